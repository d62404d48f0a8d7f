r"""The compiled episode loop of SMDP and intra-option Q-learning (:mod:`solvers.options`).

The loop is :func:`solvers.options._learn_in_python` statement for statement: the same IEEE
double operations in the same order, the same stream of uniforms (drawn from the caller's
``numpy.random.Generator`` in blocks of :data:`BLOCK`, as the Python loop draws them, so the
generator ends in the same state). Compiled by numba (cached on disk) because a step is a few
scalar operations and the interpreter's overhead was almost all of its cost.

A step-size schedule is a Python callable, tabulated by the caller for visit counts
``1..len(table)``. Before a step could need a count past the table (checked conservatively,
before any draw: the largest count of the state's row plus one) the kernel returns
:data:`NEED_ALPHA` with the loop's state in its arrays; the caller extends the table and calls
again, and the loop resumes at that step.
"""

from __future__ import annotations

import numba
import numpy as np

DONE = 0
NEED_ALPHA = 1

BLOCK = 4096

START_FIXED = 0
START_UNIFORM = 1
START_DISTRIBUTION = 2

# the integer state: where the loop is
EPISODE, PHASE, STATE, T, MADE, OPTION, FIRST_STATE, DRAWN, SNAPSHOTS, NEEDED = range(10)
# the float state
RETURN, DISCOUNT, CUMULATIVE, POWER = range(4)
# phases
AT_EPISODE_START, AT_DECISION, IN_OPTION = range(3)


@numba.njit(cache=True)
def smdp_target(reward, discount, best_next):
    """SMDP Q-learning's target: the option's discounted reward plus γ^k times the best value
    where it stopped."""
    return reward + discount * best_next


@numba.njit(cache=True)
def intra_target(reward, gamma, beta_next, same_next, best_next):
    """Intra-option Q-learning's target: continue the option with probability 1 - β(s'),
    else switch to the best option (scalars in the loop, arrays in the claims that build the
    expected update from it)."""
    return reward + gamma * ((1 - beta_next) * same_next + beta_next * best_next)


@numba.njit(cache=True)
def _uniform(rng, buffer, istate):
    """The next uniform of the stream (a new block of ``BLOCK`` when the last is used up)."""
    if istate[DRAWN] == buffer.shape[0]:
        buffer[:] = rng.random(buffer.shape[0])
        istate[DRAWN] = 0
    u = buffer[istate[DRAWN]]
    istate[DRAWN] += 1
    return u


@numba.njit(cache=True)
def _best(Q, s, start_ptr, start_idx):
    """Python's ``max(Q[s][o] for o in startable[s])``, or 0 where no option may start."""
    lo = start_ptr[s]
    hi = start_ptr[s + 1]
    if lo == hi:
        return 0.0
    best = Q[s, start_idx[lo]]
    for j in range(lo + 1, hi):
        if Q[s, start_idx[j]] > best:
            best = Q[s, start_idx[j]]
    return best


@numba.njit(cache=True)
def _choose(rng, buffer, istate, Q, s, start_ptr, start_idx, epsilon, candidates):
    """ε-greedy over the options that may start in ``s``, ties broken uniformly (two uniforms,
    always drawn)."""
    u_explore = _uniform(rng, buffer, istate)
    u_pick = _uniform(rng, buffer, istate)
    lo = start_ptr[s]
    hi = start_ptr[s + 1]
    m = 0
    if u_explore >= epsilon:
        top = _best(Q, s, start_ptr, start_idx)
        for j in range(lo, hi):
            if Q[s, start_idx[j]] == top:
                candidates[m] = start_idx[j]
                m += 1
    else:
        for j in range(lo, hi):
            candidates[m] = start_idx[j]
            m += 1
    pick = int(u_pick * m)
    if pick > m - 1:
        pick = m - 1
    return candidates[pick]


@numba.njit(cache=True)
def _act(action_det, cumulative, o, s, u):
    """The option's action in ``s``: its deterministic rule, or its cumulative probabilities
    inverted at ``u`` (Python's ``bisect_right`` of ``u`` times the row's last entry)."""
    if action_det[o, s] >= 0:
        return action_det[o, s]
    A = cumulative.shape[2]
    x = u * cumulative[o, s, A - 1]
    count = 0
    for j in range(A):
        if cumulative[o, s, j] <= x:
            count += 1
    return min(count, A - 1)


@numba.njit(cache=True)
def _row_max(visits, s):
    best = visits[s, 0]
    for j in range(1, visits.shape[1]):
        if visits[s, j] > best:
            best = visits[s, j]
    return best


