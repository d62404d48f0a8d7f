"""Bad input, as a table: (call, the error class, the text the message must contain). Every
message names the argument and echoes the value; no raw numpy or solver error reaches the
user, and nothing is silently coerced (complex to real, a string to a number, NaN tolerances)."""

import numpy as np
import pytest

from solvers.alp import SampledALPSolver, approximate_lp
from solvers.bellman_lp import bellman_lp
from solvers.dp import policy_iteration, value_iteration
from solvers.learning import q_learning, sarsa
from solvers.lp import LinearProgram, solve_lp
from solvers.pomdp import memoryless_value, prune
from solvers.pomdp import value_iteration as pomdp_value_iteration
from solvers.scenario import ScenarioSolver, interval_problem
from solvers.steps import (
    gradient_step,
    log_sum_exp_objective,
    natural_gradient_step,
    newton_step,
    steepest_ascent,
)
from theory.divergence import Bernoulli, Categorical, Gaussian
from theory.errors import InvalidArgumentError, InvalidModelError
from theory.examples import forest_management, random_mdp, two_state_choice
from theory.mdp import FiniteMDP
from theory.pomdp import FinitePOMDP, tiger
from theory.shaping import potential_term

P_ASS = np.zeros((2, 2, 2))
P_ASS[:, :, 0] = 1.0
R = np.zeros((2, 2))
MDP, _ = two_state_choice(0.9)
TINY_LP = LinearProgram([1.0], A_ub=[[-1.0]], b_ub=[0.0])
RNG = np.random.default_rng(0)
OBJECTIVE = log_sum_exp_objective(np.eye(2), np.zeros(2), np.eye(2))
TIGER = tiger()


def _td_lambda(**options):
    from solvers.linear_td import sample_transitions, td_lambda

    data = sample_transitions(MDP, [0, 0], 10, np.random.default_rng(0))
    return td_lambda(data, np.eye(2), 0.9, lam=0.5, **options)


def _cloning(**options):
    from solvers.imitation import behavioural_cloning
    from solvers.linear_td import sample_transitions

    demonstration = sample_transitions(MDP, [0, 0], 5, np.random.default_rng(0))
    return behavioural_cloning(MDP, [demonstration], **options)


def _finite_difference(**options):
    from solvers.policy_gradient import finite_difference_gradient

    return finite_difference_gradient(MDP, np.zeros((2, 2)), **options)


def _pairs(mu):
    from solvers.linear_td import expected_pair_transitions

    return expected_pair_transitions(MDP, mu)


def _smdp(**options):
    from solvers.options import smdp_q_learning
    from theory.options import primitive_options

    return smdp_q_learning(MDP, primitive_options(MDP), episodes=2, rng=RNG, max_steps=5, **options)


def _unstabilizable_lqr():
    from theory.lqr import LQR

    return LQR(np.array([[2.0]]), np.array([[0.0]]), np.eye(1), np.eye(1), gamma=0.99, sigma=1.0)


def _lspi(Phi):
    from solvers.linear_td import expected_pair_transitions, lspi

    return lspi(expected_pair_transitions(MDP, np.full((2, 2), 0.25)), Phi, 0.9, 2)


def _pbvi(beliefs):
    from solvers.pomdp import pbvi

    return pbvi(TIGER, beliefs, 2)


def _e3_defaults(**options):
    from solvers.exploration import e3_defaults

    return e3_defaults(MDP, **options)


def _lstd_with_two_feature_rows():
    from solvers.linear_td import Transitions, lstd

    data = Transitions(
        states=np.array([0, 2]),
        actions=np.array([0, 0]),
        rewards=np.array([1.0, 0.0]),
        next_states=np.array([1, 0]),
    )
    return lstd(data, np.eye(2), 0.9)


def _belief_tree(horizon):
    from solvers.pomdp import belief_tree_value

    return belief_tree_value(TIGER, TIGER.initial, horizon)


