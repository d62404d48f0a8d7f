r"""Model-based exploration on a :class:`~theory.mdp.FiniteMDP` used as a simulator: R-max
(Brafman & Tennenholtz 2002) and E³ (Kearns & Singh 2002), with a trace that the true model
audits step by step.

**R-max.** A pair :math:`(s, a)` is *known* once it has been tried ``m`` times. The R-max
model has one extra, absorbing state :math:`s^\dagger` worth :math:`R_{max}/(1-\gamma)`
(reward :math:`R_{max}` under every action); an unknown pair leads to it with reward
:math:`R_{max}`, a known pair to the empirical distribution of its ``m`` first successors with
its observed reward. The agent acts greedily with respect to the model's optimal values,
re-planned (certified policy iteration, warm-started from the last policy) whenever a pair
becomes known: optimism in the face of uncertainty, an implicit explore-or-exploit.

Optimism, exactly (derived here). Let :math:`\tilde M` be the R-max model with the *true*
transitions on the known pairs. Its optimal value is at least :math:`V^*` of the true MDP
(every unknown pair is worth :math:`R_{max}/(1-\gamma) \ge Q^*`), and the actual model
:math:`\hat M` differs from :math:`\tilde M` only on the known pairs' transitions, by
:math:`\varepsilon_P = \max_{known}\lVert\hat P - P\rVert_1`; the simulation lemma
(:mod:`theory.exploration`) applied to :math:`\tilde M`'s optimal policy gives
:math:`V^*_{\hat M} \ge V^*_{\tilde M} - \gamma\varepsilon_P\,\mathrm{span}(V^*_{\tilde M})/
(2(1-\gamma)) \ge V^* - \text{that}`.

**E³.** A *state* is known once each of its actions has been tried ``m`` times. In an unknown
state the agent *wanders*: it takes the action tried least often (the first such), so every
wandering step adds a sample to a pair with fewer than ``m``, and there are at most
:math:`S A m` of them. In a known state it consults two models on the known set :math:`K`
plus one absorbing state :math:`s_0` that stands for every unknown state (the empirical
transitions of the ``m`` first samples; mass that leaves :math:`K` goes to :math:`s_0`): the
*exploitation* MDP :math:`\hat M_K` (the observed rewards, :math:`s_0` worth 0), solved by
certified policy iteration, and the *exploration* MDP (reward only for reaching :math:`s_0`),
solved exactly over ``horizon`` :math:`T` steps by backward induction: :math:`\hat p_T(s)` is the
largest probability of leaving :math:`K` within :math:`T` steps, with its (non-stationary)
policy. If :math:`\hat p_T(s) \ge \alpha` (``escape_threshold``) the agent *explores*: it
follows that policy for :math:`T` steps or until it reaches an unknown state; otherwise it
*exploits* for one step and decides again. This is the paper's algorithm with its two
auxiliary MDPs and its escape-probability test (a lecture that names only the exploration MDP,
or stops when its value is 0, describes less).

The explore-or-exploit lemma in discounted form (derived here; the paper's is for
:math:`T`-step returns). Let :math:`M_K` be the exploitation MDP with the *true* transitions,
rewards in :math:`[0, R_{max}]` and :math:`G = R_{max}/(1-\gamma)`. For any policy and known
:math:`s`, with :math:`\tau` the first time an unknown state is entered, :math:`V^\pi_M(s) =
V^\pi_{M_K}(s) + E[\gamma^\tau V^\pi_M(s_\tau)] \le V^\pi_{M_K}(s) + G\,E[\gamma^\tau]`, and
:math:`E[\gamma^\tau] \le P(\tau \le T) + \gamma^{T+1}`. With :math:`\pi = \pi^*` and
:math:`p^*_T` the largest escape probability in :math:`M_K`:

.. math::

    V^*(s) \le V^*_{M_K}(s) + G\,\bigl(p^*_T(s) + \gamma^{T+1}\bigr),

so a state where exploration is unlikely to escape is one where exploitation is nearly
optimal: :math:`\alpha = \varepsilon/(2G)` and :math:`\gamma^{T+1} \le \varepsilon/(2G)` (the
defaults) make it :math:`\varepsilon`. The estimated models add the simulation lemma's slack:
:math:`|p_T - \hat p_T| \le T\varepsilon_P/2` for every policy, and each value moves by at most
:math:`\gamma\varepsilon_P\,\mathrm{span}/(2(1-\gamma))`.

**The trace** records per step the state, action, reward, mode (``MODES``) and size of the
known set, and whether the policy in force was ε-optimal at the state, evaluated exactly in the
true model (never seen by the agent): for R-max, its current greedy policy,
:math:`V^{\pi_t}(s_t) \ge V^*(s_t) - \varepsilon`; for E³, an exploiting step whose policy is
ε-optimal even if it earned nothing after leaving :math:`K`, :math:`V^{\hat\pi}_{M_K}(s_t) \ge
V^*(s_t) - \varepsilon` (a lower bound on its value when rewards are non-negative; exploring
and wandering steps count as not ε-optimal). ``plans`` holds every re-plan with, when
``audit=True``, the true-model quantities that the claims check.

Randomness: one explicit Generator, one uniform per step for the transition.
"""

