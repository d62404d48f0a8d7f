r"""Episodic policy search on a movement primitive: PoWER, finite differences, and the vanilla
likelihood-ratio gradient, at a given number of rollouts.

Each method searches the weights :math:`\theta` of a
:class:`theory.movement_primitive.MovementPrimitive` for a high return :math:`R(\theta)` using
``rollouts`` evaluations of exploratory weights (a *rollout* is one evaluation of
:math:`R`, the only access to the task a method has). All three record the return of their
current weights after every update, against the rollouts spent so far (that evaluation is
for the record and not counted: every method gets it).

PoWER (Kober & Peters 2011)
---------------------------
One rollout per iteration, with weights :math:`\theta_i = \theta_k + \varepsilon_i`,
:math:`\varepsilon_i \sim N(0, \operatorname{diag}\sigma_k^2)` (exploration in parameter space,
one basis function per weight: PoWER's state-dependent weighting matrix is the identity). The
update is the reward-weighted average of the ``n_best`` best rollouts so far (importance
sampling over past rollouts, the return in place of :math:`Q`):

.. math::

    \theta_{k+1} = \theta_k + \frac{\sum_{i\in\text{best}}(\theta_i - \theta_k)R_i}
    {\sum_{i\in\text{best}}R_i},

and the exploration variance is the same average of :math:`(\theta_i - \theta_{k+1})^2` over the
``n_variance`` best, clipped to ``variance_clip`` times the initial variance. The settings
default to those the documentation of Kober's sample code states (10 best for the mean, 100 for
the variance, clipped to [0.1, 10] times an initial 4000).

Finite differences
------------------
Per iteration ``perturbations`` rollouts at :math:`\theta_k + \Delta_j`, :math:`\Delta_j \sim
N(0, h^2I)`, and one at :math:`\theta_k`; the gradient is the least-squares solution of
:math:`\Delta g = R(\theta_k + \Delta) - R(\theta_k)` (Peters & Schaal 2008's finite-difference
estimator), and the step is :math:`\theta_{k+1} = \theta_k + \eta\,g/\lVert g\rVert`.

Vanilla likelihood ratio
------------------------
Per iteration ``batch`` rollouts at :math:`\theta_k + \varepsilon_j`, :math:`\varepsilon_j \sim
N(0, \sigma^2I)` (a Gaussian search distribution over the weights, Williams 1992's REINFORCE
with parameter-space exploration); the gradient of the expected return is estimated by
:math:`\frac{1}{n\sigma^2}\sum_j\varepsilon_j(R_j - \bar R)` (the batch mean as baseline), and the
step is :math:`\eta\,g/\lVert g\rVert`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from theory.errors import InvalidArgumentError
from theory.validation import check_rng, integer

__all__ = [
    "PolicySearch",
    "finite_difference_search",
    "likelihood_ratio_search",
    "power",
]


@dataclass(frozen=True)
class PolicySearch:
    """The path of one policy search.

    Attributes
    ----------
    weights : ndarray (n_basis,)
        The last weights.
    rollouts_used : ndarray of int
        Rollouts spent when each entry of ``returns`` was recorded (0 for the start).
    returns : ndarray
        :math:`R` of the current weights at those points, the start included.
    rollout_returns : ndarray
        The return of every exploratory rollout, in order.
    """

    weights: np.ndarray
    rollouts_used: np.ndarray
    returns: np.ndarray
    rollout_returns: np.ndarray

    def return_at(self, rollouts):
        """The return of the weights held after ``rollouts`` rollouts (the last update made
        within that many)."""
        index = np.searchsorted(self.rollouts_used, rollouts, side="right") - 1
        return float(self.returns[index])


def _positive(name, value):
    if not (np.isfinite(value) and value > 0):
        raise InvalidArgumentError(f"{name} must be a positive number, got {value!r}")
    return float(value)


def _start(primitive, start):
    if start is None:
        return np.zeros(primitive.n_basis)
    return primitive._weights(start, batch=False).copy()


def power(
    primitive,
    rng,
    *,
    rollouts=1000,
    initial_variance=4000.0,
    n_best=10,
    n_variance=100,
    variance_clip=(0.1, 10.0),
    start=None,
):
    """PoWER with parameter-space exploration (module docstring)."""
    rng = check_rng(rng)
    rollouts = integer(rollouts, "rollouts")
    n_best, n_variance = integer(n_best, "n_best"), integer(n_variance, "n_variance")
    variance0 = _positive("initial_variance", initial_variance)
    low, high = (float(v) for v in variance_clip)
    if not 0 < low <= high:
        raise InvalidArgumentError(f"variance_clip must be 0 < low <= high, got {variance_clip!r}")
    theta = _start(primitive, start)
    n = theta.size
    variance = np.full(n, variance0)
    tried = np.empty((rollouts, n))
    tried_returns = np.empty(rollouts)
    returns = [float(primitive.returns(theta))]
    for k in range(rollouts):
        tried[k] = theta + rng.standard_normal(n) * np.sqrt(variance)
        tried_returns[k] = primitive.returns(tried[k])
        order = np.argsort(-tried_returns[: k + 1], kind="stable")
        best = order[:n_best]
        weights = tried_returns[best]
        theta = theta + weights @ (tried[best] - theta) / weights.sum()
        best = order[:n_variance]
        weights = tried_returns[best]
        variance = weights @ (tried[best] - theta) ** 2 / weights.sum()
        variance = np.clip(variance, low * variance0, high * variance0)
        returns.append(float(primitive.returns(theta)))
    return PolicySearch(theta, np.arange(rollouts + 1), np.array(returns), tried_returns)


def _normalized_ascent(primitive, theta, rollouts, cost, step, estimate):
    """The loop both gradient searches share: while ``cost`` more rollouts fit in the budget,
    ``estimate(theta, current) -> (g, tried)`` (``current`` the return of ``theta``, already
    recorded) and a step of length ``step`` along ``g``, the return of the new weights
    recorded against the rollouts spent."""
    used, returns, tried = [0], [float(primitive.returns(theta))], []
    for _ in range(rollouts // cost):
        g, spent = estimate(theta, returns[-1])
        tried.extend(spent)
        norm = np.linalg.norm(g)
        if norm > 0:
            theta = theta + step * g / norm
        used.append(used[-1] + cost)
        returns.append(float(primitive.returns(theta)))
    return PolicySearch(theta, np.array(used), np.array(returns), np.array(tried))


def finite_difference_search(
    primitive, rng, *, rollouts=1000, step=30.0, perturbations=20, scale=10.0, start=None
):
    """Finite-difference gradient ascent with normalized steps (module docstring); an
    iteration costs ``perturbations + 1`` rollouts (the reference rollout at the current
    weights is counted, its return the one already recorded), and only whole iterations are
    run."""
    rng = check_rng(rng)
    rollouts = integer(rollouts, "rollouts")
    perturbations = integer(perturbations, "perturbations")
    step, scale = _positive("step", step), _positive("scale", scale)

    def estimate(theta, reference):
        delta = rng.standard_normal((perturbations, theta.size)) * scale
        perturbed = primitive.returns(theta + delta)
        g = np.linalg.lstsq(delta, perturbed - reference, rcond=None)[0]
        return g, [reference, *perturbed]

    theta = _start(primitive, start)
    return _normalized_ascent(primitive, theta, rollouts, perturbations + 1, step, estimate)


def likelihood_ratio_search(
    primitive, rng, *, rollouts=1000, step=30.0, batch=20, variance=4000.0, start=None
):
    """Vanilla likelihood-ratio ascent over a Gaussian search distribution with normalized
    steps (module docstring); an iteration costs ``batch`` rollouts."""
    rng = check_rng(rng)
    rollouts = integer(rollouts, "rollouts")
    batch = integer(batch, "batch", minimum=2)
    step, variance = _positive("step", step), _positive("variance", variance)

    def estimate(theta, _current):
        epsilon = rng.standard_normal((batch, theta.size)) * np.sqrt(variance)
        R = primitive.returns(theta + epsilon)
        return epsilon.T @ (R - R.mean()) / (batch * variance), R

    theta = _start(primitive, start)
    return _normalized_ascent(primitive, theta, rollouts, batch, step, estimate)
