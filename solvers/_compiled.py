r"""The compiled loops of the learners: numba kernels, one module.

Each kernel is the Python loop it replaced statement for statement: the same draws from the
caller's ``numpy.random.Generator`` (numba calls the generator's own bit generator, so a run
consumes exactly the stream the Python loop consumed and leaves the generator in the same
state) and the same IEEE double operations in the same order, except where a section says
otherwise (TD(λ)'s and the LQR simulation's small dot products, summed left to right where
numpy called ``einsum`` or BLAS). ``tests/unit/test_compiled_learners.py`` holds each to a
Python loop. They are compiled because a learner's step is a handful of scalar operations,
where the interpreter's overhead was almost all of the cost; runs side by side are a loop
over runs inside the compiled loop (a run's next step depends on its own draws).

One module, on purpose: numba caches a compiled function on disk, keyed by its own file, and
does not recompile a function when a helper it calls from another file changes, so every
helper a kernel calls lives here, where a change of any of them recompiles all.

What a kernel cannot compute itself, it asks for: a step-size or exploration schedule is a
Python callable, tabulated by the caller for counts ``1..len(table)``; a record grows; R-max
and E³ plan in Python. The kernel then returns a :class:`Request` (or, for the exploration
loops, the step of the event) with its loop's state kept in the caller's arrays, the caller
extends the table or the buffer or plans, and calls again; the loop resumes where it stopped.

The kernels read an enum's ``.value`` (a plain integer): numba 0.59, the floor, cannot index an
array with an ``IntEnum`` member, nor store one into an integer array.

Sections: the shared transition draw; Q-learning and Sarsa(0); SMDP and intra-option
Q-learning; trajectories and TD(λ); R-max and E³; LQR episodes.
"""

from __future__ import annotations

import enum

import numba
import numpy as np


class Request(enum.IntEnum):
    """What a resumable kernel returns: done, or the table or record it needs first (the
    count it needs in its state's ``NEEDED`` slot)."""

    DONE = 0
    NEED_ALPHA = 1  # a visit count beyond the step-size table
    NEED_EPSILON = 2  # a decision count beyond the exploration table
    NEED_RECORD = 3  # the state/action record or the greedy-change record is full


class Start(enum.IntEnum):
    """How an episode's first state is chosen."""

    FIXED = 0
    UNIFORM = 1
    DISTRIBUTION = 2


# -- the transition draw ----------------------------------------------------------------------


@numba.njit(cache=True)
def _entry(cum, row_start, indptr, row, u):
    """The stored transition of state-action ``row`` selected by the uniform ``u``: the first
    whose cumulative probability passes ``u``'s point in the row (``cum``: cumulative sums of
    the CSR data; ``row_start``: the sum before each row), as the Python sampler draws."""
    lo = indptr[row]
    hi = indptr[row + 1]
    base = row_start[row]
    target = base + u * (cum[hi - 1] - base)
    k = lo + np.searchsorted(cum[lo:hi], target, side="right")
    if k > hi - 1:
        k = hi - 1
    return k


# -- Q-learning and Sarsa(0) (solvers.learning) -----------------------------------------------
# A step interrupted after its three uniforms (a schedule's table ran out while choosing the
# next action) keeps them in `pending`, so that the resumed step redraws nothing.


class TabularSlot(enum.IntEnum):
    """Positions in the tabular loop's integer state."""

    EPISODE = 0
    STATE = 1
    ACTION = 2
    T = 3
    IN_EPISODE = 4
    RECORDED = 5
    CHANGES = 6
    NEEDED = 7  # the count a request asks the table to reach


