r"""Policy evaluation and control with linear features: LSTD(λ), TD(λ), LSTDQ and LSPI.

Data is a batch of transitions :math:`(s_t, a_t, r_t, s'_t)` (:class:`Transitions`), from one
trajectory of a policy (:func:`sample_transitions`, an explicit Generator) or any other source;
a transition may carry a weight (the *expected* versions weight every pair of the model by its
probability, so that the same code computes the exact projected equations). With features
:math:`\phi(s)` (the rows of an ``(S, K)`` matrix :math:`\Phi`):

* **LSTD(λ)** (Bradtke & Barto 1996; Boyan 2002): :math:`A = \sum_t w_t z_t(\phi(s_t) -
  \gamma\phi(s'_t))^\top`, :math:`b = \sum_t w_t z_t r_t`, :math:`\theta = A^{-1}b`, with the
  eligibility trace :math:`z_t = \gamma\lambda z_{t-1} + \phi(s_t)` along the trajectory
  (:math:`z_t = \phi(s_t)` for λ = 0, where :math:`A = \Phi^\top(N_1\Phi - \gamma N\Phi)` with the
  sparse matrix :math:`N` of weighted transition counts: one pass, no loop over transitions;
  for λ > 0 the traces are a linear recursion filtered in chunks). A singular :math:`A` (features
  linearly dependent on the data) is the status ``SINGULAR`` with its numerical rank, never a
  least-squares answer; ``ridge`` > 0 solves :math:`(A + \rho I)\theta = b` instead, and says so.
* **RLSTD(λ)**: the same system built one transition at a time, its inverse kept by
  Sherman–Morrison from the prior :math:`C_0 = I/\text{prior}` (:func:`rlstd`): batch LSTD
  with ``ridge=prior``.
* **TD(λ)** (Sutton 1988) with step sizes :math:`\alpha_t`: :math:`\theta \mathrel{+}=
  \alpha_t\delta_t z_t`, :math:`\delta_t = r_t + \gamma\phi(s'_t)^\top\theta -
  \phi(s_t)^\top\theta`, accumulating (:math:`z_t = \gamma\lambda z_{t-1} + \phi(s_t)`) or
  replacing traces (for binary features: the active entries set to 1).
* **LSTDQ** and **LSPI** (Lagoudakis & Parr 2003): LSTD on features :math:`\phi(s, a)` (an
  ``(S*A, K)`` matrix, row ``s*A + a``) with :math:`\phi(s'_t, \pi(s'_t))` as the next feature;
  LSPI alternates LSTDQ and the greedy policy of :math:`\Phi\theta` until the policy repeats.
"""

from __future__ import annotations

import enum
import time
import warnings
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from solvers import _compiled
from solvers.learning import _sampler_arrays
from solvers.result import ResultCore, finish
from theory.errors import InvalidArgumentError
from theory.mdp import check_mdp
from theory.validation import check_rng, integer, positive_number, real_array, real_number

__all__ = [
    "LSPIResult",
    "LSTDResult",
    "LinearTDStatus",
    "RLSTDResult",
    "TDResult",
    "Transitions",
    "expected_pair_transitions",
    "expected_transitions",
    "lspi",
    "lstd",
    "lstdq",
    "rlstd",
    "sample_trajectories",
    "sample_transitions",
    "td_lambda",
]

CHUNK = 65_536


class LinearTDStatus(enum.Enum):
    """Outcome of a linear TD method; the value is the message."""

    SOLVED = "solved: the linear system is nonsingular"
    SINGULAR = (
        "the LSTD matrix is singular: the features are linearly dependent on the data (give "
        "ridge > 0 to solve the regularized system instead)"
    )
    CONVERGED = "converged: the policy repeated"
    MAX_ITERATIONS = "reached max_iter before the policy repeated"
    DIVERGED = "theta has entries that are not finite: the step sizes made TD diverge"

    @classmethod
    def success_member(cls):
        return cls.SOLVED


