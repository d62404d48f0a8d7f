r"""Tabular temporal-difference control: Q-learning (Watkins & Dayan 1992) and Sarsa(0).

Episodic tasks on a :class:`~theory.mdp.FiniteMDP` with a set of terminal (absorbing) states:
an episode starts in ``start`` (a state, or drawn from a distribution), runs until it enters a
terminal state or reaches ``max_steps`` (a time limit, which truncates), and the value of a
terminal state is 0. Updates, with step size :math:`\alpha` and shaping term
:math:`F(s, a, s') = \gamma\Phi(s') - \Phi(s)` (optional):

* Q-learning: :math:`Q(s,a) \mathrel{+}= \alpha[r + F + \gamma\max_{a'}Q(s',a') - Q(s,a)]`;
* Sarsa(0): :math:`Q(s,a) \mathrel{+}= \alpha[r + F + \gamma Q(s',a') - Q(s,a)]` with
  :math:`a'` the action actually taken next.

The discount may be overridden (``gamma=1`` for undiscounted episodic tasks, where ε-greedy
exploration makes episodes end with probability 1). Rewards are drawn as the expected reward
:math:`R(s, a)` (deterministic given the pair), transitions from :math:`P(\cdot\mid s,a)`.

Randomness: one explicit ``numpy.random.Generator``, consumed in a fixed pattern (per step: one
uniform for exploration, one for the exploratory action, one for the transition), so that two
learners run from generators with the same seed see the same experience as long as they take
the same actions (Wiewiora 2003's equivalence, tested).

Fixed point of Sarsa with a fixed :math:`\varepsilon` (:func:`sarsa_fixed_point`): the expected
update of Sarsa(0) under an ε-greedy policy is stationary at
:math:`Q^\varepsilon(s,a) = R(s,a) + \gamma\sum_{s'}P(s'|s,a)V^\varepsilon(s')` with
:math:`V^\varepsilon(s) = \max_b[(1-\varepsilon)Q^\varepsilon(s,b) +
\varepsilon\,\mathrm{mean}_c\,Q^\varepsilon(s,c)]`. :math:`V^\varepsilon` is the optimal value of
the *ε-soft* MDP, where choosing ``b`` executes ``b`` with probability :math:`1-\varepsilon` and a
uniformly random action otherwise (so :math:`V^\varepsilon` is the best value of any ε-greedy
policy; Sutton & Barto 2018, §5.4), and it is computed by certified policy iteration on that MDP.

Exploration: a fixed ε, or a schedule ``epsilon(n)`` of the number of decisions made in the
current state (e.g. :math:`\min(1, 5/\sqrt n)`: greedy in the limit with infinite exploration,
GLIE, under which Sarsa(0) converges to :math:`Q^*`; Singh et al. 2000).

Policies: ``"epsilon-greedy"`` (ties to the lowest action index), or a callable
``policy(q_row, u_explore, u_action) -> action`` for other rules (e.g. one that looks at
absolute Q values, which breaks that equivalence).
"""

from __future__ import annotations

import enum
import inspect
import time
from bisect import bisect_right
from dataclasses import dataclass, replace

import numpy as np

from solvers import _compiled
from solvers.result import ResultCore, finish
from theory.errors import InvalidArgumentError
from theory.mdp import check_mdp
from theory.shaping import potential_term, shaping_on_transitions
from theory.validation import check_rng, integer, real_array, real_number

__all__ = [
    "EPISODE_STEP_CAP",
    "LearningStatus",
    "LearningTrace",
    "SarsaFixedPoint",
    "q_learning",
    "sarsa",
    "sarsa_fixed_point",
    "start_distribution",
]


# Without max_steps an episode runs until a terminal state; past this many steps it is taken to
# never get there (a greedy policy in a rewarding loop, a terminal state it cannot reach) and the
# learner stops with LearningStatus.EPISODE_NEVER_ENDED instead of running forever.
EPISODE_STEP_CAP = 10_000_000


class LearningStatus(enum.Enum):
    """Outcome of a learner; the value is the message."""

    COMPLETED = "every episode ran to a terminal state or to its time limit"
    EPISODE_NEVER_ENDED = (
        f"an episode ran {EPISODE_STEP_CAP:,} steps without reaching a terminal state (under "
        "this policy it may never reach one): pass max_steps, a time limit per episode"
    )
    DIVERGED = (
        "Q has entries that are not finite: the step sizes, the rewards or an undiscounted task "
        "without terminal states made the updates diverge"
    )

    @classmethod
    def success_member(cls):
        return cls.COMPLETED


