"""Teeth of the approximate-LP claims: a solver that returns a wrong theta, with its
certificate recomputed honestly from that theta, must fail the claims that check it."""

import dataclasses

import numpy as np
import pytest

import checks.claims.alp
import solvers.alp
import theory.mdp


def _returns_wrong_theta(monkeypatch, transform):
    original = solvers.alp.approximate_lp

    def approximate_lp(mdp, Phi, c=None, **kwargs):
        result = original(mdp, Phi, c, **kwargs)
        theta = transform(result.theta, np.random.default_rng(0))
        V = np.asarray(Phi) @ theta
        violation = max(0.0, float((mdp.bellman(V) - V).max()))
        return dataclasses.replace(
            result, theta=theta, V=V, objective=float(c @ V), bellman_violation=violation
        )

    monkeypatch.setattr(checks.claims.alp, "approximate_lp", approximate_lp)


WRONG_THETAS = {
    "zero": lambda theta, rng: np.zeros_like(theta),
    "halved": lambda theta, rng: theta / 2,
    "noisy": lambda theta, rng: theta + 1e-3 * np.abs(theta).max() * rng.normal(size=theta.size),
}


@pytest.mark.parametrize("wrong", sorted(WRONG_THETAS))
@pytest.mark.parametrize(
    "claim_id",
    [
        "alp-upper-bounds-optimal-value",
        "alp-greedy-policy-performance-bound",
        "alp-minimizes-weighted-l1-error",
        "alp-de-farias-van-roy-bound",
        "alp-lyapunov-bound",
    ],
)
def test_a_wrong_alp_solution_is_caught(monkeypatch, caught, claim_id, wrong):
    _returns_wrong_theta(monkeypatch, WRONG_THETAS[wrong])
    caught(claim_id)


class _Rediscounted:
    """The same model seen through another discount (even 1, which FiniteMDP refuses)."""

    def __init__(self, mdp, gamma):
        self._mdp, self.gamma = mdp, gamma

    def __getattr__(self, name):
        return getattr(self._mdp, name)


def _alp_rows_with_discount(monkeypatch, discount):
    original = solvers.alp.alp_program

    def alp_program(mdp, Phi, c=None, **kwargs):
        return original(_Rediscounted(mdp, discount(mdp.gamma)), Phi, c, **kwargs)

    monkeypatch.setattr(solvers.alp, "alp_program", alp_program)


def test_alp_rows_built_with_the_discount_squared(monkeypatch, caught):
    _alp_rows_with_discount(monkeypatch, lambda gamma: gamma**2)
    caught("alp-upper-bounds-optimal-value")


def test_alp_rows_built_without_the_discount(monkeypatch, caught):
    _alp_rows_with_discount(monkeypatch, lambda gamma: 1.0)
    caught("alp-feasible-with-constant-feature")


def test_performance_bound_with_the_occupancy_of_the_wrong_chain(monkeypatch, caught):
    # mu computed from (I - gamma P_pi)^{-1} nu instead of its transpose
    original = theory.mdp.solve_policy_system

    def untransposed(P_pi, rhs, gamma, *, transpose=False, **kwargs):
        return original(P_pi, rhs, gamma, transpose=False, **kwargs)

    monkeypatch.setattr(checks.claims.alp, "solve_policy_system", untransposed)
    caught("alp-greedy-policy-performance-bound")


def test_best_linf_fit_reporting_its_norm_doubled(monkeypatch, caught):
    """The fit reports twice its error: the bound's right side, read from the report, would
    have been twice as loose; the claim recomputes it from theta and checks the report."""
    import dataclasses

    import checks.claims.alp as alp_claims

    original = alp_claims.best_linf_fit

    def fit(V, Phi, **kwargs):
        result = original(V, Phi, **kwargs)
        return dataclasses.replace(result, error=2 * result.error)

    monkeypatch.setattr(alp_claims, "best_linf_fit", fit)
    caught("alp-de-farias-van-roy-bound")


def test_weighted_fit_that_drops_its_weights(monkeypatch, caught):
    """The Lyapunov bound's fit computed without its weights ``1/psi`` (an adapter that drops a
    parameter): a feasible fit of another program, whose error, recomputed honestly from its
    theta, only loosens the bound's right side. The claim compares it with a fit found by
    CVXPY (part ``fit_is_best``; the mutant with ``-V`` for ``-w V`` in the LP's lower rows is
    caught the same way)."""
    import checks.claims.alp as alp_claims

    original = alp_claims.best_linf_fit

    def unweighted(V, Phi, weights=None, **kwargs):
        return original(V, Phi, **kwargs)

    monkeypatch.setattr(alp_claims, "best_linf_fit", unweighted)
    caught("alp-lyapunov-bound")