class TabularFloat(enum.IntEnum):
    """Positions in the tabular loop's float state."""

    RETURN = 0
    DISCOUNT = 1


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
def _epsilon_greedy(s, u_explore, u_action, Q, epsilon, eps_table, decisions, istate):
    """ε-greedy choice (a constant ``epsilon``, or ``epsilon < 0`` and the schedule's values
    in ``eps_table``); returns -1 (with the needed count in ``istate``) when the table is too
    short, without counting the decision."""
    A = Q.shape[1]
    if eps_table.shape[0] > 0 or epsilon < 0:
        n = decisions[s] + 1
        if n > eps_table.shape[0]:
            istate[TabularSlot.NEEDED.value] = n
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
    """Run (or resume) the episodes; returns a :class:`Request`.

    ``pending`` holds the three uniforms of a step interrupted after its draws (a schedule's
    table ran out while choosing the next action), so that a resumed step redraws nothing:
    ``pending[3] == 1`` marks one. ``constant_step < 0`` and ``epsilon < 0`` mark schedules,
    read from ``alpha_table`` and ``eps_table``."""
    S, A = Q.shape
    episodes = steps.shape[0]
    while istate[TabularSlot.EPISODE.value] < episodes:
        ep = istate[TabularSlot.EPISODE.value]
        if istate[TabularSlot.IN_EPISODE.value] == 0:
            if pending[3] == 0:
                if start_mode == Start.FIXED.value:
                    s = start_state
                elif start_mode == Start.UNIFORM.value:
                    s = rng.integers(0, S)
                else:
                    s = np.searchsorted(start_cdf, rng.random(), side="right")
                pending[0] = s
                pending[1] = rng.random()
                pending[2] = rng.random()
                pending[3] = 1
            s = int(pending[0])
            a = _epsilon_greedy(s, pending[1], pending[2], Q, epsilon, eps_table, decisions, istate)
            if a < 0:
                return Request.NEED_EPSILON.value
            pending[3] = 0
            istate[TabularSlot.STATE.value] = s
            istate[TabularSlot.ACTION.value] = a
            istate[TabularSlot.T.value] = 0
            istate[TabularSlot.IN_EPISODE.value] = 1
            fstate[TabularFloat.RETURN.value] = 0.0
            fstate[TabularFloat.DISCOUNT.value] = 1.0
        s = istate[TabularSlot.STATE.value]
        a = istate[TabularSlot.ACTION.value]
        t = istate[TabularSlot.T.value]
        ret = fstate[TabularFloat.RETURN.value]
        disc = fstate[TabularFloat.DISCOUNT.value]
        while not terminal[s] and t < limit:
            if record and (
                istate[TabularSlot.RECORDED.value] >= states_out.shape[0]
                or istate[TabularSlot.CHANGES.value] >= changes.shape[0]
            ):
                istate[TabularSlot.STATE.value] = s
                istate[TabularSlot.ACTION.value] = a
                istate[TabularSlot.T.value] = t
                fstate[TabularFloat.RETURN.value] = ret
                fstate[TabularFloat.DISCOUNT.value] = disc
                return Request.NEED_RECORD.value
            if pending[3] == 0:
                pending[0] = rng.random()
                pending[1] = rng.random()
                pending[2] = rng.random()
                pending[3] = 1
            row = s * A + a
            k = _entry(cum, row_start, indptr, row, pending[0])
            s2 = indices[k]
            lr = constant_step
            if constant_step < 0:
                n = visits[s, a] + 1
                if n > alpha_table.shape[0]:
                    istate[TabularSlot.NEEDED.value] = n
                    istate[TabularSlot.STATE.value] = s
                    istate[TabularSlot.ACTION.value] = a
                    istate[TabularSlot.T.value] = t
                    fstate[TabularFloat.RETURN.value] = ret
                    fstate[TabularFloat.DISCOUNT.value] = disc
                    return Request.NEED_ALPHA.value
                lr = alpha_table[n - 1]
            a2 = _epsilon_greedy(
                s2, pending[1], pending[2], Q, epsilon, eps_table, decisions, istate
            )
            if a2 < 0:
                istate[TabularSlot.STATE.value] = s
                istate[TabularSlot.ACTION.value] = a
                istate[TabularSlot.T.value] = t
                fstate[TabularFloat.RETURN.value] = ret
                fstate[TabularFloat.DISCOUNT.value] = disc
                return Request.NEED_EPSILON.value
            pending[3] = 0
            if record:
                states_out[istate[TabularSlot.RECORDED.value]] = s
                actions_out[istate[TabularSlot.RECORDED.value]] = a
                istate[TabularSlot.RECORDED.value] += 1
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
                    c = istate[TabularSlot.CHANGES.value]
                    changes[c, 0] = istate[TabularSlot.RECORDED.value] - 1
                    changes[c, 1] = s
                    changes[c, 2] = best
                    istate[TabularSlot.CHANGES.value] = c + 1
            s = s2
            a = a2
            t += 1
        steps[ep] = t
        returns[ep] = ret
        truncated[ep] = not terminal[s]
        if record:
            history[ep] = Q
        istate[TabularSlot.IN_EPISODE.value] = 0
        istate[TabularSlot.EPISODE.value] = ep + 1
        if unlimited and truncated[ep]:
            break
    return Request.DONE.value


