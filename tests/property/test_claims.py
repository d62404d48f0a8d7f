"""Every registered claim, on its own generator and on Hypothesis-drawn instances.

The first test picks up any claim added to ``checks/claims`` with no edit here: a theorem must
hold on every trial, a counterexample claim must fail on every trial, with the seeds of the CLI.
"""

import numpy as np
import pytest
from hypothesis import given, reject
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from checks.claim import verdict
from checks.claims import dynamic_programming as dp_claims
from checks.registry import all_claims
from checks.runner import run_trial
from checks.strategies import finite_mdps, value_functions
from checks.strategies import invertible_matrices as S_inv
from checks.strategies import orthogonal_matrices as S_orth
from checks.strategies import spd_matrices as S_spd
from theory.errors import InvalidArgumentError

CLAIMS = all_claims()


@pytest.mark.parametrize("claim", CLAIMS, ids=[c.id for c in CLAIMS])
def test_claim_behaves_as_expected_on_its_generator(claim):
    records = [run_trial(claim.id, 2026, t, "quick") for t in range(min(claim.trials["quick"], 12))]
    errors = [r["error"] for r in records if r["error"]]
    assert not errors, errors[0]
    margins = [r["margin"] for r in records]
    assert verdict(claim.expect, margins) == "as-expected", (claim.id, margins)


@given(finite_mdps(max_states=7), st.data())
def test_contraction_on_drawn_models(mdp, data):
    U = data.draw(value_functions(mdp.n_states, scale=50.0))
    V = data.draw(value_functions(mdp.n_states, scale=50.0))
    assert dp_claims.contraction_margin({"mdp": mdp, "U": U, "V": V}).margin >= 0


@given(finite_mdps(max_states=7), st.floats(1e-4, 10.0), st.integers(0, 2**31 - 1))
def test_greedy_loss_bound_on_drawn_models(mdp, noise, seed):
    outcome = dp_claims.greedy_loss_margin({"mdp": mdp, "noise": noise, "seed": seed})
    assert outcome.margin >= 0


@given(
    finite_mdps(max_states=7, gamma=st.sampled_from([0.5, 0.9, 0.99])),
    st.floats(1e-8, 1e-1),
    st.sampled_from(["sup", "span"]),
)
def test_stopping_rule_on_drawn_models(mdp, epsilon, stopping):
    outcome = dp_claims.stopping_rule_margin({"mdp": mdp, "epsilon": epsilon, "stopping": stopping})
    assert outcome.margin >= 0


def test_contraction_margin_is_zero_at_equality_and_negative_for_an_expansion(monkeypatch):
    """The margin measures the statement: U - V constant gives equality, and an operator that
    expands (a deliberately broken Bellman operator) is caught."""
    from theory.examples import two_state_choice

    model, _ = two_state_choice(0.9)
    pair = {"mdp": model, "U": np.zeros(2), "V": np.ones(2)}
    assert dp_claims.contraction_margin(pair).margin == pytest.approx(0.0, abs=1e-12)
    monkeypatch.setattr(type(model), "bellman", lambda self, V: 2.0 * V)
    assert dp_claims.contraction_margin(pair).margin < -0.5


@given(finite_mdps(min_states=2, max_states=7, gamma=st.sampled_from([0.5, 0.9, 0.99])), st.data())
def test_alp_bounds_on_drawn_models_and_features(mdp, data):
    from checks.claims import alp as alp_claims
    from checks.strategies import feature_matrices

    K = data.draw(st.integers(1, mdp.n_states))
    Phi = data.draw(feature_matrices(mdp.n_states, K, constant=True))
    c = np.full(mdp.n_states, 1.0 / mdp.n_states)
    instance = {"family": "drawn", "mdp": mdp, "Phi": Phi, "c": c, "nu": c, "seed": 0}
    assert alp_claims.feasibility_margin(instance).margin >= 0
    assert alp_claims.upper_bound_margin(instance).margin >= 0
    assert alp_claims.dfvr_bound_margin(instance).margin >= 0
    assert alp_claims.performance_bound_margin(instance).margin >= 0
    assert alp_claims.lyapunov_bound_margin(instance).margin >= 0
    assert alp_claims.weighted_l1_margin(instance).margin >= 0


@given(
    st.integers(2, 5).flatmap(lambda n: st.tuples(S_inv(n), S_orth(n), st.integers(0, 2**31 - 1)))
)
def test_step_claims_on_drawn_matrices(case):
    from checks.claims import steps as step_claims

    A, Q, seed = case
    rng = np.random.default_rng(seed)
    base = step_claims.sample_objective(rng, max_dim=2)
    n = A.shape[0]
    instance = {
        "M": rng.normal(size=(n + 2, n)),
        "c": rng.normal(size=n + 2),
        "Q": 0.1 * np.eye(n),
        "b": rng.normal(size=n),
        "theta": rng.normal(size=n),
        "alpha": base["alpha"],
    }
    assert step_claims.newton_affine_margin({**instance, "A": A}).margin >= 0
    assert (
        step_claims.gradient_mismatch_margin({**instance, "A": Q, "orthogonal": True}).margin >= 0
    )


