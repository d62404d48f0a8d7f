"""Exploration schedules of the tabular learners: a callable epsilon is the same learner as a
constant when it is constant, and its values are checked."""

import numpy as np
import pytest

import solvers.learning as learning
from solvers.learning import q_learning, sarsa
from theory.errors import InvalidArgumentError
from theory.examples import random_mdp


@pytest.mark.parametrize("learner", [q_learning, sarsa])
def test_a_constant_schedule_is_the_constant(learner):
    mdp = random_mdp(np.random.default_rng(0), 6, 3, gamma=0.9)
    runs = [
        learner(mdp, episodes=20, rng=np.random.default_rng(1), epsilon=e, max_steps=30)
        for e in (0.3, lambda n: 0.3)
    ]
    np.testing.assert_array_equal(runs[0].Q, runs[1].Q)


def test_a_decaying_schedule_counts_decisions_per_state():
    mdp = random_mdp(np.random.default_rng(2), 4, 2, gamma=0.9)
    seen = []

    def schedule(n):
        seen.append(n)
        return 1.0 / n

    # the Python loop consults the schedule at each decision (the compiled loop tabulates it
    # and is the Python loop bit for bit: test_compiled_learners.py)
    rng = np.random.default_rng(3)
    setup, record = learning._setup(mdp, rng, episodes=3, epsilon=schedule, max_steps=10)
    trace = learning._run_in_python(mdp, "sarsa", setup, rng, record)
    # one decision per step plus the first of each episode, counted per state from 1
    assert len(seen) == trace.steps.sum() + 3
    assert min(seen) == 1 and max(seen) <= len(seen)


def test_a_schedule_outside_zero_one_is_named():
    mdp = random_mdp(np.random.default_rng(4), 4, 2, gamma=0.9)
    with pytest.raises(InvalidArgumentError, match=r"epsilon\(1\) must be in \[0, 1\], got 2"):
        q_learning(mdp, episodes=1, rng=np.random.default_rng(5), epsilon=lambda n: 2, max_steps=5)