@dataclass(frozen=True)
class Transitions:
    """Transitions ``(s, a, r, s')`` with optional weights; ``contiguous`` says that each
    transition's ``s'`` is the next one's ``s`` (one trajectory), which traces need."""

    states: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    next_states: np.ndarray
    weights: np.ndarray | None = None
    contiguous: bool = False

    def __len__(self):
        return self.states.size

    def head(self, n):
        """The first ``n`` transitions (weights and contiguity kept)."""
        weights = None if self.weights is None else self.weights[:n]
        return Transitions(
            self.states[:n],
            self.actions[:n],
            self.rewards[:n],
            self.next_states[:n],
            weights,
            self.contiguous,
        )


def _check_transitions(data, n_states, name="transitions", rows="Phi has {n} rows"):
    """The transitions, checked against the ``n_states`` states the features describe
    (``rows``: how the features give that number, for the message: too few feature rows is
    the features' fault as often as the data's)."""
    if not isinstance(data, Transitions):
        raise InvalidArgumentError(f"{name} must be Transitions, got {type(data).__name__}")
    if len(data) == 0:
        raise InvalidArgumentError(f"{name} is empty")
    for field in ("states", "next_states"):
        values = getattr(data, field)
        if values.min() < 0:
            raise InvalidArgumentError(f"{name}.{field} holds a negative state {int(values.min())}")
        if values.max() >= n_states:
            raise InvalidArgumentError(
                f"{name}.{field} visits state {int(values.max())}, but "
                f"{rows.format(n=n_states)} (states 0..{n_states - 1}): the features need a "
                "row for every state the data visit"
            )
    return data


def sample_transitions(mdp, policy, n, rng, *, start=None):
    """``n`` transitions of one trajectory of ``policy`` (deterministic ``(S,)`` or stochastic
    ``(S, A)``) from ``start`` (a state; drawn from the MDP's initial distribution, or uniformly,
    by default), with rewards ``R(s, a)``."""
    check_mdp(mdp)
    pi = mdp.check_policy(policy)
    n = integer(n, "n")
    rng = check_rng(rng)
    S, A = mdp.n_states, mdp.n_actions
    if start is None:
        s = int(rng.choice(S, p=mdp.initial)) if mdp.initial is not None else int(rng.integers(S))
    else:
        s = integer(start, "start", minimum=0)
        if s >= S:
            raise InvalidArgumentError(f"start must be a state in [0, {S}), got {start!r}")
    u_action, u_next = rng.random(n), rng.random(n)
    states, actions, nexts = _compiled.trajectory(
        A, *_policy_arrays(pi), *_sampler_arrays(mdp), s, u_action, u_next
    )
    rewards = mdp.R[states, actions]
    return Transitions(states, actions, rewards, nexts, contiguous=True)


def _policy_arrays(pi):
    """A policy as the compiled sampler takes it: ``(actions, cumulative probabilities)``, the
    one not in use empty."""
    if pi.ndim == 1:
        return np.asarray(pi, dtype=np.int64), np.zeros((0, 0))
    return np.zeros(0, dtype=np.int64), np.cumsum(pi, axis=1)


def sample_trajectories(mdp, policy, n, rng, *, runs, start=None):
    """``runs`` independent trajectories of ``n`` transitions each, as :func:`sample_transitions`
    draws one, simulated side by side (one vectorized step for all runs: the draws differ from
    ``runs`` calls of :func:`sample_transitions`, the distribution is the same). Returns a list
    of contiguous :class:`Transitions`."""
    check_mdp(mdp)
    pi = mdp.check_policy(policy)
    n, runs = integer(n, "n"), integer(runs, "runs")
    rng = check_rng(rng)
    S, A = mdp.n_states, mdp.n_actions
    if start is None:
        s = (
            rng.choice(S, size=runs, p=mdp.initial)
            if mdp.initial is not None
            else (rng.integers(S, size=runs))
        )
    else:
        first = integer(start, "start", minimum=0)
        if first >= S:
            raise InvalidArgumentError(f"start must be a state in [0, {S}), got {start!r}")
        s = np.full(runs, first, dtype=np.int64)
    states, actions, nexts = _compiled.trajectories(
        rng, A, *_policy_arrays(pi), *_sampler_arrays(mdp), np.asarray(s, dtype=np.int64), n
    )
    rewards = mdp.R[states, actions]
    return [
        Transitions(states[i], actions[i], rewards[i], nexts[i], contiguous=True)
        for i in range(runs)
    ]


