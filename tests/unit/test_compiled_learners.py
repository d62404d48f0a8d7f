"""The compiled learners are the Python loops they replace, bit for bit: the same results and
the same draws (each generator left in the state the Python loop leaves it in)."""

import numpy as np
import pytest

import solvers.learning as learning
from theory.errors import InvalidArgumentError
from theory.examples import random_mdp


def _mdp(seed=0, n_states=12, n_actions=3):
    return random_mdp(np.random.default_rng(seed), n_states, n_actions, n_successors=3, gamma=0.9)


def _both(method, mdp, seed, **options):
    """The compiled and the Python loop on the same options and seed: (traces, generators)."""
    out = []
    for run in (learning._run_compiled, learning._run_in_python):
        rng = np.random.default_rng(seed)
        setup, record = learning._setup(mdp, rng, **options)
        out.append((run(mdp, method, setup, rng, record), rng))
    return out


FIELDS = ("Q", "steps", "returns", "actions", "states", "Q_history", "truncated", "greedy_changes")

CASES = {
    "time limit": dict(episodes=40, max_steps=30),
    "recorded": dict(episodes=40, max_steps=30, record=True),
    "schedules and terminal states": dict(
        episodes=40,
        terminal=[0, 5],
        record=True,
        alpha=lambda n: n**-0.6,
        epsilon=lambda n: min(1.0, 5.0 / np.sqrt(n)),
    ),
    "fixed start": dict(episodes=40, terminal=[3], start=2, epsilon=0.3),
    "start distribution and shaping": dict(
        episodes=40,
        max_steps=20,
        start=np.linspace(1.0, 2.0, 12) / np.linspace(1.0, 2.0, 12).sum(),
        potential=np.arange(12.0),
        record=True,
    ),
    # past the record's first capacity (4096 steps) and the tables' first length (1024)
    "long": dict(episodes=300, max_steps=64, alpha=lambda n: n**-0.6, epsilon=1.0, record=True),
    "general shaping, Q0, gamma": dict(
        episodes=30,
        terminal=[1],
        shaping=lambda s, a, s2: 0.1 * (s2 - s) + a,
        Q0=np.linspace(-1, 1, 36).reshape(12, 3),
        gamma=1.0,
        record=True,
    ),
}


@pytest.mark.parametrize("method", ["q", "sarsa"])
@pytest.mark.parametrize("case", list(CASES))
def test_compiled_loop_is_the_python_loop_bit_for_bit(method, case):
    (compiled, rng_c), (python, rng_p) = _both(method, _mdp(), 7, **CASES[case])
    for field in FIELDS:
        a, b = getattr(compiled, field), getattr(python, field)
        assert (a is None) == (b is None), field
        if a is not None:
            assert a.dtype == b.dtype and a.shape == b.shape, field
            assert np.array_equal(a, b), field
    assert compiled.status is python.status
    assert rng_c.bit_generator.state == rng_p.bit_generator.state


def test_an_episode_that_never_ends_stops_both_loops_alike(monkeypatch):
    """Without a time limit an endless episode stops at EPISODE_STEP_CAP (made small here)."""
    monkeypatch.setattr(learning, "EPISODE_STEP_CAP", 50)
    P = np.zeros((4, 2))
    P[0, 0] = P[1, 1] = P[2, 1] = P[3, 1] = 1.0
    from theory.mdp import FiniteMDP

    mdp = FiniteMDP(P, np.array([[1.0, 0.0], [0.0, 0.0]]), 0.9)
    (compiled, _), (python, _) = _both("q", mdp, 1, episodes=20, terminal=[1], start=0, epsilon=0.0)
    assert compiled.status is python.status is learning.LearningStatus.EPISODE_NEVER_ENDED
    assert np.array_equal(compiled.steps, python.steps)
    assert np.array_equal(compiled.Q, python.Q)


def test_a_schedule_outside_the_unit_interval_is_refused_when_reached():
    """The compiled loop tabulates the schedule ahead of time, but refuses a value only at the
    decision that uses it, as the Python loop does."""
    mdp = _mdp()

    def schedule(n):
        return 0.5 if n < 3000 else 2.0

    # 20 episodes of 10 steps: no state reaches its 3000th decision, so no error
    learning.q_learning(
        mdp, episodes=20, max_steps=10, rng=np.random.default_rng(0), epsilon=schedule
    )
    with pytest.raises(InvalidArgumentError, match=r"epsilon\(3000\) must be in \[0, 1\], got 2.0"):
        learning.q_learning(
            mdp, episodes=2000, max_steps=50, rng=np.random.default_rng(0), epsilon=schedule
        )


