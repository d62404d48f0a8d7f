"""Teeth of the tabular-learning claims: Q-learning that bootstraps from the next action
taken instead of the max (Sarsa under random behaviour), learners that forget the discount,
and a GLIE schedule whose decision count never advances."""

import dataclasses

import checks.claims.learning as learning_claims
import solvers.learning


def test_q_learning_without_the_max(monkeypatch, caught):
    monkeypatch.setattr(learning_claims, "q_learning", solvers.learning.sarsa)
    caught("q-learning-converges")


def _undiscounted(monkeypatch):
    original = solvers.learning._settings

    def settings(mdp, **options):
        return dataclasses.replace(original(mdp, **options), gamma=1.0)

    monkeypatch.setattr(solvers.learning, "_settings", settings)


def test_q_learning_without_the_discount(monkeypatch, caught):
    _undiscounted(monkeypatch)
    caught("q-learning-converges")


def test_sarsa_without_the_discount(monkeypatch, caught):
    _undiscounted(monkeypatch)
    caught("sarsa-converges-under-glie")


def test_glie_schedule_whose_count_never_advances(monkeypatch, caught):
    """The schedule always sees its first decision: epsilon stays at 1, so Sarsa evaluates the
    uniformly random policy instead of improving it."""
    original = solvers.learning._exploration

    def exploration(schedule, n):
        return original(schedule, 1)

    monkeypatch.setattr(solvers.learning, "_exploration", exploration)
    caught("sarsa-converges-under-glie")


def test_sarsa_bootstrapping_from_the_max(monkeypatch, caught):
    """Sarsa with Q-learning's target: under GLIE both reach Q*, so only the fixed-epsilon
    claim, whose limit is Q^eps, can tell them apart."""
    monkeypatch.setattr(learning_claims, "sarsa", solvers.learning.q_learning)
    caught("sarsa-fixed-epsilon-converges-to-soft-optimum")


def test_sarsa_bootstrapping_from_the_action_just_taken(monkeypatch, caught, rewritten):
    """Q(s', a) for Q(s', a'): the bootstrap reads the action of the current step."""
    current = rewritten(solvers.learning, "_run", "bootstrap = Qs[s2][a2]", "bootstrap = Qs[s2][a]")
    monkeypatch.setattr(solvers.learning, "_run", current)
    caught("sarsa-fixed-epsilon-converges-to-soft-optimum")


def test_episode_time_limit_off_by_one(monkeypatch, caught, rewritten):
    """The episode loop run while ``t <= limit``: every time-limited episode one step too
    long. No error a statistical decision sees moves; the learners' step counts do."""
    import solvers.learning

    longer = rewritten(solvers.learning, "_run", "and t < limit:", "and t <= limit:")
    monkeypatch.setattr(solvers.learning, "_run", longer)
    caught("q-learning-converges")
