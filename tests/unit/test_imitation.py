"""Inverse RL: Theorem 3's condition (theory.irl) and the IRL linear program (solvers.imitation)."""

import numpy as np
import pytest

from theory.errors import InvalidArgumentError
from theory.examples import ng_russell_grid, random_mdp
from theory.mdp import FiniteMDP


def _stay_or_switch(gamma=0.9):
    """Two states; action 0 stays, action 1 switches. Rewards are ignored by IRL."""
    P = np.zeros((2, 2, 2))
    P[0] = np.eye(2)
    P[1] = [[0, 1], [1, 0]]
    return FiniteMDP.from_dense(P, np.zeros((2, 2)), gamma)


def test_the_condition_brackets_the_suboptimality_both_ways():
    from solvers.dp import policy_iteration
    from theory.irl import optimality_condition

    rng = np.random.default_rng(4)
    mdp = random_mdp(rng, 7, 3, gamma=0.9)
    R = rng.normal(size=7)
    model = FiniteMDP(mdp.P, np.repeat(R[:, None], 3, axis=1), 0.9)
    best = policy_iteration(model)
    assert optimality_condition(mdp, best.policy, R).worst >= -1e-12
    for _ in range(5):
        policy = rng.integers(3, size=7)
        g = max(0.0, -optimality_condition(mdp, policy, R).worst)
        gap = float((best.V_policy - model.evaluate(policy)).max())
        assert 0.9 * g - 1e-10 <= gap <= 0.9 * g / 0.1 + 1e-10


def test_a_constant_or_a_scale_leaves_the_condition_unchanged_up_to_scale():
    from theory.irl import optimality_condition

    rng = np.random.default_rng(5)
    mdp = random_mdp(rng, 6, 2, gamma=0.8)
    R, policy = rng.normal(size=6), rng.integers(2, size=6)
    G = optimality_condition(mdp, policy, R).G
    np.testing.assert_allclose(optimality_condition(mdp, policy, R + 3.0).G, G, atol=1e-12)
    np.testing.assert_allclose(optimality_condition(mdp, policy, 2.5 * R).G, 2.5 * G, atol=1e-12)
    zero = optimality_condition(mdp, policy, np.zeros(6))
    assert np.nanmax(np.abs(zero.G)) == 0.0


def test_condition_names_bad_input():
    from theory.irl import optimality_condition

    mdp = _stay_or_switch()
    with pytest.raises(InvalidArgumentError, match="policy must be deterministic"):
        optimality_condition(mdp, np.full((2, 2), 0.5), [0.0, 1.0])
    with pytest.raises(InvalidArgumentError, match=r"R must be a state reward of shape \(2,\)"):
        optimality_condition(mdp, [0, 0], [0.0, 1.0, 2.0])


def test_irl_lp_on_two_states_by_hand():
    """Expert: switch in state 0, stay in state 1. G = R1 - R0 at both deviations, so the
    separation is 2 (R1 - R0): R = (-1, 1) with value 4 - 2 lambda below lambda* = 2, and R = 0
    above it."""
    from solvers.imitation import irl_lp, irl_penalty_threshold

    mdp, expert = _stay_or_switch(), [1, 0]
    for backend in ("highs", "clarabel"):
        free = irl_lp(mdp, expert, backend=backend)
        np.testing.assert_allclose(free.R, [-1.0, 1.0], atol=1e-7)
        assert free.objective == pytest.approx(4.0, abs=1e-7)
        np.testing.assert_allclose(free.margins, [2.0, 2.0], atol=1e-7)
        penalized = irl_lp(mdp, expert, penalty=1.5, backend=backend)
        assert penalized.objective == pytest.approx(4.0 - 2 * 1.5, abs=1e-7)
        assert np.abs(irl_lp(mdp, expert, penalty=3.0, backend=backend).R).max() <= 1e-7
    threshold, certificate = irl_penalty_threshold(mdp, expert)
    assert threshold == pytest.approx(2.0, abs=1e-9) and certificate.success


