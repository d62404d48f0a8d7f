"""The movement primitive (its linear response against direct integration, its return) and
the three policy searches (budgets of rollouts, records, reproducibility, bad input)."""

import numpy as np
import pytest

from solvers.policy_search import finite_difference_search, likelihood_ratio_search, power
from theory.errors import InvalidArgumentError
from theory.movement_primitive import MovementPrimitive


@pytest.fixture(scope="module")
def primitive():
    return MovementPrimitive()


def test_linear_response_is_the_integration(primitive):
    """The trajectory is affine in the weights (module docstring): the response matches a
    direct Euler integration to round-off, batched or not."""
    rng = np.random.default_rng(0)
    W = rng.normal(scale=100.0, size=(4, 10))
    batch = primitive.trajectories(W)
    for w, row in zip(W, batch, strict=True):
        np.testing.assert_allclose(row, primitive.integrate(w), rtol=0, atol=1e-11)
    assert batch.shape == (4, primitive.steps) == (4, 200)


def test_the_spring_alone_reaches_the_goal(primitive):
    """With zero weights the critically damped spring ends at the goal and never overshoots;
    the return is below 1 (the start is away from the goal) and in (0, 1]."""
    y = primitive.integrate(np.zeros(10))
    assert abs(y[-1] - 1.0) < 1e-3 and y.max() <= 1.0 + 1e-12
    R = primitive.returns(np.zeros(10))
    assert 0.85 < R < 0.9


def test_power_improves_and_is_reproducible(primitive):
    a = power(primitive, np.random.default_rng(3), rollouts=300)
    b = power(primitive, np.random.default_rng(3), rollouts=300)
    np.testing.assert_array_equal(a.returns, b.returns)
    assert len(a.rollout_returns) == 300 and len(a.returns) == 301
    assert a.returns[-1] > a.returns[0] + 0.03
    assert a.return_at(300) == a.returns[-1] and a.return_at(0) == a.returns[0]


def test_competitors_spend_exactly_their_rollouts(primitive):
    """Finite differences: 21 rollouts per iteration (20 perturbations and the reference), so
    1000 rollouts make 47 iterations and 987 rollouts; the likelihood ratio: 50 batches of 20."""
    fd = finite_difference_search(primitive, np.random.default_rng(0), rollouts=1000)
    assert fd.rollouts_used[-1] == 987 == len(fd.rollout_returns)
    assert fd.return_at(1000) == fd.returns[-1] and fd.return_at(20) == fd.returns[0]
    lr = likelihood_ratio_search(primitive, np.random.default_rng(0), rollouts=1000)
    assert lr.rollouts_used[-1] == 1000 == len(lr.rollout_returns)
    assert fd.returns[-1] > fd.returns[0] and lr.returns[-1] > lr.returns[0]


def test_bad_input_is_named(primitive):
    with pytest.raises(InvalidArgumentError, match=r"weights must have shape \(10,\)"):
        primitive.returns(np.zeros(3))
    with pytest.raises(InvalidArgumentError, match="weights must be finite"):
        primitive.integrate(np.full(10, np.nan))
    with pytest.raises(InvalidArgumentError, match="dt must be a positive number"):
        MovementPrimitive(dt=0.0)
    with pytest.raises(InvalidArgumentError, match="rollouts must be a positive integer"):
        power(primitive, np.random.default_rng(0), rollouts=0)
    with pytest.raises(InvalidArgumentError, match="variance_clip"):
        power(primitive, np.random.default_rng(0), variance_clip=(2.0, 1.0))
    with pytest.raises(InvalidArgumentError, match="step must be a positive number"):
        finite_difference_search(primitive, np.random.default_rng(0), step=-1.0)
