"""Throughput of the tabular learners on Ng, Harada & Russell's grid.

``ours``: ``solvers.learning.sarsa`` and ``q_learning`` (ε = 0.1, α = 0.2, undiscounted, start
and goal in opposite corners), a given number of episodes. ``pymdptoolbox``: its
``QLearning`` on the same model (dense ``(A, S, S)`` transitions), run for as many transitions
as our Q-learning made; it restarts every 100 transitions and, by its design, recomputes ``V``
and the policy after every update. Reported: seconds and microseconds per transition. It also
times the quick budget of the two grid claims, in one process.

Usage::

    python benchmarks/learning.py --side 10 --episodes 1000 --repeats 3
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import best_of  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--side", type=int, default=10)
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--skip-claims", action="store_true")
    args = ap.parse_args(argv)

    from solvers.learning import q_learning, sarsa
    from theory.examples import nhr_grid

    mdp, start, goal, _ = nhr_grid(args.side)
    common = dict(episodes=args.episodes, start=start, terminal=[goal], gamma=1.0)
    rows = []
    for name, learner in (("ours sarsa", sarsa), ("ours q-learning", q_learning)):
        seconds, trace = best_of(
            args.repeats,
            lambda learner=learner: learner(mdp, rng=np.random.default_rng(0), **common),
        )
        rows.append((name, seconds, int(trace.steps.sum())))
    transitions = rows[-1][2]
    try:
        import mdptoolbox.mdp

        S, A = mdp.n_states, mdp.n_actions
        P = mdp.P.toarray().reshape(S, A, S).transpose(1, 0, 2).copy()

        def toolbox():
            np.random.seed(0)  # noqa: NPY002 (pymdptoolbox draws from the legacy global state)
            learner = mdptoolbox.mdp.QLearning(P, mdp.R, 0.999999, n_iter=max(transitions, 10_000))
            learner.run()
            return learner

        seconds, _ = best_of(args.repeats, toolbox)
        rows.append(("pymdptoolbox QLearning", seconds, max(transitions, 10_000)))
    except ImportError:
        print("pymdptoolbox not installed: pip install pymdptoolbox")
    print(f"grid {args.side}x{args.side}, {args.episodes} episodes, best of {args.repeats}")
    print(f"{'method':<24} {'seconds':>8} {'transitions':>12} {'us/transition':>14}")
    for name, seconds, n in rows:
        print(f"{name:<24} {seconds:8.3f} {n:12d} {1e6 * seconds / n:14.2f}")
    if not args.skip_claims:
        from checks.runner import run_trial

        for claim_id in ("ng-harada-russell-grid", "ng-harada-russell-grid-non-potential"):
            t0 = time.perf_counter()
            record = run_trial(claim_id, 0, 0, "quick")
            print(
                f"{claim_id}: quick budget (1 trial) {time.perf_counter() - t0:.1f} s, "
                f"margin {record['margin']:.3g}"
            )


if __name__ == "__main__":
    main()
