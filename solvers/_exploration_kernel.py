r"""The compiled step loops of R-max and E³ (:mod:`solvers.exploration`).

Each loop is the Python loop it replaces statement for statement (the same uniforms, drawn by
the caller before the run; the same transitions; the same records), run until the next
re-plan: when a pair (R-max) or a state (E³) becomes known, the kernel returns the step at
which it did, the caller plans in Python (policy iteration on the new model) and calls again
from the next step. The records are preallocated arrays of the run's length, filled in place.
Compiled by numba (cached on disk): between plans a step is a few scalar operations.
"""

from __future__ import annotations

import numba
import numpy as np

EXPLOIT, EXPLORE, WANDER = 0, 1, 2  # solvers.exploration.MODES, in order


@numba.njit(cache=True)
def _successor(cum, row_start, indptr, indices, row, u):
    lo = indptr[row]
    hi = indptr[row + 1]
    base = row_start[row]
    target = base + u * (cum[hi - 1] - base)
    k = lo + np.searchsorted(cum[lo:hi], target, side="right")
    if k > hi - 1:
        k = hi - 1
    return indices[k]


@numba.njit(cache=True)
def r_max_steps(
    uniforms,
    first,
    s,
    n_known,
    n_actions,
    m,
    policy,
    good,
    known,
    seen,
    counts,
    cum,
    row_start,
    indptr,
    indices,
    states,
    actions,
    modes,
    known_count,
    optimal,
):
    """R-max's steps from index ``first`` in state ``s`` until a pair becomes known (that
    step recorded whole) or the run ends. Returns ``(next index, state, known pairs)``."""
    for i in range(first, uniforms.shape[0]):
        a = policy[s]
        row = s * n_actions + a
        nxt = _successor(cum, row_start, indptr, indices, row, uniforms[i])
        states[i] = s
        actions[i] = a
        optimal[i] = good[s]
        event = False
        if known[row]:
            modes[i] = EXPLOIT
        else:
            modes[i] = EXPLORE
            counts[row, nxt] += 1
            seen[row] += 1
            if seen[row] == m:
                known[row] = True
                n_known += 1
                event = True
        known_count[i] = n_known
        s = nxt
        if event:
            return i + 1, s, n_known
    return uniforms.shape[0], s, n_known


@numba.njit(cache=True)
def _least_tried(tries):
    """Balanced wandering: the first of the actions tried least often."""
    best = 0
    for j in range(1, tries.shape[0]):
        if tries[j] < tries[best]:
            best = j
    return best


@numba.njit(cache=True)
def e3_steps(
    uniforms,
    first,
    s,
    to_go,
    n_known,
    horizon,
    m,
    explores,
    exploit_actions,
    exploit_values,
    explore_actions,
    targets,
    known,
    seen,
    counts,
    cum,
    row_start,
    indptr,
    indices,
    states,
    actions,
    modes,
    known_count,
    optimal,
):
    """E³'s steps from index ``first`` until a state becomes known (that step recorded, its
    known count included) or the run ends. Returns ``(next index, next state, steps to go,
    known states, the state just known or -1 at the end)``."""
    A = seen.shape[1]
    for i in range(first, uniforms.shape[0]):
        if not known[s]:
            mode = WANDER
            a = _least_tried(seen[s])
            to_go = 0
        elif to_go > 0 or explores[s]:
            if to_go == 0:
                to_go = horizon
            mode = EXPLORE
            a = explore_actions[to_go - 1, s]
            to_go -= 1
        else:
            mode = EXPLOIT
            a = exploit_actions[s]
        row = s * A + a
        nxt = _successor(cum, row_start, indptr, indices, row, uniforms[i])
        states[i] = s
        actions[i] = a
        modes[i] = mode
        optimal[i] = mode == EXPLOIT and exploit_values[s] >= targets[s]
        event = False
        if mode == WANDER:
            counts[row, nxt] += 1
            seen[s, a] += 1
            if seen[s].min() == m:
                known[s] = True
                n_known += 1
                event = True
        known_count[i] = n_known
        if event:
            return i + 1, nxt, to_go, n_known, s
        s = nxt
    return uniforms.shape[0], s, to_go, n_known, -1