@numba.njit(cache=True)
def option_episodes(
    rng,
    intra,
    random_actions,
    Q,
    visits,
    start_ptr,
    start_idx,
    beta,
    action_det,
    cumulative,
    consistent_ptr,
    consistent_idx,
    cum,
    row_start,
    indptr,
    indices,
    R,
    terminal,
    start_mode,
    start_state,
    start_cum,
    start_total,
    gamma,
    epsilon,
    limit,
    unlimited,
    constant_step,
    alpha_table,
    steps,
    decisions,
    returns,
    truncated,
    keep,
    snapshots,
    buffer,
    istate,
    fstate,
):
    """Run (or resume) the episodes; returns :data:`DONE` or :data:`NEED_ALPHA` (module
    docstring)."""
    S, n = Q.shape
    A = R.shape[1]
    episodes = steps.shape[0]
    table = constant_step < 0
    candidates = np.empty(n, dtype=np.int64)
    while istate[EPISODE] < episodes:
        ep = istate[EPISODE]
        if istate[PHASE] == AT_EPISODE_START:
            if start_mode == START_FIXED:
                s = start_state
            elif start_mode == START_UNIFORM:
                s = min(int(_uniform(rng, buffer, istate) * S), S - 1)
            else:
                x = _uniform(rng, buffer, istate) * start_total
                s = min(int(np.searchsorted(start_cum, x, side="right")), S - 1)
            istate[STATE] = s
            istate[T] = 0
            istate[MADE] = 0
            fstate[RETURN] = 0.0
            fstate[DISCOUNT] = 1.0
            istate[PHASE] = AT_DECISION
        s = istate[STATE]
        t = istate[T]
        ret = fstate[RETURN]
        disc = fstate[DISCOUNT]
        while True:
            if istate[PHASE] == AT_DECISION:
                if terminal[s] or t >= limit:
                    break
                if table and not intra and _row_max(visits, s) + 1 > alpha_table.shape[0]:
                    istate[NEEDED] = _row_max(visits, s) + 1
                    istate[STATE] = s
                    istate[T] = t
                    fstate[RETURN] = ret
                    fstate[DISCOUNT] = disc
                    return NEED_ALPHA
                if random_actions:
                    o = -1
                else:
                    o = _choose(
                        rng, buffer, istate, Q, s, start_ptr, start_idx, epsilon, candidates
                    )
                istate[MADE] += 1
                istate[OPTION] = o
                istate[FIRST_STATE] = s
                fstate[CUMULATIVE] = 0.0
                fstate[POWER] = 1.0
                istate[PHASE] = IN_OPTION
            o = istate[OPTION]
            s0 = istate[FIRST_STATE]
            cumulative_reward = fstate[CUMULATIVE]
            power = fstate[POWER]
            stopped = False
            while True:
                if table and intra and _row_max(visits, s) + 1 > alpha_table.shape[0]:
                    istate[NEEDED] = _row_max(visits, s) + 1
                    istate[STATE] = s
                    istate[T] = t
                    fstate[RETURN] = ret
                    fstate[DISCOUNT] = disc
                    fstate[CUMULATIVE] = cumulative_reward
                    fstate[POWER] = power
                    return NEED_ALPHA
                u_act = _uniform(rng, buffer, istate)
                u_move = _uniform(rng, buffer, istate)
                u_stop = _uniform(rng, buffer, istate)
                if random_actions:
                    a = min(int(u_act * A), A - 1)
                else:
                    a = _act(action_det, cumulative, o, s, u_act)
                row = s * A + a
                lo = indptr[row]
                hi = indptr[row + 1]
                base = row_start[row]
                target = base + u_move * (cum[hi - 1] - base)
                k = lo + np.searchsorted(cum[lo:hi], target, side="right")
                if k > hi - 1:
                    k = hi - 1
                s2 = indices[k]
                r = R[s, a]
                cumulative_reward += power * r
                power *= gamma
                ret += disc * r
                disc *= gamma
                t += 1
                if intra:
                    end = terminal[s2]
                    top = 0.0 if end else _best(Q, s2, start_ptr, start_idx)
                    for j in range(consistent_ptr[row], consistent_ptr[row + 1]):
                        c = consistent_idx[j]
                        if end:
                            value = r
                        else:
                            value = intra_target(r, gamma, beta[c, s2], Q[s2, c], top)
                        visits[s, c] += 1
                        lr = constant_step if not table else alpha_table[visits[s, c] - 1]
                        Q[s, c] += lr * (value - Q[s, c])
                s = s2
                if random_actions or terminal[s] or u_stop < beta[o, s]:
                    stopped = True
                    break
                if t >= limit:
                    break
            if not intra and stopped:
                # an option cut by the time limit did not finish: no SMDP sample
                if terminal[s]:
                    value = cumulative_reward
                else:
                    value = smdp_target(cumulative_reward, power, _best(Q, s, start_ptr, start_idx))
                visits[s0, o] += 1
                lr = constant_step if not table else alpha_table[visits[s0, o] - 1]
                Q[s0, o] += lr * (value - Q[s0, o])
            istate[PHASE] = AT_DECISION
        steps[ep] = t
        decisions[ep] = istate[MADE]
        returns[ep] = ret
        truncated[ep] = not terminal[s]
        for j in range(keep.shape[0]):
            if keep[j] == ep + 1:
                snapshots[istate[SNAPSHOTS]] = Q
                istate[SNAPSHOTS] += 1
        istate[PHASE] = AT_EPISODE_START
        istate[EPISODE] = ep + 1
        if unlimited and truncated[ep]:
            break
    return DONE
