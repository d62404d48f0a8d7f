r"""Policy gradients of tabular softmax policies: exact, by finite differences, and by
likelihood ratios; the Fisher matrix, the natural gradient and the compatible critic.

The policy :math:`\pi_\theta(a\mid s) \propto e^{\theta_{s,a}}` has one logit per pair
(``theta`` of shape ``(S, A)``, flattened row by row as a parameter vector); the objective is
the discounted return from the start distribution :math:`\mu`,
:math:`\eta(\theta) = \mu^\top V^{\pi_\theta}`.

Exact (:func:`policy_gradient`)
-------------------------------
With the discounted occupancy :math:`d^\pi = (I - \gamma P_\pi^\top)^{-1}\mu` (unnormalized: it
sums to :math:`1/(1-\gamma)`) and the advantage :math:`A^\pi = Q^\pi - V^\pi`, the
policy-gradient theorem (Sutton et al. 2000) for the softmax gives
:math:`\partial\eta/\partial\theta_{s,a} = d^\pi(s)\,\pi(a\mid s)\,A^\pi(s,a)`. Both linear
systems are solved by the certified :func:`theory.policy_system.solve_policy_system`.

Fisher matrix and natural gradient (Kakade 2001)
------------------------------------------------
The score is :math:`\psi(s,a) = \nabla_\theta\log\pi(a\mid s)`, :math:`e_{s,a} - \sum_b
\pi(b\mid s)e_{s,b}`; Kakade's metric weights the per-state Fisher matrices by the occupancy:
:math:`F = \sum_s d^\pi(s)\,(\operatorname{diag}\pi_s - \pi_s\pi_s^\top)`, block diagonal and
singular (each block annihilates :math:`\mathbf 1`: adding a constant to a state's logits
changes nothing). Solving :math:`Fw = \nabla\eta` block by block gives
:math:`w_s = A^\pi(s,\cdot) + c_s\mathbf 1` wherever :math:`d^\pi(s) > 0`: the natural gradient
is the advantage, up to the null directions; :func:`natural_gradient` returns the minimum-norm
solution (:math:`c_s = -\operatorname{mean}_a A^\pi(s,a)`, and 0 in unreached states).

Compatible critic (Kakade 2001, Theorem 1)
------------------------------------------
:func:`compatible_critic` minimizes :math:`\sum_{s,a} d^\pi(s)\pi(a\mid s)(w^\top\psi(s,a) -
Q^\pi(s,a))^2` by weighted least squares on the explicit features :math:`\psi` (minimum-norm
solution); Theorem 1 says the minimizer is :math:`F^{-1}\nabla\eta`, the natural gradient.

Finite differences and likelihood ratios
----------------------------------------
:func:`finite_difference_gradient`: central differences of :math:`\eta` with step ``h``, one
exact evaluation per side. :func:`sample_episodes` draws episodes of ``horizon`` steps for all
episodes at once (vectorised, one generator), and :func:`likelihood_ratio_gradient` turns them
into per-episode gradient estimates of the truncated objective
:math:`\eta_H = E\sum_{t<H}\gamma^tr_t`: REINFORCE (Williams 1992)
:math:`(\sum_t\psi_t)(\sum_t\gamma^tr_t - b)`, or GPOMDP
:math:`\sum_t\psi_t(\sum_{t'\ge t}\gamma^{t'}r_{t'} - \gamma^t b)`, with a baseline :math:`b`
(a number, per component, or none).

Episodic natural actor-critic and the path metric
-------------------------------------------------
The score of an :math:`H`-step path is the sum of its steps' scores (the dynamics drop out);
its covariance is the path Fisher matrix :math:`G_H = \sum_{t<H}\sum_s d_t(s)F_s`, the state
distributions undiscounted. :func:`episodic_natural_actor_critic` regresses the discounted
returns on the path scores and a constant (Peters & Schaal 2008); its population value is
:math:`G_H^+\nabla\eta_H`, :func:`path_natural_gradient` in closed form, which weights the
states by :math:`\sum_{t<H}d_t` and not, as Kakade's metric does, by the discounted occupancy.
:func:`sample_fisher_matrix` estimates :math:`G_H`. The same three functions take
:class:`LQREpisodes` (:func:`sample_lqr_episodes`), whose closed forms are
:meth:`theory.lqr.LQR.finite_horizon`'s.

Ascent with a KL budget
-----------------------
:func:`softmax_ascent` ascends :math:`\eta` along the natural or the vanilla gradient, each
step of the same exact average KL divergence between successive policies (the root of a convex
increasing function of the step length); :func:`lqr_descent` does the same on an LQR. Both
report an :class:`AscentStatus`.

LQR descent
-----------
:func:`lqr_descent` descends the cost of a linear-Gaussian policy on a
:class:`theory.lqr.LQR` along the natural or the vanilla gradient, each step scaled to a given
average KL divergence between successive policies (exact for Gaussians with equal covariance).
At equal KL :math:`\kappa` the natural step is the steepest to first order: with
:math:`\bar F` the Fisher matrix of the normalized state distribution, a step :math:`\Delta`
of KL :math:`\tfrac12\Delta^\top\bar F\Delta = \kappa` decreases :math:`J` by
:math:`\nabla J^\top\Delta` to first order, and by Cauchy-Schwarz in the :math:`\bar F`
inner product :math:`|\nabla J^\top\Delta| \le \sqrt{2\kappa\,\nabla J^\top\bar F^{-1}
\nabla J}`, attained by :math:`\Delta \propto -\bar F^{-1}\nabla J`.
"""

