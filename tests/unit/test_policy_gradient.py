"""Tabular softmax policy gradients: exact against finite differences, the likelihood-ratio
estimators against the exact gradient, the sampler's frequencies, the natural gradient three
ways, baselines, bad input."""

import numpy as np
import pytest

from solvers.policy_gradient import (
    AscentStatus,
    compatible_critic,
    finite_difference_gradient,
    fisher_matrix,
    likelihood_ratio_gradient,
    natural_gradient,
    policy_gradient,
    sample_episodes,
)
from theory.errors import InvalidArgumentError, SolverFailure
from theory.examples import random_mdp


def _model(seed=0, S=5, A=3, gamma=0.8):
    rng = np.random.default_rng(seed)
    return random_mdp(rng, S, A, n_successors=3, gamma=gamma), rng


def test_exact_gradient_matches_finite_differences():
    mdp, rng = _model()
    theta = rng.normal(size=(5, 3))
    exact = policy_gradient(mdp, theta)
    np.testing.assert_allclose(
        finite_difference_gradient(mdp, theta, 1e-5), exact.gradient, atol=1e-8
    )
    np.testing.assert_allclose(exact.occupancy.sum(), 1 / (1 - mdp.gamma), rtol=1e-12)


@pytest.mark.parametrize("estimator", ["reinforce", "gpomdp"])
@pytest.mark.parametrize("baseline", [None, 1.5])
def test_likelihood_ratio_estimates_are_unbiased(estimator, baseline):
    """Mean of 20000 episodes within 5 standard errors of the exact gradient in every component
    (horizon 80: the truncation, 0.8^80, is 1e-8 of it); a constant baseline changes nothing
    on average."""
    mdp, rng = _model(1)
    theta = rng.normal(size=(5, 3))
    exact = policy_gradient(mdp, theta).gradient.ravel()
    episodes = sample_episodes(mdp, theta, rng, 20_000, 80)
    g = likelihood_ratio_gradient(episodes, estimator=estimator, baseline=baseline)
    error = np.abs(g.mean(axis=0) - exact)
    assert (error < 5 * g.std(axis=0) / np.sqrt(len(g)) + 1e-9).all()


def test_gpomdp_has_less_variance_than_reinforce():
    mdp, rng = _model(2)
    theta = rng.normal(size=(5, 3))
    episodes = sample_episodes(mdp, theta, rng, 5000, 60)
    r = likelihood_ratio_gradient(episodes, estimator="reinforce").var(axis=0).sum()
    g = likelihood_ratio_gradient(episodes, estimator="gpomdp").var(axis=0).sum()
    assert g < r


def test_sampled_transitions_follow_the_model():
    mdp, rng = _model(3, S=4, A=2)
    theta = np.zeros((4, 2))
    episodes = sample_episodes(mdp, theta, rng, 50_000, 1, start=0)
    for a in range(2):
        taken = episodes.actions[:, 0] == a
        counts = np.bincount(episodes.states[taken, 1], minlength=4) / taken.sum()
        expected = mdp.P[[a]].toarray().ravel()  # row 0 * A + a
        assert np.abs(counts - expected).max() < 0.02


def test_natural_gradient_three_ways():
    mdp, rng = _model(4)
    theta = 2 * rng.normal(size=(5, 3))
    exact = policy_gradient(mdp, theta)
    closed = natural_gradient(exact)
    np.testing.assert_allclose(compatible_critic(exact), closed, atol=1e-10)
    pinv = np.linalg.pinv(fisher_matrix(exact)) @ exact.gradient.ravel()
    np.testing.assert_allclose(pinv.reshape(5, 3), closed, atol=1e-10)
    np.testing.assert_allclose(
        fisher_matrix(exact) @ closed.ravel(), exact.gradient.ravel(), atol=1e-12
    )