def test_irl_lp_names_bad_input():
    from solvers.imitation import irl_lp

    mdp = _stay_or_switch()
    with pytest.raises(InvalidArgumentError, match="expert_policy must be deterministic"):
        irl_lp(mdp, np.full((2, 2), 0.5))
    with pytest.raises(InvalidArgumentError, match="penalty must be non-negative, got -1"):
        irl_lp(mdp, [1, 0], penalty=-1)
    with pytest.raises(InvalidArgumentError, match="IRL needs gamma > 0"):
        irl_lp(_stay_or_switch(gamma=0.0), [1, 0])


def test_ng_russell_grid():
    mdp, R, goal = ng_russell_grid(5, noise=0.3, gamma=0.9)
    np.testing.assert_allclose(mdp.P.sum(axis=1), 1.0)
    assert goal == 4 and R[goal] == 1.0 and R.sum() == 1.0
    # a move happens w.p. 0.7 + 0.3 / 4; from the centre, "up" reaches the cell above
    assert mdp.P[[12 * 4 + 0]].toarray()[0, 7] == pytest.approx(0.775)
    deterministic, _, _ = ng_russell_grid(3, noise=0.0)
    assert deterministic.max_successors == 1
    with pytest.raises(InvalidArgumentError, match="noise must be a probability"):
        ng_russell_grid(3, noise=1.5)


def test_demonstrations_are_checked_with_named_errors():
    from solvers.imitation import behavioural_cloning, check_demonstrations
    from solvers.linear_td import Transitions

    mdp = _stay_or_switch()

    def demo(states, actions):
        s, a = np.array(states), np.array(actions)
        return Transitions(s, a, np.zeros(s.size), s)

    with pytest.raises(InvalidArgumentError, match="demonstrations is empty"):
        behavioural_cloning(mdp, [])
    with pytest.raises(
        InvalidArgumentError, match=r"demonstrations\[1\] step 2: state 5 is outside"
    ):
        check_demonstrations(mdp, [demo([0], [1]), demo([0, 1, 5], [0, 0, 0])])
    with pytest.raises(InvalidArgumentError, match=r"demonstrations\[0\] step 0: action 3"):
        check_demonstrations(mdp, [demo([0], [3])])
    with pytest.raises(
        InvalidArgumentError,
        match=r"expert_policy is inconsistent with the demonstrations: demonstrations\[0\] step 1 "
        r"takes action 1 in state 1, expert_policy\[1\] = 0",
    ):
        check_demonstrations(mdp, [demo([0, 1], [1, 1])], expert_policy=[1, 0])
    with pytest.raises(InvalidArgumentError, match="smoothing must be a finite number >= 0"):
        behavioural_cloning(mdp, [demo([0], [1])], smoothing=-1)


def test_behavioural_cloning_counts_smoothing_and_unvisited_states():
    from solvers.imitation import behavioural_cloning
    from solvers.linear_td import Transitions

    P = np.zeros((3, 3, 3))
    P[:, :, 0] = 1.0
    mdp = FiniteMDP.from_dense(P, np.zeros((3, 3)), 0.9)
    states, actions = np.array([0, 0, 0, 1]), np.array([2, 2, 0, 1])
    data = [Transitions(states, actions, np.zeros(4), states)]
    plain = behavioural_cloning(mdp, data)
    np.testing.assert_allclose(plain.policy[0], [1 / 3, 0, 2 / 3])
    np.testing.assert_allclose(plain.policy[2], [1 / 3] * 3)  # unvisited: uniform
    assert plain.visited.tolist() == [True, True, False]
    smooth = behavioural_cloning(mdp, data, smoothing=1.0)
    np.testing.assert_allclose(smooth.policy[0], [2 / 6, 1 / 6, 3 / 6])