from __future__ import annotations

import enum
import time
from dataclasses import dataclass

import numpy as np

from solvers import _compiled
from solvers.learning import _TransitionSampler, start_distribution
from solvers.result import ResultCore, finish
from theory.errors import InvalidArgumentError
from theory.mdp import check_mdp
from theory.validation import check_rng, integer, real_array

__all__ = [
    "DIRECTIONS",
    "AscentStatus",
    "Episodes",
    "LQRDescent",
    "LQREpisodes",
    "PolicyGradient",
    "SoftmaxAscent",
    "compatible_critic",
    "discounted_returns",
    "episodic_natural_actor_critic",
    "finite_difference_gradient",
    "finite_horizon_gradient",
    "fisher_matrix",
    "likelihood_ratio_gradient",
    "lqr_descent",
    "natural_gradient",
    "optimal_baseline",
    "path_scores",
    "path_natural_gradient",
    "policy_kl",
    "policy_gradient",
    "sample_episodes",
    "sample_fisher_matrix",
    "sample_lqr_episodes",
    "softmax_ascent",
    "softmax_policy",
]


DIRECTIONS = ("natural", "vanilla")
MAX_HALVINGS = 60
# the largest step multiplier tried before a direction counts as stalled
MAX_STEP = 2.0**200


class AscentStatus(enum.Enum):
    """Outcome of :func:`lqr_descent` and :func:`softmax_ascent`; the value is the message."""

    REACHED = "reached the target"
    ITERATION_LIMIT = "took max_iter steps without reaching the target"
    STALLED = (
        "stalled before the target: the direction is zero, or no step of the KL budget "
        "changes the policy (or, on an LQR, keeps it stabilising and improving) in floating "
        "point"
    )

    @classmethod
    def success_member(cls):
        return cls.REACHED


@dataclass(frozen=True)
class LQRDescent(ResultCore):
    """The path of :func:`lqr_descent`.

    Attributes
    ----------
    K : ndarray
        The last gain.
    gains : list of ndarray
        Every iterate, the start included.
    costs : ndarray
        :math:`J(K_k)` at every iterate, the start included.
    first_order : ndarray
        :math:`\\langle\\nabla J(K_k), \\Delta_k\\rangle` of each full step :math:`\\Delta_k`
        (before any halving), the decrease it promises to first order.
    halvings : int
        Steps halved to keep the system stable and the cost decreasing.
    iterations : int
    status : AscentStatus
        ``REACHED``: the relative suboptimality reached ``tol`` within ``max_iter`` steps.
    seconds : float
    """

    K: np.ndarray
    gains: list
    costs: np.ndarray
    first_order: np.ndarray
    halvings: int
    iterations: int
    status: AscentStatus
    seconds: float

    @property
    def converged(self):
        return self.status is AscentStatus.REACHED


def lqr_descent(lqr, K0, *, direction="natural", kl=1e-3, tol=1e-6, max_iter=10_000, throw=True):
    r"""Policy-gradient descent on an :class:`~theory.lqr.LQR` with a KL budget per step.

    Each step :math:`K \leftarrow K - \eta D` with :math:`D` the natural gradient
    :math:`2\sigma^2E_K` or the vanilla gradient :math:`\nabla_KJ`, and :math:`\eta` chosen so
    that the average KL divergence between the two policies (exact for these Gaussians) is
    ``kl``; a step that would destabilize the system or raise the cost is halved until it does
    neither (counted in ``halvings``; after ``MAX_HALVINGS`` halvings the descent has stalled
    at round-off and stops). Stops when :math:`J - J^* \le` ``tol`` :math:`J^*`, with
    :math:`J^*` the Riccati optimum's cost. ``throw``: raise
    :class:`~theory.errors.SolverFailure` unless the status is ``REACHED`` (``False``: return
    the result whatever its status).
    """
    began = time.perf_counter()
    if direction not in DIRECTIONS:
        raise InvalidArgumentError(f"direction must be one of {DIRECTIONS}, got {direction!r}")
    for name, value in (("kl", kl), ("tol", tol)):
        if not (np.isfinite(value) and value > 0):
            raise InvalidArgumentError(f"{name} must be a positive number, got {value!r}")
    integer(max_iter, "max_iter")
    K = lqr.check_gain(K0, "K0").copy()
    optimum = lqr.cost(lqr.optimal_gain())
    value = lqr.evaluate(K)
    gains, costs, first_order, halvings = [K], [value.cost], [], 0
    status = AscentStatus.ITERATION_LIMIT
    for _ in range(max_iter + 1):
        if value.cost - optimum <= tol * optimum:
            status = AscentStatus.REACHED
            break
        if len(costs) > max_iter:
            break
        D = value.natural_gradient if direction == "natural" else value.gradient
        size = lqr.average_kl(K, D)
        if size <= 0:  # a zero direction: a stationary point
            status = AscentStatus.STALLED
            break
        eta = np.sqrt(kl / size)
        first_order.append(float(-eta * np.sum(value.gradient * D)))
        candidate = K - eta * D
        for _ in range(MAX_HALVINGS):
            if lqr.spectral_radius(candidate) < 1 and lqr.cost(candidate) <= value.cost:
                break
            eta /= 2
            halvings += 1
            candidate = K - eta * D
        else:  # no decrease within 2^-60 of the KL step: stalled at round-off
            status = AscentStatus.STALLED
            break
        K = candidate
        value = lqr.evaluate(K)
        gains.append(K)
        costs.append(value.cost)
    result = LQRDescent(
        K=K,
        gains=gains,
        costs=np.array(costs),
        first_order=np.array(first_order),
        halvings=halvings,
        iterations=len(costs) - 1,
        status=status,
        seconds=time.perf_counter() - began,
    )
    return finish(result, throw, "lqr_descent")