def expected_transitions(mdp, policy, d):
    """Every transition ``(s, pi(s), s')`` of the model weighted by ``d(s) P_pi(s' | s)`` (with
    the expected reward ``r_pi(s)``): LSTD on them is the exact projected Bellman equation
    under the state distribution ``d``."""
    check_mdp(mdp)
    pi = mdp.check_policy(policy)
    P = mdp.policy_matrix(pi).tocoo()
    d = np.asarray(d, dtype=np.float64)
    r = mdp.policy_reward(pi)
    return Transitions(
        states=P.row.astype(np.int64),
        actions=np.zeros(P.nnz, dtype=np.int64),
        rewards=r[P.row],
        next_states=P.col.astype(np.int64),
        weights=d[P.row] * P.data,
    )


def expected_pair_transitions(mdp, mu):
    """Every transition ``(s, a, s')`` weighted by ``mu(s, a) P(s' | s, a)``, reward ``R(s, a)``
    (the exact data of LSTDQ under the pair distribution ``mu``, an ``(S, A)`` array)."""
    check_mdp(mdp)
    mu = real_array(mu, "mu")
    if mu.shape != (mdp.n_states, mdp.n_actions):
        raise InvalidArgumentError(f"mu must have shape ({mdp.n_states}, {mdp.n_actions})")
    bad = ~np.isfinite(mu) | (mu < 0)
    if bad.any():
        s, a = np.argwhere(bad)[0]
        raise InvalidArgumentError(
            f"mu must be a distribution over the pairs (finite, non-negative weights), got "
            f"mu[{s}, {a}] = {float(mu[s, a])!r}"
        )
    if mu.sum() <= 0:
        raise InvalidArgumentError("mu must put a positive weight on some pair, got all zeros")
    P = mdp.P.tocoo()
    s, a = np.divmod(P.row, mdp.n_actions)
    return Transitions(
        states=s.astype(np.int64),
        actions=a.astype(np.int64),
        rewards=mdp.R[s, a],
        next_states=P.col.astype(np.int64),
        weights=mu[s, a] * P.data,
    )


@dataclass(frozen=True)
class LSTDResult(ResultCore):
    """``theta`` and the system ``A theta = b`` it solves (``A + ridge I`` with a ridge), the
    numerical ``rank`` of ``A`` and its 1-norm condition number as LAPACK estimates it from the
    solve's LU factorization (``gecon``), ``status``, ``seconds``."""

    theta: np.ndarray
    A: np.ndarray
    b: np.ndarray
    rank: int
    condition: float
    ridge: float
    status: LinearTDStatus
    seconds: float
    detail: str = ""


def _features(Phi, n_rows, name="Phi"):
    Phi = real_array(Phi, name, ndim=2)
    if Phi.shape[0] != n_rows:
        raise InvalidArgumentError(f"{name} must have {n_rows} rows, got {Phi.shape[0]}")
    if not np.isfinite(Phi).all():
        raise InvalidArgumentError(f"{name} must be finite")
    return Phi


def _lstd_system(rows, next_rows, rewards, weights, Phi, gamma, lam, contiguous):
    """``(A, b)`` for feature rows ``rows`` (indices into ``Phi``) and next rows."""
    n, K = rows.size, Phi.shape[1]
    w = np.ones(n) if weights is None else weights
    if lam == 0:
        N = Phi.shape[0]
        here = sp.csr_array((w, (rows, rows)), shape=(N, N))
        moves = sp.csr_array((w, (rows, next_rows)), shape=(N, N))
        A = Phi.T @ (here @ Phi - gamma * (moves @ Phi))
        b = Phi.T @ np.bincount(rows, weights=w * rewards, minlength=N)
        return A, b
    if not contiguous:
        raise InvalidArgumentError("LSTD(lambda > 0) needs one trajectory (contiguous transitions)")
    from scipy.signal import lfilter

    A = np.zeros((K, K))
    b = np.zeros(K)
    state = np.zeros((1, K))
    for lo in range(0, n, CHUNK):
        hi = min(n, lo + CHUNK)
        here = Phi[rows[lo:hi]]
        z, state = lfilter([1.0], [1.0, -gamma * lam], here, axis=0, zi=state)
        wz = z * w[lo:hi, None]
        A += wz.T @ (here - gamma * Phi[next_rows[lo:hi]])
        b += wz.T @ rewards[lo:hi]
    return A, b