# -- SMDP and intra-option Q-learning (solvers.options) ---------------------------------------
# Uniforms come in blocks of BLOCK, as the Python loop drew them, so the generator ends in the
# same state. Before a step that could need a visit count past the step-size table (checked
# conservatively, before any draw: the largest count of the state's row plus one) the kernel
# returns NEED_ALPHA; the resumed loop starts that step afresh.


BLOCK = 4096  # uniforms drawn at a time, as solvers.options._Uniforms draws them


class OptionSlot(enum.IntEnum):
    """Positions in the option loop's integer state."""

    EPISODE = 0
    PHASE = 1
    STATE = 2
    T = 3
    MADE = 4
    OPTION = 5
    FIRST_STATE = 6
    DRAWN = 7  # uniforms used of the current block
    SNAPSHOTS = 8
    NEEDED = 9


class OptionFloat(enum.IntEnum):
    """Positions in the option loop's float state."""

    RETURN = 0
    DISCOUNT = 1
    CUMULATIVE = 2
    POWER = 3


class Phase(enum.IntEnum):
    """Where the option loop stopped: before an episode's start, before a decision, or
    inside an option, before its next step."""

    AT_EPISODE_START = 0
    AT_DECISION = 1
    IN_OPTION = 2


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
    if istate[OptionSlot.DRAWN.value] == buffer.shape[0]:
        buffer[:] = rng.random(buffer.shape[0])
        istate[OptionSlot.DRAWN.value] = 0
    u = buffer[istate[OptionSlot.DRAWN.value]]
    istate[OptionSlot.DRAWN.value] += 1
    return u


