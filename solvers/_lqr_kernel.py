r"""The compiled simulation of LQR episodes (:func:`solvers.policy_gradient.sample_lqr_episodes`).

The episodes advance together, one time step at a time, drawing each step's process noise for
every episode in the order numpy fills an ``(episodes, states)`` array: the same draws from the
caller's ``numpy.random.Generator`` as the numpy loop it replaced (numba calls its bit
generator), which the tests check. The small matrix products are summed left to right here,
where numpy called BLAS, so the states and costs agree with the numpy loop's to round-off, not
bit for bit. Compiled because each step was a dozen numpy calls on thin ``(episodes, 2)``
arrays.
"""

from __future__ import annotations

import numba
import numpy as np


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