def _solve_system(A, b, ridge, start, throw, caller):
    r"""Solve ``A theta = b`` (``A + ridge I`` with a ridge) by one LU factorization, which also
    gives the condition estimate (LAPACK's ``gecon``, 1-norm); the rank is computed, by a
    column-pivoted QR, only when that estimate calls ``A`` numerically singular
    (:math:`1/\kappa_1 \le K u`: numpy's ``matrix_rank`` cutoff in the 1-norm). A full SVD for
    the rank alone took 234 s at 5000 features; the LU is the solve's own work."""
    import scipy.linalg as sla

    K = A.shape[0]
    with warnings.catch_warnings():  # an exactly singular A is diagnosed below, by its rank
        warnings.simplefilter("ignore", sla.LinAlgWarning)
        lu = sla.lu_factor(A, check_finite=False)
    (rcond, info) = sla.lapack.dgecon(lu[0], float(np.abs(A).sum(axis=0).max()), norm="1")
    condition = float(1.0 / rcond) if rcond > 0 else np.inf
    singular = not rcond > K * np.finfo(float).eps
    if singular:
        diagonal = np.abs(np.diag(sla.qr(A, mode="r", pivoting=True, check_finite=False)[0]))
        cutoff = (diagonal[0] if diagonal.size else 0.0) * K * np.finfo(float).eps
        rank = int((diagonal > cutoff).sum())
    else:
        rank = K
    if singular and not ridge:
        result = LSTDResult(
            np.full(K, np.nan),
            A,
            b,
            rank,
            condition,
            0.0,
            LinearTDStatus.SINGULAR,
            time.perf_counter() - start,
            f"rank {rank} of {K} features",
        )
        return finish(result, throw, caller)
    if ridge:
        theta = np.linalg.solve(A + ridge * np.eye(K), b)
    else:
        theta = sla.lu_solve(lu, b, check_finite=False)
    detail = f"solved A + {ridge:g} I" if ridge else ""
    result = LSTDResult(
        theta,
        A,
        b,
        rank,
        condition,
        float(ridge),
        LinearTDStatus.SOLVED,
        time.perf_counter() - start,
        detail,
    )
    return finish(result, throw, caller)


def _ridge(ridge):
    ridge = real_number(ridge, "ridge")
    if not ridge >= 0:
        raise InvalidArgumentError(f"ridge must be >= 0, got {ridge!r}")
    return ridge


def _discount_and_lambda(gamma, lam):
    gamma, lam = real_number(gamma, "gamma"), real_number(lam, "lam")
    if not 0 <= gamma < 1:
        raise InvalidArgumentError(f"gamma must be in [0, 1), got {gamma!r}")
    if not 0 <= lam <= 1:
        raise InvalidArgumentError(f"lam must be in [0, 1], got {lam!r}")
    return gamma, lam


