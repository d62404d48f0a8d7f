r"""Imitation learning on finite MDPs: inverse RL as a linear program (Ng & Russell 2000).

**The IRL linear program.** Given the transitions of a finite MDP and a deterministic expert
policy :math:`\pi_E`, find a state reward :math:`R` under which :math:`\pi_E` is optimal and
that separates it as much as possible from every one-step deviation, with an :math:`\ell_1`
penalty :math:`\lambda` that favours simple rewards (module :mod:`theory.irl` for the condition
:math:`G = (P_{\pi_E} - P_a)(I - \gamma P_{\pi_E})^{-1}R \ge 0`):

.. math::

    \max_R\; \sum_s \min_{a \ne \pi_E(s)} G(s, a) - \lambda\lVert R\rVert_1
    \quad\text{s.t.}\quad G \ge 0,\quad |R(s)| \le R_{max}.

Written sparse, without the dense inverse: the variables are :math:`R`, the expert's value
:math:`V` (tied by the :math:`S` equalities :math:`V - \gamma P_{\pi_E}V - R = 0`), one
:math:`t_s` per state (:math:`t_s \le G(s, a)` for every compared :math:`a`, so :math:`t_s =
\min_a G(s, a)` at the optimum) and :math:`u \ge |R|`; every :math:`G(s, a)` row is the
difference of two sparse rows of :math:`P` applied to :math:`V`. A state where the expert's
action is the only available one has no :math:`t_s`. The program has :math:`4S` variables,
:math:`S` equality and at most :math:`2(S(A-1) + S)` inequality rows, with
:math:`O(S A k)` non-zeros for :math:`k` successors per pair; it goes through
:func:`solvers.lp.solve_lp` (Clarabel by default, the fastest here), whose certificate comes
with the result.

**IRL from sampled trajectories** (Ng & Russell's third algorithm): a reward
:math:`\alpha^\top\phi` linear in state features with :math:`|\alpha_i| \le 1`, the expert known
only by trajectories. Keep candidate policies :math:`\pi_1, \dots, \pi_K`, estimate every
discounted feature expectation by Monte Carlo, and solve the LP :math:`\max_\alpha \sum_k
p(\alpha^\top(\hat\mu_E - \hat\mu_k))` with :math:`p(x) = \min(x, 2x)` (violations
count twice); then add the policy optimal for :math:`\alpha^\top\phi` (certified policy
iteration on the model) and repeat.

**Behavioural cloning** (supervised learning of :math:`\pi(a \mid s)`): the maximum-likelihood
tabular policy from demonstrated pairs, with additive (Laplace) ``smoothing`` :math:`\alpha`,
:math:`\hat\pi(a \mid s) = (n_{sa} + \alpha)/(n_s + A\alpha)` over the available actions;
a state never demonstrated gets the uniform policy (and is marked unvisited).

**Apprenticeship learning by the projection method** (Abbeel & Ng 2004): with state features
:math:`\phi \in [0, 1]^k` and a reward :math:`w^\top\phi` of unknown :math:`w`, match the
expert's discounted feature expectations :math:`\mu_E = E[\sum_t \gamma^t \phi(s_t)]`. From
:math:`\bar\mu_0 = \mu(\pi_0)`: :math:`w_i = \mu_E - \bar\mu_{i-1}`; stop when
:math:`\lVert w_i\rVert_2 \le \varepsilon`; else :math:`\pi_i` optimal for the reward
:math:`w_i^\top\phi` and :math:`\bar\mu_i` the orthogonal projection of :math:`\mu_E` on the
line through :math:`\bar\mu_{i-1}` and :math:`\mu(\pi_i)`. Its iteration bound, derived here
(the paper's is O(·)): :math:`\pi_i`'s optimality and :math:`\mu_E` being a policy's give
:math:`w_i^\top(\mu_i - \bar\mu_{i-1}) \ge \lVert w_i\rVert^2`, so the projection removes at
least :math:`\lVert w_i\rVert^4/\lVert\mu_i - \bar\mu_{i-1}\rVert^2` from
:math:`\lVert w\rVert^2`, whence :math:`1/\lVert w_{i+1}\rVert^2 \ge 1/\lVert w_i\rVert^2 +
1/D^2` with :math:`D = \sqrt k/(1-\gamma)` the diameter of the feature expectations: at most
:math:`D^2/\varepsilon^2 = k/((1-\gamma)^2\varepsilon^2)` iterations. The iterate
:math:`\bar\mu_i` is a combination of the :math:`\mu(\pi_j)` whose coefficients are kept; when
they are non-negative (every projection coefficient in [0, 1]) it is the feature expectation of
the mixture that picks :math:`\pi_j` with that probability at the start.
"""

