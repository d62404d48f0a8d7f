"""The POMDP model, the belief update, and α-vector value iteration against brute force."""

import numpy as np
import pytest

from solvers.pomdp import (
    POMDPStatus,
    belief_tree_value,
    pbvi,
    prune,
    qmdp,
    reachable_beliefs,
    sup_difference,
    value_iteration,
)
from theory.errors import InvalidArgumentError, InvalidModelError, SolverFailure
from theory.examples import random_mdp
from theory.mdp import FiniteMDP
from theory.pomdp import FinitePOMDP, fully_observable, random_pomdp, tiger

LEFT, RIGHT = 0, 1  # hear-left, hear-right
LISTEN = 0


def test_tiger_belief_anchors():
    pomdp = tiger()
    once = pomdp.update([0.5, 0.5], LISTEN, LEFT)
    assert once.beliefs[0, 0] == pytest.approx(0.85, abs=1e-15)
    assert once.probability[0] == pytest.approx(0.5, abs=1e-15)
    twice = pomdp.update(once.beliefs, LISTEN, LEFT)
    assert twice.beliefs[0, 0] == pytest.approx(0.85**2 / (0.85**2 + 0.15**2), abs=1e-15)
    assert twice.beliefs[0, 0] == pytest.approx(0.969799, abs=1e-6)
    back = pomdp.update(once.beliefs, LISTEN, RIGHT)
    np.testing.assert_allclose(back.beliefs[0], [0.5, 0.5], atol=1e-15)
    opened = pomdp.update([0.9, 0.1], 1, LEFT)  # opening resets the tiger, uninformatively
    np.testing.assert_allclose(opened.beliefs[0], [0.5, 0.5], atol=1e-15)


def test_batch_update_equals_one_belief_at_a_time():
    rng = np.random.default_rng(3)
    pomdp = random_pomdp(rng, 6, 3, 4)
    B = rng.dirichlet(np.ones(6), size=50)
    obs = rng.integers(4, size=50)
    batch = pomdp.update(B, 2, obs)
    for i in range(50):
        one = pomdp.update(B[i], 2, int(obs[i]))
        np.testing.assert_allclose(batch.beliefs[i], one.beliefs[0], rtol=1e-13)
        assert batch.probability[i] == pytest.approx(one.probability[0], rel=1e-13)
    assert np.allclose(batch.beliefs.sum(axis=1), 1.0, atol=1e-14)
    # the normalisers are P(o | b, a): they sum to 1 over the observations
    total = pomdp.observation_probabilities(B, 2).sum(axis=1)
    np.testing.assert_allclose(total, 1.0, atol=1e-14)


def test_an_impossible_observation_is_an_error_not_a_nan_belief():
    mdp = FiniteMDP.from_dense(np.stack([np.eye(2)]), np.zeros((2, 1)), 0.9)
    pomdp = fully_observable(mdp)
    with pytest.raises(InvalidArgumentError, match=r"observation 1 .* has probability 0 under"):
        pomdp.update([1.0, 0.0], 0, 1)
    with pytest.raises(InvalidArgumentError, match=r"beliefs\[1\]"):
        pomdp.update([[0.5, 0.5], [1.0, 0.0]], 0, np.array([0, 1]))


@pytest.mark.parametrize(
    "O, message",
    [
        (np.array([[0.5, 0.4], [0.5, 0.5]]), r"O\[s'=0, a=0\] sums to 0.9"),
        (np.array([[1.5, -0.5], [0.5, 0.5]]), r"O\[s'=0, a=0, o=1\] = -0.5 is negative"),
        (np.ones((3, 1)), r"O has 3 rows, expected S\*A = 2"),
        (np.zeros((2, 0)), r"O has 0 columns"),
        (np.array([[np.nan, 1.0], [0.5, 0.5]]), r"O\[s'=0, a=0, o=0\] = nan is not finite"),
    ],
)
def test_observation_model_is_validated(O, message):
    mdp = FiniteMDP.from_dense(np.stack([np.eye(2)]), np.zeros((2, 1)), 0.9)
    with pytest.raises(InvalidModelError, match=message):
        FinitePOMDP(mdp, O)


