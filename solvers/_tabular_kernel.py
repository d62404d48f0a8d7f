r"""The compiled episode loop of tabular Q-learning and Sarsa(0) (:mod:`solvers.learning`).

The loop is the one of :func:`solvers.learning._run_in_python`, statement for statement, with the
same IEEE double operations in the same order and the same draws from the caller's
``numpy.random.Generator`` (numba calls the generator's own bit generator, so a run consumes
exactly the stream the Python loop consumes and leaves the generator in the same state); the
tests compare the two bit for bit. It is compiled by numba (cached on disk after the first
call) because a step is a handful of scalar operations, where the interpreter's overhead is
almost all of the cost; numpy across runs would not help, a run's next step depending on its
own draws.

What the loop cannot compute itself, it asks for: a step-size or exploration schedule is a
Python callable, tabulated by the caller for counts ``1..len(table)``; a record of states and
actions grows. When a count passes its table, or a record its capacity, the kernel returns a
request code with the loop's whole state kept in :class:`_LoopState`'s arrays, the caller
extends the table or the buffer, and the kernel resumes where it stopped.
"""

from __future__ import annotations

import numba
import numpy as np

# request codes of tabular_episodes
DONE = 0
NEED_ALPHA = 1  # a visit count beyond the step-size table (needed count in position[0])
NEED_EPSILON = 2  # a decision count beyond the exploration table
NEED_RECORD = 3  # the state/action record or the greedy-change record is full

# start modes
START_FIXED = 0
START_UNIFORM = 1
START_DISTRIBUTION = 2

# indices into the integer loop state
EPISODE, STATE, ACTION, T, IN_EPISODE, RECORDED, CHANGES, NEEDED = range(8)
# indices into the float loop state
RETURN, DISCOUNT = range(2)


@numba.njit(cache=True)
def _first_max(row):
    """Index of the first maximum, compared as Python's ``max(range(A), key=row.__getitem__)``
    compares (a later entry wins only if strictly greater)."""
    best = 0
    for i in range(1, row.shape[0]):
        if row[i] > row[best]:
            best = i
    return best


@numba.njit(cache=True)
def _max(row):
    """Python's ``max(row)``: the first entry, replaced by each later one that is greater."""
    best = row[0]
    for i in range(1, row.shape[0]):
        if row[i] > best:
            best = row[i]
    return best


@numba.njit(cache=True)
def _draw(cum, row_start, indptr, row, u):
    """The stored transition of ``row`` selected by the uniform ``u`` (the sampler's ``draw``)."""
    lo = indptr[row]
    hi = indptr[row + 1]
    base = row_start[row]
    target = base + u * (cum[hi - 1] - base)
    k = lo + np.searchsorted(cum[lo:hi], target, side="right")
    if k > hi - 1:
        k = hi - 1
    return k


@numba.njit(cache=True)
def _choose(rng, s, u_explore, u_action, Q, epsilon, eps_table, decisions, istate):
    """ε-greedy choice; returns -1 (with the needed count in ``istate``) when the schedule's
    table is too short, without counting the decision."""
    A = Q.shape[1]
    if eps_table.shape[0] > 0 or epsilon < 0:
        n = decisions[s] + 1
        if n > eps_table.shape[0]:
            istate[NEEDED] = n
            return -1
        decisions[s] = n
        explore = u_explore < eps_table[n - 1]
    else:
        explore = u_explore < epsilon
    if explore:
        return int(u_action * A)
    return _first_max(Q[s])