from __future__ import annotations

import enum
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from solvers.learning import start_distribution
from solvers.lp import LinearProgram, LPResult, LPStatus, solve_lp
from solvers.result import ResultCore, finish
from theory.errors import InvalidArgumentError
from theory.mdp import check_mdp
from theory.validation import check_tolerance, real_number

__all__ = [
    "ApprenticeshipResult",
    "ApprenticeshipStatus",
    "ClonedPolicy",
    "IRLResult",
    "IRLStatus",
    "TrajectoryIRLResult",
    "behavioural_cloning",
    "check_demonstrations",
    "estimated_feature_expectations",
    "feature_expectations",
    "irl_from_trajectories",
    "irl_lp",
    "irl_penalty_threshold",
    "irl_program",
    "projection_method",
]


class IRLStatus(enum.Enum):
    """Outcome of :func:`irl_lp`; the value is the message."""

    OPTIMAL = "the IRL linear program was solved to optimality"
    LP_FAILED = "the linear program was not solved (see lp.status)"

    @classmethod
    def success_member(cls):
        return cls.OPTIMAL


@dataclass(frozen=True)
class IRLResult(ResultCore):
    """The recovered state reward ``R``, the expert's value ``V`` under it (both from the LP's
    point), the separation ``margins`` ``t`` per state (NaN where there is nothing to compare),
    the LP's ``objective`` (the maximized one), the certified LP result ``lp``, ``status`` and
    ``seconds``."""

    R: np.ndarray | None
    V: np.ndarray | None
    margins: np.ndarray | None
    objective: float
    lp: LPResult
    status: IRLStatus
    seconds: float


def irl_program(mdp, expert_policy, *, penalty=0.0, r_max=1.0):
    """The sparse IRL linear program of the module docstring, as a minimization over
    ``x = (R, V, t, u)`` (each of length ``S``), and the mask of the states that have a
    ``t``."""
    check_mdp(mdp)
    if not mdp.gamma > 0:
        raise InvalidArgumentError(f"IRL needs gamma > 0 (G = 0 otherwise), got {mdp.gamma}")
    policy = mdp.check_policy(expert_policy, "expert_policy", deterministic=True)
    penalty = real_number(penalty, "penalty")
    r_max = real_number(r_max, "r_max")
    if penalty < 0:
        raise InvalidArgumentError(f"penalty must be non-negative, got {penalty!r}")
    if not r_max > 0:
        raise InvalidArgumentError(f"r_max must be positive, got {r_max!r}")
    S, A = mdp.n_states, mdp.n_actions
    states = np.arange(S)
    compared = mdp.available.copy()
    compared[states, policy] = False
    s_rows, a_rows = np.nonzero(compared)
    has_t = compared.any(axis=1)
    P = mdp.P
    # G(s, a) V-coefficients: P(. | s, pi_E(s)) - P(. | s, a)
    D = P[s_rows * A + policy[s_rows]] - P[s_rows * A + a_rows]
    m = s_rows.size
    I_S = sp.identity(S, format="csr")
    zero_m = sp.csr_array((m, S))
    t_select = sp.csr_array((np.ones(m), (np.arange(m), s_rows)), shape=(m, S))
    # t_s - G(s, a) <= 0 and -G(s, a) <= 0, then R - u <= 0 and -R - u <= 0
    A_ub = sp.vstack(
        [
            sp.hstack([zero_m, -D, t_select, zero_m]),
            sp.hstack([zero_m, -D, sp.csr_array((m, S)), zero_m]),
            sp.hstack([I_S, sp.csr_array((S, 2 * S)), -I_S]),
            sp.hstack([-I_S, sp.csr_array((S, 2 * S)), -I_S]),
        ],
        format="csr",
    )
    P_pi = mdp.policy_matrix(policy, validate=False)
    A_eq = sp.hstack([-I_S, I_S - mdp.gamma * P_pi, sp.csr_array((S, 2 * S))], format="csr")
    c = np.concatenate([np.zeros(2 * S), -has_t.astype(float), np.full(S, penalty)])
    lower = np.concatenate(
        [np.full(S, -r_max), np.full(S, -np.inf), np.full(S, -np.inf), np.zeros(S)]
    )
    upper = np.concatenate(
        [np.full(S, r_max), np.full(S, np.inf), np.full(S, np.inf), np.full(S, r_max)]
    )
    lower[2 * S : 3 * S][~has_t] = upper[2 * S : 3 * S][~has_t] = 0.0
    lp = LinearProgram(
        c, A_ub, np.zeros(A_ub.shape[0]), A_eq, np.zeros(S), lower=lower, upper=upper
    )
    return lp, has_t


