r"""Named MDP instances: random sparse MDPs and small models with closed-form values.

Random sparse MDPs
------------------
:func:`random_mdp` draws, for each of the ``S*A`` pairs, ``k`` successor states uniformly with
replacement (duplicates merge, so a row has at most ``k`` distinct successors) and weights
uniform on (0, 1], normalized to sum to 1; rewards are uniform on [0, 1). Construction is
vectorized and costs ``O(S*A*k)`` time and memory, so ``S = 10**6`` builds in about a second.

Closed-form models
------------------
:func:`two_state_choice`: state 0 chooses between *stay* (reward ``r_stay``, stay in 0) and *go*
(reward 0, move to 1); state 1 is absorbing with reward ``r_goal`` under both actions. Then

.. math::

    V^*(1) = \frac{r_{goal}}{1-\gamma}, \qquad
    V^*(0) = \max\Bigl(\frac{r_{stay}}{1-\gamma}, \frac{\gamma\, r_{goal}}{1-\gamma}\Bigr).

:func:`plateau_pair`: two states, each with *stay* (action 0) and *switch* (action 1, to the
other state, reward 0); staying pays 1 in state 0 and ``r_far`` in state 1. From state 0

.. math::

    V^*(0) = \max\Bigl(\frac{1}{1-\gamma}, \frac{\gamma\, r_{far}}{1-\gamma}\Bigr),

the second when :math:`\gamma r_{far} > 1`. A policy that almost always stays in state 0 and
almost always leaves state 1 sits on a plateau: switching from 0 only pays once state 1 is
kept, and state 1 is almost never reached.

:func:`forest_management`: pymdptoolbox's ``example.forest`` model (S = 3 by default; action 0
*wait*, action 1 *cut*; fire with probability ``p`` sends the forest back to the youngest state),
kept for the regression tests of ``tests/regression``.

Features for approximate LPs
----------------------------
:func:`random_features` draws ``K`` Gaussian columns (the first one constant when asked);
:func:`polynomial_features` evaluates ``1, x/N, (x/N)^2, ...`` on a queue length ``x``; and
:func:`two_absorbing_states` is the ALP infeasibility counterexample without a constant feature: two
absorbing states with reward 1 and the single feature ``(1, -1)``, for which the ALP asks
``theta >= 1/(1-gamma)`` and ``-theta >= 1/(1-gamma)``.

Controlled queue
----------------
:func:`controlled_queue`: a single queue of capacity ``N - 1`` (states ``x = 0..N-1``), in the
spirit of de Farias & Van Roy (2003), whose exact rates could not be checked against the paper and
are not used here. In each period a job arrives with probability ``p``; action ``a`` serves a job
with
probability ``q_a`` (if the queue is not empty); arrivals to a full queue are lost. The reward
is ``-(x + service_cost[a])``: holding cost plus a price for faster service.
:func:`geometric_weights` gives the state-relevance weights ``c(x) proportional to xi^x`` of
that paper.

Chains for least-squares methods
--------------------------------
:func:`chain_walk`: states :math:`0..n-1` in a row, actions *left* (0) and *right* (1); the
chosen move happens with probability ``success`` and the opposite one otherwise, and a move out
of the row leaves the agent in place. The reward is 1 in the states ``rewarded`` (0-based) and 0
elsewhere, received for the state the agent is in. The 4-state walk (rewards in the middle two
states, ``success=0.9``, ``gamma=0.9``) is the chain of Lagoudakis & Parr's LSPI experiments as
the lecture's summary states it; its optimal policy is right, right, left, left (checked here by
policy iteration, not taken from the paper, whose text was not read). The 50-state default
rewards states 9 and 40 (0-based), with ``success=0.9``: checked against RLPy's ``FiftyChain``
domain, which encodes "the 50-state chain described by Lagoudakis & Parr, 2003" that way; not
against the paper's text.
:func:`theta_two_theta`: two states, one feature :math:`\phi = (1, 2)`, both states move to the
second, reward 0 (the off-policy TD counterexample; derived in :mod:`checks.claims.td`).

Exploration instances
---------------------
:func:`combination_lock` (the right action in each of ``n`` states advances, any other resets:
a uniformly random policy needs a number of steps exponential in ``n`` to open it) and
:func:`distant_reward_chain` (a small reward for going back to the start, the large one at the
far end), both constructed here.

Grid worlds
-----------
:func:`grid_world`: cells of an ``n_rows x n_cols`` grid, actions up/right/down/left. The chosen
move happens with probability ``success``; otherwise one of the *other three* directions, each
with probability ``(1 - success)/3``. A move into the outer wall leaves the agent in place. Every
step costs ``step_reward`` (−1 by default) and the goal cell is absorbing with reward 0, so
``V*(s)`` is minus the expected discounted number of steps to the goal.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from theory.errors import InvalidArgumentError
from theory.mdp import FiniteMDP
from theory.validation import check_rng, integer, real_number

__all__ = [
    "chain_walk",
    "combination_lock",
    "controlled_queue",
    "distant_reward_chain",
    "forest_management",
    "geometric_weights",
    "grid_world",
    "ng_russell_grid",
    "nhr_grid",
    "plateau_pair",
    "polynomial_features",
    "random_features",
    "random_mdp",
    "river_swim",
    "theta_two_theta",
    "two_absorbing_states",
    "two_state_choice",
]

GRID_MOVES = np.array([(-1, 0), (0, 1), (1, 0), (0, -1)])  # up, right, down, left


def _positive_int(name, value, minimum=1):
    return integer(value, name, minimum=minimum, phrase=f"an integer >= {minimum}")


def random_mdp(rng, n_states, n_actions, *, n_successors=None, gamma=0.95, reward_scale=1.0):
    """A random MDP with sparse transitions.

    Parameters
    ----------
    rng : numpy.random.Generator
        The only source of randomness.
    n_states, n_actions : int
        Sizes ``S`` and ``A``.
    n_successors : int, optional
        Successor draws per pair (with replacement); ``None`` gives dense rows.
    gamma : float
        Discount.
    reward_scale : float
        Rewards are uniform on ``[0, reward_scale)``.
    """
    check_rng(rng)
    S = _positive_int("n_states", n_states)
    A = _positive_int("n_actions", n_actions)
    L = S * A
    P = random_stochastic_rows(rng, L, S, n_successors)
    R = rng.random((S, A)) * reward_scale
    return FiniteMDP(P, R, gamma)


def random_stochastic_rows(rng, n_rows, n_cols, n_successors=None):
    """The random CSR transition rows of :func:`random_mdp` (same draws, same order)."""
    if n_successors is None:
        weights = rng.random((n_rows, n_cols)) + np.finfo(float).tiny
        weights /= weights.sum(axis=1, keepdims=True)
        return sp.csr_array(weights)
    k = _positive_int("n_successors", n_successors)
    cols = rng.integers(0, n_cols, size=(n_rows, k))
    weights = 1.0 - rng.random((n_rows, k))  # in (0, 1]
    weights /= weights.sum(axis=1, keepdims=True)
    indptr = np.arange(0, n_rows * k + 1, k)
    P = sp.csr_array((weights.ravel(), cols.ravel(), indptr), shape=(n_rows, n_cols))
    P.sum_duplicates()
    return P


def two_state_choice(gamma, r_stay=1.0, r_goal=2.0):
    """Two states with a closed-form ``V*`` (module docstring); returns ``(mdp, V_star)``."""
    P = np.zeros((2, 2, 2))  # (A, S, S)
    P[0, 0, 0] = 1.0  # stay
    P[1, 0, 1] = 1.0  # go
    P[:, 1, 1] = 1.0
    R = np.array([[r_stay, 0.0], [r_goal, r_goal]])
    mdp = FiniteMDP.from_dense(P, R, gamma)
    v1 = r_goal / (1 - gamma)
    v0 = max(r_stay / (1 - gamma), gamma * v1)
    return mdp, np.array([v0, v1])


def plateau_pair(gamma, r_far=3.0):
    """The two-state plateau model (module docstring); returns ``(mdp, V_star)``."""
    gamma = float(gamma)
    P = np.zeros((2, 2, 2))  # (A, S, S)
    P[0, 0, 0] = P[0, 1, 1] = 1.0  # stay
    P[1, 0, 1] = P[1, 1, 0] = 1.0  # switch
    R = np.array([[1.0, 0.0], [float(r_far), 0.0]])
    mdp = FiniteMDP.from_dense(P, R, gamma)
    v1 = max(r_far, gamma) / (1 - gamma)
    v0 = max(1.0, gamma * r_far) / (1 - gamma)
    return mdp, np.array([v0, v1])


def forest_management(S=3, r1=4.0, r2=2.0, p=0.1, gamma=0.9):
    """pymdptoolbox's forest-management example as a :class:`FiniteMDP`.

    Action 0 (wait): with probability ``p`` a fire sends the forest to state 0, otherwise it ages
    by one state (the oldest stays oldest); reward ``r1`` in the oldest state. Action 1 (cut):
    back to state 0; reward 1 in states ``1..S-2``, ``r2`` in the oldest, 0 in state 0.
    """
    S = _positive_int("S", S, minimum=2)
    if not 0 <= real_number(p, "p") <= 1:
        raise InvalidArgumentError(f"p must be a probability in [0, 1], got {p!r}")
    P = np.zeros((2, S, S))
    P[0, :, 0] = p
    P[0, np.arange(S - 1), np.arange(1, S)] = 1 - p
    P[0, S - 1, S - 1] = 1 - p
    P[1, :, 0] = 1.0
    R = np.zeros((S, 2))
    R[S - 1, 0] = r1
    R[1:, 1] = 1.0
    R[S - 1, 1] = r2
    return FiniteMDP.from_dense(P, R, gamma)


def _grid_moves(n_rows, n_cols, probs):
    """The transitions of a grid whose chosen move ``a`` goes in direction ``d`` (``GRID_MOVES``)
    with probability ``probs[a, d]``, a move off the grid staying put: COO ``(rows, cols, vals)``
    with rows ``s * 4 + a`` (duplicates at the walls, summed by the caller's sparse array)."""
    S, A = n_rows * n_cols, 4
    r, c = np.divmod(np.arange(S), n_cols)
    dest = np.empty((S, 4), dtype=np.int64)  # next state of each direction of move
    for d, (dr, dc) in enumerate(GRID_MOVES):
        nr = np.clip(r + dr, 0, n_rows - 1)
        nc = np.clip(c + dc, 0, n_cols - 1)
        dest[:, d] = nr * n_cols + nc
    rows = np.repeat(np.arange(S * A), 4)
    cols = dest[:, None, :].repeat(A, axis=1).reshape(-1)
    vals = np.tile(probs.reshape(-1), S)
    return rows, cols, vals


def ng_russell_grid(n=5, *, noise=0.3, gamma=0.9):
    r"""The grid of Ng & Russell's (2000) first experiment as secondary sources and published
    implementations describe it (the paper was not read): ``n x n`` cells (row 0 on top), the
    four moves of ``GRID_MOVES``; a chosen move happens w.p. :math:`1 - \text{noise}` and a
    uniformly random one (the chosen one included) otherwise, a move off the grid stays put;
    the reward is a state reward, 1 in the upper-right cell and 0 elsewhere, and no state is
    absorbing. Returns ``(mdp, R, goal)``: the MDP with :math:`R(s, a) = R(s)`, the state reward
    and the goal's index."""
    n = _positive_int("n", n, minimum=2)
    noise = real_number(noise, "noise")
    if not 0.0 <= noise <= 1.0:
        raise InvalidArgumentError(f"noise must be a probability in [0, 1], got {noise!r}")
    probs = np.full((4, 4), noise / 4)
    probs[np.arange(4), np.arange(4)] += 1 - noise
    rows, cols, vals = _grid_moves(n, n, probs)
    P = sp.csr_array((vals, (rows, cols)), shape=(n * n * 4, n * n))
    P.sum_duplicates()
    P.eliminate_zeros()  # noise 0: the other directions have probability 0
    goal = n - 1
    R = np.zeros(n * n)
    R[goal] = 1.0
    return FiniteMDP(P, np.zeros((n * n, 4)), gamma).with_state_reward(R), R, goal


def grid_world(n_rows, n_cols, *, goal=None, success=0.8, step_reward=-1.0, gamma=0.99):
    """A slippery grid world with an absorbing goal (module docstring); vectorized construction.

    Parameters
    ----------
    n_rows, n_cols : int
    goal : (row, col), optional
        Default: the bottom-right corner.
    success : float
        Probability that the chosen move happens, in [0, 1].
    step_reward : float
        Reward of every step outside the goal.
    gamma : float
    """
    n_rows = _positive_int("n_rows", n_rows)
    n_cols = _positive_int("n_cols", n_cols)
    if not 0 <= success <= 1:
        raise InvalidArgumentError(f"success must be a probability in [0, 1], got {success!r}")
    goal = (n_rows - 1, n_cols - 1) if goal is None else tuple(goal)
    if not (0 <= goal[0] < n_rows and 0 <= goal[1] < n_cols):
        raise InvalidArgumentError(f"goal={goal!r} is outside the {n_rows}x{n_cols} grid")
    S, A = n_rows * n_cols, 4
    slip = (1 - success) / 3
    probs = np.full((A, 4), slip)
    np.fill_diagonal(probs, success)  # probs[a, d]: chosen a, actual direction d
    rows, cols, vals = _grid_moves(n_rows, n_cols, probs)
    g = goal[0] * n_cols + goal[1]
    keep = rows // A != g
    rows = np.concatenate([rows[keep], g * A + np.arange(A)])
    cols = np.concatenate([cols[keep], np.full(A, g)])
    vals = np.concatenate([vals[keep], np.ones(A)])
    P = sp.csr_array((vals, (rows, cols)), shape=(S * A, S))
    P.sum_duplicates()
    R = np.full((S, A), float(step_reward))
    R[g] = 0.0
    return FiniteMDP(P, R, gamma)


def random_features(rng, n_states, n_features, *, constant=True):
    """``n_states x n_features`` standard-normal features; the first column is 1 if
    ``constant``."""
    n_states = _positive_int("n_states", n_states)
    n_features = _positive_int("n_features", n_features)
    Phi = rng.standard_normal((n_states, n_features))
    if constant:
        Phi[:, 0] = 1.0
    return Phi


def polynomial_features(n_states, degree=2):
    """Columns ``(x/N)^k`` for ``k = 0..degree`` on states ``x = 0..N-1`` (scaled so that the
    LP stays well conditioned)."""
    n_states = _positive_int("n_states", n_states)
    degree = _positive_int("degree", degree, minimum=0)
    x = np.arange(n_states) / n_states
    return np.vander(x, degree + 1, increasing=True)


def geometric_weights(n_states, xi=0.99):
    """State-relevance weights ``c(x)`` proportional to ``xi**x``, normalized to sum to 1."""
    n_states = _positive_int("n_states", n_states)
    if not 0 < xi <= 1:
        raise InvalidArgumentError(f"xi must be in (0, 1], got {xi!r}")
    w = xi ** np.arange(n_states, dtype=float)
    return w / w.sum()


def controlled_queue(
    n_states,
    *,
    arrival=0.3,
    service=(0.2, 0.4, 0.6, 0.8),
    service_cost=(0.0, 0.4, 1.2, 2.4),
    gamma=0.99,
):
    """A controlled single queue (module docstring) as a :class:`FiniteMDP`."""
    N = _positive_int("n_states", n_states, minimum=2)
    service = np.asarray(service, dtype=float)
    service_cost = np.asarray(service_cost, dtype=float)
    if service.shape != service_cost.shape or service.ndim != 1:
        raise InvalidArgumentError(
            f"service and service_cost must be vectors of one length, got {service.shape} and "
            f"{service_cost.shape}"
        )
    if not (0 <= arrival <= 1) or (service < 0).any() or (service > 1).any():
        raise InvalidArgumentError("arrival and service rates must be probabilities")
    A = service.size
    x = np.repeat(np.arange(N), A)
    q = np.tile(service, N)
    q = np.where(x > 0, q, 0.0)
    p = arrival
    # up: arrival and no departure; down: departure and no arrival; else stay
    up = np.where(x < N - 1, p * (1 - q), 0.0)
    down = q * (1 - p)
    stay = 1.0 - up - down
    rows = np.arange(N * A)
    P = sp.csr_array(
        (
            np.concatenate([stay, up, down]),
            (
                np.concatenate([rows, rows, rows]),
                np.concatenate([x, np.minimum(x + 1, N - 1), np.maximum(x - 1, 0)]),
            ),
        ),
        shape=(N * A, N),
    )
    P.sum_duplicates()
    P.eliminate_zeros()
    R = -(np.arange(N)[:, None] + service_cost[None, :])
    return FiniteMDP(P, R, gamma)


def two_absorbing_states(gamma=0.9, reward=1.0):
    """Two absorbing states with reward ``reward`` and the feature ``(1, -1)``: the ALP is
    infeasible (module docstring). Returns ``(mdp, Phi)``."""
    P = np.zeros((1, 2, 2))
    P[0] = np.eye(2)
    mdp = FiniteMDP.from_dense(P, np.full((2, 1), float(reward)), gamma)
    return mdp, np.array([[1.0], [-1.0]])


def nhr_grid(n=10, *, success=0.8, gamma=0.999999):
    """The 10 x 10 grid of Ng, Harada & Russell (1999) as used on the lecture's slide.

    Start in the top-left corner, goal in the bottom-right corner (the paper's text could not
    be checked for the corners, so this is the convention chosen), reward -1
    per step, actions succeed with probability ``success`` and otherwise move in one of the
    other three directions uniformly; the goal is absorbing with reward 0. The task is
    undiscounted: learners run with ``gamma=1``; the MDP carries ``gamma`` close to 1 for the
    exact solvers. Returns ``(mdp, start, goal, phi0)`` with the potential
    ``phi0(s) = -manhattan(s, goal) / success``.
    """
    n = _positive_int("n", n, minimum=2)
    mdp = grid_world(n, n, goal=(n - 1, n - 1), success=success, step_reward=-1.0, gamma=gamma)
    r, c = np.divmod(np.arange(n * n), n)
    phi0 = -((n - 1 - r) + (n - 1 - c)) / success
    return mdp, 0, n * n - 1, phi0


def chain_walk(n=4, *, rewarded=None, success=0.9, gamma=0.9):
    """The chain walk (module docstring): ``n`` states, actions left (0) and right (1); by
    default the two middle states are rewarded for ``n = 4`` and states 9 and 40 for
    ``n = 50``. Returns the :class:`~theory.mdp.FiniteMDP`."""
    n = _positive_int("n", n, minimum=2)
    success = real_number(success, "success")
    if not 0.0 <= success <= 1.0:
        raise InvalidArgumentError(f"success must be a probability in [0, 1], got {success!r}")
    if rewarded is None:
        rewarded = {4: (1, 2), 50: (9, 40)}.get(n)
        if rewarded is None:
            raise InvalidArgumentError(f"give rewarded (0-based states) for a chain of n={n}")
    rewarded = np.asarray(rewarded, dtype=np.int64).reshape(-1)
    if rewarded.size and (rewarded.min() < 0 or rewarded.max() >= n):
        raise InvalidArgumentError(f"rewarded must be states in [0, {n}), got {rewarded.tolist()}")
    P = np.zeros((2, n, n))
    states = np.arange(n)
    for a, step in ((0, -1), (1, 1)):
        intended = np.clip(states + step, 0, n - 1)
        opposite = np.clip(states - step, 0, n - 1)
        np.add.at(P[a], (states, intended), success)
        np.add.at(P[a], (states, opposite), 1.0 - success)
    R = np.zeros(n)
    R[rewarded] = 1.0
    return FiniteMDP.from_dense(P, R, gamma)


def theta_two_theta(gamma=0.9):
    """The two-state off-policy counterexample: ``(mdp, Phi)`` with both states moving to the
    second, reward 0 and the single feature ``phi = (1, 2)``."""
    P = np.array([[[0.0, 1.0], [0.0, 1.0]]])
    return FiniteMDP.from_dense(P, np.zeros((2, 1)), gamma), np.array([[1.0], [2.0]])


def combination_lock(n, *, n_actions=2, combination=None, gamma=0.95):
    r"""A combination lock of length ``n`` (a hard exploration instance, constructed here):
    states ``0 .. n``; in state :math:`i < n` the action ``combination[i]`` (all 0 by default)
    moves to :math:`i+1` and every other action back to 0; entering state ``n`` pays 1 and ``n``
    is absorbing with reward 0. :math:`V^*(0) = \gamma^{n-1}`, while a policy choosing
    uniformly among ``n_actions`` actions needs :math:`(A^{n+1} - A)/(A - 1)` steps on average
    to open it from 0 (exponential in ``n``; checked by an exact linear solve in the tests)."""
    n = _positive_int("n", n)
    A = _positive_int("n_actions", n_actions, minimum=2)
    combination = np.zeros(n, dtype=np.int64) if combination is None else np.asarray(combination)
    if combination.shape != (n,) or combination.min() < 0 or combination.max() >= A:
        raise InvalidArgumentError(
            f"combination must hold {n} actions in [0, {A}), got {np.asarray(combination).tolist()}"
        )
    P = np.zeros((A, n + 1, n + 1))
    P[:, :n, 0] = 1.0
    P[combination, np.arange(n), 0] = 0.0
    P[combination, np.arange(n), np.arange(1, n + 1)] = 1.0
    P[:, n, n] = 1.0
    R = np.zeros((n + 1, A))
    R[n - 1, combination[n - 1]] = 1.0
    return FiniteMDP.from_dense(P, R, gamma)


def distant_reward_chain(n, *, small=0.05, slip=0.0, gamma=0.95):
    r"""A chain with a distant reward (constructed here, in the manner of Strens's chain):
    states ``0 .. n-1``; action 1 moves forward (staying in the last state) and pays 1 when
    taken in the last state, action 0 returns to state 0 and pays ``small``; with probability
    ``slip`` an action has the other one's effect. Without slip, forward everywhere is optimal
    iff :math:`\gamma^{n-1} > \text{small}`, and a learner that is greedy on its first
    rewards keeps collecting ``small``."""
    n = _positive_int("n", n, minimum=2)
    small, slip = real_number(small, "small"), real_number(slip, "slip")
    if not 0.0 <= slip <= 1.0:
        raise InvalidArgumentError(f"slip must be a probability in [0, 1], got {slip!r}")
    states = np.arange(n)
    forward = np.minimum(states + 1, n - 1)
    effect = np.zeros((2, n, n))
    effect[0, states, 0] = 1.0
    effect[1, states, forward] = 1.0
    P = np.stack(
        [(1 - slip) * effect[0] + slip * effect[1], (1 - slip) * effect[1] + slip * effect[0]]
    )
    paid = np.zeros((2, n))
    paid[0] = small
    paid[1, n - 1] = 1.0
    R = np.stack(
        [(1 - slip) * paid[0] + slip * paid[1], (1 - slip) * paid[1] + slip * paid[0]], axis=1
    )
    return FiniteMDP.from_dense(P, R, gamma)


def river_swim(n=6, *, small=0.005, large=1.0, gamma=0.95):
    r"""RiverSwim (Strehl & Littman 2008), a chain of ``n`` states against a current, with the
    transition probabilities of the variant in common use (Osband, Russo & Van Roy's
    experiments; Strehl & Littman's own figure was not available to check, and published
    implementations differ in the start state and the rewards): action 0 swims with the current,
    one state left for sure, and pays ``small`` in state 0; action 1 swims against it: from
    state 0 right w.p. 0.6 (else stay), from a middle state right w.p. 0.35, left w.p. 0.05
    (else stay), in the last state stay w.p. 0.6 (else left), where it pays ``large``. Start in
    state 0: the small reward is at hand, the large one needs ``n - 1`` lucky swims."""
    n = _positive_int("n", n, minimum=3)
    small, large = real_number(small, "small"), real_number(large, "large")
    states = np.arange(n)
    P = np.zeros((2, n, n))
    P[0, states, np.maximum(states - 1, 0)] = 1.0
    P[1, 0, 0], P[1, 0, 1] = 0.4, 0.6
    middle = states[1:-1]
    P[1, middle, middle - 1], P[1, middle, middle], P[1, middle, middle + 1] = 0.05, 0.6, 0.35
    P[1, n - 1, n - 2], P[1, n - 1, n - 1] = 0.4, 0.6
    R = np.zeros((n, 2))
    R[0, 0], R[n - 1, 1] = small, large
    return FiniteMDP.from_dense(P, R, gamma)
