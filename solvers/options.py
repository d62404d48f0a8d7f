r"""Planning with options: synchronous SMDP value iteration with a certified stopping rule.

Over a set of options with exact models (:func:`theory.options.option_model`), the SMDP
Bellman operator :math:`(\mathcal{T}V)(s) = \max_{o:\,s\in I_o}[r^o_s + \sum_{s'}p^o_{ss'}V(s')]`
is a sup-norm contraction with modulus :math:`\beta = \max_{o,s}\sum_{s'}p^o_{ss'} \le \gamma`,
so :math:`\lVert V_{k+1} - V_k\rVert_\infty \le \varepsilon(1-\beta)/\beta` certifies
:math:`\lVert V_{k+1} - V^*_O\rVert_\infty \le \varepsilon` (the DP solvers' rule, with
:math:`\beta` for :math:`\gamma`); the reported bound is :math:`(\beta\rho + 2\delta)/(1-\beta)`
for the last change :math:`\rho` and the round-off :math:`\delta` of one backup. A state where
no option may start keeps its value (an absorbing goal: 0). ``max_iter`` stops early with the
status ``MAX_ITERATIONS``; a fixed number of sweeps (``sweeps=k``, for the paper's
iteration-by-iteration figures) reports the values after each.
"""

from __future__ import annotations

import enum
import time
from bisect import bisect_right
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from solvers import _compiled
from solvers.learning import (
    LearningStatus,
    _alpha_schedule,
    _check_episodes_end,
    _episode_settings,
    _extended,
    _sampler_arrays,
    _start,
    _states,
    _status,
    _TransitionSampler,
)
from solvers.result import ResultCore, finish
from theory.errors import InvalidArgumentError
from theory.mdp import check_mdp
from theory.options import check_option, option_model
from theory.validation import check_tolerance, integer

__all__ = [
    "IntraOptionResult",
    "OptionLearningTrace",
    "SMDPResult",
    "SMDPStatus",
    "intra_option_q_learning",
    "intra_option_value_iteration",
    "option_policy_value",
    "option_values",
    "smdp_q_learning",
    "smdp_value_iteration",
]


class SMDPStatus(enum.Enum):
    """Outcome of SMDP value iteration; the value is the message."""

    CONVERGED = "converged: the stopping rule certifies the requested accuracy"
    MAX_ITERATIONS = "reached max_iter before the stopping rule was met"
    SWEEPS = "ran the requested number of sweeps (no accuracy was requested)"

    @classmethod
    def success_member(cls):
        return cls.CONVERGED


@dataclass(frozen=True)
class SMDPResult(ResultCore):
    """``V``, the greedy ``option`` per state (-1 where none may start), ``iterations``,
    ``bellman_residual`` (the last change), ``value_error_bound`` (proven, NaN after fixed
    sweeps that were not asked to certify), ``modulus``, ``history`` (``V`` after each sweep,
    the first row ``V_0``), ``status``, ``seconds``."""

    V: np.ndarray
    option: np.ndarray
    iterations: int
    bellman_residual: float
    value_error_bound: float
    modulus: float
    history: np.ndarray
    status: SMDPStatus
    seconds: float

    @property
    def success(self):
        return self.status in (SMDPStatus.CONVERGED, SMDPStatus.SWEEPS)


def _backup(models, V, fallback):
    values = np.full((len(models), V.size), -np.inf)
    for i, m in enumerate(models):
        q = m.reward + m.transition @ V
        values[i, m.initiation] = q[m.initiation]
    best = values.argmax(axis=0)
    new = values[best, np.arange(V.size)]
    startable = np.isfinite(new)
    new = np.where(startable, new, fallback)
    return new, np.where(startable, best, -1)