@numba.njit(cache=True)
def _best_startable(Q, s, start_ptr, start_idx):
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
def _option_choice(rng, buffer, istate, Q, s, start_ptr, start_idx, epsilon, candidates):
    """ε-greedy over the options that may start in ``s``, ties broken uniformly (two uniforms,
    always drawn)."""
    u_explore = _uniform(rng, buffer, istate)
    u_pick = _uniform(rng, buffer, istate)
    lo = start_ptr[s]
    hi = start_ptr[s + 1]
    m = 0
    if u_explore >= epsilon:
        top = _best_startable(Q, s, start_ptr, start_idx)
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
def _option_action(action_det, cumulative, o, s, u):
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
def _largest_count(visits, s):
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
    """Run (or resume) the episodes; returns ``Request.DONE`` or ``Request.NEED_ALPHA`` (module
    docstring)."""
    S, n = Q.shape
    A = R.shape[1]
    episodes = steps.shape[0]
    table = constant_step < 0
    candidates = np.empty(n, dtype=np.int64)
    while istate[OptionSlot.EPISODE.value] < episodes:
        ep = istate[OptionSlot.EPISODE.value]
        if istate[OptionSlot.PHASE.value] == Phase.AT_EPISODE_START.value:
            if start_mode == Start.FIXED.value:
                s = start_state
            elif start_mode == Start.UNIFORM.value:
                s = min(int(_uniform(rng, buffer, istate) * S), S - 1)
            else:
                x = _uniform(rng, buffer, istate) * start_total
                s = min(int(np.searchsorted(start_cum, x, side="right")), S - 1)
            istate[OptionSlot.STATE.value] = s
            istate[OptionSlot.T.value] = 0
            istate[OptionSlot.MADE.value] = 0
            fstate[OptionFloat.RETURN.value] = 0.0
            fstate[OptionFloat.DISCOUNT.value] = 1.0
            istate[OptionSlot.PHASE.value] = Phase.AT_DECISION.value
        s = istate[OptionSlot.STATE.value]
        t = istate[OptionSlot.T.value]
        ret = fstate[OptionFloat.RETURN.value]
        disc = fstate[OptionFloat.DISCOUNT.value]
        while True:
            if istate[OptionSlot.PHASE.value] == Phase.AT_DECISION.value:
                if terminal[s] or t >= limit:
                    break
                if table and not intra and _largest_count(visits, s) + 1 > alpha_table.shape[0]:
                    istate[OptionSlot.NEEDED.value] = _largest_count(visits, s) + 1
                    istate[OptionSlot.STATE.value] = s
                    istate[OptionSlot.T.value] = t
                    fstate[OptionFloat.RETURN.value] = ret
                    fstate[OptionFloat.DISCOUNT.value] = disc
                    return Request.NEED_ALPHA.value
                if random_actions:
                    o = -1
                else:
                    o = _option_choice(
                        rng, buffer, istate, Q, s, start_ptr, start_idx, epsilon, candidates
                    )
                istate[OptionSlot.MADE.value] += 1
                istate[OptionSlot.OPTION.value] = o
                istate[OptionSlot.FIRST_STATE.value] = s
                fstate[OptionFloat.CUMULATIVE.value] = 0.0
                fstate[OptionFloat.POWER.value] = 1.0
                istate[OptionSlot.PHASE.value] = Phase.IN_OPTION.value
            o = istate[OptionSlot.OPTION.value]
            s0 = istate[OptionSlot.FIRST_STATE.value]
            cumulative_reward = fstate[OptionFloat.CUMULATIVE.value]
            power = fstate[OptionFloat.POWER.value]
            stopped = False
            while True:
                if table and intra and _largest_count(visits, s) + 1 > alpha_table.shape[0]:
                    istate[OptionSlot.NEEDED.value] = _largest_count(visits, s) + 1
                    istate[OptionSlot.STATE.value] = s
                    istate[OptionSlot.T.value] = t
                    fstate[OptionFloat.RETURN.value] = ret
                    fstate[OptionFloat.DISCOUNT.value] = disc
                    fstate[OptionFloat.CUMULATIVE.value] = cumulative_reward
                    fstate[OptionFloat.POWER.value] = power
                    return Request.NEED_ALPHA.value
                u_act = _uniform(rng, buffer, istate)
                u_move = _uniform(rng, buffer, istate)
                u_stop = _uniform(rng, buffer, istate)
                if random_actions:
                    a = min(int(u_act * A), A - 1)
                else:
                    a = _option_action(action_det, cumulative, o, s, u_act)
                row = s * A + a
                s2 = indices[_entry(cum, row_start, indptr, row, u_move)]
                r = R[s, a]
                cumulative_reward += power * r
                power *= gamma
                ret += disc * r
                disc *= gamma
                t += 1
                if intra:
                    end = terminal[s2]
                    top = 0.0 if end else _best_startable(Q, s2, start_ptr, start_idx)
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
                    value = smdp_target(
                        cumulative_reward, power, _best_startable(Q, s, start_ptr, start_idx)
                    )
                visits[s0, o] += 1
                lr = constant_step if not table else alpha_table[visits[s0, o] - 1]
                Q[s0, o] += lr * (value - Q[s0, o])
            istate[OptionSlot.PHASE.value] = Phase.AT_DECISION.value
        steps[ep] = t
        decisions[ep] = istate[OptionSlot.MADE.value]
        returns[ep] = ret
        truncated[ep] = not terminal[s]
        for j in range(keep.shape[0]):
            if keep[j] == ep + 1:
                snapshots[istate[OptionSlot.SNAPSHOTS.value]] = Q
                istate[OptionSlot.SNAPSHOTS.value] += 1
        istate[OptionSlot.PHASE.value] = Phase.AT_EPISODE_START.value
        istate[OptionSlot.EPISODE.value] = ep + 1
        if unlimited and truncated[ep]:
            break
    return Request.DONE.value


