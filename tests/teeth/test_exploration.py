"""Teeth of the exploration claims: a simulation lemma whose exact form evaluates the
transition term at V instead of V', whose bound forgets the horizon factor 1/(1 - gamma), or
whose transition term drops its discount, its half or takes the span as a sum,
an L1 concentration radius whose exponent is read as 2 n eps^2, R-max's epsilon_P normalised
over the wrong axis, R-max routing its unknown
pairs to a pessimistic value, and E3 with an escape probability that looks one step ahead, its
escape test reversed, or wandering that repeats the most tried action."""

import dataclasses
import math

import numpy as np
import pytest

import checks.claims.exploration as exploration_claims
import solvers._compiled
import solvers.exploration
import theory.exploration
from theory.policy_system import solve_policy_system


def test_simulation_lemma_with_the_transition_term_at_v(monkeypatch, caught):
    """(I - gamma P)^-1 [dR + gamma (P - P') V] mixes the two forms of the identity (V belongs
    with P', V' with P)."""
    original = theory.exploration.simulation_lemma

    def lemma(mdp, other, pi):
        result = original(mdp, other, pi)
        P, P2 = mdp.policy_matrix(pi), other.policy_matrix(pi)
        V = mdp.evaluate(pi)
        rhs = mdp.policy_reward(pi) - other.policy_reward(pi) + mdp.gamma * ((P - P2) @ V)
        wrong = solve_policy_system(P, rhs, mdp.gamma).V
        return dataclasses.replace(result, identity=wrong)

    monkeypatch.setattr(exploration_claims, "simulation_lemma", lemma)
    caught("simulation-lemma-bound")


def test_simulation_lemma_bound_without_the_horizon_factor(monkeypatch, caught):
    original = theory.exploration.simulation_lemma

    def lemma(mdp, other, pi):
        result = original(mdp, other, pi)
        return dataclasses.replace(result, bound=result.bound * (1 - mdp.gamma))

    monkeypatch.setattr(exploration_claims, "simulation_lemma", lemma)
    caught("simulation-lemma-bound")


@pytest.mark.parametrize(
    "old, new",
    [
        ("gamma * epsilon_P * span / 2", "epsilon_P * span / 2"),  # the discount dropped
        ("epsilon_P * span / 2)", "epsilon_P * span)"),  # the half forgotten
        ("V2.max() - V2.min()", "V2.max() + V2.min()"),  # the span as a sum
    ],
    ids=["without-gamma", "without-the-half", "span-as-a-sum"],
)
def test_simulation_lemma_bound_with_its_transition_term_miscomputed(
    monkeypatch, caught, rewritten, old, new
):
    """A looser bound still holds everywhere: only the family that attains it with the
    transition term (tight-transitions) sees it."""
    lemma = rewritten(theory.exploration, "simulation_lemma", old, new)
    monkeypatch.setattr(exploration_claims, "simulation_lemma", lemma)
    caught("simulation-lemma-bound")


def test_l1_radius_with_the_exponent_read_as_two_n_epsilon_squared(monkeypatch, caught):
    """exp(-2 n eps^2) for exp(-n eps^2 / 2): the radius comes out half as large."""

    def radius(n, k, delta):
        return math.sqrt(math.log((2.0**k - 2) / delta) / (2.0 * n)) if k > 1 else 0.0

    monkeypatch.setattr(exploration_claims, "l1_deviation_bound", radius)
    caught("empirical-model-concentration")


def test_r_max_epsilon_p_normalised_over_the_wrong_axis(monkeypatch, caught, rewritten):
    """The empirical rows divided by column sums: a larger epsilon_P, which only widened the
    slack while the claim read it from the plan."""
    l1_error = rewritten(
        solvers.exploration,
        "_l1_error",
        "sum(axis=1, keepdims=True)",
        "sum(axis=0, keepdims=True)",
    )
    monkeypatch.setattr(solvers.exploration, "_l1_error", l1_error)
    caught("rmax-optimism")