def _roundoff(models, V):
    """The round-off of one backup at ``V``: ``(k + 2) u (|r| + |p||V|)`` for rows of ``k``
    entries, the largest over the options and states (the computed residual and the computed
    backup are each off by at most this much)."""
    u = np.finfo(float).eps / 2
    worst = 0.0
    absV = np.abs(V)
    for m in models:
        k = int(np.diff(m.transition.indptr).max(initial=0))
        size = np.abs(m.reward) + abs(m.transition) @ absV
        worst = max(worst, (k + 2) * u * float(size.max(initial=0.0)))
    return worst


def smdp_value_iteration(
    mdp, options, *, V0=None, tol=1e-10, max_iter=100_000, sweeps=None, throw=True
):
    """Synchronous SMDP value iteration over ``options`` (module docstring).

    Parameters
    ----------
    mdp : FiniteMDP
    options : sequence of Option
    V0 : array_like (S,), optional
        Start (zeros by default); states where no option starts keep ``V0``.
    tol : float
        Requested accuracy of ``V`` (sup norm), certified by the stopping rule.
    sweeps : int, optional
        Run exactly this many sweeps instead (status ``SWEEPS``).
    """
    start = time.perf_counter()
    check_mdp(mdp)
    if not options:
        raise InvalidArgumentError("options must hold at least one Option")
    models = [option_model(mdp, o) for o in options]
    S = mdp.n_states
    V = np.zeros(S) if V0 is None else mdp.check_values(V0, "V0").copy()
    fallback = V.copy()
    modulus = max(float(np.asarray(m.transition.sum(axis=1)).max()) for m in models)
    tol = check_tolerance(tol, "tol")
    history = [V.copy()]
    if sweeps is not None:
        sweeps = integer(sweeps, "sweeps", minimum=0)
        greedy = np.full(S, -1)
        residual = np.nan
        for _ in range(sweeps):
            new, greedy = _backup(models, V, fallback)
            residual = float(np.abs(new - V).max())
            V = new
            history.append(V.copy())
        bound = residual * modulus / (1 - modulus) if sweeps and modulus < 1 else np.nan
        result = SMDPResult(
            V,
            greedy,
            sweeps,
            residual,
            bound,
            modulus,
            np.array(history),
            SMDPStatus.SWEEPS,
            time.perf_counter() - start,
        )
        return finish(result, throw, "smdp_value_iteration")
    max_iter = integer(max_iter, "max_iter")
    threshold = tol * (1 - modulus) / max(modulus, 1e-300)
    status = SMDPStatus.MAX_ITERATIONS
    k = 0
    while k < max_iter:
        k += 1
        new, greedy = _backup(models, V, fallback)
        residual = float(np.abs(new - V).max())
        V = new
        if residual <= threshold:
            status = SMDPStatus.CONVERGED
            break
    bound = (residual * modulus + 2 * _roundoff(models, V)) / (1 - modulus)
    result = SMDPResult(
        V, greedy, k, residual, bound, modulus, np.array([V]), status, time.perf_counter() - start
    )
    return finish(result, throw, "smdp_value_iteration")


def option_policy_value(mdp, options, choice):
    """The exact value of following, in each state, the option ``choice[s]`` (re-chosen when it
    stops): :math:`V = r^{c} + P^{c}V` solved directly (``choice[s] = -1``: value 0)."""
    models = [option_model(mdp, o) for o in options]
    S = mdp.n_states
    choice = np.asarray(choice)
    r = np.zeros(S)
    rows = []
    for s in range(S):
        if choice[s] < 0:
            rows.append(sp.csr_array((1, S)))
            continue
        m = models[choice[s]]
        r[s] = m.reward[s]
        rows.append(m.transition[[s]])
    Pc = sp.vstack(rows, format="csc")
    from scipy.sparse.linalg import spsolve

    return spsolve(sp.csc_array(sp.identity(S) - Pc), r)


def option_values(mdp, options, V):
    r"""The option values :math:`Q(s, o) = r^o_s + \sum_{s'}p^o_{ss'}V(s')` over the options'
    exact models, ``(S, n_options)``, NaN where the option may not start."""
    models = [option_model(mdp, o) for o in options]
    V = mdp.check_values(V, "V")
    Q = np.full((mdp.n_states, len(models)), np.nan)
    for i, m in enumerate(models):
        Q[m.initiation, i] = (m.reward + m.transition @ V)[m.initiation]
    return Q