def test_bad_input_is_named():
    mdp, rng = _model(5)
    with pytest.raises(InvalidArgumentError, match=r"theta must hold 15 logits"):
        policy_gradient(mdp, np.zeros(4))
    with pytest.raises(InvalidArgumentError, match="h must be a positive number"):
        finite_difference_gradient(mdp, np.zeros((5, 3)), 0.0)
    episodes = sample_episodes(mdp, np.zeros((5, 3)), rng, 3, 2)
    with pytest.raises(InvalidArgumentError, match="estimator must be one of"):
        likelihood_ratio_gradient(episodes, estimator="vanilla")


def test_finite_horizon_gradient_tends_to_the_discounted_one():
    from solvers.policy_gradient import finite_horizon_gradient

    mdp, rng = _model(6)
    theta = rng.normal(size=(5, 3))
    exact = policy_gradient(mdp, theta)
    for H in (5, 20, 80):
        g, eta = finite_horizon_gradient(mdp, theta, H)
        # the tail gamma^H E[V(s_H)] and its gradient, bounded as in the estimators' claim
        reward_max = np.abs(mdp.R).max()
        spread = (mdp.R.max() - mdp.R.min()) / (1 - mdp.gamma)
        bound = mdp.gamma**H * (H * reward_max + spread) / (1 - mdp.gamma)
        assert np.abs(g - exact.gradient).max() <= bound
        assert abs(eta - exact.objective) <= mdp.gamma**H * reward_max / (1 - mdp.gamma)


def test_optimal_baseline_lowers_reinforce_variance():
    from solvers.policy_gradient import optimal_baseline

    mdp, rng = _model(7)
    theta = rng.normal(size=(5, 3))
    fit = optimal_baseline(sample_episodes(mdp, theta, rng, 20_000, 40))
    episodes = sample_episodes(mdp, theta, rng, 20_000, 40)
    plain = likelihood_ratio_gradient(episodes, estimator="reinforce").var(axis=0)
    based = likelihood_ratio_gradient(episodes, estimator="reinforce", baseline=fit).var(axis=0)
    assert (based <= plain).all()


def test_policy_kl_matches_its_definition_and_its_quadratic_model():
    """The average KL of two softmax policies from their logits, against the definition, and
    against the Fisher quadratic 1/2 t^2 D^T F D for a small step (remainder O(t^3))."""
    from solvers.policy_gradient import policy_kl, softmax_policy

    mdp, rng = _model(3)
    theta = rng.normal(size=(5, 3))
    D = rng.normal(size=(5, 3))
    weights = rng.dirichlet(np.ones(5))
    p, q = softmax_policy(theta), softmax_policy(theta + D)
    direct = weights @ (p * np.log(p / q)).sum(axis=1)
    assert policy_kl(theta, theta + D, weights) == pytest.approx(direct, rel=1e-12)
    exact = policy_gradient(mdp, theta)
    F = fisher_matrix(exact) * (1 - mdp.gamma)  # the normalized occupancy
    t = 1e-4
    quadratic = 0.5 * t**2 * D.ravel() @ F @ D.ravel()
    kl = policy_kl(theta, theta + t * D, (1 - mdp.gamma) * exact.occupancy)
    assert abs(kl - quadratic) < 10 * t**3 * np.abs(D).max() ** 3
    # an action of probability 0 (underflowed) contributes nothing
    saturated = np.array([[0.0, -1000.0]])
    assert policy_kl(saturated, saturated + np.array([[0.0, 5.0]]), [1.0]) == 0.0


