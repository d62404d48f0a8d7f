r"""Closed-form bounds of the lecture and their sources (Calafiore & Campi 2005; Campi & Garatti
2008).

Scenario programs: ``d`` decision variables, ``N`` sampled convex constraints, violation level
``eps`` and confidence ``delta``; :math:`V(x)` is the probability that a fresh constraint is
violated at ``x``.

* Calafiore & Campi (2005), Thm 1: :math:`E[V(\hat x_N)] \le d/(N+1)`; by Markov's inequality
  :math:`P(V > \varepsilon) \le d/((N+1)\varepsilon) \le \delta` once
  :math:`N \ge d/(\varepsilon\delta) - 1`.
* Campi & Garatti (2008): :math:`P(V > \varepsilon) \le \sum_{i<d}\binom{N}{i}\varepsilon^i
  (1-\varepsilon)^{N-i}`, the binomial tail :math:`P(\mathrm{Bin}(N, \varepsilon) \le d-1)`,
  with equality for fully-supported problems, where :math:`V \sim \mathrm{Beta}(d, N-d+1)`.
  It is evaluated as a regularized incomplete beta function (``scipy.special.bdtr``), which is
  accurate for ``N`` in the millions.
* Explicit sufficient sizes: :math:`N \ge \frac{2}{\varepsilon}(\ln\frac1\delta + d)` (Campi,
  Garatti & Prandini 2009) and :math:`N \ge \frac{e}{e-1}\frac1\varepsilon(d - 1 + \ln\frac1\delta)`
  (Alamo, Tempo et al. 2015); their sources could not be checked against the papers' text, so they
  are checked
  here only as sufficient conditions against the exact Campi-Garatti size (which they must not
  undercut).

Confidence intervals for Monte-Carlo frequencies are exact (Clopper-Pearson); those for a median
are distribution-free: for ``n`` independent draws of a continuous or discrete statistic with
median :math:`m`, :math:`P(X_{(k)} \le m \le X_{(n-k+1)}) \ge 1 - 2P(\mathrm{Bin}(n, 1/2) \le k-1)`
(the order statistics :math:`X_{(k)}`; the number of draws below the median is at most binomial).
Those for the mean of a bounded statistic are empirical Bernstein intervals (Maurer & Pontil 2009,
Thm 4): for ``n >= 2`` independent draws in an interval of length ``B``, with sample variance
:math:`V_n` (``ddof=1``), :math:`E X \le \bar X + \sqrt{2V_n\ln(2/\alpha)/n} +
7B\ln(2/\alpha)/(3(n-1))` with probability at least :math:`1-\alpha` (the theorem's statement
for :math:`[0, 1]`, rescaled by ``B``; the ``2`` inside the logarithm pays for estimating the
variance), and the same below.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import special, stats

from theory.errors import InvalidArgumentError
from theory.validation import integer

__all__ = [
    "alamo_sample_size",
    "calafiore_campi_sample_size",
    "calafiore_campi_tail",
    "campi_garatti_prandini_sample_size",
    "campi_garatti_sample_size",
    "campi_garatti_tail",
    "clopper_pearson",
    "discounted_return_range",
    "empirical_bernstein_radius",
    "median_confidence_interval",
    "median_lower_bound",
    "median_upper_bound",
    "order_statistic_draws",
]


def _check(d=None, eps=None, delta=None, N=None):
    if d is not None:
        integer(d, "d")
    if eps is not None and not (0 < eps < 1):
        raise InvalidArgumentError(f"eps must be in (0, 1), got {eps!r}")
    if delta is not None and not (0 < delta < 1):
        raise InvalidArgumentError(f"delta must be in (0, 1), got {delta!r}")
    if N is not None:
        integer(N, "N", minimum=0, phrase="a non-negative integer")


def calafiore_campi_sample_size(d, eps, delta):
    """Smallest integer ``N >= d/(eps*delta) - 1`` (Calafiore & Campi 2005)."""
    _check(d=d, eps=eps, delta=delta)
    return max(int(math.ceil(d / (eps * delta) - 1 - 1e-9)), d)


def calafiore_campi_tail(N, d, eps):
    """Markov's bound ``d / ((N + 1) eps)`` on ``P(V > eps)``, capped at 1."""
    _check(d=d, eps=eps, N=N)
    return min(1.0, d / ((N + 1) * eps))