@dataclass(frozen=True)
class SoftmaxAscent(ResultCore):
    """The path of :func:`softmax_ascent`.

    Attributes
    ----------
    theta : ndarray (S, A)
        The last logits.
    objectives : ndarray
        :math:`\\eta(\\theta_k)` at every iterate, the start included.
    kls : ndarray
        The average KL divergence of each step (the budget, to the root finder's accuracy).
    iterations : int
        Steps taken (to the target, when reached).
    status : AscentStatus
        ``STALLED``: the direction was zero, or even a step of length ``MAX_STEP`` changed the
        policy by less than the budget: in floating point the ascent cannot move (a policy
        whose probabilities have underflowed to 0 leaves states unreached, with zero
        gradient).
    seconds : float
    """

    theta: np.ndarray
    objectives: np.ndarray
    kls: np.ndarray
    iterations: int
    status: AscentStatus
    seconds: float

    @property
    def reached(self):
        return self.status is AscentStatus.REACHED

    @property
    def stalled(self):
        return self.status is AscentStatus.STALLED


def policy_kl(theta, new_theta, weights):
    r"""The average KL divergence :math:`\sum_s w_s\,\mathrm{KL}(\pi_\theta(\cdot\mid s)\,\Vert\,
    \pi_{\theta'}(\cdot\mid s))` of two softmax policies, from the logits (exact where a
    probability has underflowed: an action of probability 0 contributes 0)."""
    log_p = _log_softmax(theta)
    log_q = _log_softmax(new_theta)
    p = np.exp(log_p)
    terms = np.where(p > 0, p * (log_p - log_q), 0.0)
    return float(np.asarray(weights) @ terms.sum(axis=1))


def _log_softmax(theta):
    shifted = theta - theta.max(axis=1, keepdims=True)
    return shifted - np.log(np.exp(shifted).sum(axis=1, keepdims=True))


def softmax_ascent(
    mdp, theta0, *, target, direction="natural", kl=1e-2, max_iter=10_000, start=None, throw=True
):
    r"""Exact policy-gradient ascent of a tabular softmax policy with a KL budget per step.

    Each step :math:`\theta \leftarrow \theta + tD`, :math:`D` the natural gradient
    (:func:`natural_gradient`) or the vanilla gradient :math:`\nabla\eta`, with :math:`t > 0`
    the root of :math:`\sum_s \bar d^\pi(s)\,\mathrm{KL}(\pi_\theta\Vert\pi_{\theta+tD}) =`
    ``kl`` (:math:`\bar d^\pi` the normalized occupancy; the exact KL, not its quadratic
    model: in saturated states the quadratic model vanishes while the exact divergence does
    not, and a step scaled by the model would overflow). The KL of a step is convex and
    increasing in :math:`t` (an exponential family in its natural parameter), so the root is
    unique; Brent's method finds it to a relative ``1e-12``. Stops when :math:`\eta \ge`
    ``target`` (status ``REACHED``), after ``max_iter`` steps, or when the ascent has stalled
    (:class:`SoftmaxAscent`). ``throw``: raise :class:`~theory.errors.SolverFailure` unless
    the target was reached (``False``: return the result whatever its status).
    """
    from scipy.optimize import brentq

    began = time.perf_counter()
    if direction not in DIRECTIONS:
        raise InvalidArgumentError(f"direction must be one of {DIRECTIONS}, got {direction!r}")
    if not (np.isfinite(kl) and kl > 0):
        raise InvalidArgumentError(f"kl must be a positive number, got {kl!r}")
    if not (isinstance(target, (int, float, np.number)) and np.isfinite(target)):
        raise InvalidArgumentError(f"target must be a finite number, got {target!r}")
    integer(max_iter, "max_iter")
    mdp = _softmax_mdp(mdp)
    theta = _theta(mdp, theta0).copy()
    exact = policy_gradient(mdp, theta, start=start)
    objectives, kls = [exact.objective], []
    status = AscentStatus.ITERATION_LIMIT
    gamma = float(mdp.gamma)
    for _ in range(max_iter + 1):
        if exact.objective >= target:
            status = AscentStatus.REACHED
            break
        if len(kls) == max_iter:
            break
        D = natural_gradient(exact) if direction == "natural" else exact.gradient
        weights = (1 - gamma) * exact.occupancy

        def excess(t, theta=theta, D=D, weights=weights):
            return policy_kl(theta, theta + t * D, weights) - kl

        high = 1.0
        while excess(high) < 0 and high < MAX_STEP:
            high *= 2
        if not np.any(D) or excess(high) < 0:
            status = AscentStatus.STALLED
            break
        t = brentq(excess, 0.0, high, xtol=1e-300, rtol=1e-12)
        kls.append(excess(t) + kl)
        theta = theta + t * D
        exact = policy_gradient(mdp, theta, start=start)
        objectives.append(exact.objective)
    result = SoftmaxAscent(
        theta=theta,
        objectives=np.array(objectives),
        kls=np.array(kls),
        iterations=len(objectives) - 1,
        status=status,
        seconds=time.perf_counter() - began,
    )
    return finish(result, throw, "softmax_ascent")