def test_softmax_ascent_keeps_its_budget_and_rises_on_the_plateau():
    """Each step's exact KL is the budget; the natural ascent reaches 90 % of V*(0) from the
    plateau, the vanilla one from the same start stalls with the start state's switching
    probability underflowed (state 1 unreachable, its gradient exactly 0)."""
    from solvers.policy_gradient import softmax_ascent, softmax_policy
    from theory.examples import plateau_pair

    mdp, V_star = plateau_pair(0.9, 3.0)
    theta0 = np.array([[0.0, np.log(1e-3)], [np.log(1e-2), 0.0]])
    target = 0.9 * V_star[0]
    natural = softmax_ascent(mdp, theta0, direction="natural", kl=5e-3, target=target, start=0)
    assert natural.reached and not natural.stalled
    np.testing.assert_allclose(natural.kls, 5e-3, rtol=1e-9)
    assert natural.objectives[-1] >= target > natural.objectives[-2]
    vanilla = softmax_ascent(
        mdp, theta0, direction="vanilla", kl=5e-3, target=target, start=0, throw=False
    )
    assert vanilla.stalled and not vanilla.reached and not vanilla.success
    with pytest.raises(SolverFailure, match="softmax_ascent: stalled before the target") as info:
        softmax_ascent(mdp, theta0, direction="vanilla", kl=5e-3, target=target, start=0)
    assert info.value.status is AscentStatus.STALLED
    limited = softmax_ascent(mdp, theta0, target=target, kl=5e-3, max_iter=2, throw=False)
    assert limited.status is AscentStatus.ITERATION_LIMIT and limited.iterations == 2
    assert softmax_policy(vanilla.theta)[0, 1] == 0.0
    assert vanilla.objectives[-1] < target


def test_softmax_ascent_refuses_bad_input():
    from solvers.policy_gradient import softmax_ascent
    from theory.examples import plateau_pair

    mdp, _ = plateau_pair(0.9)
    with pytest.raises(InvalidArgumentError, match="direction must be one of"):
        softmax_ascent(mdp, np.zeros((2, 2)), target=1.0, direction="newton")
    with pytest.raises(InvalidArgumentError, match="kl must be a positive number, got -1"):
        softmax_ascent(mdp, np.zeros((2, 2)), target=1.0, kl=-1)
    with pytest.raises(InvalidArgumentError, match="target must be a finite number"):
        softmax_ascent(mdp, np.zeros((2, 2)), target=None)
    with pytest.raises(InvalidArgumentError, match="theta must be finite"):
        softmax_ascent(mdp, np.array([[0.0, np.inf], [0.0, 0.0]]), target=1.0)


def test_plateau_pair_closed_form_is_the_optimum():
    from checks.references import optimal_solution
    from theory.examples import plateau_pair

    for gamma, r_far in ((0.9, 3.0), (0.9, 0.5), (0.8, 1.1), (0.95, 2.0)):
        mdp, V_star = plateau_pair(gamma, r_far)
        np.testing.assert_allclose(optimal_solution(mdp).V, V_star, rtol=1e-12)


def test_path_natural_gradient_solves_the_path_fisher_system():
    """G_H w = grad eta_H with G_H built from the per-step state distributions, w orthogonal
    to each state's constant direction; eNAC on 200000 episodes lands within 0.01 of it, and
    their sample path Fisher matrix near G_H."""
    from solvers.policy_gradient import (
        episodic_natural_actor_critic,
        finite_horizon_gradient,
        path_natural_gradient,
        sample_fisher_matrix,
        softmax_policy,
    )

    mdp, rng = _model(7, S=4, A=3)
    theta = rng.normal(size=(4, 3))
    H = 6
    w, gradient = path_natural_gradient(mdp, theta, H)
    np.testing.assert_allclose(gradient, finite_horizon_gradient(mdp, theta, H)[0])
    pi, d = softmax_policy(theta), np.full(4, 0.25)
    P = mdp.policy_matrix(pi).toarray()
    G = np.zeros((12, 12))
    for _ in range(H):
        for s in range(4):
            block = np.diag(pi[s]) - np.outer(pi[s], pi[s])
            G[3 * s : 3 * s + 3, 3 * s : 3 * s + 3] += d[s] * block
        d = d @ P
    np.testing.assert_allclose(G @ w.ravel(), gradient.ravel(), atol=1e-12)
    np.testing.assert_allclose(w.sum(axis=1), 0, atol=1e-12)
    episodes = sample_episodes(mdp, theta, rng, 200_000, H)
    estimate, _ = episodic_natural_actor_critic(episodes)
    assert np.abs(estimate - w).max() < 0.01
    # the sample path Fisher matrix: entries of at most H = 6, standard errors below 0.01
    np.testing.assert_allclose(sample_fisher_matrix(episodes), G, atol=0.03)
