"""POMDPs: exact Tiger values by horizon and batched belief updates, ours against pomdp-py.

pomdp-py (the POMDP library on the package index) solves small POMDPs exactly by the belief
recursion ``pomdp_py.value`` (every action and observation expanded to the horizon, cost
``(A Z)^H``) and by ``pomdp_py.ValueIteration`` (policy trees); it updates a belief with
``pomdp_py.update_histogram_belief``, one belief at a time. Both run here on the very model of
``theory.pomdp.tiger`` (listening leaves the tiger where it is; pomdp-py's own Tiger example
leaks 1e-9 of it), through an adapter that answers pomdp-py's probability queries from our
arrays.

1. Exact value of the uniform belief at horizons 1, 2, 3, ...: each tool gets ``--budget``
   seconds; ours runs value iteration with incremental pruning once and reads the cumulative
   time of its stages, pomdp-py's recursion and its ``ValueIteration`` are called afresh per
   horizon in a subprocess that is killed when the budget is spent. Values are compared where
   both finished (``ValueIteration`` returns only the first action, compared with ours).
2. Belief updates per second for a batch of ``--beliefs`` beliefs on a random POMDP with
   ``--states`` states (5 successors per pair, 5 observations): ours in one call (the median of
   three), pomdp-py on as many beliefs as fit in ``--update-seconds``, each compared with ours.

Usage::

    python benchmarks/pomdp.py --budget 60 --states 100 --beliefs 100000
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import sys
import time

import numpy as np

SEED = 20261216


def _adapter(pomdp):
    """pomdp-py models answering from ``pomdp``'s arrays: states, actions, observations are
    integer-named, and every query is one array lookup."""
    import pomdp_py

    class Named:
        def __init__(self, index):
            self.index = index

        def __hash__(self):
            return hash(self.index)

        def __eq__(self, other):
            return isinstance(other, Named) and other.index == self.index

        def __repr__(self):
            return f"{type(self).__name__}({self.index})"

    class State(Named, pomdp_py.State):
        pass

    class Action(Named, pomdp_py.Action):
        pass

    class Observation(Named, pomdp_py.Observation):
        pass

    S, A, Z = pomdp.n_states, pomdp.n_actions, pomdp.n_observations
    T = [pomdp.transition(a).toarray() for a in range(A)]
    O = [pomdp.observation(a) for a in range(A)]
    R = pomdp.R
    states = [State(s) for s in range(S)]
    actions = [Action(a) for a in range(A)]
    observations = [Observation(o) for o in range(Z)]

    class Transition(pomdp_py.TransitionModel):
        def probability(self, next_state, state, action):
            return T[action.index][state.index, next_state.index]

        def get_all_states(self):
            return states

    class Sensor(pomdp_py.ObservationModel):
        def probability(self, observation, next_state, action):
            return O[action.index][next_state.index, observation.index]

        def get_all_observations(self):
            return observations

    class Reward(pomdp_py.RewardModel):
        def sample(self, state, action, next_state):
            return R[state.index, action.index]

    return states, actions, observations, Transition(), Sensor(), Reward()


def _pomdp_py_value(horizon, queue):
    import pomdp_py

    from theory.pomdp import tiger

    pomdp = tiger()
    S, A, Z, T, O, R = _adapter(pomdp)
    belief = pomdp_py.Histogram({s: 0.5 for s in S})
    start = time.perf_counter()
    value = pomdp_py.value(belief, S, A, Z, T, O, R, pomdp.gamma, horizon=horizon)
    queue.put((time.perf_counter() - start, float(value)))


def _pomdp_py_trees(horizon, queue):
    import pomdp_py

    from theory.pomdp import tiger

    pomdp = tiger()
    S, A, Z, T, O, R = _adapter(pomdp)

    class AllActions(pomdp_py.RolloutPolicy):
        def sample(self, state):
            return A[0]

        def rollout(self, state, history=None):
            return A[0]

        def get_all_actions(self, state=None, history=None):
            return A

    agent = pomdp_py.Agent(pomdp_py.Histogram({s: 0.5 for s in S}), AllActions(), T, O, R)
    planner = pomdp_py.ValueIteration(horizon=horizon, discount_factor=pomdp.gamma)
    start = time.perf_counter()
    action = planner.plan(agent)
    queue.put((time.perf_counter() - start, int(action.index)))


def _within_budget(target, budget, max_horizon):
    """``{H: (seconds, answer)}`` for horizons 1, 2, ... of ``target`` run in a subprocess each,
    until the cumulative time exceeds ``budget`` (the running child is then killed)."""
    found, spent = {}, 0.0
    context = mp.get_context("spawn")
    for H in range(1, max_horizon + 1):
        queue = context.Queue()
        child = context.Process(target=target, args=(H, queue))
        child.start()
        child.join(max(0.0, budget - spent))
        if child.is_alive():
            child.terminate()
            child.join()
            break
        seconds, answer = queue.get()
        spent += seconds
        if spent > budget:
            break
        found[H] = (seconds, answer)
    return found


def exact_values(budget, max_horizon):
    from solvers.pomdp import PRUNE_TOL, value_iteration
    from theory.pomdp import tiger

    pomdp = tiger()
    ours = value_iteration(pomdp, max_horizon, certify_change=False)
    cumulative = np.cumsum(ours.stage_seconds)
    reached = int(np.searchsorted(cumulative, budget, side="right"))
    ours_values = {
        H: float(ours.alpha_sets[H].values(np.full(2, 0.5))[0]) for H in range(1, reached + 1)
    }
    certified = value_iteration(pomdp, reached) if reached else None
    theirs = _within_budget(_pomdp_py_value, budget, max_horizon)
    trees = _within_budget(_pomdp_py_trees, budget, max_horizon)
    common = sorted(set(theirs) & set(ours_values))
    uniform = np.full(2, 0.5)
    actions_agree = all(
        int(ours.alpha_sets[H].policy(uniform)[0]) == action for H, (_, action) in trees.items()
    )
    return {
        "budget_seconds": budget,
        "ours_horizon": reached,
        "ours_seconds": float(cumulative[reached - 1]) if reached else 0.0,
        "ours_value": ours_values.get(reached),
        "ours_value_error_bound": None if certified is None else certified.value_error_bound,
        # sizes of the sets pruned at the witness threshold PRUNE_TOL: the exact minimal sets'
        # sizes only while no vector improves the envelope by less than it (Tiger: H <~ 20)
        "ours_alpha_set_sizes_pruned_at": PRUNE_TOL,
        "ours_alpha_set_sizes": [len(ours.alpha_sets[H]) for H in range(1, reached + 1)],
        "pomdp_py_horizon": max(theirs, default=0),
        "pomdp_py_seconds": {H: s for H, (s, _) in theirs.items()},
        "ours_seconds_by_horizon": {H: float(cumulative[H - 1]) for H in common},
        "largest_difference": max(
            (abs(theirs[H][1] - ours_values[H]) for H in common), default=None
        ),
        "pomdp_py_trees_horizon": max(trees, default=0),
        "pomdp_py_trees_seconds": {H: s for H, (s, _) in trees.items()},
        "pomdp_py_trees_actions_agree": actions_agree,
    }


def belief_updates(n_states, n_beliefs, update_seconds):
    import pomdp_py

    from theory.pomdp import random_pomdp

    rng = np.random.default_rng(SEED)
    pomdp = random_pomdp(rng, n_states, 2, 5, n_successors=5)
    B = rng.dirichlet(np.ones(n_states), n_beliefs)
    times = []
    for _ in range(3):  # the first call also pays for touching its fresh output pages
        start = time.perf_counter()
        ours = pomdp.update(B, 1, 3)
        times.append(time.perf_counter() - start)
    ours_seconds = float(np.median(times))
    S, A, Z, T, O, _ = _adapter(pomdp)
    done, start, largest = 0, time.perf_counter(), 0.0
    while time.perf_counter() - start < update_seconds and done < n_beliefs:
        belief = pomdp_py.Histogram({s: float(B[done, s.index]) for s in S})
        updated = pomdp_py.update_histogram_belief(belief, A[1], Z[3], O, T)
        theirs = np.array([updated[s] for s in S])
        largest = max(largest, float(np.abs(theirs - ours.beliefs[done]).max()))
        done += 1
    their_seconds = time.perf_counter() - start
    ours_rate, their_rate = n_beliefs / ours_seconds, done / their_seconds
    return {
        "states": n_states,
        "beliefs": n_beliefs,
        "ours_updates_per_second": ours_rate,
        "pomdp_py_updates_per_second": their_rate,
        "pomdp_py_beliefs_timed": done,
        "ratio": ours_rate / their_rate,
        "largest_difference": largest,
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--budget", type=float, default=60.0, help="seconds per tool (part 1)")
    ap.add_argument("--max-horizon", type=int, default=1000)
    ap.add_argument("--states", type=int, default=100)
    ap.add_argument("--beliefs", type=int, default=100_000)
    ap.add_argument("--update-seconds", type=float, default=10.0)
    ap.add_argument("--out", default=os.path.join("benchmarks", "results", "pomdp.json"))
    args = ap.parse_args(argv)
    try:
        import pomdp_py  # noqa: F401
    except ImportError:
        sys.exit("pomdp-py is not installed: pip install -e '.[bench]'")
    results = {
        "exact_tiger": exact_values(args.budget, args.max_horizon),
        "belief_updates": belief_updates(args.states, args.beliefs, args.update_seconds),
    }
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out, "w") as out:
        json.dump(results, out, indent=2)
    e, b = results["exact_tiger"], results["belief_updates"]
    print(f"exact Tiger value within {e['budget_seconds']:g} s:")
    print(
        f"  ours:     horizon {e['ours_horizon']} ({e['ours_seconds']:.1f} s), "
        f"V = {e['ours_value']}, |V - V*| <= {e['ours_value_error_bound']}"
    )
    print(
        f"  pomdp-py value(): horizon {e['pomdp_py_horizon']}, largest difference where both "
        f"finished: {e['largest_difference']}"
    )
    print(
        f"  pomdp-py ValueIteration (policy trees): horizon {e['pomdp_py_trees_horizon']}, "
        f"same first action as ours: {e['pomdp_py_trees_actions_agree']}"
    )
    print(
        f"belief updates per second, S = {b['states']}: ours {b['ours_updates_per_second']:.3g}"
        f", pomdp-py {b['pomdp_py_updates_per_second']:.3g}, ratio {b['ratio']:.0f}x "
        f"(largest difference {b['largest_difference']:.2g})"
    )


if __name__ == "__main__":
    main()