def _theta(mdp, theta):
    theta = real_array(theta, "theta")
    S, A = mdp.n_states, mdp.n_actions
    if theta.size != S * A:
        raise InvalidArgumentError(
            f"theta must hold {S * A} logits (shape ({S}, {A})), got shape {theta.shape}"
        )
    if not np.isfinite(theta).all():
        raise InvalidArgumentError(f"theta must be finite, got {theta.ravel()[:8]!r}")
    return theta.reshape(S, A)


def _softmax_mdp(mdp):
    check_mdp(mdp)
    if not mdp.all_available:
        raise InvalidArgumentError("a softmax policy needs every action available in every state")
    return mdp


def softmax_policy(theta):
    """:math:`\\pi(a\\mid s) \\propto e^{\\theta_{s,a}}` for logits of shape ``(S, A)``."""
    theta = np.asarray(theta, dtype=float)
    w = np.exp(theta - theta.max(axis=1, keepdims=True))
    return w / w.sum(axis=1, keepdims=True)


@dataclass(frozen=True)
class PolicyGradient:
    """The exact quantities of one softmax policy (module docstring).

    Attributes
    ----------
    theta, policy : ndarray (S, A)
    objective : float
        :math:`\\eta = \\mu^\\top V^\\pi`.
    gradient : ndarray (S, A)
        :math:`\\nabla_\\theta\\eta`.
    V : ndarray (S,)
    Q, advantage : ndarray (S, A)
    occupancy : ndarray (S,)
        :math:`d^\\pi`, summing to :math:`1/(1-\\gamma)`.
    value_error_bound, occupancy_error_bound : float
        Certified bounds of the two solves (sup norm for ``V``, L1 for ``occupancy``).
    """

    theta: np.ndarray
    policy: np.ndarray
    objective: float
    gradient: np.ndarray
    V: np.ndarray
    Q: np.ndarray
    advantage: np.ndarray
    occupancy: np.ndarray
    value_error_bound: float
    occupancy_error_bound: float


def policy_gradient(mdp, theta, *, start=None):
    """The exact gradient of :math:`\\eta` at ``theta`` (module docstring), with the value,
    the advantage and the occupancy it comes from.

    Examples
    --------
    >>> import numpy as np
    >>> from theory.examples import two_state_choice
    >>> mdp, _ = two_state_choice(gamma=0.9)
    >>> exact = policy_gradient(mdp, np.zeros((mdp.n_states, mdp.n_actions)))
    >>> bool(np.allclose(exact.gradient.sum(axis=1), 0))  # a softmax gradient sums to 0 per state
    True
    """
    from theory.policy_system import solve_policy_system

    mdp = _softmax_mdp(mdp)
    theta = _theta(mdp, theta)
    pi = softmax_policy(theta)
    mu = start_distribution(mdp, start)
    P_pi = mdp.policy_matrix(pi, validate=False)
    value = solve_policy_system(P_pi, (pi * mdp.R).sum(axis=1), mdp.gamma)
    occupancy = solve_policy_system(P_pi, mu, mdp.gamma, transpose=True)
    Q = mdp.q_values(value.V, validate=False)
    advantage = Q - value.V[:, None]
    return PolicyGradient(
        theta=theta,
        policy=pi,
        objective=float(mu @ value.V),
        gradient=occupancy.V[:, None] * pi * advantage,
        V=value.V,
        Q=Q,
        advantage=advantage,
        occupancy=occupancy.V,
        value_error_bound=value.error_bound,
        occupancy_error_bound=occupancy.error_bound,
    )