def lstd(transitions, Phi, gamma, *, lam=0.0, ridge=0.0, throw=True):
    """LSTD(λ) (module docstring) of state features ``Phi`` ``(S, K)``.

    Returns
    -------
    LSTDResult

    Examples
    --------
    >>> from theory.examples import chain_walk
    >>> mdp = chain_walk()
    >>> data = expected_transitions(mdp, np.array([1, 1, 0, 0]), np.full(4, 0.25))
    >>> result = lstd(data, np.eye(4), mdp.gamma)  # tabular: the exact value of the policy
    >>> bool(np.allclose(result.theta, mdp.evaluate(np.array([1, 1, 0, 0]))))
    True
    """
    start = time.perf_counter()
    gamma, lam = _discount_and_lambda(gamma, lam)
    ridge = _ridge(ridge)
    Phi = real_array(Phi, "Phi", ndim=2)
    data = _check_transitions(transitions, Phi.shape[0])
    Phi = _features(Phi, Phi.shape[0])
    A, b = _lstd_system(
        data.states,
        data.next_states,
        data.rewards,
        data.weights,
        Phi,
        gamma,
        lam,
        data.contiguous,
    )
    return _solve_system(A, b, ridge, start, throw, "lstd")


@dataclass(frozen=True)
class RLSTDResult(ResultCore):
    """``theta`` after the last transition, ``C`` (the running inverse of ``prior I + A``),
    ``b``, the ``prior``, ``thetas`` (``theta`` after each transition, if recorded),
    ``status``, ``seconds``."""

    theta: np.ndarray
    C: np.ndarray
    b: np.ndarray
    prior: float
    thetas: np.ndarray | None
    status: LinearTDStatus
    seconds: float
    detail: str = ""


def _sherman_morrison(C, z, v):
    """``(C^-1 + z v')^-1`` from ``C`` (Sherman–Morrison), and the denominator ``1 + v'Cz``."""
    Cz = C @ z
    vC = v @ C
    denominator = 1.0 + vC @ z
    return C - np.outer(Cz, vC) / denominator, denominator


def rlstd(transitions, Phi, gamma, *, lam=0.0, prior=1.0, record=False, throw=True):
    r"""Recursive LSTD(λ) (Bradtke & Barto 1996; Xu, He & Hu 2002): LSTD's system built one
    transition at a time, its inverse kept by Sherman–Morrison,

    .. math:: C_t = (C_{t-1}^{-1} + w_t z_t v_t^\top)^{-1}, \quad v_t = \phi(s_t) -
              \gamma\phi(s'_t), \quad b_t = b_{t-1} + w_t z_t r_t, \quad \theta_t = C_t b_t,

    from :math:`C_0 = I/\text{prior}`: after the last transition :math:`\theta = (\text{prior}
    \cdot I + A)^{-1}b`, batch LSTD with ``ridge=prior`` (the claim ``rlstd-equals-lstd``
    checks it, with a first-order round-off bound). ``O(K^2)`` work per transition, a Python
    loop (the batch :func:`lstd` is the fast path). A zero or non-finite denominator
    :math:`1 + v^\top C z` (a singular intermediate system) is the status ``SINGULAR``, naming
    the transition.
    """
    start = time.perf_counter()
    gamma, lam = _discount_and_lambda(gamma, lam)
    prior = real_number(prior, "prior")
    if not prior > 0:
        raise InvalidArgumentError(f"prior must be > 0, got {prior!r}")
    Phi = real_array(Phi, "Phi", ndim=2)
    data = _check_transitions(transitions, Phi.shape[0])
    Phi = _features(Phi, Phi.shape[0])
    if lam > 0 and not data.contiguous:
        raise InvalidArgumentError(
            "RLSTD(lambda > 0) needs one trajectory (contiguous transitions)"
        )
    K = Phi.shape[1]
    C = np.eye(K) / prior
    b = np.zeros(K)
    z = np.zeros(K)
    weights = np.ones(len(data)) if data.weights is None else data.weights
    thetas = np.empty((len(data), K)) if record else None
    here, there = Phi[data.states], Phi[data.next_states]
    status, detail = LinearTDStatus.SOLVED, ""
    for t in range(len(data)):
        z = gamma * lam * z + here[t]
        wz = weights[t] * z
        C, denominator = _sherman_morrison(C, wz, here[t] - gamma * there[t])
        if not (np.isfinite(denominator) and denominator != 0 and np.isfinite(C).all()):
            status = LinearTDStatus.SINGULAR
            detail = (
                f"1 + v'Cz = {denominator:g} at transition {t}: the system prior I + A_t is "
                "singular there (for rlstd, a different prior moves it)"
            )
            break
        b = b + wz * data.rewards[t]
        if record:
            thetas[t] = C @ b
    theta = C @ b if status is LinearTDStatus.SOLVED else np.full(K, np.nan)
    result = RLSTDResult(
        theta, C, b, float(prior), thetas, status, time.perf_counter() - start, detail
    )
    return finish(result, throw, "rlstd")


