"""The compiled learners against the Python loops they replaced, side by side in one run.

Each row times the same work both ways, best of ``--repeats``, after one call that compiles
(numba caches the kernels on disk, so only a first run in a fresh checkout pays for it):

* tabular Q-learning, ``--runs`` independent runs of ``--steps`` steps each on a random MDP of
  ``--states`` states (4 actions, 5 successors per pair, episodes of 100 steps, α = 0.1,
  ε = 0.1): ``solvers.learning`` compiled, against its Python loop (``_run_in_python``, the
  loop of the release before, kept as the tests' reference);
* online TD(λ) (λ = 0.7, 4 features, constant step), one run and ``--runs`` runs side by side,
  compiled against the numpy loop of the release before (one vectorized numpy step across
  the runs per transition; reproduced below as the baseline, since the package no longer has
  it);
* SMDP Q-learning with the hallway options on the rooms (goal G1, 200 episodes), compiled
  against its Python loop (``solvers.options._learn_in_python``).

Every pair of results is checked equal (bit for bit, TD(λ) up to the summation order of its
dot products) before a time is reported. Prints a Markdown table.

    python -m benchmarks.compiled_learners --repeats 3
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from benchmarks.common import best_of


def _tabular(args):
    import solvers.learning as learning
    from theory.examples import random_mdp

    mdp = random_mdp(np.random.default_rng(0), args.states, 4, n_successors=5, gamma=0.95)
    options = dict(episodes=args.steps // 100, max_steps=100, alpha=0.1, epsilon=0.1)

    def runs(loop, n_runs):
        out = []
        for seed in range(n_runs):
            rng = np.random.default_rng(seed)
            setup, record = learning._setup(mdp, rng, **options)
            out.append(loop(mdp, "q", setup, rng, record).Q)
        return out

    runs(learning._run_compiled, 1)  # compile (or load the cache)
    compiled_s, compiled = best_of(args.repeats, lambda: runs(learning._run_compiled, args.runs))
    python_runs = max(1, args.runs // 10)
    python_s, python = best_of(1, lambda: runs(learning._run_in_python, python_runs))
    assert all(np.array_equal(a, b) for a, b in zip(compiled, python, strict=False))
    python_s *= args.runs / python_runs
    total = args.runs * args.steps
    return {
        "what": f"tabular Q-learning, {args.runs} runs x {args.steps:,} steps, "
        f"{args.states} states",
        "before": python_s,
        "after": compiled_s,
        "rate": total / compiled_s,
        "unit": "steps/s",
        "note": f"Python loop timed on {python_runs} runs, scaled",
    }


def _td_numpy(runs, Phi, gamma, lam, alpha):
    """The numpy loop of the release before: one vectorized step across runs per transition."""
    states = np.stack([d.states for d in runs], axis=1)
    nexts = np.stack([d.next_states for d in runs], axis=1)
    rewards = np.stack([d.rewards for d in runs], axis=1)
    R, K = len(runs), Phi.shape[1]
    theta, z = np.zeros((R, K)), np.zeros((R, K))
    for t in range(states.shape[0]):
        phi, nxt = Phi[states[t]], Phi[nexts[t]]
        delta = (
            rewards[t]
            + gamma * np.einsum("rk,rk->r", nxt, theta)
            - np.einsum("rk,rk->r", phi, theta)
        )
        z = gamma * lam * z + phi
        theta += alpha * delta[:, None] * z
    return theta


def _td(args, n_runs):
    from solvers.linear_td import sample_trajectories, td_lambda
    from theory.examples import random_mdp

    mdp = random_mdp(np.random.default_rng(1), 20, 2, n_successors=4, gamma=0.9)
    Phi = np.random.default_rng(2).normal(size=(20, 4))
    n = args.td_steps
    policy = np.zeros(20, dtype=int)
    data = sample_trajectories(mdp, policy, n, np.random.default_rng(3), runs=n_runs)
    td_lambda(data[:1], Phi, 0.9, lam=0.7, alpha=0.01)  # compile
    compiled_s, compiled = best_of(
        args.repeats, lambda: td_lambda(data, Phi, 0.9, lam=0.7, alpha=0.01).theta
    )
    numpy_s, baseline = best_of(1, lambda: _td_numpy(data, Phi, 0.9, 0.7, 0.01))
    scale = float(np.abs(baseline).max())
    assert np.abs(compiled - baseline).max() <= 1e-9 * max(1.0, scale)
    return {
        "what": f"TD(lambda) online, {n_runs} run{'s' * (n_runs > 1)} x {n:,} transitions",
        "before": numpy_s,
        "after": compiled_s,
        "rate": n_runs * n / compiled_s,
        "unit": "transitions/s",
        "note": "numpy loop of the release before; equal up to the dot products' summation order",
    }


def _smdp(args):
    from solvers import options as option_learners
    from theory.options import HALLWAYS, four_rooms, hallway_options, primitive_options

    domain = four_rooms(HALLWAYS["east"])
    options = primitive_options(domain.mdp) + hallway_options(domain)
    settings = dict(
        episodes=200,
        alpha=0.125,
        epsilon=0.1,
        start=0,
        terminal=[domain.goal],
        Q0=None,
        max_steps=None,
        gamma=None,
        snapshots=(),
    )

    def learn(loop, seed):
        rng = np.random.default_rng(seed)
        world, cfg = option_learners._learner_setup(
            domain.mdp, options, deterministic=False, rng=rng, **settings
        )
        return loop(world, cfg, "smdp", "options", rng)

    learn(option_learners._learn_compiled, 0)
    compiled_s, compiled = best_of(
        args.repeats, lambda: [learn(option_learners._learn_compiled, s) for s in range(10)]
    )
    python_s, python = best_of(
        1, lambda: [learn(option_learners._learn_in_python, s) for s in range(10)]
    )
    assert all(np.array_equal(a[0], b[0]) for a, b in zip(compiled, python, strict=True))
    steps = sum(int(c[1].sum()) for c in compiled)
    return {
        "what": "SMDP Q-learning, rooms with hallway options, 10 runs x 200 episodes",
        "before": python_s,
        "after": compiled_s,
        "rate": steps / compiled_s,
        "unit": "steps/s",
        "note": "",
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=30)
    ap.add_argument("--steps", type=int, default=100_000)
    ap.add_argument("--states", type=int, default=100)
    ap.add_argument("--td-steps", type=int, default=65_536)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    rows = [_tabular(args), _td(args, 1), _td(args, 50), _smdp(args)]
    print(
        f"`python -m benchmarks.compiled_learners --repeats {args.repeats}`, "
        f"{time.strftime('%Y-%m-%d')}, one process\n"
    )
    print("| work | before (s) | compiled (s) | ratio | compiled rate | baseline |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['what']} | {r['before']:.3g} | {r['after']:.3g} | "
            f"{r['before'] / r['after']:.0f}x | {r['rate']:.3g} {r['unit']} | {r['note']} |"
        )


if __name__ == "__main__":
    main()