@dataclass(frozen=True)
class IntraOptionResult(ResultCore):
    """``Q`` ``(S, n_options)`` (the value of the option *running* in each state, also outside
    its initiation set), ``V`` (the best startable option's value, 0 where none starts), the
    greedy ``option`` (-1 where none starts), ``iterations``, ``bellman_residual``,
    ``value_error_bound`` (proven, on every entry of ``Q``), ``status``, ``seconds``."""

    Q: np.ndarray
    V: np.ndarray
    option: np.ndarray
    iterations: int
    bellman_residual: float
    value_error_bound: float
    status: SMDPStatus
    seconds: float


def _best_startable(Q, startable):
    """Per state: the largest ``Q`` over the options that may start there (0 where none may),
    and which (-1 where none)."""
    masked = np.where(startable, Q, -np.inf)
    best = masked.argmax(axis=1)
    value = masked[np.arange(Q.shape[0]), best]
    none = ~startable.any(axis=1)
    return np.where(none, 0.0, value), np.where(none, -1, best)


def intra_option_value_iteration(mdp, options, *, tol=1e-10, max_iter=100_000, throw=True):
    r"""Value iteration on the intra-option Bellman equation of Markov options,

    .. math::

        Q(s, o) = \sum_a \pi_o(a|s)\Bigl[R(s, a) + \gamma\sum_{s'}P(s'|s, a)\,U(s', o)\Bigr],
        \quad U(s', o) = (1-\beta_o(s'))\,Q(s', o) + \beta_o(s')\max_{o':\,s'\in I_{o'}} Q(s', o'),

    the expected update of intra-option Q-learning (Sutton, Precup & Singh 1999, section 6),
    with the max over no option taken as 0 (an absorbing goal). The map is a γ-contraction in
    the sup norm over all pairs, so a last change :math:`\rho` certifies
    :math:`\lVert Q - Q^*\rVert_\infty \le (\gamma\rho + 2\delta)/(1-\gamma)`, :math:`\delta`
    the round-off of one backup. On the initiation sets its fixed point is the SMDP option
    value :math:`r^o_s + \sum_{s'}p^o_{ss'}V^*_O(s')` (the claim
    ``intra-option-learning-converges`` checks that), computed here without option models.
    """
    start = time.perf_counter()
    check_mdp(mdp)
    if not options:
        raise InvalidArgumentError("options must hold at least one Option")
    if mdp.gamma >= 1:
        raise InvalidArgumentError(f"intra-option value iteration needs gamma < 1, got {mdp.gamma}")
    tol = check_tolerance(tol, "tol")
    max_iter = integer(max_iter, "max_iter")
    checked = [check_option(mdp, o) for o in options]
    startable = np.column_stack([init for init, _, _ in checked])
    beta = np.column_stack([b for _, b, _ in checked])
    P = [mdp.policy_matrix(pi, validate=False) for _, _, pi in checked]
    r = np.column_stack([mdp.policy_reward(pi) for _, _, pi in checked])
    g = mdp.gamma
    S, n = r.shape
    Q = np.zeros((S, n))

    def backup(Q):
        best, _ = _best_startable(Q, startable)
        U = (1 - beta) * Q + beta * best[:, None]
        return r + g * np.column_stack([P[i] @ U[:, i] for i in range(n)]), U

    threshold = tol * (1 - g) / g
    status = SMDPStatus.MAX_ITERATIONS
    k = 0
    while k < max_iter:
        k += 1
        new, U = backup(Q)
        residual = float(np.abs(new - Q).max())
        Q = new
        if residual <= threshold:
            status = SMDPStatus.CONVERGED
            break
    u = np.finfo(float).eps / 2
    width = max(int(np.diff(p.indptr).max(initial=0)) for p in P)
    size = np.abs(r) + g * np.column_stack([abs(P[i]) @ np.abs(U[:, i]) for i in range(n)])
    roundoff = (width + 4) * u * float(size.max(initial=0.0))
    V, greedy = _best_startable(Q, startable)
    result = IntraOptionResult(
        Q=Q,
        V=V,
        option=greedy,
        iterations=k,
        bellman_residual=residual,
        value_error_bound=(g * residual + 2 * roundoff) / (1 - g),
        status=status,
        seconds=time.perf_counter() - start,
    )
    return finish(result, throw, "intra_option_value_iteration")


