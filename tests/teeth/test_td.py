"""Teeth of the linear-TD claims: a policy matrix that forgets the policy's weights, uniform
weights in place of the stationary distribution, the TD(0) fixed point whatever λ or with its
residual's sign slipped, LSTD that
pairs each state with itself, expected TD(0) with the sign of A flipped, LSTDQ that
evaluates the "always left" continuation whatever the policy, and recursive LSTD whose
Sherman-Morrison step drops the 1 of its denominator or updates by z z' instead of z v', and
TD(lambda) whose TD error forgets the discount or flips its sign, and sampled LSTD that
pairs each state with itself."""

import dataclasses

import numpy as np
import pytest
import scipy.sparse as sp

import checks.claims.td as td_claims
import solvers._compiled
import solvers.linear_td
from theory.mdp import FiniteMDP
from theory.td import StationaryDistribution


def test_policy_matrix_without_the_policy_weights(monkeypatch, caught):
    def policy_matrix(self, pi, *, validate=True):
        S, A = self.n_states, self.n_actions
        mixer = sp.csr_array(  # every action's row added with weight 1
            (np.ones(S * A), (np.repeat(np.arange(S), A), np.arange(S * A))), shape=(S, S * A)
        )
        return mixer @ self.P

    monkeypatch.setattr(FiniteMDP, "policy_matrix", policy_matrix)
    caught("bellman-policy-operator-contraction")


def _uniform_weights(monkeypatch):
    def stationary_distribution(P):  # the states weighted equally, whatever the chain
        return StationaryDistribution(np.full(P.shape[0], 1.0 / P.shape[0]), 0.0)

    monkeypatch.setattr(td_claims, "stationary_distribution", stationary_distribution)


def test_d_norm_with_a_distribution_that_is_not_stationary(monkeypatch, caught):
    _uniform_weights(monkeypatch)
    caught("projected-bellman-contraction-stationary-norm")


def test_fixed_point_of_td_zero_whatever_lambda(monkeypatch, caught):
    original = td_claims.projected_bellman_fixed_point

    def fixed_point(P, r, gamma, lam, Phi, d):
        return original(P, r, gamma, 0.0, Phi, d)

    monkeypatch.setattr(td_claims, "projected_bellman_fixed_point", fixed_point)
    caught("td-fixed-point-bound")


@pytest.mark.parametrize("shrink", [0.9, 0.5, 0.0])
def test_fixed_point_shrunk_with_its_own_residual(monkeypatch, caught, shrink):
    """A fixed point returned as shrink * theta*, with the residual the library computes for
    it in the projected equation (that residual once widened the claim's slack, and all three
    held on every quick trial)."""
    import theory.td

    original = td_claims.projected_bellman_fixed_point

    def fixed_point(P, r, gamma, lam, Phi, d):
        theta, _ = original(P, r, gamma, lam, Phi, d)
        A, b = theory.td.projected_bellman_system(P, r, gamma, lam, Phi, d)
        wrong = shrink * theta
        return wrong, float(np.abs(A @ wrong - b).max())

    monkeypatch.setattr(td_claims, "projected_bellman_fixed_point", fixed_point)
    caught("td-fixed-point-bound")


def test_fixed_point_residual_with_the_sign_slipped(monkeypatch, caught, rewritten):
    """The certificate the library returns with its fixed point, Phi' D (T v + v) for
    Phi' D (T v - v): the answer is right, its residual is not."""
    import theory.td

    fixed_point = rewritten(
        theory.td,
        "projected_bellman_fixed_point",
        "(T(Phi @ theta) - Phi @ theta)",
        "(T(Phi @ theta) + Phi @ theta)",
    )
    monkeypatch.setattr(td_claims, "projected_bellman_fixed_point", fixed_point)
    caught("td-fixed-point-bound")


def test_lstd_pairing_each_state_with_itself(monkeypatch, caught):
    original = solvers.linear_td.lstd

    def lstd(transitions, Phi, gamma, **kwargs):
        same = dataclasses.replace(transitions, next_states=transitions.states)
        return original(same, Phi, gamma, **kwargs)

    monkeypatch.setattr(td_claims, "lstd", lstd)
    caught("lstd-equals-td-fixed-point")