# -- trajectories and TD(lambda) (solvers.linear_td) ------------------------------------------
# TD(lambda)'s dot products phi'theta are summed left to right; the numpy loop before summed
# them with einsum, in its own order, so iterates may differ from the earlier release's in the
# last bits (never in a draw).


@numba.njit(cache=True)
def _policy_action(policy, actions_of, s, u):
    """The policy's action in ``s``: deterministic (``actions_of`` empty), or the number of
    cumulative action probabilities at most ``u`` (capped at the last action)."""
    if actions_of.shape[0] == 0:
        return policy[s]
    A = actions_of.shape[1]
    count = 0
    for j in range(A):
        if actions_of[s, j] <= u:
            count += 1
    return min(count, A - 1)


@numba.njit(cache=True)
def trajectory(n_actions, policy, actions_of, cum, row_start, indptr, indices, s, u_action, u_next):
    """One trajectory from ``s`` with the uniforms the caller drew: ``(states, actions,
    next_states)``."""
    n = u_action.shape[0]
    states = np.empty(n, dtype=np.int64)
    actions = np.empty(n, dtype=np.int64)
    nexts = np.empty(n, dtype=np.int64)
    for t in range(n):
        a = _policy_action(policy, actions_of, s, u_action[t])
        s2 = indices[_entry(cum, row_start, indptr, s * n_actions + a, u_next[t])]
        states[t] = s
        actions[t] = a
        nexts[t] = s2
        s = s2
    return states, actions, nexts


@numba.njit(cache=True)
def trajectories(rng, n_actions, policy, actions_of, cum, row_start, indptr, indices, starts, n):
    """``len(starts)`` trajectories of ``n`` steps side by side: at each step the uniforms of
    every run's action, then of every run's transition (the draws of the vectorized loop).
    Returns ``(states, actions, next_states)``, each ``(runs, n)``."""
    runs = starts.shape[0]
    states = np.empty((runs, n), dtype=np.int64)
    actions = np.empty((runs, n), dtype=np.int64)
    nexts = np.empty((runs, n), dtype=np.int64)
    u_action = np.empty(runs)
    u_next = np.empty(runs)
    s = starts.copy()
    for t in range(n):
        for i in range(runs):
            u_action[i] = rng.random()
        for i in range(runs):
            u_next[i] = rng.random()
        for i in range(runs):
            a = _policy_action(policy, actions_of, s[i], u_action[i])
            states[i, t] = s[i]
            actions[i, t] = a
            s2 = indices[_entry(cum, row_start, indptr, s[i] * n_actions + a, u_next[i])]
            nexts[i, t] = s2
            s[i] = s2
    return states, actions, nexts