@dataclass(frozen=True)
class OptionLearningTrace(ResultCore):
    """Result of an option learner: the final ``Q`` ``(S, n_options)``, per episode the
    primitive ``steps``, the option ``decisions`` and the discounted ``returns`` from the
    start, ``truncated`` (hit ``max_steps``), ``snapshots`` (``Q`` after each episode count
    asked for, ``(len(snapshot_episodes), S, n_options)``), ``status``, ``seconds``."""

    Q: np.ndarray
    steps: np.ndarray
    decisions: np.ndarray
    returns: np.ndarray
    truncated: np.ndarray
    snapshot_episodes: np.ndarray
    snapshots: np.ndarray
    status: LearningStatus
    seconds: float


class _Uniforms:
    """Uniforms from one Generator, drawn in blocks (the per-call cost of ``rng.random`` would
    dominate the step loop) and handed out in order: the stream is the same whatever the
    block size."""

    def __init__(self, rng, block=4096):
        self.rng, self.block = rng, block
        self.buffer, self.i = [], 0

    def next(self):
        if self.i == len(self.buffer):
            self.buffer, self.i = self.rng.random(self.block).tolist(), 0
        self.i += 1
        return self.buffer[self.i - 1]


class _OptionWorld:
    """What the learners' loop needs, as Python lists: who may start where, each option's
    action rule and termination, the transition sampler and the rewards."""

    def __init__(self, mdp, options, terminal, deterministic):
        check_mdp(mdp)
        if not options:
            raise InvalidArgumentError("options must hold at least one Option")
        S, A = mdp.n_states, mdp.n_actions
        self.mdp, self.S, self.A, self.n = mdp, S, A, len(options)
        checked = [check_option(mdp, o) for o in options]
        self.terminal = np.zeros(S, dtype=bool)
        if terminal is not None:
            self.terminal[_states(terminal, "terminal", S)] = True
        init = np.column_stack([c[0] for c in checked])
        stranded = np.flatnonzero(~init.any(axis=1) & ~self.terminal)
        if stranded.size:
            raise InvalidArgumentError(
                f"no option may start in the non-terminal state {int(stranded[0])}: give it an "
                "option (e.g. the primitive actions) or make it terminal"
            )
        self.startable = [np.flatnonzero(row).tolist() for row in init]
        self.beta = [c[1].tolist() for c in checked]
        self.action, self.cumulative = [], []
        for option, (_, _, pi) in zip(options, checked, strict=True):
            if pi.ndim == 1:
                self.action.append(pi.tolist())
                self.cumulative.append(None)
            elif deterministic:
                raise InvalidArgumentError(
                    f"intra-option learning (without importance weights) needs deterministic "
                    f"option policies; option {option.name!r} has a stochastic one"
                )
            else:
                self.action.append(None)
                self.cumulative.append(np.cumsum(pi, axis=1).tolist())
        # where an option may be running: its initiation set and where it may continue
        running = init | (np.column_stack([c[1] for c in checked]) < 1)
        self.running = running
        self.sampler = _TransitionSampler(mdp)
        self.R = mdp.R.tolist()
        self.terminal_list = self.terminal.tolist()

    def act(self, o, s, u):
        rule = self.action[o]
        if rule is not None:
            return rule[s]
        row = self.cumulative[o][s]
        return min(bisect_right(row, u * row[-1]), self.A - 1)


