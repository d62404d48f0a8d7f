r"""Models from gymnasium, checked against gymnasium's own dynamics.

:meth:`theory.mdp.FiniteMDP.from_gymnasium` reads a toy-text environment's model (its
``P[s][a]`` table). :func:`compare_with_rollouts` checks that reading independently: it solves
the model, runs the optimal policy in the environment itself (``env.unwrapped.step``, which
samples from the environment's random generator and ends episodes by its own rules), and asks
whether the Monte-Carlo mean of the discounted returns from ``env.reset()`` covers the model's
value :math:`\sum_s \mu_0(s) V^*(s)` (:math:`\mu_0` the environment's start distribution).

The interval
------------
Each episode runs until it terminates or for :math:`H` steps. Under the policy, a transition
that does not end the episode pays a reward in :math:`[a, b]` and one that ends it a reward in
:math:`[c, d]` (read off the table for the policy's actions), so a return lies in
:math:`[\min(a, 0)/(1-\gamma) + \min(c, 0),\; \max(b, 0)/(1-\gamma) + \max(d, 0)]`, of length
:math:`B`; stopping at :math:`H` changes a return by at most :math:`\gamma^H B`. The
two-sided empirical Bernstein interval (:func:`theory.bounds.empirical_bernstein_radius`, each
side at level :math:`\alpha/2`) widened by :math:`\gamma^H B` and by the value's certified
bound then covers the model's value with probability at least :math:`1-\alpha` if the model is
the environment's.
"""

from __future__ import annotations

import math

import numpy as np

from theory.bounds import discounted_return_range, empirical_bernstein_radius
from theory.errors import InvalidArgumentError

__all__ = ["compare_with_rollouts", "return_range", "rollout_returns"]


def return_range(env, policy, gamma):
    """``(lo, hi)``: the range of a discounted return under ``policy`` (module docstring)."""
    table = env.unwrapped.P
    going, ending = [], []
    for s, a in enumerate(policy):
        for probability, _, reward, done in table[s][int(a)]:
            if probability > 0:
                (ending if done else going).append(float(reward))
    return discounted_return_range(going, gamma, ending)


def rollout_returns(env, policy, gamma, episodes, *, horizon, seed):
    """Discounted returns of ``episodes`` episodes of ``policy`` in ``env`` (its own ``reset``
    and ``step``), each stopped when it terminates or after ``horizon`` steps."""
    base = env.unwrapped
    policy = np.asarray(policy, dtype=int)
    returns = np.empty(episodes)
    state, _ = env.reset(seed=int(seed))
    for episode in range(episodes):
        if episode:
            state, _ = env.reset()
        total, discount = 0.0, 1.0
        for _ in range(horizon):
            state, reward, terminated, _, _ = base.step(int(policy[state]))
            total += discount * float(reward)
            discount *= gamma
            if terminated:
                break
        returns[episode] = total
    return returns


def compare_with_rollouts(
    env, gamma, *, episodes=20_000, alpha=1e-3, seed=0, horizon=None, model=None
):
    """Solve ``model`` (default ``FiniteMDP.from_gymnasium(env, gamma)``) and compare its
    value with the mean return of its optimal policy in ``env`` (module docstring).

    Returns a dict: ``model_value``, ``rollout_mean``, ``radius`` (the interval's half-width:
    statistics, truncation and the value's bound), ``covered`` (the model's value is inside),
    ``horizon``, ``episodes``, ``alpha``, ``return_range``.
    """
    from solvers.dp import policy_iteration
    from theory.mdp import FiniteMDP

    if not 0 < alpha < 1:
        raise InvalidArgumentError(f"alpha must be in (0, 1), got {alpha!r}")
    mdp = FiniteMDP.from_gymnasium(env, gamma) if model is None else model
    if mdp.initial is None:
        raise InvalidArgumentError("the environment has no initial_state_distrib to compare from")
    solution = policy_iteration(mdp)
    lo, hi = return_range(env, solution.policy, gamma)
    width = hi - lo
    if horizon is None:  # truncation at most a thousandth of the statistical radius's floor
        horizon = max(1, math.ceil(math.log(1e-6) / math.log(gamma)))
    returns = rollout_returns(env, solution.policy, gamma, episodes, horizon=horizon, seed=seed)
    truncation = gamma**horizon * width
    radius = (
        empirical_bernstein_radius(returns, width, alpha / 2)
        + truncation
        + solution.value_error_bound
    )
    model_value = float(mdp.initial @ solution.V)
    mean = float(returns.mean())
    return {
        "model_value": model_value,
        "rollout_mean": mean,
        "radius": float(radius),
        "covered": bool(abs(mean - model_value) <= radius),
        "horizon": horizon,
        "episodes": episodes,
        "alpha": alpha,
        "return_range": (lo, hi),
        "truncation": truncation,
    }