# Measured on the 100 x 100 grid (S = 10^4, benchmarks/imitation.py): Clarabel solves the IRL
# program in 10 s; HiGHS needs 118 s with its interior point (67 s without crossover) and more
# than 600 s with the default simplex, which also takes 6 minutes on the threshold LP.
DEFAULT_BACKEND = "clarabel"


def irl_lp(
    mdp,
    expert_policy,
    *,
    penalty=0.0,
    r_max=1.0,
    backend=DEFAULT_BACKEND,
    options=None,
    throw=True,
):
    r"""Ng & Russell's IRL linear program (module docstring) for a deterministic expert.

    Parameters
    ----------
    mdp : FiniteMDP
        The transitions (its rewards are ignored) and the discount, :math:`0 < \gamma < 1`.
    expert_policy : array_like of int, shape (S,)
    penalty : float
        The :math:`\ell_1` weight :math:`\lambda \ge 0`.
    r_max : float
        The bound on :math:`|R|`.
    backend, options
        As in :func:`solvers.lp.solve_lp`; Clarabel by default (``DEFAULT_BACKEND``: much
        faster than HiGHS on this program at scale). HiGHS's simplex returns a vertex, so
        exact zeros where Clarabel returns entries of size 1e-12.
    throw : bool
        Raise :class:`~theory.errors.SolverFailure` when the LP is not solved.

    Returns
    -------
    IRLResult
    """
    began = time.perf_counter()
    lp, has_t = irl_program(mdp, expert_policy, penalty=penalty, r_max=r_max)
    result = solve_lp(lp, backend, throw=False, options=options)
    S = mdp.n_states
    if result.status is not LPStatus.OPTIMAL or result.x is None:
        irl = IRLResult(None, None, None, np.nan, result, IRLStatus.LP_FAILED, 0.0)
    else:
        x = result.x
        margins = np.where(has_t, x[2 * S : 3 * S], np.nan)
        irl = IRLResult(
            R=x[:S].copy(),
            V=x[S : 2 * S].copy(),
            margins=margins,
            objective=-result.objective,
            lp=result,
            status=IRLStatus.OPTIMAL,
            seconds=0.0,
        )
    irl = IRLResult(**{**irl.__dict__, "seconds": time.perf_counter() - began})
    return finish(irl, throw, "irl_lp")


def irl_penalty_threshold(mdp, expert_policy, *, backend=DEFAULT_BACKEND, options=None, throw=True):
    r"""The penalty :math:`\lambda^*` above which :math:`R = 0` solves the IRL program, with
    the certified LP result. The separation :math:`f(R) = \sum_s \min_a G(s, a)` is positively
    homogeneous and the constraints are cones cut by the box, so the program's value is
    :math:`R_{max}\,\max(0, \max_R f(R) - \lambda\lVert R\rVert_1)` over
    :math:`\lVert R\rVert_\infty \le 1`, which is 0 exactly when :math:`\lambda \ge
    \lambda^* = \max\{f(R) : G \ge 0, \lVert R\rVert_1 \le 1\}` — one LP, the program of
    :func:`irl_program` with the row :math:`\sum u \le 1` and no penalty. Returns
    ``(threshold, lp_result)``."""
    lp, _ = irl_program(mdp, expert_policy, penalty=0.0, r_max=1.0)
    S = mdp.n_states
    row = sp.csr_array(
        (np.ones(S), (np.zeros(S, dtype=np.int64), np.arange(3 * S, 4 * S))), shape=(1, 4 * S)
    )
    bounded = LinearProgram(
        lp.c,
        sp.vstack([lp.A_ub, row], format="csr"),
        np.append(lp.b_ub, 1.0),
        lp.A_eq,
        lp.b_eq,
        lower=lp.lower,
        upper=lp.upper,
    )
    result = solve_lp(bounded, backend, throw=throw, options=options)
    # R = 0 is feasible with f = 0, so the maximum is >= 0; an interior-point backend returns
    # -5e-12 where it is 0 (every deviation ties with the expert)
    return max(0.0, -result.objective), result