def _learner_setup(
    mdp,
    options,
    *,
    episodes,
    rng,
    alpha,
    epsilon,
    start,
    terminal,
    Q0,
    max_steps,
    gamma,
    snapshots,
    deterministic,
):
    world = _OptionWorld(mdp, options, terminal, deterministic)
    if callable(epsilon):
        raise InvalidArgumentError("the option learners take a fixed epsilon, not a schedule")
    g, Q, limit = _episode_settings(
        mdp,
        episodes=episodes,
        rng=rng,
        epsilon=epsilon,
        gamma=gamma,
        has_terminal=bool(world.terminal.any()),
        max_steps=max_steps,
        Q0=Q0,
        n_choices=world.n,
    )
    keep = np.unique(np.asarray(list(snapshots), dtype=np.int64))
    if keep.size and (keep[0] < 0 or keep[-1] > episodes):
        raise InvalidArgumentError(
            f"snapshots must be episode counts in 0..{episodes}, got {list(snapshots)!r}"
        )
    start, step_size = _start(start, world.S), _alpha_schedule(alpha)
    _check_episodes_end(bool(world.terminal.any()), max_steps)
    return world, {
        "episodes": int(episodes),
        "epsilon": float(epsilon),
        "gamma": g,
        "start": start,
        "Q": Q,
        "step_size": step_size,
        "constant_step": None if callable(alpha) else float(alpha),
        "limit": limit,
        "unlimited": max_steps is None,
        "keep": keep,
    }


def _draw_start(start, S, uniforms):
    if start is None:
        return min(int(uniforms.next() * S), S - 1)
    if np.ndim(start) == 0:
        return start
    return min(
        int(np.searchsorted(np.cumsum(start), uniforms.next() * start.sum(), "right")), S - 1
    )


def _choose(Qs, s, startable, epsilon, uniforms):
    """ε-greedy over the options that may start in ``s``, ties broken uniformly (two
    uniforms per decision, always drawn)."""
    u_explore, u_pick = uniforms.next(), uniforms.next()
    candidates = startable[s]
    if u_explore >= epsilon:
        row = Qs[s]
        top = max(row[o] for o in candidates)
        candidates = [o for o in candidates if row[o] == top]
    return candidates[min(int(u_pick * len(candidates)), len(candidates) - 1)]


def _learn(mdp, options, method, *, throw, behaviour="options", **settings):
    """Validate, then learn by the compiled loop (:mod:`solvers._compiled`)."""
    began = time.perf_counter()
    world, cfg = _learner_setup(mdp, options, deterministic=method == "intra", **settings)
    Q, steps, decisions, returns, truncated, snapshots = _learn_compiled(
        world, cfg, method, behaviour, settings["rng"]
    )
    trace = OptionLearningTrace(
        Q=Q,
        steps=steps,
        decisions=decisions,
        returns=returns,
        truncated=truncated,
        snapshot_episodes=cfg["keep"].astype(np.int64),
        snapshots=np.asarray(snapshots).reshape(-1, world.S, world.n),
        status=_status(Q, truncated, cfg["unlimited"]),
        seconds=time.perf_counter() - began,
    )
    return finish(
        trace, throw, "smdp_q_learning" if method == "smdp" else "intra_option_q_learning"
    )


def _ragged(lists):
    """A list of lists of integers as ``(pointers, entries)`` (compressed rows)."""
    sizes = [len(x) for x in lists]
    pointers = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    entries = np.array([v for x in lists for v in x], dtype=np.int64)
    return pointers, entries


def _consistent(world):
    """Per state-action row ``s * A + a``: the options whose deterministic policy takes ``a``
    in ``s`` while running there (the options an intra-option update reaches)."""
    lists = [[] for _ in range(world.S * world.A)]
    for o in range(world.n):
        for s in np.flatnonzero(world.running[:, o]).tolist():
            lists[s * world.A + world.action[o][s]].append(o)
    return lists