@given(st.integers(2, 6).flatmap(lambda n: st.tuples(S_spd(n), st.integers(0, 2**31 - 1))))
def test_natural_gradient_closed_form_on_drawn_metrics(case):
    from solvers.steps import steepest_ascent

    G, seed = case
    g = np.random.default_rng(seed).normal(size=G.shape[0])
    closed = steepest_ascent(g, G, 0.01).direction
    assert 0.5 * closed @ G @ closed == pytest.approx(0.01, rel=1e-9)
    for method in ("socp", "ipopt"):
        d = steepest_ascent(g, G, 0.01, backend=method).direction
        assert d @ closed / (np.linalg.norm(d) * np.linalg.norm(closed)) > 1 - 1e-8


@given(
    st.integers(2, 6).flatmap(
        lambda K: st.tuples(
            st.just(K),
            hnp.arrays(np.float64, (K - 1,), elements=st.floats(-3, 3)),
            hnp.arrays(np.float64, (K - 1,), elements=st.floats(-1, 1)),
        )
    )
)
def test_kl_expansion_on_drawn_categoricals(case):
    from checks.claims import kl_fisher
    from theory.divergence import Categorical

    K, logits, u = case
    if np.linalg.norm(u) < 1e-3:
        u = np.ones(K - 1)
    instance = {"family": Categorical(K), "theta": logits, "u": u / np.linalg.norm(u)}
    assert kl_fisher.kl_expansion_margin(instance).margin >= 0


@given(st.floats(0.01, 0.99), st.floats(0.01, 0.99))
def test_bernoulli_reparameterizations_on_drawn_pairs(p, q):
    from checks.claims import kl_fisher

    assert kl_fisher.bernoulli_margin({"p": p, "q": q}).margin >= 0


@given(
    st.integers(3, 6).flatmap(
        lambda K: st.tuples(
            st.just(K),
            S_inv(K - 1, max_condition=10.0),
            hnp.arrays(np.float64, (K - 1,), elements=st.floats(-1, 1)),
            hnp.arrays(np.float64, (K,), elements=st.floats(-1, 1)),
        )
    )
)
def test_fisher_covariance_on_drawn_maps(case):
    from checks.claims import kl_fisher

    K, A, x, f = case
    instance = {"K": K, "A": A, "x": x, "f": f}
    assert kl_fisher.fisher_covariance_margin(instance).margin >= 0


@given(
    finite_mdps(
        min_states=2,
        max_states=7,
        min_actions=2,
        gamma=st.sampled_from([0.5, 0.9, 0.99]),
        unavailable=True,
    ),
    st.data(),
)
def test_inverse_rl_condition_and_program_on_drawn_models(mdp, data):
    """Ng & Russell's bracket for a drawn state reward and policy (any available actions), and
    the IRL program's expert optimal under the reward it returns, on Hypothesis-drawn models."""
    from checks.claims import imitation as imitation_claims
    from checks.references import optimal_solution

    S = mdp.n_states
    R = np.array(data.draw(st.lists(st.floats(-2, 2), min_size=S, max_size=S)))
    policy = np.array(
        [data.draw(st.sampled_from(np.flatnonzero(row).tolist())) for row in mdp.available]
    )
    instance = {"family": "drawn", "mdp": mdp, "R": R, "policy": policy}
    assert imitation_claims.condition_margin(instance).margin >= 0
    expert = optimal_solution(mdp.with_state_reward(R)).policy
    share = data.draw(st.sampled_from([0.0, 0.5, 1.5]))
    lp_instance = {"mdp": mdp, "R_true": R, "expert": expert, "penalty_share": share}
    assert imitation_claims.lp_expert_margin(lp_instance).margin >= 0


@given(
    finite_mdps(min_states=2, max_states=5, min_actions=2, gamma=st.sampled_from([0.5, 0.9])),
    st.sampled_from([0.0, 1.0, 3.0]),
    st.integers(0, 2**31 - 1),
)
def test_natural_policy_gradient_theorems_on_drawn_models(mdp, scale, seed):
    """Kakade's two theorems on Hypothesis-drawn models (every action available: the draw has
    no unavailable actions by default) and random logits."""
    from checks.claims import policy_gradient as pg_claims

    theta = scale * np.random.default_rng(seed).normal(size=(mdp.n_states, mdp.n_actions))
    instance = {"mdp": mdp, "theta": theta, "scale": scale}
    assert pg_claims.compatible_margin(instance).margin >= 0
    assert pg_claims.large_step_margin(instance).margin >= 0


@given(
    finite_mdps(min_states=2, max_states=4, min_actions=2, gamma=st.sampled_from([0.5, 0.9])),
    st.sampled_from([0.0, 0.3]),
    st.integers(0, 2**31 - 1),
)
def test_reparameterized_policy_steps_on_drawn_models(mdp, curvature, seed):
    """On Hypothesis-drawn models: a natural step in psi maps to the natural step in theta
    within the second-order bound; a vanilla one does not (away from stationary points)."""
    from checks.claims import policy_gradient as pg_claims

    rng = np.random.default_rng(seed)
    S, A = mdp.n_states, mdp.n_actions
    B = rng.normal(size=(S, A, A))
    instance = {
        "mdp": mdp,
        "psi": rng.normal(scale=0.7, size=(S, A)),
        "M": B / np.linalg.norm(B, 2, axis=(1, 2))[:, None, None] + 1.5 * np.eye(A),
        "offset": rng.normal(size=(S, A)),
        "curvature": curvature,
    }
    try:
        outcome = pg_claims.natural_reparam_margin(instance)
    except InvalidArgumentError as error:  # every action equally good: no step to compare
        assert "stationary to round-off" in str(error)
        reject()
    assert outcome.margin >= 0