def test_expected_td_with_the_sign_of_a_flipped(monkeypatch, caught):
    original = solvers.linear_td.lstd

    def lstd(transitions, Phi, gamma, **kwargs):
        result = original(transitions, Phi, gamma, **kwargs)
        return dataclasses.replace(result, A=-result.A)

    monkeypatch.setattr(td_claims, "lstd", lstd)
    caught("off-policy-td-converges-below-five-sixths")


def test_lstdq_continuing_with_a_fixed_action(monkeypatch, caught):
    original = solvers.linear_td.lstdq

    def lstdq(transitions, Phi, gamma, policy, **kwargs):
        return original(transitions, Phi, gamma, np.zeros_like(policy), **kwargs)

    monkeypatch.setattr(solvers.linear_td, "lstdq", lstdq)
    caught("lspi-chain-walk-policy")


def test_td_matrix_with_a_distribution_that_is_not_stationary(monkeypatch, caught):
    _uniform_weights(monkeypatch)
    caught("td-matrix-positive-definite")


def test_sherman_morrison_without_the_one_in_the_denominator(monkeypatch, caught):
    def sherman_morrison(C, z, v):
        Cz, vC = C @ z, v @ C
        denominator = vC @ z
        return C - np.outer(Cz, vC) / denominator, 1.0 + denominator

    monkeypatch.setattr(solvers.linear_td, "_sherman_morrison", sherman_morrison)
    caught("rlstd-equals-lstd")


def test_sherman_morrison_for_a_symmetric_update(monkeypatch, caught):
    """The update of ``z z'`` instead of ``z v'`` (RLS regression, not TD)."""
    original = solvers.linear_td._sherman_morrison

    def sherman_morrison(C, z, v):
        return original(C, z, z)

    monkeypatch.setattr(solvers.linear_td, "_sherman_morrison", sherman_morrison)
    caught("rlstd-equals-lstd")


def test_td_errors_without_the_discount(monkeypatch, caught, rewritten_module):
    """TD(lambda) bootstrapping with gamma = 1: it heads for another fixed point (or none)."""
    kernel = rewritten_module(
        solvers._compiled,
        "delta = rewards[t, r] + gamma * next_value - value",
        "delta = rewards[t, r] + next_value - value",
    )
    monkeypatch.setattr(solvers.linear_td, "_compiled", kernel)
    caught("td-lambda-converges")


def test_td_errors_with_the_sign_flipped(monkeypatch, caught, rewritten_module):
    kernel = rewritten_module(
        solvers._compiled,
        "delta = rewards[t, r] + gamma * next_value - value",
        "delta = value - rewards[t, r] - gamma * next_value",
    )
    monkeypatch.setattr(solvers.linear_td, "_compiled", kernel)
    caught("td-lambda-converges")


def test_sampled_lstd_pairing_each_state_with_itself(monkeypatch, caught):
    """Consistent for another fixed point ((1 - gamma) Phi'D Phi theta = Phi'D r), so its error
    to the TD fixed point stalls and the fitted rate goes to 0."""
    original = solvers.linear_td.lstd

    def lstd(transitions, Phi, gamma, **kwargs):
        same = dataclasses.replace(transitions, next_states=transitions.states)
        return original(same, Phi, gamma, **kwargs)

    monkeypatch.setattr(td_claims, "lstd", lstd)
    caught("lstd-converges-at-root-n")


def test_lspi_improving_toward_the_action_of_least_value(monkeypatch, caught):
    """The improvement step greedy for the smallest fitted value (argmin for argmax): the next
    policy then loses against the current one by more than the fit error allows."""

    def least(q, S, A, policy):
        return q.reshape(S, A).argmin(axis=1)

    monkeypatch.setattr(solvers.linear_td, "_greedy_keeping_ties", least)
    caught("lspi-approximate-policy-iteration-bound")