def test_spec_errors_name_the_entry():
    good = {
        "states": ["l", "r"],
        "actions": ["stay"],
        "observations": ["x"],
        "discount": 0.9,
        "transitions": {"stay": "identity"},
        "observation_probabilities": {"stay": "uniform"},
        "rewards": {"stay": {"l": 1.0, "r": 0.0}},
    }
    assert FinitePOMDP.from_spec(good).R[:, 0].tolist() == [1.0, 0.0]
    with pytest.raises(InvalidModelError, match=r"unknown keys \['colour'\]"):
        FinitePOMDP.from_spec({**good, "colour": 1})
    with pytest.raises(InvalidModelError, match=r"spec\['transitions'\]\['stay'\] = 'diagonal'"):
        FinitePOMDP.from_spec({**good, "transitions": {"stay": "diagonal"}})
    with pytest.raises(InvalidModelError, match=r"must give a reward for every state"):
        FinitePOMDP.from_spec({**good, "rewards": {"stay": {"l": 1.0}}})
    with pytest.raises(InvalidModelError, match=r"repeated names"):
        FinitePOMDP.from_spec({**good, "states": ["l", "l"]})


def test_a_pomdp_needs_every_action_everywhere():
    P = np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 1.0], [0.0, 1.0]])
    available = np.array([[True, False], [True, True]])
    mdp = FiniteMDP(P, np.zeros((2, 2)), 0.9, available=available)
    with pytest.raises(InvalidModelError, match=r"action a=1 unavailable in state s=0"):
        FinitePOMDP(mdp, np.full((4, 1), 1.0))


def test_value_iteration_equals_the_belief_tree_and_the_policy_trees_on_tiger():
    pomdp = tiger()
    beliefs = np.vstack([[[1.0, 0.0], [0.0, 1.0]], np.random.default_rng(0).dirichlet([1, 1], 20)])
    unpruned = value_iteration(pomdp, 3, prune_vectors=False)
    assert len(unpruned.value_function) == 3 * 27**2  # every 3-step policy tree
    for H in (1, 2, 3, 4):
        result = value_iteration(pomdp, H)
        assert result.success and result.status is POMDPStatus.SOLVED
        brute = belief_tree_value(pomdp, beliefs, H)
        np.testing.assert_allclose(result.values(beliefs), brute, rtol=0, atol=1e-10)
        assert result.backup_residual.max() <= result.pruning_loss_bound
        if H == 3:
            np.testing.assert_allclose(
                unpruned.values(beliefs), result.values(beliefs), rtol=0, atol=1e-10
            )
    # two steps from the uniform belief: listen twice, -1 - gamma (opening loses 45 on average)
    assert value_iteration(pomdp, 2).values([0.5, 0.5])[0] == pytest.approx(-1.95, abs=1e-12)


def test_value_iteration_on_random_pomdps_and_the_infinite_horizon_bound():
    rng = np.random.default_rng(7)
    pomdp = random_pomdp(rng, 3, 2, 2, gamma=0.7)
    beliefs = rng.dirichlet(np.ones(3), 15)
    result = value_iteration(pomdp, 4)
    np.testing.assert_allclose(
        result.values(beliefs), belief_tree_value(pomdp, beliefs, 4), rtol=0, atol=1e-9
    )
    longer = value_iteration(pomdp, 40)
    much_longer = value_iteration(pomdp, 80)
    gap = np.abs(longer.values(beliefs) - much_longer.values(beliefs)).max()
    assert gap <= longer.value_error_bound + much_longer.value_error_bound
    assert longer.value_error_bound < 1e-4


def test_pruning_keeps_exactly_the_vectors_best_somewhere():
    rng = np.random.default_rng(11)
    V = rng.normal(size=(60, 3))
    kept = prune(V)
    beliefs = rng.dirichlet(np.ones(3), 5000)
    np.testing.assert_allclose(
        (beliefs @ V[kept].T).max(axis=1), (beliefs @ V.T).max(axis=1), rtol=0, atol=1e-9
    )
    # every kept vector is best somewhere: against the others, its witness is positive,
    # checked by another backend
    from solvers.pomdp import AlphaSet

    for k in kept:
        others = AlphaSet(np.delete(V[kept], list(kept).index(k), axis=0), np.zeros(len(kept) - 1))
        alone = AlphaSet(V[k : k + 1], np.zeros(1))
        assert sup_difference(alone, others, backend="clarabel") > 0
    assert prune(np.vstack([V[:1], V[:1]])).tolist() == [0]  # duplicates: one stays