@dataclass(frozen=True)
class LearningTrace(ResultCore):
    """Result of a learner: final ``Q``, steps per episode, and (if recorded) the actions taken,
    the visited states, snapshots of ``Q`` after each episode and every change of the greedy
    policy (``greedy_changes``: rows ``(step, state, action)``, ``step`` counting the
    transitions of all episodes, the change made by that step's update; the greedy action is
    the first maximum, as the learner's).

    ``status`` is ``DIVERGED`` when ``Q`` ends with a non-finite entry (raised as
    :class:`~theory.errors.SolverFailure` with ``throw=True``); ``truncated`` marks the episodes
    that hit ``max_steps``, which is not a failure."""

    Q: np.ndarray
    steps: np.ndarray
    returns: np.ndarray
    actions: np.ndarray | None
    states: np.ndarray | None
    Q_history: np.ndarray | None
    truncated: np.ndarray
    greedy_changes: np.ndarray | None = None
    status: LearningStatus = LearningStatus.COMPLETED
    seconds: float = 0.0


def _alpha_schedule(alpha):
    if callable(alpha):
        return alpha
    a = float(alpha)
    if not 0 < a <= 1:
        raise InvalidArgumentError(f"alpha must be in (0, 1] or a callable, got {alpha!r}")
    return lambda n: a


def _states(states, name, S):
    """Integer state indices in ``range(S)``, or a named error."""
    array = np.atleast_1d(np.asarray(states))
    if array.size and not np.issubdtype(array.dtype, np.integer):
        raise InvalidArgumentError(f"{name} must be state indices (integers), got {states!r}")
    outside = array[(array < 0) | (array >= S)]
    if outside.size:
        whole = "" if np.ndim(states) == 0 else f" (in {states!r})"
        raise InvalidArgumentError(
            f"{name} must be states in 0..{S - 1}, got {int(outside[0])}{whole}"
        )
    return array.astype(np.int64)


def _start(start, S):
    """A start state (an index) or a start distribution over the ``S`` states."""
    if start is None:
        return None
    if np.ndim(start) == 0:
        return int(_states(start, "start", S)[0])
    p = real_array(start, "start", ndim=1)
    if p.shape != (S,) or (p < 0).any() or not np.isclose(p.sum(), 1.0, rtol=0, atol=1e-9):
        raise InvalidArgumentError(
            f"start must be a state in 0..{S - 1} or a distribution over the {S} states "
            f"(non-negative, summing to 1), got {np.array2string(p, threshold=6)}"
        )
    return p


def start_distribution(mdp, start=None):
    """The start distribution as a vector: ``start`` a state or a distribution (validated as
    the learners' ``start``), or, when ``None``, the MDP's initial distribution, or uniform."""
    start = _start(start, mdp.n_states)
    if start is None:
        if mdp.initial is None:
            return np.full(mdp.n_states, 1.0 / mdp.n_states)
        return np.asarray(mdp.initial, float)
    if np.ndim(start) == 0:
        return np.eye(mdp.n_states)[start]
    return start


@dataclass(frozen=True)
class _Settings:
    """A learner's validated options (what :func:`_settings` checked and derived)."""

    episodes: int
    epsilon: object  # a float, or a callable of the state's decision count
    gamma: float
    terminal: np.ndarray  # bool (S,)
    start: object  # None, a state, or a distribution
    Q0: np.ndarray
    extra: np.ndarray | None  # the shaping term per stored transition
    step_size: object
    constant_step: float | None
    act: object  # None for epsilon-greedy, else the policy callable
    limit: int
    unlimited: bool  # no max_steps: an episode at the limit is one that never ended