@numba.njit(cache=True)
def td_lambda_runs(Phi, states, nexts, rewards, gamma, lam, replacing, steps, theta, record_every):
    """Online TD(λ) of every run (``states``, ``nexts``, ``rewards``: ``(n, runs)``; ``theta``
    ``(runs, K)``, updated in place) with step ``steps[t]`` at step ``t + 1``. Returns the
    history ``(n // record_every, runs, K)`` (empty without ``record_every``)."""
    n, runs = states.shape
    K = Phi.shape[1]
    decay = gamma * lam
    z = np.zeros((runs, K))
    m = n // record_every if record_every > 0 else 0
    history = np.empty((m, runs, K))
    for t in range(n):
        step = steps[t]
        for r in range(runs):
            phi = Phi[states[t, r]]
            nxt = Phi[nexts[t, r]]
            next_value = 0.0
            value = 0.0
            for k in range(K):
                next_value += nxt[k] * theta[r, k]
            for k in range(K):
                value += phi[k] * theta[r, k]
            delta = rewards[t, r] + gamma * next_value - value
            for k in range(K):
                if replacing and phi[k] != 0:
                    z[r, k] = phi[k]
                elif replacing:
                    z[r, k] = decay * z[r, k]
                else:
                    z[r, k] = decay * z[r, k] + phi[k]
            scale = step * delta
            for k in range(K):
                theta[r, k] += scale * z[r, k]
        if record_every > 0 and (t + 1) % record_every == 0:
            history[(t + 1) // record_every - 1] = theta
    return history


# -- R-max and E3 (solvers.exploration) -------------------------------------------------------
# The uniforms are drawn by the caller before the run (as before); a kernel runs until a pair
# (R-max) or a state (E3) becomes known, returns, and the caller plans and calls again.


class Mode(enum.IntEnum):
    """What an exploring agent's step was (solvers.exploration.MODES, in order)."""

    EXPLOIT = 0
    EXPLORE = 1
    WANDER = 2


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
        nxt = indices[_entry(cum, row_start, indptr, row, uniforms[i])]
        states[i] = s
        actions[i] = a
        optimal[i] = good[s]
        event = False
        if known[row]:
            modes[i] = Mode.EXPLOIT.value
        else:
            modes[i] = Mode.EXPLORE.value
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
def _least_tried_action(tries):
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
            mode = Mode.WANDER.value
            a = _least_tried_action(seen[s])
            to_go = 0
        elif to_go > 0 or explores[s]:
            if to_go == 0:
                to_go = horizon
            mode = Mode.EXPLORE.value
            a = explore_actions[to_go - 1, s]
            to_go -= 1
        else:
            mode = Mode.EXPLOIT.value
            a = exploit_actions[s]
        row = s * A + a
        nxt = indices[_entry(cum, row_start, indptr, row, uniforms[i])]
        states[i] = s
        actions[i] = a
        modes[i] = mode
        optimal[i] = mode == Mode.EXPLOIT.value and exploit_values[s] >= targets[s]
        event = False
        if mode == Mode.WANDER.value:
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


# -- LQR episodes (solvers.policy_gradient) ---------------------------------------------------
# The episodes advance together, each step's process noise drawn for every episode in the
# order numpy fills an (episodes, states) array. The small matrix products are summed left to
# right, where numpy called BLAS: the states and costs agree with the numpy loop's to
# round-off, not bit for bit.


@numba.njit(cache=True)
def lqr_episodes(rng, x0, noises, K, A, B, Q, R, process, sigma):
    """States ``(n, H, nx)`` and costs ``(n, H)`` of the episodes from ``x0`` ``(n, nx)`` with
    exploration noises ``noises`` ``(n, H, m)``; ``process`` is the process noise's factor.
    A step's process noise is drawn for every episode before any episode moves (the numpy
    loop drew it after computing the step's controls and costs, which draw nothing)."""
    n, H, m = noises.shape
    nx = x0.shape[1]
    states = np.empty((n, H, nx))
    costs = np.empty((n, H))
    x = x0.copy()
    w = np.empty((n, nx))
    u = np.empty(m)
    new = np.empty(nx)
    for t in range(H):
        for i in range(n):
            for k in range(nx):
                w[i, k] = rng.standard_normal()
        for i in range(n):
            for j in range(m):
                total = 0.0
                for k in range(nx):
                    total += -x[i, k] * K[j, k]
                u[j] = total + sigma * noises[i, t, j]
            state_cost = 0.0
            for k in range(nx):
                states[i, t, k] = x[i, k]
                row = 0.0
                for ell in range(nx):
                    row += x[i, ell] * Q[ell, k]
                state_cost += row * x[i, k]
            control_cost = 0.0
            for j in range(m):
                row = 0.0
                for ell in range(m):
                    row += u[ell] * R[ell, j]
                control_cost += row * u[j]
            costs[i, t] = state_cost + control_cost
            for k in range(nx):
                drift = 0.0
                for ell in range(nx):
                    drift += x[i, ell] * A[k, ell]
                push = 0.0
                for j in range(m):
                    push += u[j] * B[k, j]
                shock = 0.0
                for ell in range(nx):
                    shock += w[i, ell] * process[k, ell]
                new[k] = drift + push + shock
            for k in range(nx):
                x[i, k] = new[k]
    return states, costs