def fisher_matrix(exact):
    """Kakade's Fisher matrix :math:`\\sum_s d^\\pi(s)(\\operatorname{diag}\\pi_s -
    \\pi_s\\pi_s^\\top)`, dense ``(S A, S A)``, from a :class:`PolicyGradient`."""
    pi, d = exact.policy, exact.occupancy
    S, A = pi.shape
    F = np.zeros((S * A, S * A))
    for s in range(S):
        block = d[s] * (np.diag(pi[s]) - np.outer(pi[s], pi[s]))
        F[s * A : (s + 1) * A, s * A : (s + 1) * A] = block
    return F


def natural_gradient(exact):
    """The minimum-norm solution of :math:`Fw = \\nabla\\eta`: per reached state the
    advantage minus its mean over actions, 0 in unreached states (module docstring)."""
    reached = exact.occupancy > 0
    w = exact.advantage - exact.advantage.mean(axis=1, keepdims=True)
    return np.where(reached[:, None], w, 0.0)


def compatible_critic(exact):
    r"""The minimum-norm weighted least-squares fit of :math:`Q^\pi` on the compatible
    features :math:`\psi(s,a)`, weights :math:`d^\pi(s)\pi(a\mid s)` (module docstring), from
    the explicit features; shape ``(S, A)``.

    The fit separates by state (the features of state ``s`` live in its own block). Each
    block's null direction, :math:`\mathbf 1` (a constant added to a state's logits), is
    removed by solving in an orthonormal basis of its complement: the explicit features,
    rounded, leave that direction a singular value of order :math:`10^{-16}`, which a
    least-squares solver inverts into a component of :math:`10^{16}` (seen on a 2-state model
    with a policy of probabilities 0.0014 and 0.9986)."""
    pi, d = exact.policy, exact.occupancy
    S, A = pi.shape
    # an orthonormal basis of the vectors that sum to zero: the last A - 1 columns of the
    # Q factor of [1, I]
    basis = np.linalg.qr(np.column_stack([np.ones(A), np.eye(A)]))[0][:, 1:A]
    w = np.zeros((S, A))
    for s in range(S):
        if d[s] <= 0:
            continue
        psi = np.eye(A) - pi[s][None, :]  # row a: e_a - pi_s
        weights = np.sqrt(d[s] * pi[s])
        z, *_ = np.linalg.lstsq(weights[:, None] * psi @ basis, weights * exact.Q[s], rcond=None)
        w[s] = basis @ z
    return w


def finite_horizon_gradient(mdp, theta, horizon, *, start=None):
    r"""The exact gradient of the truncated objective :math:`\eta_H = E\sum_{t<H}\gamma^tr_t`
    (what the likelihood-ratio estimators of ``horizon``-step episodes estimate without bias):
    :math:`\sum_{t<H}\gamma^t d_t(s)\pi(a\mid s)(Q_{H-t}(s,a) - V_{H-t}(s))`, with the state
    distributions :math:`d_t = \mu^\top P_\pi^t` and the :math:`k`-step values
    :math:`Q_k = R + \gamma PV_{k-1}`, :math:`V_k = \sum_a\pi Q_k`, :math:`V_0 = 0` (the
    policy-gradient theorem over a finite horizon). Returns ``(gradient, eta_H)``."""
    gradient, eta, _ = _finite_horizon(mdp, theta, horizon, start)
    return gradient, eta


def _finite_horizon(mdp, theta, horizon, start):
    r""":func:`finite_horizon_gradient`'s gradient and objective, and the visits
    :math:`\sum_{t<H}d_t` its pass over the state distributions accumulates."""
    mdp = _softmax_mdp(mdp)
    theta = _theta(mdp, theta)
    H = integer(horizon, "horizon")
    pi = softmax_policy(theta)
    P_pi = mdp.policy_matrix(pi, validate=False)
    V = np.zeros(mdp.n_states)
    values = [(None, V)]
    for _ in range(H):
        Q = mdp.q_values(V, validate=False)
        V = (pi * Q).sum(axis=1)
        values.append((Q, V))
    d = start_distribution(mdp, start)
    gradient = np.zeros_like(theta)
    visits = np.zeros(mdp.n_states)
    for t in range(H):
        Q, V = values[H - t]
        gradient += mdp.gamma**t * d[:, None] * pi * (Q - V[:, None])
        visits += d
        d = P_pi.T @ d
    return gradient, float(start_distribution(mdp, start) @ values[H][1]), visits