# -- the compiled loops of solvers.linear_td, against the loops they replace ------------------


def _reference_trajectories(mdp, pi, n, rng, runs, starts):
    """The vectorized sampler the kernel replaced (one numpy step for all runs)."""
    sampler = learning._TransitionSampler(mdp)
    A = mdp.n_actions
    actions_of = None if pi.ndim == 1 else np.cumsum(pi, axis=1)
    states, actions, nexts = (np.empty((runs, n), dtype=np.int64) for _ in range(3))
    s = starts
    for t in range(n):
        u_action, u_next = rng.random(runs), rng.random(runs)
        if actions_of is None:
            a = pi[s]
        else:
            a = np.minimum((actions_of[s] <= u_action[:, None]).sum(axis=1), A - 1)
        states[:, t], actions[:, t] = s, a
        s = nexts[:, t] = sampler.successors(s * A + a, u_next)
    return states, actions, nexts


def _reference_trajectory(mdp, pi, n, rng, s):
    """The one-trajectory Python loop the kernel replaced."""
    sampler = learning._TransitionSampler(mdp)
    A = mdp.n_actions
    actions_of = None if pi.ndim == 1 else np.cumsum(pi, axis=1)
    u_action, u_next = rng.random(n), rng.random(n)
    out = np.empty((3, n), dtype=np.int64)
    for t in range(n):
        if actions_of is None:
            a = int(pi[s])
        else:
            a = min(int(np.searchsorted(actions_of[s], u_action[t], side="right")), A - 1)
        _, nxt = sampler.draw(s * A + a, u_next[t])
        out[:, t] = s, a, nxt
        s = nxt
    return out


def _reference_td_lambda(Phi, data, gamma, lam, steps, replacing, record_every):
    """Online TD(λ), one run at a time, dot products summed left to right."""
    K = Phi.shape[1]
    theta, z, history = np.zeros(K), np.zeros(K), []
    for t in range(len(data)):
        phi, nxt = Phi[data.states[t]], Phi[data.next_states[t]]
        value = next_value = 0.0
        for k in range(K):
            next_value += nxt[k] * theta[k]
        for k in range(K):
            value += phi[k] * theta[k]
        delta = data.rewards[t] + gamma * next_value - value
        z = gamma * lam * z
        if replacing:
            z[phi != 0] = phi[phi != 0]
        else:
            z = z + phi
        theta = theta + steps[t] * delta * z
        if (t + 1) % record_every == 0:
            history.append(theta.copy())
    return theta, np.array(history)


@pytest.mark.parametrize("stochastic", [False, True])
def test_compiled_trajectories_are_the_vectorized_sampler(stochastic):
    from solvers.linear_td import sample_trajectories, sample_transitions

    mdp = _mdp(3, n_states=9, n_actions=4)
    pi = np.random.default_rng(1).dirichlet(np.ones(4), size=9) if stochastic else np.arange(9) % 4
    rng, reference = np.random.default_rng(5), np.random.default_rng(5)
    runs = sample_trajectories(mdp, pi, 300, rng, runs=7)
    expected = _reference_trajectories(mdp, pi, 300, reference, 7, reference.integers(9, size=7))
    for field, want in zip(("states", "actions", "next_states"), expected, strict=True):
        assert np.array_equal(np.stack([getattr(d, field) for d in runs]), want), field
    assert rng.bit_generator.state == reference.bit_generator.state

    rng, reference = np.random.default_rng(6), np.random.default_rng(6)
    one = sample_transitions(mdp, pi, 500, rng, start=2)
    want = _reference_trajectory(mdp, pi, 500, reference, 2)
    assert np.array_equal(np.stack([one.states, one.actions, one.next_states]), want)
    assert rng.bit_generator.state == reference.bit_generator.state