def _learn_compiled(world, cfg, method, behaviour, rng):
    """The compiled episode loop (:mod:`solvers._compiled`) on the arrays it reads, extending
    the step-size table as it asks: ``(Q, steps, decisions, returns, truncated, snapshots)``."""
    S, A, n = world.S, world.A, world.n
    start = cfg["start"]
    if start is None:
        start_mode, start_state = _compiled.Start.UNIFORM, 0
        start_cum, start_total = np.zeros(0), 0.0
    elif np.ndim(start) == 0:
        start_mode, start_state = _compiled.Start.FIXED, int(start)
        start_cum, start_total = np.zeros(0), 0.0
    else:
        start_mode, start_state = _compiled.Start.DISTRIBUTION, 0
        start_cum, start_total = np.cumsum(start), float(start.sum())
    action_det = np.full((n, S), -1, dtype=np.int64)
    cumulative = np.zeros((n, S, A))
    for o in range(n):
        if world.action[o] is not None:
            action_det[o] = world.action[o]
        else:
            cumulative[o] = world.cumulative[o]
    intra = method == "intra"
    # SMDP learning updates no option along the way: no consistent options anywhere
    consistent_ptr, consistent_idx = _ragged(_consistent(world) if intra else [[]] * (S * A))
    keep = cfg["keep"].astype(np.int64)
    Q = np.ascontiguousarray(cfg["Q"], dtype=np.float64)
    snapshots = np.zeros((keep.size, S, n))
    istate = np.zeros(len(_compiled.OptionSlot), dtype=np.int64)
    if keep.size and keep[0] == 0:
        snapshots[0] = Q
        istate[_compiled.OptionSlot.SNAPSHOTS] = 1
    istate[_compiled.OptionSlot.DRAWN] = _compiled.BLOCK
    episodes = cfg["episodes"]
    steps = np.zeros(episodes, dtype=np.int64)
    decisions = np.zeros(episodes, dtype=np.int64)
    returns = np.zeros(episodes)
    truncated = np.zeros(episodes, dtype=bool)
    step_size = cfg["step_size"]
    constant = cfg["constant_step"]
    alpha_table = np.zeros(0)
    fixed = (
        np.ascontiguousarray(np.array(world.beta, dtype=np.float64).reshape(n, S)),
        action_det,
        cumulative,
        consistent_ptr,
        consistent_idx,
        *_sampler_arrays(world.mdp),
        np.ascontiguousarray(world.mdp.R, dtype=np.float64),
        world.terminal,
        start_mode,
        start_state,
        np.asarray(start_cum, dtype=np.float64),
        start_total,
        float(cfg["gamma"]),
        float(cfg["epsilon"]),
        int(cfg["limit"]),
        bool(cfg["unlimited"]),
        -1.0 if constant is None else float(constant),
    )
    visits = np.zeros((S, n), dtype=np.int64)
    start_ptr, start_idx = _ragged(world.startable)
    buffer = np.zeros(_compiled.BLOCK)
    fstate = np.zeros(len(_compiled.OptionFloat))
    while True:
        code = _compiled.option_episodes(
            rng,
            intra,
            behaviour == "random-actions",
            Q,
            visits,
            start_ptr,
            start_idx,
            *fixed,
            alpha_table,
            steps,
            decisions,
            returns,
            truncated,
            keep,
            snapshots,
            buffer,
            istate,
            fstate,
        )
        if code == _compiled.Request.DONE:
            break
        alpha_table = _extended(alpha_table, step_size, int(istate[_compiled.OptionSlot.NEEDED]))
    kept = istate[_compiled.OptionSlot.SNAPSHOTS]
    return Q, steps, decisions, returns, truncated, snapshots[:kept]


