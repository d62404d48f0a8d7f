"""Teeth of the shaping claims: a shaping term without its discount, in the MDP transform and
in the learners, learners that ignore the shaping, and a counterexample whose test of
potential-basedness says yes."""

import numpy as np
import pytest

import checks.claims.shaping
import solvers.learning
from theory.mdp import FiniteMDP


def _undiscounted_potential_shaping(mdp, phi):
    phi = np.asarray(phi, dtype=float)
    R = mdp.R + (mdp.P @ phi).reshape(mdp.n_states, mdp.n_actions) - phi[:, None]
    return FiniteMDP(mdp.P, R, mdp.gamma)


@pytest.mark.parametrize(
    "claim_id",
    [
        "shaping-preserves-optimal-policies",
        "shaping-shifts-every-policy-value",
        "shaping-with-optimal-value-potential",
    ],
)
def test_potential_shaping_without_the_discount(monkeypatch, caught, claim_id):
    monkeypatch.setattr(checks.claims.shaping, "potential_shaping", _undiscounted_potential_shaping)
    caught(claim_id)


def test_learners_shape_without_the_discount(monkeypatch, caught):
    def potential_term(phi, gamma):
        phi = np.asarray(phi, dtype=float)
        return lambda s, a, s_next: phi[s_next] - phi[s]

    monkeypatch.setattr(solvers.learning, "potential_term", potential_term)
    caught("shaping-equals-q-initialization")


def test_learners_that_ignore_the_potential(monkeypatch, caught):
    def potential_term(phi, gamma):
        return lambda s, a, s_next: np.zeros(np.shape(s))

    monkeypatch.setattr(solvers.learning, "potential_term", potential_term)
    caught("ng-harada-russell-grid")


def test_counterexample_whose_shaping_passes_for_potential_based(monkeypatch, rewritten):
    """A test of potential-basedness with its comparison reversed says yes to "+1 for every
    move closer": the counterexample no longer drops its hypothesis, and its trials stop
    failing (the verdict was only reported before)."""
    import checks.claims.shaping as shaping_claims
    import theory.shaping
    from checks.registry import get_claim
    from checks.runner import run_trial, summarize

    planted = rewritten(
        theory.shaping, "is_potential_based", "return residual <= atol", "return residual >= atol"
    )
    monkeypatch.setattr(shaping_claims, "is_potential_based", planted)
    claim = get_claim("non-potential-shaping-preserves-optimal-policies")
    records = [run_trial(claim.id, 0, t, "quick") for t in range(claim.trials["quick"])]
    assert summarize(claim, records)["verdict"] == "unexpected"


def test_potential_test_with_the_residual_of_the_wrong_sign(monkeypatch, caught, rewritten):
    """``is_potential_based`` measuring ``M phi + values``: every shaping tests
    non-potential, which the counterexample claims cannot see (their shapings are not). The
    value-shift claim asks it about a potential-based shaping."""
    import checks.claims.shaping as shaping_claims
    import theory.shaping

    wrong = rewritten(theory.shaping, "is_potential_based", "M @ phi - values", "M @ phi + values")
    monkeypatch.setattr(shaping_claims, "is_potential_based", wrong)
    caught("shaping-shifts-every-policy-value")