def _settings(
    mdp,
    *,
    episodes,
    rng,
    alpha,
    epsilon,
    start,
    terminal,
    Q0,
    potential,
    shaping,
    max_steps,
    gamma,
    policy,
    record,
):
    """Validate a learner's options (named errors) and derive what the loop needs."""
    check_mdp(mdp)
    S, A = mdp.n_states, mdp.n_actions
    if not mdp.all_available:
        raise InvalidArgumentError("the learners need every action available in every state")
    is_terminal = np.zeros(S, dtype=bool)
    if terminal is not None:
        is_terminal[_states(terminal, "terminal", S)] = True
    g, Q, limit = _episode_settings(
        mdp,
        episodes=episodes,
        rng=rng,
        epsilon=epsilon,
        gamma=gamma,
        has_terminal=bool(is_terminal.any()),
        max_steps=max_steps,
        Q0=Q0,
        n_choices=A,
    )
    start = _start(start, S)
    phi = None if potential is None else real_array(potential, "potential")
    if phi is not None and phi.shape != (S,):
        raise InvalidArgumentError(f"potential must have shape ({S},), got {phi.shape}")
    if phi is not None and shaping is not None:
        raise InvalidArgumentError("give potential or shaping, not both")
    if phi is not None:
        shaping = potential_term(phi, g)
    greedy = policy in (None, "epsilon-greedy")
    if not greedy and not callable(policy):
        raise InvalidArgumentError(f"policy must be 'epsilon-greedy' or a callable, got {policy!r}")
    step_size = _alpha_schedule(alpha)
    _check_episodes_end(bool(is_terminal.any()), max_steps)
    return _Settings(
        episodes=int(episodes),
        epsilon=epsilon if callable(epsilon) else float(epsilon),
        gamma=g,
        terminal=is_terminal,
        start=start,
        Q0=Q,
        extra=None if shaping is None else shaping_on_transitions(mdp, shaping),
        step_size=step_size,
        constant_step=None if callable(alpha) else float(alpha),
        act=None if greedy else policy,
        limit=limit,
        unlimited=max_steps is None,
    )


def _episode_settings(
    mdp, *, episodes, rng, epsilon, gamma, has_terminal, max_steps, Q0, n_choices
):
    """The checks every episodic learner shares (the tabular and the option learners): returns
    the discount, the initial ``Q`` ``(S, n_choices)`` and the time limit (``EPISODE_STEP_CAP``
    for none: see :attr:`LearningStatus.EPISODE_NEVER_ENDED`)."""
    check_rng(rng)
    integer(episodes, "episodes")
    if not callable(epsilon) and not 0 <= real_number(epsilon, "epsilon") <= 1:
        raise InvalidArgumentError(f"epsilon must be in [0, 1] or a callable, got {epsilon!r}")
    g = mdp.gamma if gamma is None else real_number(gamma, "gamma")
    if not 0 <= g <= 1:
        raise InvalidArgumentError(f"gamma must be in [0, 1], got {gamma!r}")
    if max_steps is not None:
        integer(max_steps, "max_steps", phrase="a positive integer or None")
    S = mdp.n_states
    Q = np.zeros((S, n_choices)) if Q0 is None else real_array(Q0, "Q0").copy()
    if Q.shape != (S, n_choices):
        raise InvalidArgumentError(f"Q0 must have shape ({S}, {n_choices}), got {Q.shape}")
    if not np.isfinite(Q).all():
        s, c = np.argwhere(~np.isfinite(Q))[0]
        raise InvalidArgumentError(f"Q0 must be finite, got Q0[{s}, {c}] = {float(Q[s, c])!r}")
    return g, Q, EPISODE_STEP_CAP if max_steps is None else int(max_steps)


def _check_episodes_end(has_terminal, max_steps):
    """Checked after every other option (which are named first): an episode ends at a
    terminal state or at ``max_steps``, so one of them is needed."""
    if not has_terminal and max_steps is None:
        raise InvalidArgumentError(
            "without terminal states an episode never ends: pass terminal= (the absorbing "
            "states) or max_steps (a time limit per episode)"
        )


def _exploration(schedule, n):
    """The exploration rate ``schedule(n)`` at a state's ``n``-th decision, checked."""
    e = schedule(n)
    if not 0 <= e <= 1:
        raise InvalidArgumentError(f"epsilon({n}) must be in [0, 1], got {e!r}")
    return e