def lstdq(transitions, Phi, gamma, policy, *, ridge=0.0, throw=True):
    """LSTDQ: LSTD(0) on pair features ``Phi`` ``(S*A, K)`` (row ``s*A + a``), the next feature
    being that of ``(s', policy(s'))`` for a deterministic ``policy``."""
    start = time.perf_counter()
    gamma, _ = _discount_and_lambda(gamma, 0.0)
    ridge = _ridge(ridge)
    policy = np.asarray(policy)
    if policy.ndim != 1 or not np.issubdtype(policy.dtype, np.integer):
        raise InvalidArgumentError("policy must be an integer vector (one action per state)")
    S = policy.size
    Phi = real_array(Phi, "Phi", ndim=2)
    if Phi.shape[0] % S:
        raise InvalidArgumentError(f"Phi has {Phi.shape[0]} rows, not a multiple of S = {S}")
    A_count = Phi.shape[0] // S
    data = _check_transitions(transitions, S, rows="the policy has {n} entries (one per state)")
    if data.actions.min() < 0 or data.actions.max() >= A_count:
        raise InvalidArgumentError(f"transitions.actions holds actions outside [0, {A_count})")
    rows = data.states * A_count + data.actions
    next_rows = data.next_states * A_count + policy[data.next_states]
    A, b = _lstd_system(rows, next_rows, data.rewards, data.weights, Phi, gamma, 0.0, False)
    return _solve_system(A, b, ridge, start, throw, "lstdq")


def _greedy_keeping_ties(q, S, A, policy):
    """The greedy policy of ``q`` (``S*A`` values), keeping the current action where it is
    within round-off (``64 u`` of the largest value) of the best: exact policy iteration with
    tabular features would otherwise cycle between equally good policies on round-off."""
    Q = q.reshape(S, A)
    best = Q.argmax(axis=1)
    tie = 64 * np.finfo(float).eps * max(1.0, float(np.abs(Q).max()))
    keep = Q[np.arange(S), policy] >= Q[np.arange(S), best] - tie
    return np.where(keep, policy, best)


@dataclass(frozen=True)
class LSPIResult(ResultCore):
    """``policy``, ``theta`` of its LSTDQ, the ``policies`` visited, ``iterations``."""

    policy: np.ndarray
    theta: np.ndarray
    policies: tuple
    iterations: int
    status: LinearTDStatus
    seconds: float
    detail: str = ""

    @property
    def success(self):
        return self.status is LinearTDStatus.CONVERGED


def lspi(transitions, Phi, gamma, n_actions, *, policy0=None, max_iter=30, ridge=0.0, throw=True):
    """LSPI (module docstring): LSTDQ and greedy improvement until the policy repeats any
    policy seen before (where the current action is within round-off of the best it is kept,
    so that ties do not make the policies cycle)."""
    start = time.perf_counter()
    A = integer(n_actions, "n_actions")
    Phi = real_array(Phi, "Phi", ndim=2)
    if Phi.shape[0] % A:
        raise InvalidArgumentError(f"Phi has {Phi.shape[0]} rows, not a multiple of A = {A}")
    Phi = _features(Phi, Phi.shape[0])
    S = Phi.shape[0] // A
    policy = np.zeros(S, dtype=np.int64) if policy0 is None else np.asarray(policy0, np.int64)
    max_iter = integer(max_iter, "max_iter")
    seen = [policy]

    def done(theta, iterations, status, detail=""):
        result = LSPIResult(
            policy, theta, tuple(seen), iterations, status, time.perf_counter() - start, detail
        )
        return finish(result, throw, "lspi")

    theta = np.full(Phi.shape[1], np.nan)
    for it in range(1, max_iter + 1):
        fit = lstdq(transitions, Phi, gamma, policy, ridge=ridge, throw=False)
        if not fit.success:
            return done(fit.theta, it, fit.status, fit.message)
        theta = fit.theta
        improved = _greedy_keeping_ties(Phi @ theta, S, A, policy)
        if any(np.array_equal(improved, earlier) for earlier in seen):
            return done(theta, it, LinearTDStatus.CONVERGED)
        policy = improved
        seen.append(policy)
    return done(theta, max_iter, LinearTDStatus.MAX_ITERATIONS)


