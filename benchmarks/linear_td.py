"""Throughput of the linear TD methods: LSTD(λ) in one pass, RLSTD, and TD(λ) one run or many.

On the 50-state chain (``theory.examples.chain_walk(50)``) under uniformly random actions with
``--features`` Gaussian features: LSTD(0) and LSTD(0.5) on ``--transitions`` transitions of one
trajectory (the sparse count assembly for λ = 0, chunked trace filtering for λ > 0), RLSTD on a
tenth of them (a Python loop of Sherman–Morrison steps), and TD(λ) steps per second for one
trajectory and for ``--runs`` trajectories side by side (one vectorized step for all). Best of
``--repeats``.

Usage::

    python benchmarks/linear_td.py --transitions 1e6 --features 50 --runs 100
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import best_of  # noqa: E402


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--transitions", type=float, default=1e6)
    parser.add_argument("--features", type=int, default=50)
    parser.add_argument("--runs", type=int, default=100)
    parser.add_argument("--td-steps", type=int, default=20_000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)

    from solvers.linear_td import lstd, rlstd, sample_trajectories, sample_transitions, td_lambda
    from theory.examples import chain_walk

    rng = np.random.default_rng(20261216)
    mdp = chain_walk(50)
    uniform = np.full((mdp.n_states, 2), 0.5)
    n = int(args.transitions)
    data = sample_transitions(mdp, uniform, n, rng)
    Phi = rng.normal(size=(mdp.n_states, args.features))
    for lam in (0.0, 0.5):
        seconds, _ = best_of(args.repeats, lambda lam=lam: lstd(data, Phi, mdp.gamma, lam=lam))
        print(f"LSTD({lam}) on {n} transitions, {args.features} features: {seconds:.3f} s")
    tenth = data.head(n // 10)
    seconds, _ = best_of(1, lambda: rlstd(tenth, Phi, mdp.gamma))
    print(f"RLSTD(0) on {n // 10} transitions: {seconds:.3f} s ({n // 10 / seconds:,.0f} per s)")
    m = args.td_steps
    one = data.head(m)
    seconds, _ = best_of(args.repeats, lambda: td_lambda(one, Phi, mdp.gamma, lam=0.5))
    print(f"TD(0.5), one run: {m / seconds:,.0f} steps per s")
    runs = sample_trajectories(mdp, uniform, m, rng, runs=args.runs)
    seconds, _ = best_of(args.repeats, lambda: td_lambda(runs, Phi, mdp.gamma, lam=0.5))
    print(f"TD(0.5), {args.runs} runs side by side: {m * args.runs / seconds:,.0f} run-steps per s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
