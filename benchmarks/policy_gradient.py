"""Throughput of the policy-gradient tools: the vectorised episode sampler, the likelihood-ratio
estimator, and the exact gradient of a large model.

``sampler``: ``solvers.policy_gradient.sample_episodes`` (all episodes advanced together) on a
random 100-state model (4 actions, 5 successors), episodes of 100 steps, against the loop users
write first: one episode at a time, one ``Generator.choice`` per action and per successor.
``estimator``: GPOMDP on the sampled episodes (``likelihood_ratio_gradient``). ``exact``: the
analytical gradient (``policy_gradient``: one certified policy evaluation and one transposed
solve) at S = 10^4, against the same two systems solved by ``scipy.sparse.linalg.spsolve``
(timed once: about three minutes, by the fill-in of a sparse LU of a random model), with the
certificate's error bounds printed. The other timings are the best of ``--repeats``, all in
one run.

Usage::

    python benchmarks/policy_gradient.py --episodes 10000 --loop-episodes 200 --states 10000
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import best_of  # noqa: E402


def loop_episodes(mdp, theta, rng, n, horizon):
    """One episode at a time, one draw per step: the straightforward sampler."""
    from solvers.policy_gradient import softmax_policy

    pi = softmax_policy(theta)
    P = mdp.P.tocsr()
    A = mdp.n_actions
    states = np.empty((n, horizon + 1), dtype=np.int64)
    for i in range(n):
        s = int(rng.integers(mdp.n_states))
        states[i, 0] = s
        for t in range(horizon):
            a = int(rng.choice(A, p=pi[s]))
            row = s * A + a
            lo, hi = P.indptr[row], P.indptr[row + 1]
            s = int(rng.choice(P.indices[lo:hi], p=P.data[lo:hi]))
            states[i, t + 1] = s
    return states


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--episodes", type=int, default=10_000)
    ap.add_argument("--loop-episodes", type=int, default=200)
    ap.add_argument("--horizon", type=int, default=100)
    ap.add_argument("--states", type=int, default=10_000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--skip-spsolve", action="store_true", help="skip the slow direct solve")
    args = ap.parse_args(argv)

    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    from solvers.policy_gradient import (
        likelihood_ratio_gradient,
        policy_gradient,
        sample_episodes,
        softmax_policy,
    )
    from theory.examples import random_mdp

    rng = np.random.default_rng(0)
    mdp = random_mdp(rng, 100, 4, n_successors=5, gamma=0.95)
    theta = rng.normal(size=(100, 4))
    H = args.horizon
    ours, episodes = best_of(
        args.repeats,
        lambda: sample_episodes(mdp, theta, np.random.default_rng(1), args.episodes, H),
    )
    loop, _ = best_of(
        args.repeats,
        lambda: loop_episodes(mdp, theta, np.random.default_rng(1), args.loop_episodes, H),
    )
    estimate, _ = best_of(args.repeats, lambda: likelihood_ratio_gradient(episodes))
    per_ours, per_loop = ours / args.episodes, loop / args.loop_episodes
    print(f"sampler, S = 100, A = 4, episodes of {H} steps")
    print(
        f"  vectorised: {args.episodes} episodes in {ours:.3f} s = {1 / per_ours:,.0f} episodes/s"
    )
    print(
        f"  loop:       {args.loop_episodes} episodes in {loop:.3f} s = "
        f"{1 / per_loop:,.0f} episodes/s  (vectorised {per_loop / per_ours:.0f}x faster)"
    )
    print(f"  GPOMDP on the {args.episodes} episodes: {estimate:.3f} s")

    big = random_mdp(np.random.default_rng(2), args.states, 4, n_successors=5, gamma=0.99)
    theta = np.random.default_rng(3).normal(size=(args.states, 4))
    exact_time, exact = best_of(args.repeats, lambda: policy_gradient(big, theta))
    print(f"exact gradient, S = {args.states}, A = 4, gamma = 0.99")
    print(
        f"  ours: {exact_time:.3f} s (certified: |V error| <= {exact.value_error_bound:.1e}, "
        f"|d error|_1 <= {exact.occupancy_error_bound:.1e})"
    )

    def direct():
        pi = softmax_policy(theta)
        P_pi = big.policy_matrix(pi)
        system = (sp.identity(args.states, format="csc") - big.gamma * P_pi).tocsc()
        V = spla.spsolve(system, (pi * big.R).sum(axis=1))
        d = spla.spsolve(system.T.tocsc(), np.full(args.states, 1.0 / args.states))
        return V, d

    if args.skip_spsolve:
        return
    # once: its fill-in makes it minutes at this size, where the best of several adds nothing
    direct_time, (V, d) = best_of(1, direct)
    print(
        f"  spsolve, the two systems: {direct_time:.3f} s (no bound); "
        f"max |V - V_spsolve| = {np.abs(exact.V - V).max():.1e}, "
        f"spsolve / ours = {direct_time / exact_time:,.0f}x"
    )


if __name__ == "__main__":
    main()
