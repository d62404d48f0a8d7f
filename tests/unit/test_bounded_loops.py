"""Every loop a user can start ends: the learners' episodes without a time limit."""

import numpy as np
import pytest

import solvers.learning
from solvers.learning import LearningStatus, q_learning, sarsa
from solvers.options import intra_option_q_learning, smdp_q_learning
from theory.errors import InvalidArgumentError, SolverFailure
from theory.mdp import FiniteMDP
from theory.options import primitive_options


def _loop_or_leave(gamma=0.9):
    """State 0: action 0 stays (reward 1), action 1 moves to the absorbing state 1 (reward 0).
    A greedy learner that values staying never reaches the terminal state."""
    P = np.zeros((4, 2))
    P[0, 0] = P[1, 1] = P[2, 1] = P[3, 1] = 1.0
    return FiniteMDP(P, np.array([[1.0, 0.0], [0.0, 0.0]]), gamma)


LEARNERS = {
    "q_learning": lambda mdp, **kw: q_learning(mdp, alpha=0.5, **kw),
    "sarsa": lambda mdp, **kw: sarsa(mdp, alpha=0.5, **kw),
    "smdp_q_learning": lambda mdp, **kw: smdp_q_learning(mdp, primitive_options(mdp), **kw),
    "intra_option_q_learning": lambda mdp, **kw: intra_option_q_learning(
        mdp, primitive_options(mdp), **kw
    ),
}


@pytest.mark.parametrize("learner", list(LEARNERS))
def test_no_terminal_state_and_no_time_limit_is_refused(learner):
    """With gamma < 1 and neither terminal= nor max_steps, sarsa and smdp_q_learning ran their
    first episode forever (only gamma = 1 was refused)."""
    with pytest.raises(InvalidArgumentError, match="pass terminal= .* or max_steps"):
        LEARNERS[learner](_loop_or_leave(), episodes=2, rng=np.random.default_rng(0), epsilon=0.1)


@pytest.mark.parametrize("learner", list(LEARNERS))
def test_an_episode_that_never_reaches_its_terminal_state_stops_with_its_status(
    learner, monkeypatch
):
    monkeypatch.setattr(solvers.learning, "EPISODE_STEP_CAP", 500)
    mdp = _loop_or_leave()
    kwargs = dict(episodes=3, rng=np.random.default_rng(0), epsilon=0.0, terminal=[1], start=0)
    Q0 = np.array([[5.0, 0.0], [0.0, 0.0]])  # staying looks best, and stays best (value 10)
    result = LEARNERS[learner](mdp, Q0=Q0, throw=False, **kwargs)
    assert result.status is LearningStatus.EPISODE_NEVER_ENDED
    assert result.truncated[0] and result.steps[0] == 500
    with pytest.raises(SolverFailure, match="without reaching a terminal state"):
        LEARNERS[learner](mdp, Q0=Q0, **kwargs)


@pytest.mark.parametrize("learner", list(LEARNERS))
def test_a_time_limit_still_truncates_without_failing(learner):
    mdp = _loop_or_leave()
    Q0 = np.array([[5.0, 0.0], [0.0, 0.0]])
    result = LEARNERS[learner](
        mdp, Q0=Q0, episodes=3, rng=np.random.default_rng(0), epsilon=0.0, start=0, max_steps=50
    )
    assert result.status is LearningStatus.COMPLETED and result.truncated.all()