CASES = {
    "complex P in from_dense": (
        lambda: FiniteMDP.from_dense(P_ASS + 0j, R, 0.9),
        InvalidModelError,
        "P must be real-valued",
    ),
    "complex P": (lambda: FiniteMDP(np.eye(2) + 0j, R, 0.9), InvalidModelError, "P must be real"),
    "atol NaN": (
        lambda: FiniteMDP.from_dense(P_ASS, R, 0.9, atol=float("nan")),
        InvalidModelError,
        "atol must be a finite number >= 0, got nan",
    ),
    "negative atol": (
        lambda: FiniteMDP(np.eye(2), R, 0.9, atol=-1e-9),
        InvalidModelError,
        "atol must be a finite number >= 0",
    ),
    "gamma as a string": (
        lambda: FiniteMDP.from_dense(P_ASS, R, "0.9"),
        InvalidModelError,
        "gamma must be a real number in [0, 1), got '0.9'",
    ),
    "gamma True": (lambda: FiniteMDP(np.eye(2), R, True), InvalidModelError, "gamma must be"),
    "gamma 1": (lambda: FiniteMDP(np.eye(2), R, 1.0), InvalidModelError, "outside [0, 1)"),
    "ragged R": (
        lambda: FiniteMDP(np.eye(2), [[0.0, 1.0], [2.0]], 0.9),
        InvalidModelError,
        "R must be a rectangular array",
    ),
    "string R": (
        lambda: FiniteMDP(np.eye(2), [["a"], ["b"]], 0.9),
        InvalidModelError,
        "R must be an array of real numbers, got [['a'], ['b']]",
    ),
    "string P in from_dense": (
        lambda: FiniteMDP.from_dense([["x"]], R, 0.9),
        InvalidModelError,
        "P must be an array of real numbers",
    ),
    "P rows not summing to 1": (
        lambda: FiniteMDP(np.full((2, 2), 0.4), np.zeros((2, 1)), 0.9),
        InvalidModelError,
        "sums to 0.8",
    ),
    "greedy of a string": (
        lambda: MDP.greedy("ab"),
        InvalidModelError,
        "V must be an array of real numbers, got 'ab'",
    ),
    "bellman of a wrong shape": (
        lambda: MDP.bellman(np.zeros(3)),
        InvalidModelError,
        "V must have shape (2,), got (3,)",
    ),
    "evaluate a float policy vector": (
        lambda: MDP.evaluate(np.zeros(2)),
        InvalidModelError,
        "must be an integer vector",
    ),
    "n_states as a string": (
        lambda: random_mdp(np.random.default_rng(0), "x", 2),
        InvalidArgumentError,
        "n_states must be an integer >= 1, got 'x'",
    ),
    "rng not a Generator": (
        lambda: random_mdp(0, 3, 2),
        InvalidArgumentError,
        "rng must be a numpy.random.Generator",
    ),
    "LP objective of strings": (
        lambda: LinearProgram(["a"]),
        InvalidArgumentError,
        "c must be an array of real numbers, got ['a']",
    ),
    "LP matrix of strings": (
        lambda: LinearProgram([1.0], A_ub=[["a"]], b_ub=[0.0]),
        InvalidArgumentError,
        "A_ub must be an array of real numbers",
    ),
    "LP right-hand side complex": (
        lambda: LinearProgram([1.0], A_ub=[[1.0]], b_ub=[1j]),
        InvalidArgumentError,
        "b_ub must be real-valued",
    ),
    "LP backend unknown": (
        lambda: solve_lp(TINY_LP, "gurobi"),
        InvalidArgumentError,
        "backend must be one of",
    ),
    "CVXPY option unknown": (
        lambda: solve_lp(TINY_LP, "cvxpy", options={"nosuch_option": 1}),
        InvalidArgumentError,
        "rejected the options ['nosuch_option']",
    ),
    "CVXPY solver not installed": (
        lambda: solve_lp(TINY_LP, "cvxpy", options={"solver": "NOSUCH"}),
        InvalidArgumentError,
        "options['solver'] = 'NOSUCH' is not an installed CVXPY solver",
    ),
    "HiGHS option unknown": (
        lambda: solve_lp(TINY_LP, "highs", options={"nosuch_option": 1}),
        InvalidArgumentError,
        "HiGHS rejected option nosuch_option",
    ),
    "Clarabel setting unknown": (
        lambda: solve_lp(TINY_LP, "clarabel", options={"nosuch": 1}),
        InvalidArgumentError,
        "Clarabel has no setting 'nosuch'",
    ),
    "Bellman LP backend unknown": (
        lambda: bellman_lp(MDP, backend="glpk"),
        InvalidArgumentError,
        "backend must be one of",
    ),
    "Bellman LP weights of a wrong shape": (
        lambda: bellman_lp(MDP, np.ones(3)),
        InvalidArgumentError,
        "c must have shape (2,), got (3,)",
    ),
    "ALP features of a wrong shape": (
        lambda: approximate_lp(MDP, np.ones((3, 1))),
        InvalidArgumentError,
        "Phi must have shape (n_states, K)",
    ),
    "value iteration tolerance 0": (
        lambda: value_iteration(MDP, tol=0.0),
        InvalidArgumentError,
        "tol must be a positive finite number, got 0.0",
    ),
    "policy iteration max_iter as a float": (
        lambda: policy_iteration(MDP, max_iter=2.5),
        InvalidArgumentError,
        "max_iter must be a positive integer, got 2.5",
    ),
    "learner start outside the states": (
        lambda: q_learning(MDP, episodes=5, rng=RNG, start=7),
        InvalidArgumentError,
        "start must be states in 0..1, got 7",
    ),
    "learner start distribution not summing to 1": (
        lambda: q_learning(MDP, episodes=5, rng=RNG, start=[0.5, 0.6]),
        InvalidArgumentError,
        "start must be a state in 0..1 or a distribution over the 2 states",
    ),
    "learner terminal outside the states": (
        lambda: sarsa(MDP, episodes=5, rng=RNG, start=0, terminal=[9]),
        InvalidArgumentError,
        "terminal must be states in 0..1, got 9 (in [9])",
    ),
    "learner terminal as floats": (
        lambda: sarsa(MDP, episodes=5, rng=RNG, start=0, terminal=[1.5]),
        InvalidArgumentError,
        "terminal must be state indices (integers), got [1.5]",
    ),
    "learner max_steps 0": (
        lambda: sarsa(MDP, episodes=5, rng=RNG, start=0, max_steps=0),
        InvalidArgumentError,
        "max_steps must be a positive integer or None, got 0",
    ),
    "learner epsilon as a string": (
        lambda: sarsa(MDP, episodes=5, rng=RNG, start=0, epsilon="0.1"),
        InvalidArgumentError,
        "epsilon must be a real number, got '0.1'",
    ),
    "learner Q0 of strings": (
        lambda: q_learning(MDP, episodes=5, rng=RNG, start=0, Q0=[["a", "b"], ["c", "d"]]),
        InvalidArgumentError,
        "Q0 must be an array of real numbers",
    ),
    "scenario solver rng as an int": (
        lambda: ScenarioSolver(interval_problem()).solve(3, 10),
        InvalidArgumentError,
        "rng must be a numpy.random.Generator, got int",
    ),
    "scenario solver N 0": (
        lambda: ScenarioSolver(interval_problem()).solve(RNG, 0),
        InvalidArgumentError,
        "N must be a positive integer, got 0",
    ),
    "scenario solver of a name": (
        lambda: ScenarioSolver("interval"),
        InvalidArgumentError,
        "problem must be a ScenarioProblem, got str",
    ),
    "sampled ALP solver m 0": (
        lambda: SampledALPSolver(MDP, np.ones((2, 1)), box=1.0).solve(RNG, 0),
        InvalidArgumentError,
        "m must be a positive integer, got 0",
    ),
    "sampled ALP solver box 0": (
        lambda: SampledALPSolver(MDP, np.ones((2, 1)), box=0.0),
        InvalidArgumentError,
        "box must be a positive number, got 0.0",
    ),
    "step at a point of strings": (
        lambda: gradient_step(OBJECTIVE, "ab"),
        InvalidArgumentError,
        "x must be an array of real numbers, got 'ab'",
    ),
    "step at a point of the wrong length": (
        lambda: gradient_step(OBJECTIVE, np.zeros(3)),
        InvalidArgumentError,
        "x must have length 2 (the objective's), got 3",
    ),
    "step size NaN": (
        lambda: gradient_step(OBJECTIVE, np.zeros(2), step_size=float("nan")),
        InvalidArgumentError,
        "step_size must be finite, got nan",
    ),
    "Newton step at NaN": (
        lambda: newton_step(OBJECTIVE, [np.nan, 0.0]),
        InvalidArgumentError,
        "x must be finite",
    ),
    "natural step with a metric of the wrong size": (
        lambda: natural_gradient_step(OBJECTIVE, np.zeros(2), np.eye(3), eps=0.1),
        InvalidArgumentError,
        "metric must be 2 x 2 (the gradient's length), got 3 x 3",
    ),
    "natural step with a metric that is not positive definite": (
        lambda: natural_gradient_step(OBJECTIVE, np.zeros(2), -np.eye(2), eps=0.1),
        InvalidArgumentError,
        "metric is not positive definite",
    ),
    "natural step with both eps and step_size": (
        lambda: natural_gradient_step(OBJECTIVE, np.zeros(2), np.eye(2), eps=0.1, step_size=1.0),
        InvalidArgumentError,
        "give exactly one of eps and step_size, got eps=0.1, step_size=1.0",
    ),
    "steepest ascent of a string gradient": (
        lambda: steepest_ascent("ab"),
        InvalidArgumentError,
        "g must be an array of real numbers",
    ),
    "steepest ascent with eps 0": (
        lambda: steepest_ascent(np.ones(2), eps=0.0),
        InvalidArgumentError,
        "eps must be positive, got 0.0",
    ),
    "steepest ascent with a metric of the wrong size": (
        lambda: steepest_ascent(np.ones(2), np.eye(3)),
        InvalidArgumentError,
        "metric must be 2 x 2 (g's length), got 3 x 3",
    ),
    "test objective with mismatched c": (
        lambda: log_sum_exp_objective(np.eye(2), np.zeros(3), np.eye(2)),
        InvalidArgumentError,
        "c must have shape (2,) (M's rows), got (3,)",
    ),
    "Bernoulli mean outside [0, 1]": (
        lambda: Bernoulli().kl(1.5, 0.5),
        InvalidArgumentError,
        "t must be a probability in [0, 1] in the mean parameterization, got 1.5",
    ),
    "Categorical with one outcome": (
        lambda: Categorical(1),
        InvalidArgumentError,
        "n_outcomes must be an integer >= 2, got 1",
    ),
    "Gaussian with a singular covariance": (
        lambda: Gaussian(np.zeros((1, 1))),
        InvalidArgumentError,
        "cov must be positive definite",
    ),
    "potential term with gamma 2": (
        lambda: potential_term(np.zeros(2), 2.0),
        InvalidArgumentError,
        "gamma must be in [0, 1], got 2.0",
    ),
    "forest fire probability 2": (
        lambda: forest_management(p=2.0),
        InvalidArgumentError,
        "p must be a probability in [0, 1], got 2.0",
    ),
    "POMDP of something that is not an MDP": (
        lambda: FinitePOMDP("mdp", np.ones((4, 1))),
        InvalidArgumentError,
        "mdp must be a FiniteMDP, got str",
    ),
    "POMDP observations as strings": (
        lambda: FinitePOMDP(MDP, [["a"], ["b"], ["c"], ["d"]]),
        InvalidModelError,
        "O must be",
    ),
    "POMDP O row not summing to 1": (
        lambda: FinitePOMDP(MDP, np.full((4, 2), 0.4)),
        InvalidModelError,
        "O[s'=0, a=0] sums to 0.8, expected 1 within atol=1e-10",
    ),
    "POMDP initial belief negative": (
        lambda: FinitePOMDP(MDP, np.ones((4, 1)), initial=[1.5, -0.5]),
        InvalidModelError,
        "initial[1] = -0.5 is not a probability",
    ),
    "POMDP names of the wrong length": (
        lambda: FinitePOMDP(MDP, np.ones((4, 1)), names={"states": ["a"]}),
        InvalidModelError,
        "names['states'] has 1 entries, expected 2",
    ),
    "POMDP spec not a dict": (
        lambda: FinitePOMDP.from_spec([1, 2]),
        InvalidModelError,
        "spec must be a dict, got list",
    ),
    "POMDP spec missing keys": (
        lambda: FinitePOMDP.from_spec({"states": ["a"]}),
        InvalidModelError,
        "spec is missing ['actions', 'discount'",
    ),
    "POMDP from_dense O of the wrong shape": (
        lambda: FinitePOMDP.from_dense(P_ASS, R, np.ones((2, 3, 1)), 0.9),
        InvalidModelError,
        "O must have shape (A, S, Z) = (2, 2, Z) (O[a, s', o]), got (2, 3, 1)",
    ),
    "belief not summing to 1": (
        lambda: TIGER.update([0.5, 0.6], 0, 0),
        InvalidArgumentError,
        "beliefs[0] sums to 1.1, expected 1 within atol=1e-09",
    ),
    "belief of the wrong length": (
        lambda: TIGER.update([1.0], 0, 0),
        InvalidArgumentError,
        "beliefs must have shape (S,) or (n, S) with S=2, got (1, 1)",
    ),
    "belief update action out of range": (
        lambda: TIGER.update([0.5, 0.5], 3, 0),
        InvalidArgumentError,
        "action must be in [0, 3), got 3",
    ),
    "belief update observation out of range": (
        lambda: TIGER.update([0.5, 0.5], 0, 2),
        InvalidArgumentError,
        "observation must be in [0, 2), got 2",
    ),
    "belief update observations of the wrong length": (
        lambda: TIGER.update([[0.5, 0.5]], 0, np.array([0, 1])),
        InvalidArgumentError,
        "observation must be an int or 1 ints (one per belief)",
    ),
    "tiger accuracy 2": (
        lambda: tiger(accuracy=2.0),
        InvalidArgumentError,
        "accuracy must be in [0, 1], got 2.0",
    ),
    "POMDP value iteration horizon 0": (
        lambda: pomdp_value_iteration(TIGER, 0),
        InvalidArgumentError,
        "horizon must be a positive integer, got 0",
    ),
    "POMDP value iteration of an MDP": (
        lambda: pomdp_value_iteration(MDP, 2),
        InvalidArgumentError,
        "pomdp must be a FinitePOMDP, got FiniteMDP",
    ),
    "POMDP value iteration unknown backend": (
        lambda: pomdp_value_iteration(TIGER, 2, backend="glpk"),
        InvalidArgumentError,
        "backend must be one of ('highs', 'clarabel', 'cvxpy'), got 'glpk'",
    ),
    "unpruned enumeration beyond max_vectors": (
        lambda: pomdp_value_iteration(TIGER, 4, prune_vectors=False),
        InvalidArgumentError,
        "more than max_vectors=2000000; prune, or lower the horizon",
    ),
    "prune of an empty set": (
        lambda: prune(np.zeros((0, 2))),
        InvalidArgumentError,
        "vectors must be a non-empty (m, S) array, got (0, 2)",
    ),
    # issue 33, item 7: accepted before, or a raw error
    "TD(lambda) with a negative step": (
        lambda: _td_lambda(alpha=-0.01),
        InvalidArgumentError,
        "alpha must be a finite number > 0, got -0.01",
    ),
    "behavioural cloning with NaN smoothing": (
        lambda: _cloning(smoothing=float("nan")),
        InvalidArgumentError,
        "smoothing must be a finite number >= 0, got nan",
    ),
    "finite differences below the logits' resolution": (
        lambda: _finite_difference(h=1e-300),
        InvalidArgumentError,
        "h=1e-300 is below the resolution of the logits",
    ),
    "negative pair weights for LSTDQ's exact data": (
        lambda: _pairs(np.array([[0.5, -0.1], [0.3, 0.3]])),
        InvalidArgumentError,
        "mu[0, 1] = -0.1",
    ),
    "SMDP Q-learning from a NaN Q0": (
        lambda: _smdp(Q0=np.full((2, 2), np.nan)),
        InvalidArgumentError,
        "Q0 must be finite, got Q0[0, 0] = nan",
    ),
    "optimal gain of an LQR that cannot be stabilized": (
        lambda: _unstabilizable_lqr().optimal_gain(),
        InvalidModelError,
        "the LQR has no stabilizing optimal gain",
    ),
    "LSPI with NaN features": (
        lambda: _lspi(np.full((4, 2), np.nan)),
        InvalidArgumentError,
        "Phi must be finite",
    ),
    "PBVI with no beliefs": (
        lambda: _pbvi(np.zeros((0, 2))),
        InvalidArgumentError,
        "beliefs must hold at least one belief, got none",
    ),
    "E3 defaults at accuracy 0": (
        lambda: _e3_defaults(epsilon=0),
        InvalidArgumentError,
        "epsilon must be a finite number > 0, got 0",
    ),
    "LSTD with features for fewer states than the data visit": (
        lambda: _lstd_with_two_feature_rows(),
        InvalidArgumentError,
        "transitions.states visits state 2, but Phi has 2 rows (states 0..1): the features need",
    ),
    "a belief tree too deep for memory": (
        lambda: _belief_tree(12),
        InvalidArgumentError,
        "holds up to 362,797,056 beliefs at its last level",
    ),
    "memoryless policy of the wrong length": (
        lambda: memoryless_value(TIGER, [0, 1], 2),
        InvalidArgumentError,
        "policy must be 3 ints (start, then one per observation)",
    ),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input_is_a_named_error(case):
    call, error, text = CASES[case]
    with pytest.raises(error) as info:
        call()
    assert text in str(info.value)
