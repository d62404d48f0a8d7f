"""The claims' one statistical rule (docs/statistics.md): one-sided order-statistic bounds, the
draws a level needs, refutation-only decisions, strata, and every statistical claim saying
what it refutes."""

import math

import numpy as np
import pytest

from checks.claim import Claim, Outcome, budgets
from checks.references import convergence_toward_zero, runs_for_level
from checks.registry import all_claims
from theory.bounds import (
    median_lower_bound,
    median_upper_bound,
    order_statistic_draws,
)
from theory.errors import InvalidArgumentError


@pytest.mark.parametrize("alpha", [0.25, 1e-3, 1e-3 / 50, 2.6e-5, 1e-9])
def test_order_statistic_draws_is_the_fewest_that_give_a_bound(alpha):
    n = order_statistic_draws(alpha)
    x = np.arange(float(n))
    assert median_lower_bound(x, alpha) == 0.0  # the extreme order statistic
    assert median_upper_bound(x, alpha) == n - 1
    with pytest.raises(InvalidArgumentError, match="cannot give"):
        median_lower_bound(x[:-1], alpha)
    assert 0.5**n <= alpha < 0.5 ** (n - 1)


def test_one_sided_bounds_cover_the_median_at_their_level():
    """Exact coverage by enumeration: the lower bound is the k-th order statistic with
    P(Bin(n, 1/2) <= k - 1) <= alpha, so over many samples it exceeds the median at most at
    rate alpha (checked at alpha = 0.05 with 4000 samples of 21 standard normals: a
    Clopper-Pearson interval of the rate must reach below 0.05)."""
    from theory.bounds import clopper_pearson

    rng = np.random.default_rng(0)
    samples = rng.normal(size=(4000, 21))
    above = sum(median_lower_bound(x, 0.05) > 0 for x in samples)
    below = sum(median_upper_bound(x, 0.05) < 0 for x in samples)
    for count in (above, below):
        assert clopper_pearson(count, 4000, 1e-3)[0] <= 0.05


def test_runs_for_level_never_lowers_the_runs():
    assert runs_for_level(20, 1e-3) == 20
    assert runs_for_level(4, 1e-3) == 10
    assert runs_for_level(16, 1e-3 / 50 / 4) == order_statistic_draws(5e-6)


def test_convergence_is_refuted_only_by_the_lower_bound():
    """Ratios spread around a median below the threshold hold even when the spread puts the
    upper bound above it (the confirming rule failed those); a stalled learner (ratios near 1)
    is refuted; exactly at the order statistic the margin changes sign."""
    rng = np.random.default_rng(1)
    first = np.ones(20)
    spread = np.exp(rng.normal(np.log(0.2), 1.0, size=20))
    margin, decision = convergence_toward_zero(first, spread, 1e-3, 0.09)
    assert margin >= 0 and decision["ratio_lower_bound"] <= decision["threshold"]
    # the confirming rule (the upper bound below the threshold) would have failed it
    assert median_upper_bound(spread, 1e-3) > decision["threshold"]
    stalled = np.full(20, 0.9) + 0.01 * rng.random(20)
    margin, _ = convergence_toward_zero(first, stalled, 1e-3, 0.25)
    assert margin < 0
    # unpaired: the lower bound of the later median over the upper bound of the earlier one
    margin, decision = convergence_toward_zero(first, stalled, 1e-3, 0.25, paired=False)
    assert margin < 0 and decision["ratio_lower_bound"] > 0.5


def _claim(**kwargs):
    base = dict(
        id="a-claim",
        title="t",
        statement="s",
        source="x",
        hypotheses="h",
        expect="holds",
        sample=lambda rng, **size: size,
        evaluate=lambda instance: Outcome(1.0),
        trials=budgets(3, 3, 3),
    )
    base.update(kwargs)
    return Claim(**base)


def test_strata_are_drawn_by_trial_index():
    claim = _claim(strata=({"family": "a"}, {"family": "b"}, {"family": "c"}))
    assert [claim.size("quick", trial=t)["family"] for t in range(6)] == list("abcabc")
    assert "family" not in claim.size("quick")
    with pytest.raises(InvalidArgumentError, match="cannot reach its 4 strata"):
        _claim(strata=tuple({"k": i} for i in range(4)))


def test_a_statistical_claim_must_say_what_it_refutes():
    with pytest.raises(InvalidArgumentError, match="refutes"):
        _claim(level=1e-3)
    claim = _claim(level=1e-3, refutes="the data show it")
    assert "a trial fails when the data show it" in claim.level_text()
    assert math.isclose(claim.size("quick", 50)["alpha"], 2e-5)


