r"""Exact references of the claims, held to the accuracy their solvers promise.

A claim that compares a quantity with a reference solve (policy iteration for :math:`V^*`, a
certified policy evaluation) adds the reference's proven error bound to its tolerance. Left
alone, that makes the claim blind to a wrong reference: a policy evaluation that is off by
:math:`O(\lVert V\rVert)` reports, honestly, a bound of the same size, and every comparison
passes. So each reference bound is also held to the accuracy the exact solvers deliver on the
claims' models, as a separate part of the margin:

.. math::

    m_{ref} = 1 - \frac{b}{a \cdot \max(1, R_{max})/(1-\gamma)}, \qquad a = 10^{-9}.

Measured on 1500 random models of the thorough budget (up to 100 states, 5 actions,
:math:`\gamma \le 0.99`): policy iteration's ``value_error_bound`` and ``evaluate``'s
``error_bound`` stay below :math:`2 \cdot 10^{-12}` of the value scale (a direct sparse LU solve,
backward stable, with :math:`\lVert(I - \gamma P_\pi)^{-1}\rVert_\infty \le 1/(1-\gamma)`), so
:math:`a` leaves a factor of 500 for round-off while any bug of practical size fails.
"""

from __future__ import annotations

import math

__all__ = [
    "EXACT_REFERENCE_STATES",
    "LP_ACCURACY",
    "lp_slack",
    "REFERENCE_ACCURACY",
    "margin_parts",
    "convergence_toward_zero",
    "runs_for_level",
    "optimal_solution",
    "promise_margin",
    "value_scale",
    "within",
]

REFERENCE_ACCURACY = 1e-9
# What an LP backend promises on the claims' programs, relative to the value scale:
# interior-point gaps of 1e-8 relative (Clarabel's default tol_gap_rel, HiGHS's
# ipm_optimality_tolerance), with two orders of magnitude for the conditioning of E - gamma P.
LP_ACCURACY = 1e-6
# Policy iteration (exact evaluations) up to this size; modified PI above, whose certified
# bound is then at most a hundredth of the promise (policy iteration took 49 s on the 1e5-state
# queue, modified PI 4.6 s).
EXACT_REFERENCE_STATES = 2000


def value_scale(mdp):
    """:math:`\\max(1, R_{max})/(1-\\gamma)`: the size of the values of ``mdp``."""
    return max(1.0, mdp.reward_bound) / (1 - mdp.gamma)


def promise_margin(bound, mdp, accuracy=REFERENCE_ACCURACY):
    """``1 - bound / (accuracy * value_scale(mdp))``: negative when a certified bound shows
    that a reference (or a solver under test) missed the accuracy it promises."""
    return 1.0 - float(bound) / (accuracy * value_scale(mdp))


def margin_parts(**parts):
    """The margin of a check made of several parts, and the parts as floats.

    Each part is ``>= 0`` iff that part held; a NaN part counts as failed. Use as
    ``margin, parts = margin_parts(statement=..., reference_promise=...)`` and store ``parts``
    among the outcome's quantities, so that a report shows which part decided.
    """
    parts = {name: float(value) for name, value in parts.items()}
    # an undefined part (0/0, inf - inf) is a part that could not be shown to hold
    margin = min(-math.inf if math.isnan(v) else v for v in parts.values())
    return margin, parts


def within(error, tolerance):
    """``1 - error / tolerance``: ``>= 0`` iff ``error <= tolerance``; an exact agreement with a
    zero tolerance (``0 / 0``) holds, any error beyond a zero tolerance does not."""
    error, tolerance = float(error), float(tolerance)
    if tolerance > 0:
        return 1.0 - error / tolerance
    return 1.0 if error <= 0 else -math.inf