from __future__ import annotations

import enum
import math
import time
from dataclasses import dataclass

import numpy as np

from solvers import _compiled
from solvers.learning import _sampler_arrays
from solvers.result import ResultCore, finish
from theory.errors import InvalidArgumentError
from theory.mdp import FiniteMDP, check_mdp
from theory.validation import check_rng, integer, positive_number, real_number

__all__ = [
    "MODES",
    "E3Plan",
    "ExplorationStatus",
    "ExplorationTrace",
    "RMaxPlan",
    "e3",
    "e3_defaults",
    "greedy_non_optimal_steps",
    "r_max",
]

# a step's mode, as the compiled loops record it (solvers._compiled.Mode), by name
MODES = tuple(mode.name.lower() for mode in _compiled.Mode)
# The models re-planned here are small and chain-like: "auto" evaluation hands systems above
# 100 states to Krylov methods, which crawl on slowly mixing chains (a 101-state R-max model of
# a chain with gamma = 0.99: 15 ms per GMRES evaluation against well under 1 ms for sparse LU).
_DIRECT_PLANNING_STATES = 2000
_EXPLOIT, _EXPLORE, _WANDER = (int(mode) for mode in _compiled.Mode)


def _evaluation(n_states):
    return "direct" if n_states <= _DIRECT_PLANNING_STATES else "auto"


class ExplorationStatus(enum.Enum):
    """Outcome of an exploration run; the value is the message."""

    COMPLETED = "ran the requested number of steps"

    @classmethod
    def success_member(cls):
        return cls.COMPLETED


@dataclass(frozen=True)
class RMaxPlan:
    """One R-max re-plan: the ``step`` it happened at, the number of ``known`` pairs, the
    model's optimal ``V`` (true states), that of the model with the true transitions on the
    known pairs (``V_true_known``, ``None`` without ``audit``) and its span over all the
    model's states (``span``, the absorbing state included), the known pairs' largest L1 error
    ``epsilon_P``, the certified ``error_bound`` of the solves (the larger), the greedy
    ``policy``, the ``known_pairs`` (rows ``s * A + a``; the known set in force from
    ``step`` on) and the model's ``estimated_rows`` of those pairs (over its ``S + 1`` states:
    what the plan was made with, for an audit independent of ``epsilon_P``)."""

    step: int
    known: int
    V: np.ndarray
    V_true_known: np.ndarray | None
    span: float
    epsilon_P: float
    error_bound: float
    policy: np.ndarray
    known_pairs: np.ndarray
    estimated_rows: np.ndarray


@dataclass(frozen=True)
class E3Plan:
    """One E³ re-plan, made when a state became known, on the ``states`` of the known set
    (sorted; every array below is indexed like it): the estimated exploitation MDP's optimal
    values ``V`` and ``policy``, the estimated largest escape probabilities within the horizon
    ``escape`` and their policy ``explore_policy`` (``explore_policy[k - 1]`` with ``k`` steps
    to go); in the true models (``None`` without ``audit``) the exploitation MDP's optimal
    values ``V_true`` and largest escape probabilities ``escape_true``; always the exploitation
    policy's true value in the true exploitation MDP, ``V_policy_true``; the known pairs'
    largest L1 error ``epsilon_P`` and the certified ``error_bound`` of the solves."""

    step: int
    states: np.ndarray
    V: np.ndarray
    policy: np.ndarray
    escape: np.ndarray
    explore_policy: np.ndarray
    V_true: np.ndarray | None
    escape_true: np.ndarray | None
    V_policy_true: np.ndarray
    epsilon_P: float
    error_bound: float