def campi_garatti_tail(N, d, eps):
    """``sum_{i<d} C(N, i) eps^i (1 - eps)^(N - i)``: the exact tail bound (1 if ``N < d``)."""
    _check(d=d, eps=eps, N=N)
    if N < d:
        return 1.0
    return float(special.bdtr(d - 1, N, eps))


def campi_garatti_sample_size(d, eps, delta):
    """The smallest ``N >= d`` with ``campi_garatti_tail(N, d, eps) <= delta``.

    The tail decreases in ``N``; found by doubling then bisection (O(log N) tail evaluations).
    """
    _check(d=d, eps=eps, delta=delta)
    lo, hi = d, d
    while campi_garatti_tail(hi, d, eps) > delta:
        lo, hi = hi, 2 * hi
    while lo < hi:
        mid = (lo + hi) // 2
        if campi_garatti_tail(mid, d, eps) <= delta:
            hi = mid
        else:
            lo = mid + 1
    return hi


def campi_garatti_prandini_sample_size(d, eps, delta):
    """``ceil((2/eps)(ln(1/delta) + d))`` (Campi, Garatti & Prandini 2009)."""
    _check(d=d, eps=eps, delta=delta)
    return int(math.ceil(2 / eps * (math.log(1 / delta) + d)))


def alamo_sample_size(d, eps, delta):
    """``ceil(e/(e-1) (1/eps) (d - 1 + ln(1/delta)))`` (Alamo, Tempo et al. 2015)."""
    _check(d=d, eps=eps, delta=delta)
    return int(math.ceil(math.e / (math.e - 1) / eps * (d - 1 + math.log(1 / delta))))


def clopper_pearson(k, n, alpha):
    """Exact two-sided ``1 - alpha`` confidence interval ``(lower, upper)`` for a binomial
    proportion with ``k`` successes in ``n`` trials; each side has level ``alpha / 2``."""
    if not (0 <= k <= n) or n < 1:
        raise InvalidArgumentError(f"need 0 <= k <= n and n >= 1, got k={k!r}, n={n!r}")
    if not 0 < alpha < 1:
        raise InvalidArgumentError(f"alpha must be in (0, 1), got {alpha!r}")
    lower = 0.0 if k == 0 else float(stats.beta.ppf(alpha / 2, k, n - k + 1))
    upper = 1.0 if k == n else float(stats.beta.ppf(1 - alpha / 2, k + 1, n - k))
    return lower, upper


def discounted_return_range(step_rewards, gamma, final_rewards=()):
    r"""``(lo, hi)``: an almost-sure range of a discounted return :math:`\sum_{t<\tau}\gamma^t
    r_t + \gamma^{\tau-1}(\text{final})` of any length :math:`\tau \ge 1`.

    Every reward of a step that does not end the episode lies among ``step_rewards``
    (:math:`[a, b]`), the reward of the step that ends it among ``final_rewards``
    (:math:`[c, d]`; empty when the last step pays like any other). The partial sums of
    :math:`\gamma^t r_t` lie between :math:`\min(a, 0)/(1-\gamma)` and :math:`\max(b,
    0)/(1-\gamma)`: zero belongs to the range because the number of steps is not fixed, and
    with rewards of one sign a narrower range (such as :math:`[\min R, \max R]/(1-\gamma)`)
    is *not* almost sure (a return of one step of reward :math:`\min R > 0` lies below
    :math:`\min R/(1-\gamma)`). The final reward adds :math:`[\min(c, 0), \max(d, 0)]`."""
    step = np.asarray(step_rewards, dtype=np.float64).ravel()
    final = np.asarray(final_rewards, dtype=np.float64).ravel()
    if not 0 <= gamma < 1:
        raise InvalidArgumentError(f"gamma must be in [0, 1), got {gamma!r}")
    for name, values in (("step_rewards", step), ("final_rewards", final)):
        if not np.isfinite(values).all():
            raise InvalidArgumentError(f"{name} must be finite, got {values!r}")
    a = min(float(step.min()), 0.0) if step.size else 0.0
    b = max(float(step.max()), 0.0) if step.size else 0.0
    c = min(float(final.min()), 0.0) if final.size else 0.0
    d = max(float(final.max()), 0.0) if final.size else 0.0
    return a / (1 - gamma) + c, b / (1 - gamma) + d