def _learn_in_python(world, cfg, method, behaviour, rng):
    """The episode loop in Python: the reference the compiled loop is tested against."""
    intra_target, smdp_target = _compiled.intra_target, _compiled.smdp_target
    uniforms = _Uniforms(rng)
    S, A, n = world.S, world.A, world.n
    g, epsilon, limit, step_size = cfg["gamma"], cfg["epsilon"], cfg["limit"], cfg["step_size"]
    Qs = cfg["Q"].tolist()
    visits = [[0] * n for _ in range(S)]
    startable, beta, R, terminal = world.startable, world.beta, world.R, world.terminal_list
    draw, act = world.sampler.draw, world.act
    # intra-option: the options whose (deterministic) policy takes a in s while running there
    consistent = None
    if method == "intra":
        running = world.running
        consistent = [[[] for _ in range(A)] for _ in range(S)]
        for o in range(n):
            for s in np.flatnonzero(running[:, o]).tolist():
                consistent[s][world.action[o][s]].append(o)
    random_actions = behaviour == "random-actions"

    def best(s):
        row = Qs[s]
        return max(row[o] for o in startable[s]) if startable[s] else 0.0

    episodes = cfg["episodes"]
    steps = np.zeros(episodes, dtype=np.int64)
    decisions = np.zeros(episodes, dtype=np.int64)
    returns = np.zeros(episodes)
    truncated = np.zeros(episodes, dtype=bool)
    keep = cfg["keep"].tolist()
    snapshots = [np.array(Qs) for k in keep if k == 0]
    for ep in range(episodes):
        s = _draw_start(cfg["start"], S, uniforms)
        t, ret, disc, made = 0, 0.0, 1.0, 0
        while not terminal[s] and t < limit:
            o = None if random_actions else _choose(Qs, s, startable, epsilon, uniforms)
            made += 1
            s0, cumulative, power, stopped = s, 0.0, 1.0, False
            while True:
                u_act, u_move, u_stop = uniforms.next(), uniforms.next(), uniforms.next()
                a = min(int(u_act * A), A - 1) if random_actions else act(o, s, u_act)
                _, s2 = draw(s * A + a, u_move)
                r = R[s][a]
                cumulative += power * r
                power *= g
                ret += disc * r
                disc *= g
                t += 1
                if consistent is not None:
                    end = terminal[s2]
                    top = 0.0 if end else best(s2)
                    for c in consistent[s][a]:
                        target = r if end else intra_target(r, g, beta[c][s2], Qs[s2][c], top)
                        visits[s][c] += 1
                        Qs[s][c] += step_size(visits[s][c]) * (target - Qs[s][c])
                s = s2
                if random_actions or terminal[s] or u_stop < beta[o][s]:
                    stopped = True
                    break
                if t >= limit:
                    break
            if method == "smdp" and stopped:
                # an option cut by the time limit did not finish: no SMDP sample
                target = cumulative if terminal[s] else smdp_target(cumulative, power, best(s))
                visits[s0][o] += 1
                Qs[s0][o] += step_size(visits[s0][o]) * (target - Qs[s0][o])
        steps[ep], decisions[ep], returns[ep] = t, made, ret
        truncated[ep] = not terminal[s]
        snapshots.extend(np.array(Qs) for k in keep if k == ep + 1)
        if cfg["unlimited"] and truncated[ep]:
            break
    Q = np.array(Qs, dtype=np.float64).reshape(S, n)
    return Q, steps, decisions, returns, truncated, np.array(snapshots).reshape(-1, S, n)