class _TransitionSampler:
    """Draws ``s'`` from ``P(. | s, a)`` by inverting the row's cumulative sums with one
    uniform; held as Python lists, since numpy's per-call overhead on rows of a few entries
    dominated the loop (the arithmetic is the same IEEE double arithmetic in the same order)."""

    def __init__(self, mdp):
        cum, before, indptr, indices = self._arrays = _sampler_arrays(mdp)
        self.row_start = before.tolist()
        self.cum, self.indptr, self.indices = cum.tolist(), indptr.tolist(), indices.tolist()

    def successors(self, rows, uniforms):
        """One successor per entry of ``rows`` (state-action rows ``s * A + a``), each selected
        by its uniform as :meth:`draw` selects one: a single ``searchsorted`` for all of them."""
        cum, before, indptr, indices = self._arrays
        target = before[rows] + uniforms * (cum[indptr[rows + 1] - 1] - before[rows])
        k = np.clip(np.searchsorted(cum, target, side="right"), indptr[rows], indptr[rows + 1] - 1)
        return indices[k]

    def draw(self, row, u):
        """``(k, s')``: the stored transition ``k`` of ``row`` selected by the uniform ``u``."""
        lo, hi = self.indptr[row], self.indptr[row + 1]
        base = self.row_start[row]
        k = min(bisect_right(self.cum, base + u * (self.cum[hi - 1] - base), lo, hi), hi - 1)
        return k, self.indices[k]


def _sampler_arrays(mdp):
    """The transition table as the samplers read it (:class:`_TransitionSampler` and the
    compiled loops): cumulative probabilities, each row's starting sum, row pointers and
    successors."""
    P = mdp.P
    cum = np.cumsum(P.data)
    row_start = np.concatenate([[0.0], cum])[P.indptr[:-1]]
    return cum, row_start, P.indptr.astype(np.int64), P.indices.astype(np.int64)


def _run(mdp, method, *, throw, **options):
    """Validate, then learn: Q-learning (``method="q"``) or Sarsa(0), by the compiled loop for
    the ε-greedy policy and by the Python loop for a callable one (the same loop, the same
    draws: :mod:`solvers._compiled`)."""
    began = time.perf_counter()
    setup = _settings(mdp, **options)
    run = _run_in_python if setup.act is not None else _run_compiled
    trace = run(mdp, method, setup, options["rng"], options["record"])
    trace = replace(trace, seconds=time.perf_counter() - began)
    return finish(trace, throw, "q_learning" if method == "q" else "sarsa")


def _trace(Q, steps, returns, truncated, unlimited, record, states, actions, history, changes):
    return LearningTrace(
        Q=Q,
        steps=steps,
        returns=returns,
        actions=np.asarray(actions, dtype=np.int64) if record else None,
        states=np.asarray(states, dtype=np.int64) if record else None,
        Q_history=np.asarray(history) if record else None,
        truncated=truncated,
        greedy_changes=np.asarray(changes, dtype=np.int64).reshape(-1, 3) if record else None,
        status=_status(Q, truncated, unlimited),
    )


def _extended(table, schedule, needed, check=None):
    """``table`` of ``schedule(1..m)`` extended to at least ``needed`` entries (doubling, so that
    a run asks O(log n) times); a value ``check`` refuses is computed only when needed."""
    values = table.tolist()
    target = max(needed, 2 * len(values), 1024)
    for n in range(len(values) + 1, target + 1):
        value = schedule(n)
        if check is not None and not 0 <= value <= 1:
            if n <= needed:
                check(schedule, n)
            break
        values.append(value)
    return np.array(values, dtype=np.float64)