def test_r_max_routing_unknown_pairs_to_the_smallest_reward(monkeypatch, caught):
    """Pessimism instead of optimism: unknown pairs lead to an absorbing state worth R_min."""
    original = solvers.exploration._model

    def model(counts, rewards, known, r_max, gamma, true_P=None):
        return original(
            counts, rewards, known, float(rewards.min(initial=0.0)) - 1.0, gamma, true_P
        )

    monkeypatch.setattr(solvers.exploration, "_model", model)
    caught("rmax-optimism")


def test_e3_escape_probability_that_does_not_look_beyond_one_step(monkeypatch, caught):
    """Backward induction that never propagates: every horizon gets the one-step escape
    probability, so a known set left only through a longer path looks closed."""

    def escape(inside, leaving, horizon):
        best = leaving.argmax(axis=0)
        return leaving.max(axis=0), np.tile(best, (horizon, 1))

    monkeypatch.setattr(solvers.exploration, "_escape", escape)
    caught("e3-explores-then-exploits")


def test_e3_with_the_escape_test_reversed(monkeypatch, caught):
    """Exploits where escaping is likely and explores where it is not."""
    original = solvers.exploration._lookups

    def lookups(plan, S, escape_threshold):
        explores, actions, values, explore_actions = original(plan, S, escape_threshold)
        known = set(plan.states.tolist())
        flipped = np.array([(not e) if s in known else e for s, e in enumerate(explores)])
        return flipped, actions, values, explore_actions

    monkeypatch.setattr(solvers.exploration, "_lookups", lookups)
    caught("e3-explores-then-exploits")


def test_e3_wandering_with_the_most_tried_action(monkeypatch, caught, rewritten_module):
    """max for min: wandering repeats the action tried most, the others are never tried, the
    state never becomes known, and wandering does not stop."""
    kernel = rewritten_module(
        solvers._compiled, "if tries[j] < tries[best]:", "if tries[j] > tries[best]:"
    )
    monkeypatch.setattr(solvers.exploration, "_compiled", kernel)
    caught("e3-explores-then-exploits")


def test_r_max_sample_complexity_with_pessimistic_unknown_pairs(monkeypatch, caught):
    """Unknown pairs worth nothing: R-max settles on the small reward at hand and never swims
    to the far end, so its non-optimal steps fill the budget."""
    original = solvers.exploration._model

    def model(counts, rewards, known, r_max, gamma, true_P=None):
        return original(counts, rewards, known, 0.0, gamma, true_P)

    monkeypatch.setattr(solvers.exploration, "_model", model)
    caught("rmax-sample-complexity-polynomial")


def test_r_max_replaced_by_epsilon_greedy_q_learning(monkeypatch, caught):
    """R-max's counts replaced by the ε-greedy Q-learning baseline's, which sit at the budget:
    an earlier version decided an exponent at most 3, which counts proportional to the budget
    (5 m n^2, exponent 2) met."""
    from types import SimpleNamespace

    def q_learning_counts(mdp, *, steps, rng, m, epsilon, audit):
        trace = exploration_claims.q_learning(
            mdp, episodes=1, rng=rng, start=0, max_steps=steps, record=True
        )
        count = exploration_claims.greedy_non_optimal_steps(
            mdp, trace.states, trace.greedy_changes, epsilon=epsilon
        )
        return SimpleNamespace(non_optimal_steps=count, optimal=[False])

    monkeypatch.setattr(exploration_claims, "r_max", q_learning_counts)
    caught("rmax-sample-complexity-polynomial")


def test_e3_exploiting_with_a_fixed_action(monkeypatch, caught, rewritten):
    """The exploitation policy "always the first action" instead of the exploitation MDP's
    optimum: on the deterministic families the true loss is then far above beta."""
    fixed = rewritten(
        solvers.exploration,
        "e3",
        "policy = model.policy[:K]",
        "policy = np.zeros(K, dtype=np.int64)",
    )
    monkeypatch.setattr(exploration_claims, "e3", fixed)
    caught("e3-explores-then-exploits")