def path_natural_gradient(mdp, theta, horizon, *, start=None):
    r"""The natural gradient of :math:`\eta_H` in the metric of ``horizon``-step paths:
    the minimum-norm solution of :math:`G_H w = \nabla\eta_H`, with the path Fisher matrix
    :math:`G_H = \sum_{t<H}\sum_s d_t(s)F_s` (:math:`d_t = \mu^\top P_\pi^t`, undiscounted:
    the score of a path is the plain sum of its steps' scores). Block by block, with
    :math:`c_s = \sum_{t<H}d_t(s)` and :math:`\sum_a\partial_{s,a}\eta_H = 0`,
    :math:`w_s = \nabla_s\eta_H/(c_s\pi_s) - \text{its mean}`; 0 where :math:`c_s = 0`. This is
    what episodic natural actor-critic estimates (:func:`episodic_natural_actor_critic`); it
    is not Kakade's :func:`natural_gradient`, whose metric weights the states by the
    discounted occupancy. Returns ``(w, gradient)``, both ``(S, A)``."""
    gradient, _, visits = _finite_horizon(mdp, theta, horizon, start)
    pi = softmax_policy(np.reshape(theta, gradient.shape))  # validated by _finite_horizon
    reached = visits > 0
    ratio = np.divide(
        gradient,
        visits[:, None] * pi,
        out=np.zeros_like(gradient),
        where=reached[:, None] & (pi > 0),
    )
    w = ratio - ratio.mean(axis=1, keepdims=True)
    return np.where(reached[:, None], w, 0.0), gradient


def path_scores(episodes):
    r"""Each episode's score :math:`\sum_t\nabla\log\pi(a_t\mid s_t)`, shape ``(n, d)``
    (``d = S A`` for :class:`Episodes`, ``m n`` for :class:`LQREpisodes`): the score of the
    whole path, the dynamics dropping out."""
    if isinstance(episodes, LQREpisodes):
        return _lqr_weighted_scores(episodes, np.ones(episodes.costs.shape[1]))
    theta = episodes.theta
    S, A = theta.shape
    n, H = episodes.actions.shape
    pi = softmax_policy(theta).ravel()
    return _score_sums(episodes.states[:, :H], episodes.actions, np.ones((n, H)), S, A, pi)


def discounted_returns(episodes):
    r"""Each episode's :math:`\sum_t\gamma^tr_t` (costs for :class:`LQREpisodes`)."""
    values = episodes.costs if isinstance(episodes, LQREpisodes) else episodes.rewards
    return (values * episodes.gamma ** np.arange(values.shape[1])).sum(axis=1)


def sample_fisher_matrix(episodes):
    r"""The sample path Fisher matrix :math:`\frac1n\sum_iX_iX_i^\top` of the episodes'
    :func:`path_scores`, shape ``(d, d)``: unbiased for :math:`G_H` (the path Fisher matrix
    of :func:`path_natural_gradient` and of :meth:`theory.lqr.LQR.finite_horizon`)."""
    from theory.divergence import sample_fisher

    return sample_fisher(path_scores(episodes))


def episodic_natural_actor_critic(episodes):
    r"""Episodic natural actor-critic (Peters & Schaal 2008): the least-squares regression of
    each episode's discounted return :math:`R_i` (:func:`discounted_returns`) on
    :math:`[X_i, 1]`, :math:`X_i` its :func:`path_scores`. Returns ``(w, baseline)``: ``w`` of
    the parameters' shape (the logits' ``(S, A)``, or the gain's), and the intercept. For a
    softmax the score sums have a null direction per state (a constant added to its logits),
    which the data cannot identify: ``w`` is the minimum-norm solution, orthogonal to them.

    In the population the coefficients are :math:`\operatorname{Cov}(X)^{+}
    \operatorname{Cov}(X, R)`: :math:`E[X] = 0`, so :math:`\operatorname{Cov}(X) = E[XX^\top]
    = G_H` (the cross terms of different steps vanish) and :math:`\operatorname{Cov}(X, R) =
    E[XR] = \nabla\eta_H` (REINFORCE) — the path natural gradient
    (:func:`path_natural_gradient`; :meth:`theory.lqr.LQR.finite_horizon` for an LQR, where
    the returns are costs); the estimate is consistent."""
    X = path_scores(episodes)
    R = discounted_returns(episodes)
    design = np.hstack([X, np.ones((X.shape[0], 1))])
    coefficients = np.linalg.lstsq(design, R, rcond=None)[0]
    if isinstance(episodes, LQREpisodes):
        return coefficients[:-1].reshape(episodes.K.shape), float(coefficients[-1])
    w = coefficients[:-1].reshape(episodes.theta.shape)
    # lstsq's minimum-norm solution is already orthogonal to the per-state constants; removing
    # each state's mean only clears the round-off along them
    return w - w.mean(axis=1, keepdims=True), float(coefficients[-1])


def finite_difference_gradient(mdp, theta, h, *, start=None):
    """Central differences :math:`(\\eta(\\theta + he_k) - \\eta(\\theta - he_k))/(2h)` for
    every logit, each :math:`\\eta` from an exact evaluation; shape ``(S, A)``."""
    mdp = _softmax_mdp(mdp)
    theta = _theta(mdp, theta)
    if not (np.isfinite(h) and h > 0):
        raise InvalidArgumentError(f"h must be a positive number, got {h!r}")
    # below a few thousand ulps of the logits, theta +- h rounds to (nearly) theta and the
    # differences are round-off or exactly 0
    resolution = 2**12 * float(np.spacing(max(1.0, float(np.abs(theta).max(initial=0.0)))))
    if h < resolution:
        raise InvalidArgumentError(
            f"h={h!r} is below the resolution of the logits (need h >= {resolution:.3g}, 4096 "
            "ulps of max(1, |theta|)): the differences would be round-off"
        )
    mu = start_distribution(mdp, start)

    def objective(logits):
        return float(mu @ mdp.evaluate(softmax_policy(logits), method="direct"))

    grad = np.zeros_like(theta)
    for index in np.ndindex(theta.shape):
        step = np.zeros_like(theta)
        step[index] = h
        grad[index] = (objective(theta + step) - objective(theta - step)) / (2 * h)
    return grad