def _run_compiled(mdp, method, setup, rng, record):
    """The episode loop of :mod:`solvers._compiled`, extending its tables and records as
    it asks."""
    S, A = mdp.n_states, mdp.n_actions
    start = setup.start
    if start is None:
        start_mode, start_state, start_cdf = _compiled.Start.UNIFORM, 0, np.zeros(0)
    elif np.ndim(start) == 0:
        start_mode, start_state, start_cdf = _compiled.Start.FIXED, int(start), np.zeros(0)
    else:
        # as numpy.random.Generator.choice(S, p=start) builds its table
        start_cdf = np.asarray(start, dtype=np.float64).cumsum()
        start_cdf /= start_cdf[-1]
        start_mode, start_state = _compiled.Start.DISTRIBUTION, 0
    schedule = setup.epsilon if callable(setup.epsilon) else None
    alpha_table = np.zeros(0)
    eps_table = np.zeros(0)
    episodes = setup.episodes
    Q = np.ascontiguousarray(setup.Q0, dtype=np.float64)
    capacity = 4096 if record else 0
    states = np.zeros(capacity, dtype=np.int64)
    actions = np.zeros(capacity, dtype=np.int64)
    changes = np.zeros((capacity, 3), dtype=np.int64)
    history = np.zeros((episodes if record else 0, S, A))
    steps = np.zeros(episodes, dtype=np.int64)
    returns = np.zeros(episodes)
    truncated = np.zeros(episodes, dtype=bool)
    istate = np.zeros(len(_compiled.TabularSlot), dtype=np.int64)
    fstate = np.zeros(len(_compiled.TabularFloat))
    pending = np.zeros(4)
    fixed = (
        np.ascontiguousarray(mdp.R, dtype=np.float64),
        *_sampler_arrays(mdp),
        np.zeros(0) if setup.extra is None else np.asarray(setup.extra, dtype=np.float64),
        setup.terminal,
        start_mode,
        start_state,
        start_cdf,
        float(setup.gamma),
        int(setup.limit),
        bool(setup.unlimited),
        -1.0 if setup.constant_step is None else float(setup.constant_step),
    )
    visits = np.zeros((S, A), dtype=np.int64)
    decisions = np.zeros(S, dtype=np.int64)
    greedy_actions = np.array([_first_maximum(row) for row in Q], dtype=np.int64)
    while True:
        code = _compiled.tabular_episodes(
            rng,
            method == "q",
            Q,
            visits,
            decisions,
            greedy_actions,
            *fixed,
            alpha_table,
            -1.0 if schedule is not None else float(setup.epsilon),
            eps_table,
            steps,
            returns,
            truncated,
            record,
            states,
            actions,
            history,
            changes,
            istate,
            fstate,
            pending,
        )
        if code == _compiled.Request.DONE:
            break
        needed = int(istate[_compiled.TabularSlot.NEEDED])
        if code == _compiled.Request.NEED_ALPHA:
            alpha_table = _extended(alpha_table, setup.step_size, needed)
        elif code == _compiled.Request.NEED_EPSILON:
            eps_table = _extended(eps_table, schedule, needed, check=_exploration)
        else:
            capacity *= 2
            states = np.resize(states, capacity)
            actions = np.resize(actions, capacity)
            changes = np.resize(changes, (capacity, 3))
    recorded, n_changes, done = (
        int(istate[i])
        for i in (
            _compiled.TabularSlot.RECORDED,
            _compiled.TabularSlot.CHANGES,
            _compiled.TabularSlot.EPISODE,
        )
    )
    return _trace(
        Q,
        steps,
        returns,
        truncated,
        setup.unlimited,
        record,
        states[:recorded],
        actions[:recorded],
        history[:done],
        changes[:n_changes],
    )


def _first_maximum(row):
    """The first maximum of ``row`` as the learners break ties (Python's ``max`` with a key)."""
    return max(range(len(row)), key=row.__getitem__)