def check_demonstrations(mdp, demonstrations, *, expert_policy=None):
    """Validate demonstrations (a non-empty sequence of objects with ``states`` and
    ``actions``, e.g. the ``Transitions`` of :func:`solvers.linear_td.sample_trajectories`)
    against ``mdp``: states and actions in range, every demonstrated action available, and, with
    a deterministic ``expert_policy``, every demonstrated action the expert's. Returns the
    concatenated ``(states, actions)``; a violation is a named error giving the demonstration,
    the step and the values."""
    check_mdp(mdp)
    if demonstrations is None or len(demonstrations) == 0:
        raise InvalidArgumentError("demonstrations is empty: give at least one demonstration")
    S, A = mdp.n_states, mdp.n_actions
    available = mdp.available
    expert = None
    if expert_policy is not None:
        expert = mdp.check_policy(expert_policy, "expert_policy", deterministic=True)
    all_states, all_actions = [], []
    for i, demonstration in enumerate(demonstrations):
        states = np.asarray(getattr(demonstration, "states", None))
        actions = np.asarray(getattr(demonstration, "actions", None))
        if states.dtype == object or actions.dtype == object or states.shape != actions.shape:
            raise InvalidArgumentError(
                f"demonstrations[{i}] must have integer arrays states and actions of one shape"
            )
        for name, values, size in (("state", states, S), ("action", actions, A)):
            if values.size and not np.issubdtype(values.dtype, np.integer):
                raise InvalidArgumentError(f"demonstrations[{i}] has non-integer {name}s")
            outside = np.flatnonzero((values < 0) | (values >= size))
            if outside.size:
                t = int(outside[0])
                raise InvalidArgumentError(
                    f"demonstrations[{i}] step {t}: {name} {int(values[t])} is outside the "
                    f"model's {size} {name}s"
                )
        unavailable = np.flatnonzero(~available[states, actions])
        if unavailable.size:
            t = int(unavailable[0])
            raise InvalidArgumentError(
                f"demonstrations[{i}] step {t}: action {int(actions[t])} is not available in "
                f"state {int(states[t])}"
            )
        if expert is not None:
            other = np.flatnonzero(expert[states] != actions)
            if other.size:
                t = int(other[0])
                raise InvalidArgumentError(
                    f"expert_policy is inconsistent with the demonstrations: demonstrations[{i}] "
                    f"step {t} takes action {int(actions[t])} in state {int(states[t])}, "
                    f"expert_policy[{int(states[t])}] = {int(expert[states[t]])}"
                )
        all_states.append(states.astype(np.int64))
        all_actions.append(actions.astype(np.int64))
    return np.concatenate(all_states), np.concatenate(all_actions)


@dataclass(frozen=True)
class ClonedPolicy:
    """Behavioural cloning's ``policy`` ``(S, A)``, the demonstrated ``counts`` ``(S, A)`` and
    the ``visited`` states (the others get the uniform policy over their available actions)."""

    policy: np.ndarray
    counts: np.ndarray
    visited: np.ndarray


