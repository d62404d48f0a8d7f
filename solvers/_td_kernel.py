r"""Compiled loops of :mod:`solvers.linear_td`: simulating trajectories and online TD(λ).

Each is the loop it replaces step for step, with the same draws from the caller's
``numpy.random.Generator`` (numba calls its bit generator: the same stream, the generator left
in the same state). A step is a few scalar operations per run, so the interpreter's overhead was
almost all of the cost; compiled, runs side by side are a loop over runs inside the loop over
time.

Summation order: a dot product :math:`\phi^\top\theta` is summed left to right over the
features. The numpy version it replaces summed with ``einsum``, whose order is its own, so
TD(λ)'s iterates may differ from the earlier release's in the last bits (not in any draw); the
tests hold the kernel to a plain per-run loop with this order, bit for bit.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def _successor(cum, row_start, indptr, indices, row, u):
    """The successor of ``row`` selected by the uniform ``u``: the first stored transition whose
    cumulative probability passes ``u``'s point in the row (as the Python sampler draws)."""
    lo = indptr[row]
    hi = indptr[row + 1]
    base = row_start[row]
    target = base + u * (cum[hi - 1] - base)
    k = lo + np.searchsorted(cum[lo:hi], target, side="right")
    if k > hi - 1:
        k = hi - 1
    return indices[k]


@numba.njit(cache=True)
def _action(policy, actions_of, s, u):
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
        a = _action(policy, actions_of, s, u_action[t])
        s2 = _successor(cum, row_start, indptr, indices, s * n_actions + a, u_next[t])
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
            a = _action(policy, actions_of, s[i], u_action[i])
            states[i, t] = s[i]
            actions[i, t] = a
            s2 = _successor(cum, row_start, indptr, indices, s[i] * n_actions + a, u_next[i])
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
