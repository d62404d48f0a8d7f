"""Options: validation, exact multi-time models, the four-rooms domain, SMDP and intra-option
value iteration, and the option learners."""

import numpy as np
import pytest

from solvers.dp import policy_iteration
from solvers.options import (
    SMDPStatus,
    intra_option_q_learning,
    intra_option_value_iteration,
    option_policy_value,
    option_values,
    smdp_q_learning,
    smdp_value_iteration,
)
from theory.errors import InvalidArgumentError, InvalidModelError
from theory.examples import random_mdp
from theory.mdp import FiniteMDP
from theory.options import Option, four_rooms, hallway_options, option_model, primitive_options


def test_four_rooms_has_104_cells_and_eight_hallway_options():
    domain = four_rooms()
    assert domain.mdp.n_states == 104 and len(domain.hallways) == 4
    assert sum(len(r) for r in domain.rooms.values()) == 100
    options = hallway_options(domain)
    assert len(options) == 8
    for option in options:
        model = option_model(domain.mdp, option)
        mass = np.asarray(model.transition.sum(axis=1)).ravel()
        assert mass.max() <= domain.mdp.gamma + 1e-12
        # a hallway option stops only at hallways or the goal
        stops = np.unique(model.transition.indices)
        assert set(stops) <= set(domain.hallways.values()) | {domain.goal} | set(
            np.flatnonzero(option.termination > 0)
        )


def test_primitive_options_are_one_step_models():
    mdp = random_mdp(np.random.default_rng(0), 6, 2, gamma=0.8)
    for a, option in enumerate(primitive_options(mdp)):
        model = option_model(mdp, option)
        np.testing.assert_allclose(model.reward, mdp.R[:, a], atol=1e-15)
        np.testing.assert_allclose(
            model.transition.toarray(), 0.8 * mdp.P[np.arange(6) * 2 + a].toarray(), atol=1e-15
        )


def test_option_model_equals_a_monte_carlo_estimate_roughly():
    mdp = random_mdp(np.random.default_rng(1), 5, 2, gamma=0.9)
    rng = np.random.default_rng(2)
    option = Option(
        initiation=np.ones(5, dtype=bool),
        policy=np.array([0, 1, 0, 1, 0]),
        termination=np.array([0.2, 0.5, 0.9, 0.3, 1.0]),
    )
    model = option_model(mdp, option)
    P = mdp.P.toarray()
    returns = []
    for _ in range(4000):
        s, total, discount = 0, 0.0, 1.0
        while True:
            a = option.policy[s]
            total += discount * mdp.R[s, a]
            s = rng.choice(5, p=P[s * 2 + a])
            discount *= 0.9
            if rng.random() < option.termination[s]:
                break
        returns.append(total)
    # rewards in [0, 1): the discounted return lies in [0, 10); a 6-sigma band
    assert abs(np.mean(returns) - model.reward[0]) < 6 * np.std(returns) / np.sqrt(4000)


def test_bad_options_are_named_errors():
    mdp = random_mdp(np.random.default_rng(3), 4, 2, gamma=0.9)
    with pytest.raises(InvalidModelError, match=r"termination must be \(4,\) probabilities"):
        option_model(mdp, Option(np.ones(4, bool), np.zeros(4, int), np.full(4, 1.5), "b"))
    stay = np.zeros((1, 2, 2))
    stay[0] = np.eye(2)
    from theory.mdp import FiniteMDP

    absorbing = FiniteMDP.from_dense(stay, np.zeros((2, 1)), 0.9)
    never = Option(np.array([True, False]), np.zeros(2, int), np.array([0.0, 1.0]), "never")
    with pytest.raises(InvalidModelError, match=r"option 'never' can never stop when started"):
        option_model(absorbing, never)