def behavioural_cloning(mdp, demonstrations, *, smoothing=0.0, expert_policy=None):
    """Tabular behavioural cloning (module docstring) from validated demonstrations
    (:func:`check_demonstrations`; ``expert_policy`` only checks them)."""
    states, actions = check_demonstrations(mdp, demonstrations, expert_policy=expert_policy)
    smoothing = check_tolerance(smoothing, "smoothing")  # finite and >= 0
    S, A = mdp.n_states, mdp.n_actions
    counts = np.zeros((S, A))
    np.add.at(counts, (states, actions), 1.0)
    available = mdp.available.astype(float)
    weights = (counts + smoothing) * available
    visited = counts.sum(axis=1) > 0
    totals = weights.sum(axis=1, keepdims=True)
    uniform = available / available.sum(axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        policy = np.where(visited[:, None], weights / totals, uniform)
    return ClonedPolicy(policy=policy, counts=counts, visited=visited)


def _features(mdp, features):
    features = np.asarray(features, dtype=np.float64)
    if features.ndim != 2 or features.shape[0] != mdp.n_states:
        raise InvalidArgumentError(
            f"features must have shape ({mdp.n_states}, k), got {features.shape}"
        )
    return features


def feature_expectations(mdp, policy, features, *, start=None):
    r"""Exact discounted feature expectations :math:`\mu(\pi) = \Phi^\top d_\pi` with the
    discounted occupancy :math:`d_\pi = (I - \gamma P_\pi^\top)^{-1} d_0` (one certified
    transposed solve; ``start`` a state or a distribution, uniform by default). Returns
    ``(mu, error_bound)``, the bound on :math:`\lVert\mu - \mu^\star\rVert_\infty` (the
    occupancy's L1 bound times the largest feature)."""
    from theory.policy_system import solve_policy_system

    check_mdp(mdp)
    Phi = _features(mdp, features)
    pi = mdp.check_policy(policy)
    d0 = start_distribution(mdp, start)
    occupancy = solve_policy_system(mdp.policy_matrix(pi), d0, mdp.gamma, transpose=True)
    return Phi.T @ occupancy.V, occupancy.error_bound * float(np.abs(Phi).max(initial=0.0))


def estimated_feature_expectations(trajectories, features, gamma):
    r"""The Monte-Carlo estimate of the discounted feature expectations: the mean over
    ``trajectories`` (objects with ``states``) of :math:`\sum_t \gamma^t \phi(s_t)`."""
    Phi = np.asarray(features, dtype=np.float64)
    if not trajectories:
        raise InvalidArgumentError("trajectories is empty: give at least one trajectory")
    sums = []
    for trajectory in trajectories:
        states = np.asarray(trajectory.states)
        sums.append((gamma ** np.arange(states.size)) @ Phi[states])
    return np.mean(sums, axis=0)


class ApprenticeshipStatus(enum.Enum):
    """Outcome of :func:`projection_method`; the value is the message."""

    CONVERGED = "the feature expectations are matched to epsilon"
    MAX_ITERATIONS = "max_iter reached before matching the feature expectations to epsilon"

    @classmethod
    def success_member(cls):
        return cls.CONVERGED


@dataclass(frozen=True)
class ApprenticeshipResult(ResultCore):
    """The projection method's ``policies`` (``policies[0]`` the initial one), their exact
    feature expectations ``mus`` ``(n, k)`` with their certified bounds ``mu_errors``, the
    certified value bound of each policy's solve ``plan_error_bounds`` (NaN for the first), the
    distances ``distances[i] = ||mu_E - mubar_i||_2``, the rewards' weights ``weights[i] =
    mu_E - mubar_{i-1}`` (``i >= 1``), the projection coefficients ``thetas``, the combination
    ``coefficients`` of ``mubar`` over ``mus`` (a mixture of the policies when all are
    non-negative), ``status`` and ``seconds``."""

    policies: list
    mus: np.ndarray
    mu_errors: np.ndarray
    plan_error_bounds: np.ndarray
    distances: np.ndarray
    weights: np.ndarray
    thetas: np.ndarray
    coefficients: np.ndarray
    status: ApprenticeshipStatus
    seconds: float


def projection_method(
    mdp, features, expert_mu, *, epsilon, start=None, max_iter=1000, policy0=None, throw=True
):
    r"""Abbeel & Ng's projection method (module docstring): every policy solved by certified
    policy iteration for the state reward :math:`w^\top\phi`, every feature expectation exact
    (:func:`feature_expectations`). ``policy0``: the first policy (action 0 everywhere by
    default; every action 0 must then be available)."""
    from solvers.dp import policy_iteration

    began = time.perf_counter()
    check_mdp(mdp)
    Phi = _features(mdp, features)
    mu_E = np.asarray(expert_mu, dtype=np.float64).reshape(-1)
    if mu_E.shape != (Phi.shape[1],):
        raise InvalidArgumentError(
            f"expert_mu must have the {Phi.shape[1]} entries of the features, got {mu_E.shape}"
        )
    epsilon = real_number(epsilon, "epsilon")
    if not epsilon > 0:
        raise InvalidArgumentError(f"epsilon must be positive, got {epsilon!r}")
    S = mdp.n_states
    policy = np.zeros(S, dtype=np.int64) if policy0 is None else mdp.check_policy(policy0)
    policies = [policy]
    first, first_error = feature_expectations(mdp, policy, Phi, start=start)
    mus, mu_errors, plan_error_bounds = [first], [first_error], [np.nan]
    mubar = mus[0].copy()
    coefficients = [np.array([1.0])]
    distances = [float(np.linalg.norm(mu_E - mubar))]
    weights, thetas = [np.full(Phi.shape[1], np.nan)], [np.nan]
    status = ApprenticeshipStatus.MAX_ITERATIONS
    for _ in range(max_iter):
        if distances[-1] <= epsilon:
            status = ApprenticeshipStatus.CONVERGED
            break
        w = mu_E - mubar
        plan = policy_iteration(mdp.with_state_reward(Phi @ w))
        policy = plan.policy
        mu, mu_error = feature_expectations(mdp, policy, Phi, start=start)
        step = mu - mubar
        theta = float(step @ w) / float(step @ step) if step @ step > 0 else 0.0
        mubar = mubar + theta * step
        coefficients.append(np.append((1 - theta) * coefficients[-1], theta))
        policies.append(policy)
        mus.append(mu)
        mu_errors.append(mu_error)
        plan_error_bounds.append(plan.value_error_bound)
        weights.append(w)
        thetas.append(theta)
        distances.append(float(np.linalg.norm(mu_E - mubar)))
    else:
        if distances[-1] <= epsilon:
            status = ApprenticeshipStatus.CONVERGED
    result = ApprenticeshipResult(
        policies=policies,
        mus=np.array(mus),
        mu_errors=np.array(mu_errors),
        plan_error_bounds=np.array(plan_error_bounds),
        distances=np.array(distances),
        weights=np.array(weights),
        thetas=np.array(thetas),
        coefficients=coefficients[-1],
        status=status,
        seconds=time.perf_counter() - began,
    )
    return finish(result, throw, "projection_method")


@dataclass(frozen=True)
class TrajectoryIRLResult:
    """:func:`irl_from_trajectories`: the reward weights ``alphas`` after each LP, the
    candidate ``policies`` (the first one given or action 0), their estimated feature
    expectations ``mus``, the expert's ``expert_mu`` and the certified ``lp_results``."""

    alphas: np.ndarray
    policies: list
    mus: np.ndarray
    expert_mu: np.ndarray
    lp_results: list


def irl_from_trajectories(
    mdp,
    features,
    expert_trajectories,
    *,
    rng,
    iterations=10,
    episodes=100,
    horizon=100,
    start=None,
    policy0=None,
    backend="highs",
):
    """Ng & Russell's IRL from sampled trajectories (module docstring). ``expert_trajectories``:
    objects with ``states`` (e.g. :func:`solvers.linear_td.sample_trajectories`); each candidate
    is estimated from ``episodes`` trajectories of ``horizon`` steps from ``start`` (a state, or
    the MDP's initial distribution / uniform), drawn with ``rng``."""
    from solvers.dp import policy_iteration
    from solvers.linear_td import sample_trajectories
    from theory.validation import check_rng, integer

    check_mdp(mdp)
    check_rng(rng)
    Phi = _features(mdp, features)
    iterations = integer(iterations, "iterations")
    episodes, horizon = integer(episodes, "episodes"), integer(horizon, "horizon")
    if not expert_trajectories:
        raise InvalidArgumentError("expert_trajectories is empty: give at least one trajectory")
    gamma, S, k = mdp.gamma, mdp.n_states, Phi.shape[1]
    expert_mu = estimated_feature_expectations(expert_trajectories, Phi, gamma)

    def estimate(policy):
        runs = sample_trajectories(mdp, policy, horizon, rng, runs=episodes, start=start)
        return estimated_feature_expectations(runs, Phi, gamma)

    policy = np.zeros(S, dtype=np.int64) if policy0 is None else mdp.check_policy(policy0)
    policies, mus, alphas, lp_results = [policy], [estimate(policy)], [], []
    for _ in range(iterations):
        differences = expert_mu - np.array(mus)  # (K, k)
        K = differences.shape[0]
        # variables (alpha, z): maximize sum z, z_k <= d_k alpha, z_k <= 2 d_k alpha
        A_ub = sp.vstack(
            [
                sp.hstack([sp.csr_array(-differences), sp.identity(K)]),
                sp.hstack([sp.csr_array(-2 * differences), sp.identity(K)]),
            ],
            format="csr",
        )
        lp = LinearProgram(
            np.concatenate([np.zeros(k), -np.ones(K)]),
            A_ub,
            np.zeros(2 * K),
            lower=np.concatenate([-np.ones(k), np.full(K, -np.inf)]),
            upper=np.concatenate([np.ones(k), np.full(K, np.inf)]),
        )
        result = solve_lp(lp, backend)
        alpha = result.x[:k]
        policy = policy_iteration(mdp.with_state_reward(Phi @ alpha)).policy
        alphas.append(alpha)
        lp_results.append(result)
        policies.append(policy)
        mus.append(estimate(policy))
    return TrajectoryIRLResult(
        alphas=np.array(alphas).reshape(-1, k),
        policies=policies,
        mus=np.array(mus),
        expert_mu=expert_mu,
        lp_results=lp_results,
    )