@dataclass(frozen=True)
class Episodes:
    """Episodes of one policy, all of ``horizon`` steps: ``states`` ``(n, H + 1)``,
    ``actions`` and ``rewards`` ``(n, H)``, the policy's logits ``theta`` and ``gamma``."""

    states: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    theta: np.ndarray
    gamma: float


def sample_episodes(mdp, theta, rng, n_episodes, horizon, *, start=None):
    """``n_episodes`` episodes of ``horizon`` steps of the softmax policy, drawn together
    (one vector operation per step), rewards the expected rewards :math:`R(s, a)`."""
    mdp = _softmax_mdp(mdp)
    theta = _theta(mdp, theta)
    check_rng(rng)
    n = integer(n_episodes, "n_episodes")
    H = integer(horizon, "horizon")
    S, A = mdp.n_states, mdp.n_actions
    pi_cum = np.cumsum(softmax_policy(theta), axis=1)
    sampler = _TransitionSampler(mdp)
    mu = start_distribution(mdp, start)
    states = np.empty((n, H + 1), dtype=np.int64)
    actions = np.empty((n, H), dtype=np.int64)
    rewards = np.empty((n, H))
    states[:, 0] = np.minimum(np.searchsorted(np.cumsum(mu), rng.random(n), side="right"), S - 1)
    for t in range(H):
        s = states[:, t]
        a = (pi_cum[s] < rng.random(n)[:, None]).sum(axis=1)
        a = np.minimum(a, A - 1)
        actions[:, t] = a
        rewards[:, t] = mdp.R[s, a]
        states[:, t + 1] = sampler.successors(s * A + a, rng.random(n))
    return Episodes(states, actions, rewards, theta, float(mdp.gamma))


ESTIMATORS = ("reinforce", "gpomdp")


def likelihood_ratio_gradient(episodes, *, estimator="gpomdp", baseline=None):
    r"""Per-episode likelihood-ratio gradient estimates of :math:`\eta_H`, shape
    ``(n, S * A)`` (their mean estimates the gradient; module docstring). On
    :class:`LQREpisodes` the same estimators of the truncated discounted *cost*'s gradient
    :math:`\nabla_KJ_H`, shape ``(n, m * n)`` (the gain flattened row by row), with the score
    :math:`-\varepsilon_tx_t^\top/\sigma`.

    ``baseline``: ``None``, a number, or an array of ``S * A`` numbers (one per component),
    chosen independently of these episodes for the estimate to stay unbiased.

    The component :math:`(s, a)` of :math:`\sum_t\psi_t c_t` is :math:`\sum_{t: s_t = s}
    (1\{a_t = a\} - \pi(a\mid s))c_t`, accumulated per episode and pair (memory
    ``n * S * A``, not ``n * H * S * A``).
    """
    if estimator not in ESTIMATORS:
        raise InvalidArgumentError(f"estimator must be one of {ESTIMATORS}, got {estimator!r}")
    if isinstance(episodes, LQREpisodes):
        return _lqr_likelihood_ratio(episodes, estimator, baseline)
    theta = episodes.theta
    S, A = theta.shape
    pi = softmax_policy(theta).ravel()
    n, H = episodes.actions.shape
    discounts = episodes.gamma ** np.arange(H)
    b = (
        np.zeros(S * A)
        if baseline is None
        else np.broadcast_to(np.asarray(baseline, dtype=float), (S * A,))
    )
    states, actions = episodes.states[:, :H], episodes.actions
    discounted = episodes.rewards * discounts
    if estimator == "reinforce":
        weights = np.ones((n, H))
        total = discounted.sum(axis=1)
        scores = _score_sums(states, actions, weights, S, A, pi)
        return scores * (total[:, None] - b)
    to_go = np.cumsum(discounted[:, ::-1], axis=1)[:, ::-1]
    weighted = _score_sums(states, actions, to_go, S, A, pi)
    if baseline is None:
        return weighted
    return weighted - _score_sums(states, actions, np.broadcast_to(discounts, (n, H)), S, A, pi) * b