@dataclass(frozen=True)
class ExplorationTrace(ResultCore):
    """An exploration run (``algorithm`` ``"r_max"`` or ``"e3"``): per step the ``states``,
    ``actions``, ``rewards``, ``modes`` (indices into ``MODES``; for R-max a step is
    exploring when its pair is unknown), the size of the ``known`` set (pairs for R-max, states
    for E³) after the step (the sets themselves are in the ``plans``, in force from each plan's
    ``step``), and whether the policy in force was ε-optimal (``optimal``, module
    docstring); the ``plans``, the settings that the claims need (``m``, ``r_max``,
    ``horizon``, ``escape_threshold``, ``epsilon``), ``status``, ``seconds`` and the part of them
    spent re-planning (``planning_seconds``, audit included)."""

    algorithm: str
    states: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    modes: np.ndarray
    known: np.ndarray
    optimal: np.ndarray
    plans: tuple
    m: int
    r_max: float
    epsilon: float
    horizon: int | None
    escape_threshold: float | None
    planning_seconds: float
    status: ExplorationStatus
    seconds: float

    @property
    def non_optimal_steps(self):
        """The number of steps whose policy was not ε-optimal at the current state."""
        return int((~self.optimal).sum())

    def mode_counts(self):
        """Steps spent in each mode, by name."""
        counts = np.bincount(self.modes, minlength=len(MODES))
        return dict(zip(MODES, counts.tolist(), strict=True))

    @property
    def last_exploration_step(self):
        """The last step that was not exploiting (-1 if none)."""
        away = np.flatnonzero(self.modes != _EXPLOIT)
        return int(away[-1]) if away.size else -1

    @property
    def steps_to_first_reward(self):
        """Steps up to and including the first one with a positive reward (``None`` if none)."""
        paid = np.flatnonzero(self.rewards > 0)
        return int(paid[0]) + 1 if paid.size else None


def greedy_non_optimal_steps(mdp, states, changes, *, epsilon=0.1, initial=None):
    r"""The sample-complexity count of a learner that records its greedy policy's changes
    (``solvers.learning`` with ``record=True``): the number of steps :math:`t` whose greedy
    policy in force, :math:`\pi_t`, is not ε-optimal at the state, :math:`V^{\pi_t}(s_t) <
    V^*(s_t) - \varepsilon`, the measure of the R-max and E³ traces. ``changes`` holds rows
    ``(step, state, action)``; a change at step :math:`t` comes from that step's update and is
    in force from :math:`t + 1`. ``initial``: the greedy policy before the first step (action
    0 everywhere, the greedy policy of :math:`Q_0 = 0`, by default). Each distinct policy is
    evaluated once, exactly."""
    from solvers.dp import policy_iteration

    S = mdp.n_states
    states = np.asarray(states, dtype=np.int64)
    changes = np.asarray(changes, dtype=np.int64).reshape(-1, 3)
    policy = np.zeros(S, dtype=np.int64) if initial is None else np.array(initial, np.int64)
    targets = policy_iteration(mdp, evaluation=_evaluation(S)).V_policy - epsilon
    bad_by_policy = {}
    count, begin = 0, 0
    boundaries = np.append(changes[:, 0] + 1, states.size)
    for k, end in enumerate(boundaries.tolist()):
        end = min(end, states.size)
        if end > begin:
            key = policy.tobytes()
            if key not in bad_by_policy:
                values = mdp.evaluate(policy, method=_evaluation(S))
                bad_by_policy[key] = values < targets
            count += int(bad_by_policy[key][states[begin:end]].sum())
            begin = end
        if k < changes.shape[0]:
            policy[changes[k, 1]] = changes[k, 2]
    return count