def test_smdp_value_iteration_with_primitives_is_value_iteration():
    mdp = random_mdp(np.random.default_rng(4), 20, 3, gamma=0.9)
    result = smdp_value_iteration(mdp, primitive_options(mdp), tol=1e-10)
    assert result.status is SMDPStatus.CONVERGED and result.success
    exact = policy_iteration(mdp)
    assert np.abs(result.V - exact.V).max() <= result.value_error_bound + exact.error_bound
    value = option_policy_value(mdp, primitive_options(mdp), result.option)
    np.testing.assert_allclose(value, exact.V, atol=1e-9)


def _random_options(rng, mdp, n, deterministic=False):
    S, A = mdp.n_states, mdp.n_actions
    options = []
    for i in range(n):
        if deterministic:
            policy = rng.integers(A, size=S)
        else:
            policy = rng.random((S, A)) + 0.05
            policy /= policy.sum(axis=1, keepdims=True)
        init = rng.random(S) < 0.6
        init[i % S] = True
        options.append(Option(init, policy, rng.uniform(0.1, 1.0, S), f"random {i}"))
    return options


@pytest.mark.parametrize("seed", range(5))
def test_intra_option_fixed_point_equals_the_smdp_option_values(seed):
    """Two routes to the option values: the intra-option operator (no option models) and the
    SMDP fixed point over the exact models."""
    rng = np.random.default_rng(seed)
    mdp = random_mdp(rng, 12, 3, gamma=0.9)
    options = primitive_options(mdp) + _random_options(rng, mdp, 4)
    intra = intra_option_value_iteration(mdp, options)
    smdp = smdp_value_iteration(mdp, options)
    exact = option_values(mdp, options, smdp.V)
    startable = ~np.isnan(exact)
    gap = np.abs(intra.Q[startable] - exact[startable]).max()
    assert gap <= intra.value_error_bound + smdp.value_error_bound + 1e-12
    assert np.abs(intra.V - smdp.V).max() <= intra.value_error_bound + smdp.value_error_bound


def _deterministic_corridor():
    """States 0 - 1 - 2 - 3 (goal, absorbing); action 0 moves right, 1 stays; reward 1 on
    entering the goal."""
    P = np.zeros((2, 4, 4))
    for s in range(3):
        P[0, s, s + 1] = 1.0
        P[1, s, s] = 1.0
    P[:, 3, 3] = 1.0
    R = P[:, :, 3].T.copy()
    R[3] = 0.0
    return FiniteMDP.from_dense(P, R, 0.9)


def _go_to_goal(mdp):
    return Option(
        initiation=np.array([True, True, True, False]),
        policy=np.zeros(4, dtype=np.int64),
        termination=np.array([0.0, 0.0, 0.0, 1.0]),
        name="to goal",
    )


def test_smdp_q_learning_with_unit_steps_on_a_deterministic_task_is_exact():
    """Deterministic transitions and alpha = 1: every update writes its target, so after
    enough random episodes Q is the SMDP fixed point, to round-off."""
    mdp = _deterministic_corridor()
    options = primitive_options(mdp) + [_go_to_goal(mdp)]
    trace = smdp_q_learning(
        mdp,
        options,
        episodes=200,
        rng=np.random.default_rng(0),
        alpha=1.0,
        epsilon=1.0,
        start=[1 / 3, 1 / 3, 1 / 3, 0.0],
        terminal=[3],
    )
    exact = option_values(mdp, options, smdp_value_iteration(mdp, options).V)
    startable = ~np.isnan(exact)
    np.testing.assert_allclose(trace.Q[startable], exact[startable], atol=1e-12)
    assert exact[0, 2] == pytest.approx(0.9**2)  # the option: three steps, reward at the last
    assert trace.status.name == "COMPLETED" and (trace.steps > 0).all()


def test_intra_option_learning_from_random_actions_on_a_deterministic_task_is_exact():
    mdp = _deterministic_corridor()
    options = primitive_options(mdp) + [_go_to_goal(mdp)]
    trace = intra_option_q_learning(
        mdp,
        options,
        episodes=200,
        rng=np.random.default_rng(1),
        behaviour="random-actions",
        alpha=1.0,
        terminal=[3],
    )
    intra = intra_option_value_iteration(mdp, options)
    running = np.ones((4, 3), dtype=bool)
    running[3] = False
    np.testing.assert_allclose(trace.Q[running], intra.Q[running], atol=1e-12)
    assert (trace.decisions == trace.steps).all()  # one decision per random action