@dataclass(frozen=True)
class TDResult(ResultCore):
    """``theta`` after TD(λ) and, if asked, its value after every ``record_every`` steps."""

    theta: np.ndarray
    history: np.ndarray | None
    status: LinearTDStatus
    seconds: float
    detail: str = ""


def td_lambda(
    transitions,
    Phi,
    gamma,
    *,
    lam=0.0,
    alpha=0.01,
    traces="accumulating",
    theta0=None,
    record_every=None,
    throw=True,
):
    """TD(λ) with linear features over one trajectory (module docstring), or over several
    trajectories of equal length side by side (a list of :class:`Transitions`: independent
    runs, one vectorized step for all, ``theta`` of shape ``(runs, K)``); ``alpha`` is a
    constant or a callable ``t -> step size`` (``t`` from 1). ``history``: ``theta`` after
    every ``record_every`` steps, ``(m, K)`` (``(m, runs, K)`` for several runs)."""
    start = time.perf_counter()
    gamma, lam = _discount_and_lambda(gamma, lam)
    if traces not in ("accumulating", "replacing"):
        raise InvalidArgumentError(f"traces must be 'accumulating' or 'replacing', got {traces!r}")
    Phi = real_array(Phi, "Phi", ndim=2)
    single = isinstance(transitions, Transitions)
    runs = [transitions] if single else list(transitions)
    if not runs:
        raise InvalidArgumentError("transitions must be Transitions or a non-empty list of them")
    for i, data in enumerate(runs):
        _check_transitions(data, Phi.shape[0], "transitions" if single else f"transitions[{i}]")
        if lam > 0 and not data.contiguous:
            raise InvalidArgumentError(
                "TD(lambda > 0) needs one trajectory (contiguous transitions)"
            )
    n = len(runs[0])
    if any(len(data) != n for data in runs):
        raise InvalidArgumentError(
            f"the runs must have equal lengths, got {sorted({len(d) for d in runs})}"
        )
    K, R = Phi.shape[1], len(runs)
    theta = np.zeros((R, K)) if theta0 is None else np.tile(real_array(theta0, "theta0"), (R, 1))
    if theta.shape != (R, K):
        raise InvalidArgumentError(f"theta0 must have shape ({K},), got {np.shape(theta0)}")
    if callable(alpha):
        step = alpha
    else:
        constant = positive_number(alpha, "alpha")

        def step(t):
            return constant

    states = np.stack([d.states for d in runs], axis=1)  # (n, R)
    nexts = np.stack([d.next_states for d in runs], axis=1)
    rewards = np.stack([d.rewards for d in runs], axis=1)
    steps = np.array([step(t) for t in range(1, n + 1)], dtype=np.float64)
    every = int(record_every) if record_every else 0
    history = _compiled.td_lambda_runs(
        Phi,
        np.ascontiguousarray(states, dtype=np.int64),
        np.ascontiguousarray(nexts, dtype=np.int64),
        np.ascontiguousarray(rewards, dtype=np.float64),
        float(gamma),
        float(lam),
        traces == "replacing",
        steps,
        theta,
        every,
    )
    if single:
        history = history[:, 0]
    status = LinearTDStatus.SOLVED if np.isfinite(theta).all() else LinearTDStatus.DIVERGED
    result = TDResult(
        theta[0] if single else theta,
        history if record_every else None,
        status,
        time.perf_counter() - start,
    )
    return finish(result, throw, "td_lambda")