def test_qmdp_above_and_pbvi_below_the_exact_value():
    rng = np.random.default_rng(5)
    for pomdp in (tiger(), random_pomdp(rng, 4, 3, 2, gamma=0.9)):
        H = 4
        exact = value_iteration(pomdp, H, certify_change=False)
        beliefs = np.vstack([rng.dirichlet(np.ones(pomdp.n_states), 40), np.eye(pomdp.n_states)])
        upper, _ = qmdp(pomdp, H)
        assert (upper.values(beliefs) >= exact.values(beliefs) - 1e-10).all()
        points = reachable_beliefs(pomdp, 12, np.random.default_rng(1))
        lower = pbvi(pomdp, points, H)[-1]
        assert (lower.values(beliefs) <= exact.values(beliefs) + 1e-10).all()
        # over every belief reachable in fewer than H steps, the point-based backups are exact
        # where they are needed, so PBVI is exact at the initial belief
        every = [pomdp.initial[None, :]]
        for _ in range(H - 1):
            nxt = []
            for a in range(pomdp.n_actions):
                p = pomdp.observation_probabilities(every[-1], a)
                for o in range(pomdp.n_observations):
                    seen = p[:, o] > 0
                    nxt.append(pomdp.update(every[-1][seen], a, o).beliefs)
            every.append(np.vstack(nxt))
        full = pbvi(pomdp, np.vstack(every), H)[-1]
        np.testing.assert_allclose(
            full.values(pomdp.initial), exact.values(pomdp.initial), rtol=0, atol=1e-9
        )


def test_fully_observable_pomdp_is_the_mdp_at_the_vertices():
    mdp = random_mdp(np.random.default_rng(2), 4, 2, gamma=0.8)
    result = value_iteration(fully_observable(mdp), 5, certify_change=False)
    V = np.zeros(4)
    for _ in range(5):
        V = mdp.bellman(V)
    np.testing.assert_allclose(result.values(np.eye(4)), V, rtol=0, atol=1e-10)


def test_a_failed_warm_start_is_retried_from_scratch(monkeypatch):
    """HiGHS's warm-started witness LP stopped exact POMDP VI with "numerical error" (random
    20-state POMDPs at horizon 4): the same LP solved from scratch usually succeeds."""
    from solvers.lp import LPResult, LPStatus, ReusableLP

    expected = value_iteration(tiger(), 3)

    def failing(self, *, throw=True, certify=True):
        return LPResult(None, np.nan, None, LPStatus.NUMERICAL_ERROR, "highs", 0.0)

    monkeypatch.setattr(ReusableLP, "resolve", failing)
    result = value_iteration(tiger(), 3)
    assert result.status is POMDPStatus.SOLVED
    assert np.array_equal(result.alpha_sets[-1].vectors, expected.alpha_sets[-1].vectors)


def test_a_witness_lp_that_fails_twice_is_a_status_naming_the_stage(monkeypatch):
    import solvers.lp
    from solvers.lp import LPResult, LPStatus, ReusableLP

    def failing(*args, **kwargs):
        return LPResult(None, np.nan, None, LPStatus.NUMERICAL_ERROR, "highs", 0.0)

    monkeypatch.setattr(ReusableLP, "resolve", lambda self, **kwargs: failing())
    monkeypatch.setattr(solvers.lp, "solve_lp", failing)
    result = value_iteration(tiger(), 3, throw=False)
    assert result.status is POMDPStatus.LP_FAILED
    assert "stage 2, the union over actions: witness LP (highs) against" in result.message
    assert "(after a warm start, and from scratch)" in result.message
    assert result.horizon < 3
    with pytest.raises(SolverFailure, match=r"value_iteration: a witness LP"):
        value_iteration(tiger(), 3)


def test_uncertified_reusable_solve_returns_the_solution_without_a_certificate():
    from solvers.lp import ReusableLP

    model = ReusableLP(c=[1.0], bounds=(None, None))
    fast = model.solve(np.array([[-1.0], [-1.0]]), [-0.3, -0.7], certify=False)
    assert fast.success and fast.x.tolist() == pytest.approx([0.7])
    assert np.isnan(fast.duality_gap) and fast.info["certified"] is False
    full = model.solve(np.array([[-1.0], [-1.0]]), [-0.3, -0.7])
    assert full.duality_gap == pytest.approx(0.0, abs=1e-12)