def test_option_learners_are_reproducible_and_snapshot_their_q():
    domain = four_rooms()
    options = hallway_options(domain) + primitive_options(domain.mdp)
    runs = [
        smdp_q_learning(
            domain.mdp,
            options,
            episodes=30,
            rng=np.random.default_rng(5),
            terminal=[domain.goal],
            snapshots=[0, 10, 30],
        )
        for _ in range(2)
    ]
    np.testing.assert_array_equal(runs[0].Q, runs[1].Q)
    np.testing.assert_array_equal(runs[0].steps, runs[1].steps)
    assert runs[0].snapshots.shape == (3, 104, 12)
    assert (runs[0].snapshots[0] == 0).all()
    np.testing.assert_array_equal(runs[0].snapshots[-1], runs[0].Q)
    assert (runs[0].decisions <= runs[0].steps).all()


def test_an_option_cut_by_the_time_limit_is_not_an_smdp_sample():
    mdp = _deterministic_corridor()
    trace = smdp_q_learning(
        mdp,
        [_go_to_goal(mdp), *primitive_options(mdp)[1:]],
        episodes=5,
        rng=np.random.default_rng(2),
        epsilon=0.0,
        start=0,
        terminal=[3],
        max_steps=2,
    )
    assert trace.truncated.all()
    assert trace.Q[0, 0] == 0.0  # the option never finished within two steps


def test_option_learners_name_bad_input():
    mdp = _deterministic_corridor()
    options = primitive_options(mdp)
    rng = np.random.default_rng(0)
    with pytest.raises(InvalidArgumentError, match="no option may start in the non-terminal"):
        smdp_q_learning(mdp, [_go_to_goal(mdp)], episodes=1, rng=rng)  # 3 is not terminal
    stochastic = Option(np.ones(4, bool), np.full((4, 2), 0.5), np.ones(4), "coin")
    with pytest.raises(InvalidArgumentError, match="option 'coin' has a stochastic one"):
        intra_option_q_learning(mdp, options + [stochastic], episodes=1, rng=rng, terminal=[3])
    with pytest.raises(InvalidArgumentError, match="behaviour must be 'options' or"):
        intra_option_q_learning(mdp, options, episodes=1, rng=rng, behaviour="greedy")
    with pytest.raises(InvalidArgumentError, match=r"snapshots must be episode counts in 0..3"):
        smdp_q_learning(mdp, options, episodes=3, rng=rng, terminal=[3], snapshots=[4])
    with pytest.raises(InvalidArgumentError, match=r"Q0 must have shape \(4, 2\)"):
        smdp_q_learning(mdp, options, episodes=1, rng=rng, terminal=[3], Q0=np.zeros((4, 3)))
    with pytest.raises(InvalidArgumentError, match="epsilon must be in"):
        smdp_q_learning(mdp, options, episodes=1, rng=rng, epsilon=2)


def test_return_range_is_almost_sure_for_rewards_of_one_sign():
    """Rewards all in [1, 2]: an option that stops after one step returns 1, below the
    ``[min R, max R]/(1 - gamma) = [10, 20]`` once used as the Hoeffding range; a constant
    reward gave that range width 0 (option-model-matches-simulation at seed 33 of the
    thorough budget ended in a margin that was not finite)."""
    from theory.bounds import discounted_return_range

    gamma = 0.9
    lo, hi = discounted_return_range([1.0, 2.0], gamma)
    assert lo <= 1.0 and hi >= 2.0 / (1 - gamma)
    assert (lo, hi) == (0.0, 2.0 / (1 - gamma))
    lo, hi = discounted_return_range([-3.0, -1.0], gamma, final_rewards=[5.0])
    assert (lo, hi) == (-3.0 / (1 - gamma), 5.0)
    lo, hi = discounted_return_range(np.full((3, 2), 0.5), gamma)
    assert hi - lo == 0.5 / (1 - gamma) > 0