def _run_in_python(mdp, method, setup, rng, record):
    """The episode loop in Python: for a callable ``policy``, and the reference the compiled
    loop is tested against."""
    sampler = _TransitionSampler(mdp)
    S, A = mdp.n_states, mdp.n_actions
    g, epsilon, limit, start = setup.gamma, setup.epsilon, setup.limit, setup.start
    act, constant_step, step_size = setup.act, setup.constant_step, setup.step_size
    greedy = act is None
    draw = sampler.draw
    R = mdp.R.tolist()
    Qs = setup.Q0.tolist()
    extra_list = None if setup.extra is None else setup.extra.tolist()
    terminal_list = setup.terminal.tolist()
    visits = [[0] * A for _ in range(S)]
    by_value = [row.__getitem__ for row in Qs]
    action_range = range(A)
    episodes = setup.episodes
    steps = np.zeros(episodes, dtype=np.int64)
    returns = np.zeros(episodes)
    truncated = np.zeros(episodes, dtype=bool)
    actions, states, history, changes = [], [], [], []
    greedy_actions = [_first_maximum(row) for row in Qs]
    q_learning = method == "q"

    def draw_start():
        if start is None:
            return int(rng.integers(S))
        if np.ndim(start) == 0:
            return start
        return int(rng.choice(S, p=start))

    schedule = epsilon if callable(epsilon) else None
    decisions = [0] * S

    def choose(s, u_explore, u_action):
        if greedy:
            if schedule is not None:
                decisions[s] += 1
                explore = u_explore < _exploration(schedule, decisions[s])
            else:
                explore = u_explore < epsilon
            if explore:
                return int(u_action * A)
            return max(action_range, key=by_value[s])  # first maximum, as numpy.argmax
        return act(np.array(Qs[s]), u_explore, u_action)

    for ep in range(episodes):
        s = draw_start()
        u_explore, u_action = rng.random(2).tolist()
        a = choose(s, u_explore, u_action)
        t, ret, disc = 0, 0.0, 1.0
        while not terminal_list[s] and t < limit:
            if record:
                states.append(s)
                actions.append(a)
            # one stream, in the order: transition, then the next action's two uniforms
            u_move, u_explore, u_action = rng.random(3).tolist()
            k, s2 = draw(s * A + a, u_move)
            r = R[s][a]
            if extra_list is not None:
                r = r + extra_list[k]
            ret += disc * R[s][a]
            disc *= g
            visits[s][a] += 1
            a2 = choose(s2, u_explore, u_action)
            if terminal_list[s2]:
                bootstrap = 0.0
            elif q_learning:
                bootstrap = max(Qs[s2])
            else:
                bootstrap = Qs[s2][a2]
            lr = constant_step if constant_step is not None else step_size(visits[s][a])
            Qs[s][a] += lr * (r + g * bootstrap - Qs[s][a])
            if record:
                best = max(action_range, key=by_value[s])
                if best != greedy_actions[s]:
                    greedy_actions[s] = best
                    changes.append((len(states) - 1, s, best))
            s, a = s2, a2
            t += 1
        steps[ep] = t
        returns[ep] = ret
        truncated[ep] = not terminal_list[s]
        if record:
            history.append(np.array(Qs))
        if setup.unlimited and truncated[ep]:
            break
    Q = np.array(Qs, dtype=np.float64).reshape(S, A)
    return _trace(
        Q, steps, returns, truncated, setup.unlimited, record, states, actions, history, changes
    )


def _status(Q, truncated, unlimited):
    if unlimited and truncated.any():
        return LearningStatus.EPISODE_NEVER_ENDED
    return LearningStatus.COMPLETED if np.isfinite(Q).all() else LearningStatus.DIVERGED


def _signature(
    mdp,
    *,
    episodes,
    rng,
    alpha=0.2,
    epsilon=0.1,
    start=None,
    terminal=None,
    Q0=None,
    potential=None,
    shaping=None,
    max_steps=None,
    gamma=None,
    policy=None,
    record=False,
    throw=True,
):
    """The learners' one signature (bound by :func:`_learner`)."""


_SIGNATURE = inspect.signature(_signature)


def _setup(mdp, rng, **options):
    """The options of ``q_learning(mdp, rng=rng, **options)`` validated and derived, for
    calling a loop (``_run_compiled``, ``_run_in_python``) directly: ``(setup, record)``."""
    bound = _SIGNATURE.bind(mdp, rng=rng, **options)
    bound.apply_defaults()
    arguments = dict(bound.arguments)
    arguments.pop("mdp"), arguments.pop("throw")
    return _settings(mdp, **arguments), arguments["record"]


def _learner(method, name, doc):
    """A learner with the signature of :func:`_signature` and the given docstring."""

    def learner(*args, **kwargs):
        bound = _SIGNATURE.bind(*args, **kwargs)
        bound.apply_defaults()
        options = dict(bound.arguments)
        return _run(options.pop("mdp"), method, **options)

    learner.__name__ = learner.__qualname__ = name
    learner.__doc__ = doc
    learner.__signature__ = _SIGNATURE
    learner.__module__ = __name__
    return learner