def median_confidence_interval(x, alpha):
    """Distribution-free two-sided ``1 - alpha`` confidence interval for the median of the
    distribution that the independent draws ``x`` come from: ``(x_(k), x_(n-k+1))`` with the
    largest ``k`` such that ``2 P(Bin(n, 1/2) <= k - 1) <= alpha``; each side has level at most
    ``alpha / 2``. Raises if ``n`` is too small for that level (``n`` draws reach at best
    ``2^(1-n)``)."""
    x = np.sort(np.asarray(x, dtype=np.float64).ravel())
    n = x.size
    if not 0 < alpha < 1:
        raise InvalidArgumentError(f"alpha must be in (0, 1), got {alpha!r}")
    if n == 0 or not np.isfinite(x).all():
        raise InvalidArgumentError(f"x must be a non-empty array of finite values, got {x!r}")
    k = 0
    while k < (n + 1) // 2 and 2 * stats.binom.cdf(k, n, 0.5) <= alpha:
        k += 1
    if k == 0:
        raise InvalidArgumentError(
            f"{n} draws cannot give a {1 - alpha:g} confidence interval for a median "
            f"(the best level is {1 - 2.0 ** (1 - n):g}); draw more or raise alpha={alpha!r}"
        )
    return float(x[k - 1]), float(x[n - k])


def order_statistic_draws(alpha):
    r"""The fewest independent draws for which a one-sided distribution-free bound of a median
    exists at level ``alpha`` (:func:`median_lower_bound`): the extreme order statistic has
    level :math:`2^{-n}`, so :math:`n = \lceil\log_2(1/\alpha)\rceil`. A sampled claim
    takes at least this many draws for the level its trial decides at, whatever ``--trials``."""
    if not 0 < alpha < 1:
        raise InvalidArgumentError(f"alpha must be in (0, 1), got {alpha!r}")
    n = max(1, math.ceil(math.log2(1 / alpha)))
    while 0.5**n > alpha:  # the logarithm's rounding
        n += 1
    return n


def median_lower_bound(x, alpha):
    """One-sided distribution-free ``1 - alpha`` lower confidence bound for the median of the
    distribution the independent draws ``x`` come from: the median lies below it with
    probability at most ``alpha`` (the lower end of :func:`median_confidence_interval` at
    ``2 alpha``)."""
    if not 0 < alpha < 0.5:
        raise InvalidArgumentError(f"alpha must be in (0, 1/2), got {alpha!r}")
    return median_confidence_interval(x, 2 * alpha)[0]


def median_upper_bound(x, alpha):
    """One-sided distribution-free ``1 - alpha`` upper confidence bound for the median (the
    median lies above it with probability at most ``alpha``)."""
    if not 0 < alpha < 0.5:
        raise InvalidArgumentError(f"alpha must be in (0, 1/2), got {alpha!r}")
    return median_confidence_interval(x, 2 * alpha)[1]


def empirical_bernstein_radius(x, value_range, alpha):
    """The one-sided empirical Bernstein radius at level ``alpha`` (module docstring): the mean
    of the distribution of the independent draws ``x``, each in an interval of length
    ``value_range``, exceeds ``mean(x) + radius`` with probability at most ``alpha`` (and is
    below ``mean(x) - radius`` with probability at most ``alpha``: a two-sided interval of level
    ``2 alpha``)."""
    x = np.asarray(x, dtype=np.float64).ravel()
    n = x.size
    if n < 2 or not np.isfinite(x).all():
        raise InvalidArgumentError(f"x must hold at least 2 finite draws, got {n} values")
    if not 0 < alpha < 1:
        raise InvalidArgumentError(f"alpha must be in (0, 1), got {alpha!r}")
    if not (math.isfinite(value_range) and value_range >= 0):
        raise InvalidArgumentError(f"value_range must be finite and >= 0, got {value_range!r}")
    log_term = math.log(2 / alpha)
    return math.sqrt(2 * x.var(ddof=1) * log_term / n) + 7 * value_range * log_term / (3 * (n - 1))