@pytest.mark.parametrize("traces", ["accumulating", "replacing"])
def test_compiled_td_lambda_is_the_per_run_loop(traces):
    from solvers.linear_td import sample_trajectories, td_lambda

    mdp = _mdp(4, n_states=10, n_actions=2)
    Phi = np.random.default_rng(2).normal(size=(10, 3))
    Phi[::3, 1] = 0.0  # zero features: the replacing traces' two branches
    runs = sample_trajectories(mdp, np.zeros(10, dtype=int), 400, np.random.default_rng(3), runs=4)

    def alpha(t):
        return 0.05 / (1 + t / 100) ** 0.7

    steps = [alpha(t) for t in range(1, 401)]
    result = td_lambda(runs, Phi, 0.9, lam=0.7, alpha=alpha, traces=traces, record_every=50)
    single = td_lambda(runs[2], Phi, 0.9, lam=0.7, alpha=alpha, traces=traces, record_every=50)
    for i, data in enumerate(runs):
        theta, history = _reference_td_lambda(Phi, data, 0.9, 0.7, steps, traces == "replacing", 50)
        assert np.array_equal(result.theta[i], theta)
        assert np.array_equal(result.history[:, i], history)
    assert np.array_equal(single.theta, result.theta[2])
    assert np.array_equal(single.history, result.history[:, 2])


# -- the compiled loop of solvers.options, against the Python loop ------------------------------


def _option_runs(method, mdp, options, seed, behaviour="options", **settings):
    from solvers import options as option_learners

    out = []
    for run in (option_learners._learn_compiled, option_learners._learn_in_python):
        rng = np.random.default_rng(seed)
        world, cfg = option_learners._learner_setup(
            mdp, options, deterministic=method == "intra", rng=rng, **settings
        )
        out.append((run(world, cfg, method, behaviour, rng), rng))
    return out


def _option_settings(**settings):
    defaults = dict(
        alpha=0.125, epsilon=0.1, start=None, terminal=None, Q0=None, max_steps=None, gamma=None
    )
    return {**defaults, "snapshots": (), **settings}


def _room_options():
    from theory.options import four_rooms, hallway_options, primitive_options

    domain = four_rooms()
    return domain, primitive_options(domain.mdp) + hallway_options(domain)


OPTION_CASES = {
    "smdp, constant step": (
        "smdp",
        "options",
        dict(episodes=30, start=0, snapshots=(0, 5, 30)),
    ),
    "smdp, schedule, start distribution, time limit": (
        "smdp",
        "options",
        dict(episodes=40, alpha=lambda n: n**-0.6, max_steps=80, snapshots=(10, 40)),
    ),
    "intra, random actions, schedule": (
        "intra",
        "random-actions",
        dict(episodes=20, alpha=lambda n: 1 / (1 + n) ** 0.7, snapshots=(0, 20)),
    ),
    "intra, options": ("intra", "options", dict(episodes=20, epsilon=0.3, max_steps=300)),
}


@pytest.mark.parametrize("case", list(OPTION_CASES))
def test_compiled_option_loop_is_the_python_loop_bit_for_bit(case):
    method, behaviour, settings = OPTION_CASES[case]
    domain, options = _room_options()
    settings = _option_settings(terminal=[domain.goal], **settings)
    if "start distribution" in case:
        settings["start"] = (
            np.linspace(1, 2, domain.mdp.n_states) / np.linspace(1, 2, domain.mdp.n_states).sum()
        )
    (compiled, rng_c), (python, rng_p) = _option_runs(
        method, domain.mdp, options, 11, behaviour, **settings
    )
    for a, b in zip(compiled, python, strict=True):
        assert a.dtype == b.dtype and a.shape == b.shape
        assert np.array_equal(a, b)
    assert rng_c.bit_generator.state == rng_p.bit_generator.state


def test_compiled_option_loop_with_stochastic_option_policies():
    """SMDP Q-learning accepts stochastic option policies (the intra-option learner does not)."""
    from theory.options import Option, primitive_options

    mdp = _mdp(8, n_states=10, n_actions=3)
    pi = np.random.default_rng(9).dirichlet(np.ones(3), size=10)
    wander = Option(initiation=np.ones(10, dtype=bool), termination=np.full(10, 0.3), policy=pi)
    options = primitive_options(mdp) + [wander]
    settings = _option_settings(episodes=25, terminal=[4], snapshots=(25,))
    (compiled, rng_c), (python, rng_p) = _option_runs("smdp", mdp, options, 3, **settings)
    for a, b in zip(compiled, python, strict=True):
        assert np.array_equal(a, b)
    assert rng_c.bit_generator.state == rng_p.bit_generator.state