def smdp_q_learning(
    mdp,
    options,
    *,
    episodes,
    rng,
    alpha=1 / 8,
    epsilon=0.1,
    start=None,
    terminal=None,
    Q0=None,
    max_steps=None,
    gamma=None,
    snapshots=(),
    throw=True,
):
    r"""SMDP Q-learning over ``options`` (Sutton, Precup & Singh 1999, section 3.2).

    In each state the learner picks an option ε-greedily among those that may start there
    (greedy ties broken uniformly at random), runs it until it stops after :math:`k` steps in
    :math:`s'` (or the episode ends), and updates

    .. math:: Q(s, o) \mathrel{+}= \alpha\bigl[r + \gamma^k \max_{o':\,s'\in I_{o'}}Q(s', o')
              - Q(s, o)\bigr],

    with :math:`r` the discounted reward collected and the max taken as 0 in a terminal state.
    An option cut by ``max_steps`` gives no update (its return is not a sample of the SMDP
    target). Randomness: one Generator, consumed as a stream of uniforms in a fixed pattern
    (two per decision, three per primitive step: action, move, termination).

    Parameters
    ----------
    mdp : FiniteMDP
    options : sequence of Option
        Every non-terminal state needs an option that may start there.
    episodes : int
    rng : numpy.random.Generator
    alpha : float or callable ``n_visits -> step size``
        Constant (1/8 as in the paper's rooms experiment) or a schedule in the visits of
        ``(s, o)``.
    epsilon : float
    start : int or array_like (S,), optional
        Start state or distribution (uniform by default).
    terminal : array_like of int, optional
        Terminal states (value 0; the episode ends there).
    Q0 : array_like (S, n_options), optional
    max_steps : int, optional
        Time limit per episode in primitive steps.
        Required without terminal states. Without it an episode runs until a terminal
        state, and one that runs ``EPISODE_STEP_CAP`` (:data:`solvers.learning.EPISODE_STEP_CAP`,
        ten million) steps stops the learner with status ``EPISODE_NEVER_ENDED`` (raised as
        :class:`~theory.errors.SolverFailure` with ``throw=True``), so no call runs forever.
    gamma : float, optional
        Discount (the MDP's by default).
    snapshots : iterable of int
        Episode counts after which to keep a copy of ``Q`` (0: the initial ``Q``).
    throw : bool
        Raise :class:`~theory.errors.SolverFailure` if ``Q`` diverges.

    Returns
    -------
    OptionLearningTrace
    """
    return _learn(
        mdp,
        options,
        "smdp",
        throw=throw,
        episodes=episodes,
        rng=rng,
        alpha=alpha,
        epsilon=epsilon,
        start=start,
        terminal=terminal,
        Q0=Q0,
        max_steps=max_steps,
        gamma=gamma,
        snapshots=snapshots,
    )


def intra_option_q_learning(
    mdp,
    options,
    *,
    episodes,
    rng,
    behaviour="options",
    alpha=1 / 4,
    epsilon=0.1,
    start=None,
    terminal=None,
    Q0=None,
    max_steps=None,
    gamma=None,
    snapshots=(),
    throw=True,
):
    r"""Intra-option Q-learning (Sutton, Precup & Singh 1999, section 6): after every primitive
    step :math:`(s, a, r, s')`, every option :math:`o` that may be running in ``s`` and whose
    (deterministic) policy takes ``a`` there is updated,

    .. math:: Q(s, o) \mathrel{+}= \alpha\bigl[r + \gamma U(s', o) - Q(s, o)\bigr], \quad
              U(s', o) = (1-\beta_o(s'))Q(s', o) + \beta_o(s')\max_{o':\,s'\in I_{o'}}Q(s', o'),

    whichever option (or none) generated the step: learning about options that are never
    executed. ``behaviour``: ``"options"`` (ε-greedy over the options, each run until it stops,
    as :func:`smdp_q_learning`) or ``"random-actions"`` (uniformly random primitive actions).
    ``Q(s, o)`` is learned wherever the option may be running (its initiation set and where
    :math:`\beta_o < 1`); its expected update is :func:`intra_option_value_iteration`'s
    operator. Options must be Markov with deterministic policies (named error otherwise). Other
    parameters as in :func:`smdp_q_learning`; ``alpha`` counts the visits of ``(s, o)``.
    """
    if behaviour not in ("options", "random-actions"):
        raise InvalidArgumentError(
            f"behaviour must be 'options' or 'random-actions', got {behaviour!r}"
        )
    return _learn(
        mdp,
        options,
        "intra",
        throw=throw,
        behaviour=behaviour,
        episodes=episodes,
        rng=rng,
        alpha=alpha,
        epsilon=epsilon,
        start=start,
        terminal=terminal,
        Q0=Q0,
        max_steps=max_steps,
        gamma=gamma,
        snapshots=snapshots,
    )