def test_feature_expectations_exact_and_estimated():
    """Indicator features: mu is the discounted occupancy, which sums to 1 / (1 - gamma); the
    Monte-Carlo estimate from many trajectories agrees within a Hoeffding interval."""
    from solvers.imitation import estimated_feature_expectations, feature_expectations
    from solvers.linear_td import sample_trajectories

    rng = np.random.default_rng(3)
    mdp = random_mdp(rng, 5, 2, gamma=0.5)
    policy = np.array([0, 1, 0, 1, 0])
    mu, error = feature_expectations(mdp, policy, np.eye(5), start=2)
    assert mu.sum() == pytest.approx(2.0, rel=1e-12) and error < 1e-12
    runs = sample_trajectories(mdp, policy, 40, rng, runs=4000, start=2)
    estimate = estimated_feature_expectations(runs, np.eye(5), 0.5)
    # each entry is a mean of 4000 draws in [0, 2]; gamma^40 truncation is below 1e-12
    assert np.abs(estimate - mu).max() <= 2 * np.sqrt(np.log(2 * 5 / 1e-6) / (2 * 4000))


def test_projection_method_matches_an_expert_and_keeps_its_progress_bound():
    from solvers.dp import policy_iteration
    from solvers.imitation import feature_expectations, projection_method

    mdp, R, _ = ng_russell_grid(4, noise=0.3, gamma=0.8)
    expert = policy_iteration(mdp).policy
    Phi = np.eye(16)
    mu_E, _ = feature_expectations(mdp, expert, Phi, start=0)
    result = projection_method(mdp, Phi, mu_E, epsilon=1e-3, start=0)
    d2 = result.distances**2
    D2 = 16 / 0.2**2
    assert all(d2[i + 1] <= d2[i] - d2[i] ** 2 / D2 + 1e-12 for i in range(d2.size - 1))
    mixture = result.mus.T @ result.coefficients
    assert np.linalg.norm(mixture - mu_E) <= 1e-3 + 1e-12
    assert result.coefficients.sum() == pytest.approx(1.0)
    with pytest.raises(InvalidArgumentError, match="expert_mu must have the 16 entries"):
        projection_method(mdp, Phi, mu_E[:3], epsilon=0.1)


def test_irl_from_trajectories_on_the_grid_is_a_seeded_regression():
    """Not a theorem (the paper gives no guarantee): a seeded run on the 5 x 5 grid with cell
    indicators, whose measured outcome was 0.99 of the optimal value from cell 20 after ten
    LPs; every LP certified, every candidate optimal for its reward, alpha in the box."""
    from solvers.dp import policy_iteration
    from solvers.imitation import irl_from_trajectories
    from solvers.linear_td import sample_trajectories

    mdp, R, goal = ng_russell_grid()
    best = policy_iteration(mdp)
    rng = np.random.default_rng(0)
    demonstrations = sample_trajectories(mdp, best.policy, 60, rng, runs=200, start=20)
    result = irl_from_trajectories(
        mdp, np.eye(25), demonstrations, rng=rng, iterations=10, episodes=200, horizon=60, start=20
    )
    assert all(lp.success for lp in result.lp_results)
    assert np.abs(result.alphas).max() <= 1 + 1e-9
    final = mdp.evaluate(result.policies[-1])[20]
    assert final >= 0.98 * best.V_policy[20] > mdp.evaluate(result.policies[0])[20]
    for alpha, policy in zip(result.alphas, result.policies[1:], strict=True):
        reward = FiniteMDP(mdp.P, np.repeat((alpha)[:, None], 4, axis=1), mdp.gamma)
        np.testing.assert_allclose(
            reward.evaluate(policy), policy_iteration(reward).V_policy, atol=1e-9
        )


def test_the_threshold_is_zero_when_no_deviation_can_be_separated():
    """Both actions identical: every reward ties the expert with its deviations, f = 0, and the
    threshold is 0 up to the LP's certified accuracy, never negative (an interior point
    returned -5e-12 before the clip, which the penalty check then refused)."""
    from solvers.imitation import irl_lp, irl_penalty_threshold

    P = np.zeros((2, 3, 3))
    P[:, :, 0] = 1.0
    mdp = FiniteMDP.from_dense(P, np.zeros((3, 2)), 0.9)
    for backend in ("highs", "clarabel"):
        threshold, certificate = irl_penalty_threshold(mdp, [0, 1, 0], backend=backend)
        assert 0.0 <= threshold <= certificate.optimum_error_bound
        result = irl_lp(mdp, [0, 1, 0], penalty=threshold, backend=backend)
        assert abs(result.objective) <= result.lp.optimum_error_bound