def test_every_statistical_claim_states_its_refutation_and_draws_enough():
    """Each statistical claim's sampler, at the trial level of 1000 trials, draws at least the
    runs its bounds need (the samplers take their runs from runs_for_level): sampling alone
    must not raise."""
    statistical = [c for c in all_claims() if c.level is not None]
    assert len(statistical) >= 15
    for claim in statistical:
        assert claim.refutes, claim.id
        rng = np.random.default_rng(0)
        claim.sample(rng, **claim.size("quick", 1000, 0))


# ---------------------------------------------------------------- theory.bounds, independently
def _binomial_cdf(k, n, p):
    """P(Bin(n, p) <= k) by exact summation of math.comb terms (an independent computation)."""
    from fractions import Fraction

    p = Fraction(p)
    return float(sum(math.comb(n, i) * p**i * (1 - p) ** (n - i) for i in range(k + 1)))


@pytest.mark.parametrize(
    ("N", "d", "eps"), [(50, 2, 0.05), (130, 2, 0.05), (40, 1, 0.05), (90, 5, 0.1)]
)
def test_campi_garatti_tail_is_the_binomial_sum(N, d, eps):
    from theory.bounds import campi_garatti_tail

    assert campi_garatti_tail(N, d, eps) == pytest.approx(_binomial_cdf(d - 1, N, eps), rel=1e-10)


@pytest.mark.parametrize(("d", "eps", "delta"), [(1, 0.05, 0.01), (3, 0.1, 0.05), (7, 0.2, 0.1)])
def test_sample_sizes_are_the_smallest_that_meet_their_bounds(d, eps, delta):
    """Calafiore-Campi by Markov's inequality, d / ((N + 1) eps) <= delta, and Campi-Garatti's
    exact tail, each the smallest N found by a search over N with the exact binomial sum."""
    from theory.bounds import calafiore_campi_sample_size, campi_garatti_sample_size

    cc = calafiore_campi_sample_size(d, eps, delta)
    assert d / ((cc + 1) * eps) <= delta * (1 + 1e-12) and d / (cc * eps) > delta
    cg = campi_garatti_sample_size(d, eps, delta)
    smallest = next(N for N in range(d, 10_000) if _binomial_cdf(d - 1, N, eps) <= delta)
    assert cg == smallest


@pytest.mark.parametrize(("k", "n", "alpha"), [(0, 20, 0.05), (3, 20, 0.05), (7, 30, 1e-3)])
def test_clopper_pearson_ends_solve_their_defining_equations(k, n, alpha):
    """The upper end u solves P(Bin(n, u) <= k) = alpha / 2 and the lower end l solves
    P(Bin(n, l) >= k) = alpha / 2 (exact sums, not the beta quantiles the function uses)."""
    from theory.bounds import clopper_pearson

    lower, upper = clopper_pearson(k, n, alpha)
    assert _binomial_cdf(k, n, upper) == pytest.approx(alpha / 2, rel=1e-6)
    if k > 0:
        assert 1 - _binomial_cdf(k - 1, n, lower) == pytest.approx(alpha / 2, rel=1e-6)
    else:
        assert lower == 0.0


@pytest.mark.parametrize(("n", "alpha"), [(20, 1e-3), (16, 1e-3 / 4), (60, 1e-4), (9, 0.1)])
def test_median_interval_rank_from_the_exact_binomial_sum(n, alpha):
    """The interval's rank k is the largest with 2 P(Bin(n, 1/2) <= k - 1) <= alpha."""
    from theory.bounds import median_confidence_interval

    x = np.arange(1.0, n + 1)
    lo, hi = median_confidence_interval(x, alpha)
    k = max(j for j in range(1, (n + 1) // 2 + 1) if 2 * _binomial_cdf(j - 1, n, 0.5) <= alpha)
    assert (lo, hi) == (float(k), float(n - k + 1))


def test_return_range_contains_every_return_by_enumeration():
    """Every discounted return of 1 to 6 steps with step rewards from a set and a final
    reward from another lies in discounted_return_range (enumerated exhaustively)."""
    import itertools

    from theory.bounds import discounted_return_range

    gamma = 0.8
    for steps, finals in (([1.0, 2.0], []), ([-1.0, 0.5], [3.0]), ([0.2], [-4.0, 1.0])):
        lo, hi = discounted_return_range(steps, gamma, finals)
        for length in range(1, 7):
            for rewards in itertools.product(steps, repeat=length - (1 if finals else 0)):
                for final in finals or [None]:
                    path = list(rewards) + ([] if final is None else [final])
                    value = sum(r * gamma**t for t, r in enumerate(path))
                    assert lo - 1e-12 <= value <= hi + 1e-12