def _trace(algorithm, mdp, per_step, plans, *, settings, planning, began):
    """The :class:`ExplorationTrace` of a run from its per-step lists ``(states, actions,
    modes, known, optimal)``."""
    states, actions, modes, known, optimal = per_step
    states, actions = np.array(states, dtype=np.int64), np.array(actions, dtype=np.int64)
    return ExplorationTrace(
        algorithm=algorithm,
        states=states,
        actions=actions,
        rewards=mdp.R[states, actions],
        modes=np.array(modes, dtype=np.int8),
        known=np.array(known, dtype=np.int64),
        optimal=np.array(optimal, dtype=bool),
        plans=tuple(plans),
        **settings,
        planning_seconds=planning,
        status=ExplorationStatus.COMPLETED,
        seconds=time.perf_counter() - began,
    )


def _settings(mdp, steps, rng, m, r_max, start, epsilon, caller):
    """The checks R-max and E³ share: returns ``(steps, m, r_max, start, epsilon)``."""
    check_mdp(mdp)
    check_rng(rng)
    if not mdp.all_available:
        raise InvalidArgumentError(f"{caller} needs every action available in every state")
    if not mdp.gamma < 1:
        raise InvalidArgumentError(f"{caller} needs gamma < 1, got {mdp.gamma}")
    steps, m = integer(steps, "steps"), integer(m, "m")
    largest = float(mdp.R.max())
    r_max = largest if r_max is None else real_number(r_max, "r_max")
    if r_max < largest:
        raise InvalidArgumentError(
            f"r_max must be at least the largest reward {largest:g}, got {r_max!r}"
        )
    s = 0 if start is None else integer(start, "start", minimum=0)
    if s >= mdp.n_states:
        raise InvalidArgumentError(f"start must be a state in [0, {mdp.n_states}), got {start!r}")
    epsilon = real_number(epsilon, "epsilon")
    if not epsilon > 0:
        raise InvalidArgumentError(f"epsilon must be positive, got {epsilon!r}")
    return steps, m, r_max, s, epsilon


def _l1_error(counts, true_P, rows):
    """The largest L1 distance between the empirical rows ``rows`` of ``counts`` and the true
    ones (0 for no rows)."""
    if not rows.size:
        return 0.0
    empirical = counts[rows] / counts[rows].sum(axis=1, keepdims=True)
    return float(np.abs(empirical - true_P[rows]).sum(axis=1).max())