def optimal_solution(mdp):
    """The reference ``V*`` of a claim, certified: policy iteration up to
    ``EXACT_REFERENCE_STATES`` states, modified policy iteration to a hundredth of the promised
    accuracy above. Either way the result's ``value_error_bound`` is what a claim adds to its
    tolerance and holds to :func:`promise_margin`."""
    from solvers.dp import modified_policy_iteration, policy_iteration

    if mdp.n_states <= EXACT_REFERENCE_STATES:
        return policy_iteration(mdp)
    return modified_policy_iteration(mdp, tol=1e-2 * REFERENCE_ACCURACY * value_scale(mdp))


def lp_slack(lp_result):
    """How far an LP's reported optimum may be from the true one: its certificate's
    ``optimum_error_bound`` (the duality gap, the dual norm times the primal residual, the
    dual residual times the primal norm, and the round-off of computing them: see
    :mod:`solvers.lp`). Without the round-off and dual-residual terms, an exactly
    representable V* (ALP optimum 0) came out 1.5e-11 off with a slack of 1.3e-11."""
    return lp_result.optimum_error_bound


def runs_for_level(runs, alpha):
    """``max(runs, order_statistic_draws(alpha))``: the independent runs a sampled claim draws
    so that its order-statistic bound at the trial's level ``alpha`` exists whatever the number
    of trials (``docs/statistics.md``)."""
    from theory.bounds import order_statistic_draws

    return max(int(runs), order_statistic_draws(alpha))


def convergence_toward_zero(first, last, alpha, asymptotic_ratio, *, paired=True):
    r"""Decide, by refutation, that a learner's error falls *toward zero* between two amounts
    of experience.

    ``first``, ``last``: each independent run's error at the earlier and the later checkpoint.
    A learner that converges to the right point has, once its transient has decayed, a ratio
    ``last / first`` near ``asymptotic_ratio`` :math:`\rho` (from the rate at which its
    fluctuations shrink, derived by the caller); one that converges elsewhere stalls at its bias
    and its ratio goes to 1. The statement decided is that the median ratio is at most
    :math:`\tau = \sqrt\rho`, the geometric midpoint between the two. Following the claims'
    one rule (``docs/statistics.md``), the data *refute* it at level ``alpha`` when a
    distribution-free confidence bound (order statistics,
    :func:`theory.bounds.median_lower_bound`) shows the median ratio above :math:`\tau`:

    * ``paired=True`` (the same run at both checkpoints): the lower end :math:`\ell` of a
      one-sided ``1 - alpha`` bound for the median run's ratio;
    * ``paired=False`` (independent estimates at the two sizes): the ratio of the medians of
      the two errors, :math:`\ell` = the lower ``1 - alpha/2`` bound of the later median over
      the upper ``1 - alpha/2`` bound of the earlier one (a ratio of two independent errors is
      heavy-tailed, a ratio of medians is not).

    A learner that meets the statement fails with probability at most ``alpha``; one that stalls
    (ratio near 1) is refuted once the runs are enough for the bound to pass :math:`\tau`,
    which the teeth tests show. Too few runs for the level is an error
    (:func:`theory.bounds.order_statistic_draws` says how many a sampler must draw).

    Returns ``(margin, quantities)``: margin :math:`1 - \ell/\tau`, and the median ratio (or
    the ratio of the medians), :math:`\ell` and :math:`\tau`.
    """
    import numpy as np

    from theory.bounds import median_lower_bound, median_upper_bound

    first = np.asarray(first, dtype=float)
    last = np.asarray(last, dtype=float)
    if paired:
        bound = median_lower_bound(last / first, alpha)
        ratio = float(np.median(last / first))
    else:
        upper_first = median_upper_bound(first, alpha / 2)
        lower_last = median_lower_bound(last, alpha / 2)
        if upper_first > 0:
            bound = lower_last / upper_first
        else:  # exact at the first checkpoint already: refuted only if the later is not
            bound = 0.0 if lower_last <= 0 else math.inf
        ratio = float(np.median(last) / np.median(first))
    threshold = math.sqrt(asymptotic_ratio)
    return 1.0 - bound / threshold, {
        "median_ratio": ratio,
        "ratio_lower_bound": bound,
        "threshold": threshold,
    }