q_learning = _learner(
    "q",
    "q_learning",
    """Tabular Q-learning (module docstring).

    Parameters
    ----------
    mdp : FiniteMDP
    episodes : int
    rng : numpy.random.Generator
    alpha : float or callable ``n_visits -> step size``
    epsilon : float or callable ``n -> rate``
        Exploration rate of the ε-greedy policy, or a schedule in the number ``n`` of decisions
        made so far in the current state (counting this one), e.g. ``lambda n: n ** -0.5``,
        greedy in the limit with infinite exploration (GLIE; Singh et al. 2000).
    start : int or array_like (S,), optional
        Start state or distribution (uniform by default).
    terminal : array_like of int, optional
        Terminal states (value 0, the episode ends there).
    Q0 : array_like (S, A), optional
        Initial Q (zeros by default).
    potential : array_like (S,), optional
        Potential of the shaping term ``gamma phi(s') - phi(s)``.
    shaping : callable, sparse (S*A, S) or array (S, A, S), optional
        A general shaping term ``F(s, a, s')`` added to every reward, in any form that
        :func:`theory.shaping.shaping_on_transitions` takes (not with ``potential``).
    max_steps : int, optional
        Time limit per episode.
        Required without terminal states. Without it an episode runs until a terminal
        state, and one that runs ``EPISODE_STEP_CAP`` (:data:`solvers.learning.EPISODE_STEP_CAP`,
        ten million) steps stops the learner with status ``EPISODE_NEVER_ENDED`` (raised as
        :class:`~theory.errors.SolverFailure` with ``throw=True``), so no call runs forever.
    gamma : float, optional
        Discount of the learner (the MDP's by default; 1 allowed with terminal states).
    policy : "epsilon-greedy" or callable
    record : bool
        Keep the states, actions, Q after each episode and the greedy policy's changes.
    throw : bool
        Raise :class:`~theory.errors.SolverFailure` if ``Q`` diverges (a non-finite entry);
        with ``False`` the trace comes back with the status ``DIVERGED``.

    Returns
    -------
    LearningTrace
    """,
)

sarsa = _learner("sarsa", "sarsa", """Tabular Sarsa(0); parameters as in :func:`q_learning`.""")


@dataclass(frozen=True)
class SarsaFixedPoint:
    r"""The stationary point of Sarsa(0) with a fixed ε (module docstring).

    Attributes
    ----------
    Q : ndarray (S, A)
        :math:`Q^\varepsilon`.
    V : ndarray (S,)
        :math:`V^\varepsilon`, the optimal value over ε-greedy policies.
    policy : ndarray (S, A)
        The ε-greedy policy of ``Q`` (ties to the lowest action index, as the learners break
        them), as action probabilities.
    target_variance : ndarray (S, A)
        The conditional variance of Sarsa's target :math:`r + \gamma Q^\varepsilon(s', a')` given
        :math:`(s, a)`, with :math:`s' \sim P(\cdot|s,a)` and :math:`a'` drawn from ``policy``.
    value_error_bound : float
        Proven bound on :math:`\lVert V - V^\varepsilon\rVert_\infty` (from policy iteration on
        the ε-soft MDP); ``Q`` is off by at most ``gamma`` times it.
    """

    Q: np.ndarray
    V: np.ndarray
    policy: np.ndarray
    target_variance: np.ndarray
    value_error_bound: float


def sarsa_fixed_point(mdp, *, epsilon):
    """Solve for the stationary point of Sarsa(0) with exploration ``epsilon`` (module docstring).

    Terminal states of the learners correspond to absorbing states with reward 0 in ``mdp``
    (their value is then 0 here too). Uses the MDP's discount, which must be below 1.
    """
    from solvers.dp import policy_iteration

    check_mdp(mdp)
    if not mdp.all_available:
        raise InvalidArgumentError("sarsa_fixed_point needs every action available in every state")
    if not 0 <= real_number(epsilon, "epsilon") <= 1:
        raise InvalidArgumentError(f"epsilon must be in [0, 1], got {epsilon!r}")
    S, A = mdp.n_states, mdp.n_actions
    result = policy_iteration(mdp.epsilon_soft(epsilon))
    V = result.V_policy
    Q = mdp.q_values(V)
    policy = np.full((S, A), epsilon / A)
    policy[np.arange(S), Q.argmax(axis=1)] += 1 - epsilon
    # law of total variance over (s', a'), each part as a sum of centred squares (no
    # cancellation of E[X^2] - E[X]^2 when |Q| is large against its spread)
    V_next = (policy * Q).sum(axis=1)
    within = (policy * (Q - V_next[:, None]) ** 2).sum(axis=1)
    P = mdp.P
    mean = P @ V_next
    rows = np.repeat(np.arange(S * A), np.diff(P.indptr))
    between = np.bincount(
        rows, weights=P.data * (V_next[P.indices] - mean[rows]) ** 2, minlength=S * A
    )
    variance = (mdp.gamma**2 * (P @ within + between)).reshape(S, A)
    return SarsaFixedPoint(
        Q=Q,
        V=V,
        policy=policy,
        target_variance=variance,
        value_error_bound=float(result.value_error_bound),
    )