def optimal_baseline(episodes, weights=None):
    r"""The per-component baseline of REINFORCE that minimizes each component's variance
    among constant baselines (Peters & Schaal 2008): :math:`b_h = E[X_h^2R]/E[X_h^2]` with
    :math:`X = \sum_t\psi_t` and :math:`R = \sum_t\gamma^tr_t`, the expectations taken over the
    episodes (``weights``: their probabilities, uniform by default). A component whose score
    is always 0 gets 0. Estimate it from other episodes than the gradient's, or the estimate is
    biased by :math:`O(1/n)`."""
    theta = episodes.theta
    S, A = theta.shape
    n, H = episodes.actions.shape
    pi = softmax_policy(theta).ravel()
    X = _score_sums(episodes.states[:, :H], episodes.actions, np.ones((n, H)), S, A, pi)
    R = (episodes.rewards * episodes.gamma ** np.arange(H)).sum(axis=1)
    w = np.full(n, 1.0 / n) if weights is None else np.asarray(weights, dtype=float)
    second = w @ X**2
    first = (w * R) @ X**2
    return np.divide(first, second, out=np.zeros_like(second), where=second > 0)


def _score_sums(states, actions, weights, S, A, pi):
    r""":math:`\sum_t\psi_t w_t` per episode, shape ``(n, S A)``, for the softmax score
    :math:`\psi_t = e_{s_t a_t} - \sum_b\pi(b\mid s_t)e_{s_t b}`."""
    n = states.shape[0]
    rows = np.repeat(np.arange(n), states.shape[1])
    pair = np.zeros((n, S * A))
    np.add.at(pair, (rows, (states * A + actions).ravel()), weights.ravel())
    per_state = np.zeros((n, S))
    np.add.at(per_state, (rows, states.ravel()), weights.ravel())
    return pair - np.repeat(per_state, A, axis=1) * pi


@dataclass(frozen=True)
class LQREpisodes:
    """Episodes of a linear-Gaussian policy on an LQR, all of ``horizon`` steps: ``states``
    ``(n, H, n_states)`` (the state at each step), ``noises`` ``(n, H, n_controls)`` (the
    policy's :math:`\\varepsilon_t`, so :math:`u_t = -Kx_t + \\sigma\\varepsilon_t`),
    ``costs`` ``(n, H)``, the gain ``K``, ``sigma`` and ``gamma``."""

    states: np.ndarray
    noises: np.ndarray
    costs: np.ndarray
    K: np.ndarray
    sigma: float
    gamma: float


def sample_lqr_episodes(lqr, K, rng, n_episodes, horizon):
    """``n_episodes`` episodes of ``horizon`` steps of :math:`u = -Kx + \\sigma\\varepsilon`
    on ``lqr`` from :math:`x_0 \\sim N(0, \\Sigma_0)`, with process noise :math:`N(0, W)`,
    all advanced together (compiled: :mod:`solvers._compiled`)."""
    K = lqr.check_gain(K)
    check_rng(rng)
    n, H = integer(n_episodes, "n_episodes"), integer(horizon, "horizon")
    nx, m = lqr.n_states, lqr.n_controls
    start = _gaussian_factor(lqr.initial_covariance)
    process = _gaussian_factor(lqr.noise_covariance)
    noises = rng.standard_normal((n, H, m))
    x0 = rng.standard_normal((n, nx)) @ start.T
    states, costs = _compiled.lqr_episodes(
        rng,
        np.ascontiguousarray(x0),
        noises,
        *(np.ascontiguousarray(M, dtype=np.float64) for M in (K, lqr.A, lqr.B, lqr.Q, lqr.R)),
        np.ascontiguousarray(process),
        float(lqr.sigma),
    )
    return LQREpisodes(states, noises, costs, K, lqr.sigma, lqr.gamma)


def _gaussian_factor(covariance):
    """A matrix :math:`L` with :math:`LL^\\top` = ``covariance`` (positive semidefinite: from
    its eigendecomposition, negative round-off clipped)."""
    values, vectors = np.linalg.eigh(covariance)
    return vectors * np.sqrt(np.clip(values, 0.0, None))


def _lqr_weighted_scores(episodes, weights):
    r""":math:`\sum_tw_t\nabla_K\log\pi(u_t\mid x_t)` per episode, with the score
    :math:`-\varepsilon_tx_t^\top/\sigma` flattened row by row: shape ``(n, m n)``. ``weights``
    of shape ``(n, H)`` or ``(H,)``; one batched matrix product, no ``(n, H, m n)`` array."""
    weighted = episodes.noises * np.broadcast_to(weights, episodes.costs.shape)[..., None]
    sums = np.matmul(weighted.transpose(0, 2, 1), episodes.states)
    return sums.reshape(sums.shape[0], -1) / -episodes.sigma


def _lqr_likelihood_ratio(episodes, estimator, baseline):
    """:func:`likelihood_ratio_gradient` on :class:`LQREpisodes` (costs in place of rewards)."""
    n, H = episodes.costs.shape
    d = episodes.K.size
    discounts = episodes.gamma ** np.arange(H)
    b = np.zeros(d) if baseline is None else np.broadcast_to(np.asarray(baseline, float), (d,))
    discounted = episodes.costs * discounts
    if estimator == "reinforce":
        total = discounted.sum(axis=1)
        return _lqr_weighted_scores(episodes, np.ones(H)) * (total[:, None] - b)
    to_go = np.cumsum(discounted[:, ::-1], axis=1)[:, ::-1]
    return _lqr_weighted_scores(episodes, to_go) - _lqr_weighted_scores(episodes, discounts) * b