# -- every kernel, compiled and interpreted -----------------------------------------------------


def _interpreted(module):
    """``module`` executed from its source with numba's ``njit`` as the identity: the kernels
    run as plain Python (numpy scalars and arrays, the same statements)."""
    import types

    fake = types.ModuleType("numba")
    fake.njit = lambda *args, **kwargs: (
        (lambda f: f) if not args or not callable(args[0]) else args[0]
    )
    with open(module.__file__) as file:
        source = file.read().replace("import numba\n", "")
    copy = types.ModuleType(module.__name__)
    copy.numba = fake
    exec(compile(source, module.__file__, "exec"), vars(copy))
    return copy


@pytest.mark.parametrize("algorithm", ["r_max", "e3"])
def test_exploration_kernels_compiled_are_the_kernels_interpreted(algorithm, monkeypatch):
    import solvers._compiled as kernel
    import solvers.exploration as exploration
    from theory.examples import river_swim

    mdp = river_swim(6)
    run = getattr(exploration, algorithm)
    compiled = run(mdp, steps=3000, rng=np.random.default_rng(4), m=5)
    monkeypatch.setattr(exploration, "_compiled", _interpreted(kernel))
    interpreted = run(mdp, steps=3000, rng=np.random.default_rng(4), m=5)
    for field in ("states", "actions", "modes", "known", "optimal"):
        assert np.array_equal(getattr(compiled, field), getattr(interpreted, field)), field
    assert [p.step for p in compiled.plans] == [p.step for p in interpreted.plans]
    assert len(compiled.plans) > 2  # re-plans happened inside the run


def _numpy_lqr_episodes(lqr, K, rng, n, H):
    """The numpy loop the LQR kernel replaced (all episodes one step at a time)."""
    from solvers.policy_gradient import _gaussian_factor

    start = _gaussian_factor(lqr.initial_covariance)
    process = _gaussian_factor(lqr.noise_covariance)
    states = np.empty((n, H, lqr.n_states))
    noises = rng.standard_normal((n, H, lqr.n_controls))
    costs = np.empty((n, H))
    x = rng.standard_normal((n, lqr.n_states)) @ start.T
    for t in range(H):
        u = -x @ K.T + lqr.sigma * noises[:, t]
        states[:, t] = x
        costs[:, t] = ((x @ lqr.Q) * x).sum(axis=1) + ((u @ lqr.R) * u).sum(axis=1)
        x = x @ lqr.A.T + u @ lqr.B.T + rng.standard_normal((n, lqr.n_states)) @ process.T
    return states, noises, costs


def test_compiled_lqr_episodes_draw_as_the_numpy_loop():
    """The same draws (the generators end equal, the exploration noises are equal) and the
    same trajectories to round-off (the kernel sums its small products left to right)."""
    from solvers.policy_gradient import sample_lqr_episodes
    from theory.lqr import LQR

    rng = np.random.default_rng(0)
    A = np.array([[0.9, 0.2, 0.0], [0.0, 0.8, 0.1], [0.1, 0.0, 0.7]])
    B = rng.normal(size=(3, 2))
    lqr = LQR(A, B, np.eye(3), np.eye(2), gamma=0.9, sigma=0.3, noise_covariance=0.1 * np.eye(3))
    K = 0.1 * rng.normal(size=(2, 3))
    ours, reference = np.random.default_rng(7), np.random.default_rng(7)
    episodes = sample_lqr_episodes(lqr, K, ours, 200, 40)
    states, noises, costs = _numpy_lqr_episodes(lqr, K, reference, 200, 40)
    assert ours.bit_generator.state == reference.bit_generator.state
    assert np.array_equal(episodes.noises, noises)
    assert np.array_equal(episodes.states[:, 0], states[:, 0])
    scale = np.abs(states).max(axis=(0, 2), keepdims=True)
    assert np.abs(episodes.states - states).max() <= 1e-12 * scale.max()
    assert np.allclose(episodes.costs, costs, rtol=1e-12, atol=1e-12 * costs.max())