@numba.njit(cache=True)
def tabular_episodes(
    rng,
    q_learning,
    Q,
    visits,
    decisions,
    greedy_actions,
    R,
    cum,
    row_start,
    indptr,
    indices,
    extra,
    terminal,
    start_mode,
    start_state,
    start_cdf,
    gamma,
    limit,
    unlimited,
    constant_step,
    alpha_table,
    epsilon,
    eps_table,
    steps,
    returns,
    truncated,
    record,
    states_out,
    actions_out,
    history,
    changes,
    istate,
    fstate,
    pending,
):
    """Run (or resume) the episodes; returns a request code (module docstring).

    ``pending`` holds the three uniforms of a step interrupted after its draws (a schedule's
    table ran out while choosing the next action), so that a resumed step redraws nothing:
    ``pending[3] == 1`` marks one. ``epsilon < 0`` with an empty table cannot happen (the
    caller passes a constant rate or a table)."""
    S, A = Q.shape
    episodes = steps.shape[0]
    while istate[EPISODE] < episodes:
        ep = istate[EPISODE]
        if istate[IN_EPISODE] == 0:
            if pending[3] == 0:
                if start_mode == START_FIXED:
                    s = start_state
                elif start_mode == START_UNIFORM:
                    s = rng.integers(0, S)
                else:
                    s = np.searchsorted(start_cdf, rng.random(), side="right")
                pending[0] = s
                pending[1] = rng.random()
                pending[2] = rng.random()
                pending[3] = 1
            s = int(pending[0])
            a = _choose(rng, s, pending[1], pending[2], Q, epsilon, eps_table, decisions, istate)
            if a < 0:
                return NEED_EPSILON
            pending[3] = 0
            istate[STATE] = s
            istate[ACTION] = a
            istate[T] = 0
            istate[IN_EPISODE] = 1
            fstate[RETURN] = 0.0
            fstate[DISCOUNT] = 1.0
        s = istate[STATE]
        a = istate[ACTION]
        t = istate[T]
        ret = fstate[RETURN]
        disc = fstate[DISCOUNT]
        while not terminal[s] and t < limit:
            if record and (
                istate[RECORDED] >= states_out.shape[0] or istate[CHANGES] >= changes.shape[0]
            ):
                istate[STATE] = s
                istate[ACTION] = a
                istate[T] = t
                fstate[RETURN] = ret
                fstate[DISCOUNT] = disc
                return NEED_RECORD
            if pending[3] == 0:
                pending[0] = rng.random()
                pending[1] = rng.random()
                pending[2] = rng.random()
                pending[3] = 1
            row = s * A + a
            k = _draw(cum, row_start, indptr, row, pending[0])
            s2 = indices[k]
            lr = constant_step
            if constant_step < 0:
                n = visits[s, a] + 1
                if n > alpha_table.shape[0]:
                    istate[NEEDED] = n
                    istate[STATE] = s
                    istate[ACTION] = a
                    istate[T] = t
                    fstate[RETURN] = ret
                    fstate[DISCOUNT] = disc
                    return NEED_ALPHA
                lr = alpha_table[n - 1]
            a2 = _choose(rng, s2, pending[1], pending[2], Q, epsilon, eps_table, decisions, istate)
            if a2 < 0:
                istate[STATE] = s
                istate[ACTION] = a
                istate[T] = t
                fstate[RETURN] = ret
                fstate[DISCOUNT] = disc
                return NEED_EPSILON
            pending[3] = 0
            if record:
                states_out[istate[RECORDED]] = s
                actions_out[istate[RECORDED]] = a
                istate[RECORDED] += 1
            r = R[s, a]
            if extra.shape[0] > 0:
                r = r + extra[k]
            ret += disc * R[s, a]
            disc *= gamma
            visits[s, a] += 1
            if terminal[s2]:
                bootstrap = 0.0
            elif q_learning:
                bootstrap = _max(Q[s2])
            else:
                bootstrap = Q[s2, a2]
            Q[s, a] += lr * (r + gamma * bootstrap - Q[s, a])
            if record:
                best = _first_max(Q[s])
                if best != greedy_actions[s]:
                    greedy_actions[s] = best
                    c = istate[CHANGES]
                    changes[c, 0] = istate[RECORDED] - 1
                    changes[c, 1] = s
                    changes[c, 2] = best
                    istate[CHANGES] = c + 1
            s = s2
            a = a2
            t += 1
        steps[ep] = t
        returns[ep] = ret
        truncated[ep] = not terminal[s]
        if record:
            history[ep] = Q
        istate[IN_EPISODE] = 0
        istate[EPISODE] = ep + 1
        if unlimited and truncated[ep]:
            break
    return DONE