def _model(counts, rewards, known, r_max, gamma, true_P=None):
    """The R-max model on ``S + 1`` states from the first-``m`` counts of the known pairs (or,
    with ``true_P``, their true rows)."""
    SA, S = counts.shape
    A = SA // S
    P = np.zeros((A, S + 1, S + 1))
    R = np.full((S + 1, A), r_max)
    rows = np.flatnonzero(known)
    s, a = np.divmod(rows, A)
    if true_P is not None:
        P[a, s, :S] = true_P[rows]
    else:
        P[a, s, :S] = counts[rows] / counts[rows].sum(axis=1)[:, None]
    R[s, a] = rewards[rows]
    unknown = np.flatnonzero(~known)
    P[unknown % A, unknown // A, S] = 1.0
    P[:, S, S] = 1.0
    return FiniteMDP.from_dense(P, R, gamma)


def r_max(mdp, *, steps, rng, m, r_max=None, start=None, epsilon=0.1, audit=True, throw=True):
    r"""R-max on ``mdp`` for ``steps`` steps (module docstring).

    Parameters
    ----------
    mdp : FiniteMDP
        The simulator (every action available, gamma < 1); its model is used only to sample
        transitions and, for the trace, to evaluate the agent's policies exactly.
    steps : int
    rng : numpy.random.Generator
    m : int
        Visits after which a pair is known.
    r_max : float, optional
        The optimistic reward (the MDP's largest reward by default); must be at least every
        reward, else the model is not optimistic (a named error).
    start : int, optional
        Start state (0 by default).
    epsilon : float
        Accuracy of the trace's ε-optimality test.
    audit : bool
        Also solve, at every re-plan, the model with the true transitions on the known pairs
        (``RMaxPlan.V_true_known``): a second solve per plan.
    throw : bool
        Raise instead of returning a failed status (a run always completes today).

    Returns
    -------
    ExplorationTrace
    """
    from solvers.dp import policy_iteration

    began = time.perf_counter()
    steps, m, r_max, s, epsilon = _settings(mdp, steps, rng, m, r_max, start, epsilon, "r_max")
    S, A, gamma = mdp.n_states, mdp.n_actions, mdp.gamma
    optimal_values = policy_iteration(mdp, evaluation=_evaluation(S)).V_policy
    true_P = mdp.P.toarray()
    counts = np.zeros((S * A, S))
    rewards = mdp.R.ravel()  # a pair's observed reward is its reward: the simulator pays R
    known = np.zeros(S * A, dtype=bool)
    plans, policy, policy_array, values_array = [], None, None, None
    planning = 0.0

    def plan(step):
        nonlocal policy, policy_array, values_array, planning
        began_plan = time.perf_counter()
        warm = None if policy is None else np.append(policy, 0)
        how = _evaluation(S + 1)
        agent_model = _model(counts, rewards, known, r_max, gamma)
        model = policy_iteration(agent_model, policy0=warm, evaluation=how)
        bound, ideal_values, span = model.error_bound, None, float(np.ptp(model.V_policy))
        if audit:
            ideal = policy_iteration(
                _model(counts, rewards, known, r_max, gamma, true_P),
                policy0=model.policy,  # the models differ only on the known pairs' rows
                evaluation=how,
            )
            bound = max(bound, ideal.error_bound)
            ideal_values, span = ideal.V_policy[:S], float(np.ptp(ideal.V_policy))
        policy = model.policy[:S]
        values = mdp.evaluate(policy, method=_evaluation(S))
        policy_array, values_array = policy.astype(np.int64), values
        plans.append(
            RMaxPlan(
                step=step,
                known=int(known.sum()),
                V=model.V_policy[:S],
                V_true_known=ideal_values,
                span=span,
                epsilon_P=_l1_error(counts, true_P, np.flatnonzero(known)),
                error_bound=bound,
                policy=policy.copy(),
                known_pairs=np.flatnonzero(known),
                estimated_rows=agent_model.P[np.flatnonzero(known)].toarray(),
            )
        )
        planning += time.perf_counter() - began_plan

    plan(0)
    records = _records(steps)
    uniforms, sampler_arrays = rng.random(steps), _sampler_arrays(mdp)
    seen = np.zeros(S * A, dtype=np.int64)
    step, n_known = 0, 0
    while step < steps:
        step, s, now_known = _compiled.r_max_steps(
            uniforms,
            step,
            s,
            n_known,
            A,
            m,
            policy_array,
            values_array >= optimal_values - epsilon,
            known,
            seen,
            counts,
            *sampler_arrays,
            *records,
        )
        if now_known > n_known:  # the step before `step` made a pair known
            n_known = now_known
            plan(step)
    trace = _trace(
        "r_max",
        mdp,
        records,
        plans,
        settings=dict(m=m, r_max=r_max, epsilon=epsilon, horizon=None, escape_threshold=None),
        planning=planning,
        began=began,
    )
    return finish(trace, throw, "r_max")


def e3_defaults(mdp, *, epsilon=0.1, r_max=None):
    r"""E³'s default ``(horizon, escape_threshold)`` for accuracy ``epsilon``: the smallest
    :math:`T` with :math:`G\gamma^{T+1} \le \varepsilon/2` and :math:`\alpha =
    \varepsilon/(2G)`, :math:`G = R_{max}/(1-\gamma)` (``r_max`` the largest reward by
    default), so that exploiting where the true escape probability is below :math:`\alpha`
    loses at most :math:`\varepsilon` (module docstring)."""
    r_max = float(mdp.R.max()) if r_max is None else positive_number(r_max, "r_max")
    epsilon = positive_number(epsilon, "epsilon")
    if not 0 < mdp.gamma < 1:
        raise InvalidArgumentError(f"e3 needs 0 < gamma < 1, got {mdp.gamma}")
    scale = max(r_max, np.finfo(float).tiny) / (1 - mdp.gamma)
    horizon = max(1, math.ceil(math.log(epsilon / (2 * scale)) / math.log(mdp.gamma)) - 1)
    return horizon, epsilon / (2 * scale)


def _known_blocks(rows_P, known_states, A):
    """The transitions among the known states ``(A, K, K)`` and the mass that leaves them
    ``(A, K)``, from transition rows ``(S*A, S)``."""
    block = rows_P[known_states[None, :] * A + np.arange(A)[:, None]]  # (A, K, S)
    inside = block[:, :, known_states]
    leaving = np.delete(block, known_states, axis=2).sum(axis=2)
    return inside, leaving


def _exploitation_mdp(inside, leaving, R_known, gamma):
    """The exploitation MDP on ``K + 1`` states: the known states, then ``s0`` (absorbing,
    reward 0) that receives the mass leaving them."""
    A, K, _ = inside.shape
    P = np.zeros((A, K + 1, K + 1))
    P[:, :K, :K] = inside
    P[:, :K, K] = leaving
    P[:, K, K] = 1.0
    return FiniteMDP.from_dense(P, np.vstack([R_known, np.zeros((1, A))]), gamma)


def _escape(inside, leaving, horizon):
    """Backward induction for the largest probability of leaving the known set within
    ``horizon`` steps: ``(probabilities (K,), policies (horizon, K))``, ``policies[k - 1]`` the
    action with ``k`` steps to go."""
    q = np.zeros(inside.shape[1])
    policies = np.empty((horizon, inside.shape[1]), dtype=np.int64)
    columns = np.arange(inside.shape[1])
    for k in range(horizon):
        choices = leaving + inside @ q
        best = choices.argmax(axis=0)
        q = choices[best, columns]
        if k:
            # among equally likely escapes, the one of the shorter horizon: it escapes sooner
            keep = choices[policies[k - 1], columns] == q
            best[keep] = policies[k - 1][keep]
        policies[k] = best
    return np.minimum(q, 1.0), policies


def _lookups(plan, S, escape_threshold):
    """A plan's decisions as arrays indexed by state (unknown states hold placeholders):
    whether to explore, the exploitation action and its true value, and the exploration
    actions by steps to go ``(horizon, S)``."""
    explores = np.zeros(S, dtype=bool)
    actions = np.zeros(S, dtype=np.int64)
    values = np.full(S, -np.inf)
    by_state = np.zeros((plan.explore_policy.shape[0], S), dtype=np.int64)
    by_state[:, plan.states] = plan.explore_policy
    explores[plan.states] = plan.escape >= escape_threshold
    actions[plan.states] = plan.policy
    values[plan.states] = plan.V_policy_true
    return explores, actions, values, by_state


def _records(steps):
    """The per-step records of a run, filled by the compiled loop: states, actions, modes,
    known count and whether the step's policy was ε-optimal there."""
    return (
        np.zeros(steps, dtype=np.int64),
        np.zeros(steps, dtype=np.int64),
        np.zeros(steps, dtype=np.int8),
        np.zeros(steps, dtype=np.int64),
        np.zeros(steps, dtype=bool),
    )


def e3(
    mdp,
    *,
    steps,
    rng,
    m,
    horizon=None,
    escape_threshold=None,
    r_max=None,
    start=None,
    epsilon=0.1,
    audit=True,
    throw=True,
):
    r"""E³ on ``mdp`` for ``steps`` steps (module docstring).

    Parameters
    ----------
    mdp : FiniteMDP
        The simulator (every action available, gamma < 1, rewards non-negative as in the
        paper); its model is used only to sample transitions and, for the trace, to evaluate
        the agent's policies exactly.
    steps : int
    rng : numpy.random.Generator
    m : int
        Tries of each action after which a state is known.
    horizon : int, optional
        The exploration horizon :math:`T`; by default the smallest with
        :math:`G\gamma^{T+1} \le \varepsilon/2`, :math:`G = R_{max}/(1-\gamma)`.
    escape_threshold : float, optional
        Explore when the estimated escape probability within the horizon is at least this;
        :math:`\varepsilon/(2G)` by default (module docstring: then exploiting is
        ε-optimal in the true exploitation MDP).
    r_max : float, optional
        A bound on the rewards (the largest by default), for :math:`G`.
    start : int, optional
        Start state (0 by default).
    epsilon : float
        The accuracy the defaults aim at and of the trace's ε-optimality test.
    audit : bool
        Also solve, at every re-plan, the true exploitation and exploration models
        (``E3Plan.V_true``, ``E3Plan.escape_true``).
    throw : bool
        Raise instead of returning a failed status (a run always completes today).

    Returns
    -------
    ExplorationTrace
    """
    from solvers.dp import policy_iteration

    began = time.perf_counter()
    steps, m, r_max, s, epsilon = _settings(mdp, steps, rng, m, r_max, start, epsilon, "e3")
    if float(mdp.R.min()) < 0:
        raise InvalidArgumentError(
            f"e3 needs non-negative rewards (the unknown states are worth 0 to the "
            f"exploitation MDP), got a smallest reward of {float(mdp.R.min()):g}"
        )
    S, A, gamma = mdp.n_states, mdp.n_actions, mdp.gamma
    default_horizon, default_threshold = e3_defaults(mdp, epsilon=epsilon, r_max=r_max)
    horizon = integer(default_horizon if horizon is None else horizon, "horizon")
    if escape_threshold is None:
        escape_threshold = default_threshold
    escape_threshold = real_number(escape_threshold, "escape_threshold")
    if not 0 < escape_threshold <= 1:
        raise InvalidArgumentError(
            f"escape_threshold must be a probability in (0, 1], got {escape_threshold!r}"
        )
    optimal_values = policy_iteration(mdp, evaluation=_evaluation(S)).V_policy
    true_P = mdp.P.toarray()
    counts = np.zeros((S * A, S))
    position = np.full(S, -1, dtype=np.int64)
    plans = []
    current = None
    planning = 0.0

    def plan(step):
        nonlocal current, planning
        began_plan = time.perf_counter()
        states_known = np.flatnonzero(position >= 0)
        rows = (states_known[:, None] * A + np.arange(A)).ravel()
        estimated = np.zeros_like(true_P)
        estimated[rows] = counts[rows] / m
        inside, leaving = _known_blocks(estimated, states_known, A)
        R_known = mdp.R[states_known]
        K = states_known.size
        warm = None
        if current is not None:
            warm = np.zeros(K + 1, dtype=np.int64)
            warm[position[current.states]] = current.policy
        how = _evaluation(K + 1)
        model = policy_iteration(
            _exploitation_mdp(inside, leaving, R_known, gamma), policy0=warm, evaluation=how
        )
        escape, explore_policy = _escape(inside, leaving, horizon)
        true_inside, true_leaving = _known_blocks(true_P, states_known, A)
        true_exploitation = _exploitation_mdp(true_inside, true_leaving, R_known, gamma)
        policy = model.policy[:K]
        V_policy_true = true_exploitation.evaluate(np.append(policy, 0), method=how)[:K]
        bound, V_true, escape_true = model.error_bound, None, None
        if audit:
            exact = policy_iteration(true_exploitation, policy0=model.policy, evaluation=how)
            bound = max(bound, exact.error_bound)
            V_true = exact.V_policy[:K]
            escape_true = _escape(true_inside, true_leaving, horizon)[0]
        current = E3Plan(
            step=step,
            states=states_known,
            V=model.V_policy[:K],
            policy=policy,
            escape=escape,
            explore_policy=explore_policy,
            V_true=V_true,
            escape_true=escape_true,
            V_policy_true=V_policy_true,
            epsilon_P=_l1_error(counts, true_P, rows),
            error_bound=bound,
        )
        plans.append(current)
        planning += time.perf_counter() - began_plan

    records = _records(steps)
    uniforms, sampler_arrays = rng.random(steps), _sampler_arrays(mdp)
    known, seen = np.zeros(S, dtype=bool), np.zeros((S, A), dtype=np.int64)
    # no state is known before the first plan, so E3 only wanders and these are never read
    lookups = (
        np.zeros(S, dtype=bool),
        np.zeros(S, dtype=np.int64),
        np.full(S, -np.inf),
        np.zeros((1, S), dtype=np.int64),
    )
    targets = optimal_values - epsilon
    step, to_go, n_known = 0, 0, 0
    while step < steps:
        step, s, to_go, n_known, became_known = _compiled.e3_steps(
            uniforms,
            step,
            s,
            to_go,
            n_known,
            horizon,
            m,
            *lookups,
            targets,
            known,
            seen,
            counts,
            *sampler_arrays,
            *records,
        )
        if became_known >= 0:
            position[became_known] = 0
            position[position >= 0] = np.arange(n_known)
            plan(step)
            lookups = _lookups(current, S, escape_threshold)
    trace = _trace(
        "e3",
        mdp,
        records,
        plans,
        settings=dict(
            m=m, r_max=r_max, epsilon=epsilon, horizon=horizon, escape_threshold=escape_threshold
        ),
        planning=planning,
        began=began,
    )
    return finish(trace, throw, "e3")