def test_option_model_claim_on_a_constant_reward():
    """A constant non-zero reward: the claim's margin is finite and the statement holds."""
    from checks.claims.options import model_simulation_margin, sample_rollouts
    from theory.mdp import FiniteMDP

    instance = sample_rollouts(np.random.default_rng(3), alpha=1e-4, rollouts=500)
    mdp = instance["mdp"]
    P = mdp.P.toarray().reshape(mdp.n_states, mdp.n_actions, mdp.n_states)
    instance["mdp"] = FiniteMDP.from_dense(P, np.full(mdp.R.shape, 0.7), mdp.gamma, layout="SAS")
    outcome = model_simulation_margin(instance)
    assert np.isfinite(outcome.margin) and outcome.margin >= 0


def _dense_option_model(mdp, option):
    """The model by its definition, densely: (I - gamma P diag(1 - beta))^-1 applied to the
    reward and to gamma P diag(beta), rows outside the initiation set zeroed."""
    pi = option.policy
    P = mdp.policy_matrix(pi).toarray()
    r = mdp.policy_reward(pi)
    beta = option.termination
    M = np.eye(mdp.n_states) - mdp.gamma * P * (1 - beta)[None, :]
    mask = option.initiation.astype(float)
    reward = np.linalg.solve(M, r) * mask
    transition = np.linalg.solve(M, mdp.gamma * P * beta[None, :]) * mask[:, None]
    return reward, transition


@pytest.mark.parametrize("seed", range(12))
def test_sparse_option_model_equals_its_dense_definition(seed):
    """The model is solved only on the stopping states' columns, or the starting states' rows
    by the transposed system, whichever is fewer: both branches against the dense formula."""
    from theory.examples import random_mdp
    from theory.options import Option, option_model

    rng = np.random.default_rng(seed)
    S = int(rng.integers(3, 12))
    mdp = random_mdp(rng, S, 2, gamma=0.9)
    stops = rng.random(S) < (0.2 if seed % 2 else 0.8)  # few stopping states, or many
    stops[rng.integers(S)] = True
    beta = np.where(stops, rng.uniform(0.2, 1.0, S), 0.0)
    init = rng.random(S) < (0.8 if seed % 2 else 0.2)
    init[rng.integers(S)] = True
    option = Option(init, rng.integers(2, size=S), beta, name="random")
    model = option_model(mdp, option)
    reward, transition = _dense_option_model(mdp, option)
    np.testing.assert_allclose(model.reward, reward, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(model.transition.toarray(), transition, rtol=1e-10, atol=1e-12)


def test_an_option_that_always_stops_needs_no_solve_and_is_one_step():
    from theory.examples import random_mdp
    from theory.options import option_model, primitive_options

    mdp = random_mdp(np.random.default_rng(1), 6, 3, gamma=0.8)
    for option in primitive_options(mdp):
        model = option_model(mdp, option)
        reward, transition = _dense_option_model(mdp, option)
        np.testing.assert_allclose(model.transition.toarray(), transition, atol=1e-15)
        np.testing.assert_allclose(model.reward, reward, atol=1e-15)


def test_an_option_model_too_large_for_memory_is_refused_with_its_size(monkeypatch):
    import theory.options
    from theory.errors import InvalidArgumentError
    from theory.examples import random_mdp
    from theory.options import Option, option_model

    mdp = random_mdp(np.random.default_rng(2), 30, 2, gamma=0.9)
    option = Option(np.ones(30, bool), np.zeros(30, int), np.full(30, 0.5), name="everywhere")
    monkeypatch.setattr(theory.options, "OPTION_MODEL_MAX_ENTRIES", 100)
    with pytest.raises(InvalidArgumentError, match="needs a dense block of 900 entries"):
        option_model(mdp, option)
