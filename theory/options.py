r"""Options (Sutton, Precup & Singh 1999): temporally extended actions and their exact models.

An option :math:`o = (I, \pi, \beta)` on a :class:`~theory.mdp.FiniteMDP` may start in the
states of its initiation set :math:`I`, then acts by :math:`\pi` (deterministic or stochastic)
and, after each step, stops in the state :math:`s'` it reached with probability
:math:`\beta(s')`. Its *multi-time model* is the discounted reward and the discounted
probability of where it stops,

.. math::

    r^o_s = E\Bigl[\sum_{k=0}^{\tau-1}\gamma^k r_{t+k}\Bigr], \qquad
    p^o_{ss'} = \sum_{k\ge1}\gamma^k P(\tau = k, s_\tau = s' \mid s_t = s),

and conditioning on the first step gives the linear equations (derived here)

.. math::

    (I - \gamma P_\pi(I - B))\,r^o = r_\pi, \qquad (I - \gamma P_\pi(I - B))\,p^o = \gamma P_\pi B,

with :math:`B = \mathrm{diag}(\beta)`, solved by one sparse LU factorization (never by
simulation); :math:`\sum_{s'} p^o_{ss'} \le \gamma`. A primitive action is the option that
stops after one step (:math:`\beta \equiv 1`): :math:`r = R(\cdot, a)`, :math:`p = \gamma
P_a`. The SMDP Bellman operator over a set of options is :math:`(\mathcal{T}V)(s) =
\max_{o:\, s \in I_o}[r^o_s + \sum_{s'}p^o_{ss'}V(s')]`, a contraction in the sup norm with
modulus :math:`\max_{o,s}\sum_{s'}p^o_{ss'} \le \gamma`.

The four-rooms domain (:func:`four_rooms`): a 13 × 13 grid with walls (104 free cells: four
rooms and four hallways), moves up/right/down/left that succeed with probability 2/3 and go in
each other direction with probability 1/9, a wall leaving the agent in place, reward 0 except
+1 on entering the goal, which is absorbing (and stops every option), γ = 0.9. The dynamics,
rewards and discount are the paper's (its full text was read when this domain was specified);
the layout (walls in row 6 with a gap at column 2, in row 7 with a gap at column 9, in column 6
with gaps at rows 3 and 10, 0-indexed with the outer wall) follows public reimplementations,
and its count of 104 free cells is checked. :func:`hallway_options`: the eight options that
take the agent from inside a room to one of its two hallways by a shortest path (avoiding the
other hallway), with :math:`\beta = 0` in the room and 1 elsewhere, startable in the room and at
its other hallway.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from theory.errors import InvalidArgumentError, InvalidModelError
from theory.mdp import FiniteMDP, check_mdp
from theory.validation import real_array

__all__ = [
    "FOUR_ROOMS_LAYOUT",
    "Option",
    "OptionModel",
    "check_option",
    "four_rooms",
    "hallway_options",
    "option_model",
    "primitive_options",
]


@dataclass(frozen=True)
class Option:
    """An option: ``initiation`` (bool ``(S,)``), ``policy`` (int ``(S,)`` or ``(S, A)``
    probabilities) and ``termination`` (``beta``, ``(S,)`` in [0, 1]); ``name`` for reports."""

    initiation: np.ndarray
    policy: np.ndarray
    termination: np.ndarray
    name: str = ""
    primitive_action: int | None = field(default=None, compare=False)


@dataclass(frozen=True)
class OptionModel:
    """The exact multi-time model of an option: ``reward`` ``(S,)`` and the sparse discounted
    stopping distribution ``transition`` ``(S, S)`` (rows outside the initiation set are
    zero), with its ``initiation`` set."""

    reward: np.ndarray
    transition: sp.csr_array
    initiation: np.ndarray
    name: str = ""


def _validate(mdp, option):
    S = mdp.n_states
    if not isinstance(option, Option):
        raise InvalidArgumentError(f"option must be an Option, got {type(option).__name__}")
    init = np.asarray(option.initiation)
    if init.shape != (S,) or init.dtype != np.bool_:
        raise InvalidModelError(
            f"option {option.name!r}: initiation must be a boolean array of shape ({S},)"
        )
    beta = real_array(option.termination, "termination", InvalidModelError)
    if beta.shape != (S,) or not np.isfinite(beta).all() or (beta < 0).any() or (beta > 1).any():
        bad = (
            int(np.argmax(~np.isfinite(beta) | (beta < 0) | (beta > 1)))
            if beta.shape == (S,)
            else 0
        )
        raise InvalidModelError(
            f"option {option.name!r}: termination must be ({S},) probabilities, got "
            f"beta[{bad}] = {beta.reshape(-1)[bad] if beta.size else None}"
        )
    pi = mdp.check_policy(option.policy, name=f"option {option.name!r} policy")
    return init, beta, pi


def _never_stops(mdp, pi, beta, init):
    """Initiation states from which the option's policy can never reach a state with beta > 0
    (the support graph of ``P_pi``, searched backwards from the stopping states)."""
    P = mdp.policy_matrix(pi, validate=False)
    # the support graph (a stored entry is an edge), searched a whole frontier at a time: the
    # states with a successor in the frontier are its predecessors
    edges = sp.csr_array((np.ones_like(P.data), P.indices, P.indptr), shape=P.shape)
    reached = beta > 0
    frontier = reached.copy()
    while frontier.any():
        frontier = ((edges @ frontier.astype(float)) > 0) & ~reached
        reached |= frontier
    # a state reaches a stopping state after at least one step: its successors must
    successors_reach = (P @ reached.astype(float)) > 0
    return np.flatnonzero(init & ~successors_reach)


def check_option(mdp, option):
    """Validate ``option`` on ``mdp``: its ``(initiation, termination, policy)`` as arrays (the
    policy as :meth:`~theory.mdp.FiniteMDP.check_policy` returns it).

    Raises
    ------
    InvalidModelError
        For a policy choosing unavailable actions, ``beta`` outside [0, 1], or an option that can
        never stop from some initiation state (naming the state).
    """
    init, beta, pi = _validate(mdp, option)
    stuck = _never_stops(mdp, pi, beta, init)
    if stuck.size:
        raise InvalidModelError(
            f"option {option.name!r} can never stop when started in state {int(stuck[0])}: no "
            "state with termination > 0 is reachable under its policy"
        )
    return init, beta, pi


# Largest dense block of an option model computed (rows x stopping states): 8 bytes each.
OPTION_MODEL_MAX_ENTRIES = 200_000_000


def option_model(mdp, option):
    r"""The exact multi-time model of ``option`` (module docstring) by one sparse LU solve;
    raises as :func:`check_option`.

    Only the columns of the states where the option may stop (:math:`\beta > 0`) and the rows
    of the states where it may start can be non-zero, so the solve is done for the fewer of
    the two (right-hand sides for the stopping states, or the transposed system for the
    starting states) and the model is stored sparse: a hallway option of a 10^4-state grid
    takes a few columns, not a dense :math:`S \times S` solve (98 s and 2 GB before). An
    option that stops everywhere (a primitive action) needs no solve. A dense block beyond
    :data:`OPTION_MODEL_MAX_ENTRIES` entries is refused with its size.
    """
    check_mdp(mdp)
    init, beta, pi = check_option(mdp, option)
    S = mdp.n_states
    P = mdp.policy_matrix(pi, validate=False)
    r = mdp.policy_reward(pi)
    gamma = mdp.gamma
    stops = np.flatnonzero(beta > 0)
    starts = np.flatnonzero(init)
    stop = sp.csc_array(gamma * (P[:, stops] @ sp.diags_array(beta[stops])))
    continuing = P @ sp.diags_array(1.0 - beta)
    continuing.eliminate_zeros()
    if continuing.nnz == 0:  # stops after one step wherever it is: no solve
        reward, block = r.copy(), sp.csr_array(stop)[starts]
    else:
        entries = min(stops.size, starts.size) * S
        if entries > OPTION_MODEL_MAX_ENTRIES:
            raise InvalidArgumentError(
                f"the model of option {option.name!r} needs a dense block of {entries:,} "
                f"entries ({entries * 8 / 2**30:.1f} GiB: {starts.size} starting states, "
                f"{stops.size} stopping states, {S} states), more than OPTION_MODEL_MAX_ENTRIES"
                f"={OPTION_MODEL_MAX_ENTRIES:,}; give the option fewer starting or stopping states"
            )
        lu = spla.splu(sp.csc_array(sp.identity(S) - gamma * continuing))
        reward = lu.solve(r)
        if stops.size <= starts.size:
            block = lu.solve(stop.toarray())[starts] if stops.size else np.zeros((starts.size, 0))
        else:
            unit = np.zeros((S, starts.size))
            unit[starts, np.arange(starts.size)] = 1.0
            block = (stop.T @ lu.solve(unit, trans="T")).T
        block[np.abs(block) < 1e-300] = 0.0
    block = sp.coo_array(block)
    transition = sp.csr_array((block.data, (starts[block.row], stops[block.col])), shape=(S, S))
    transition.eliminate_zeros()
    mask = init.astype(float)
    return OptionModel(
        reward=reward * mask,
        transition=transition,
        initiation=init.copy(),
        name=option.name,
    )


def primitive_options(mdp):
    """One one-step option per action, available where the action is."""
    S, A = mdp.n_states, mdp.n_actions
    return [
        Option(
            initiation=mdp.available[:, a].copy(),
            policy=np.full(S, a, dtype=np.int64),
            termination=np.ones(S),
            name=f"action {a}",
            primitive_action=a,
        )
        for a in range(A)
        if mdp.available[:, a].all()
    ]


FOUR_ROOMS_LAYOUT = (
    "wwwwwwwwwwwww",
    "w     w     w",
    "w     w     w",
    "w           w",
    "w     w     w",
    "w     w     w",
    "ww wwww     w",
    "w     www www",
    "w     w     w",
    "w     w     w",
    "w           w",
    "w     w     w",
    "wwwwwwwwwwwww",
)
HALLWAYS = {"north": (3, 6), "west": (6, 2), "east": (7, 9), "south": (10, 6)}
ROOMS = {  # room: (its cells' bounding rows and columns, its two hallways)
    "top-left": ((1, 5), (1, 5), ("north", "west")),
    "top-right": ((1, 6), (7, 11), ("north", "east")),
    "bottom-left": ((7, 11), (1, 5), ("west", "south")),
    "bottom-right": ((8, 11), (7, 11), ("east", "south")),
}
MOVES = ((-1, 0), (0, 1), (1, 0), (0, -1))  # up, right, down, left


@dataclass(frozen=True)
class FourRooms:
    """The four-rooms MDP and its geometry: ``cells`` (row, col) of each state, ``index``
    (cell -> state), ``goal`` (state), ``rooms`` (name -> states) and ``hallways`` (name ->
    state)."""

    mdp: FiniteMDP
    cells: tuple
    index: dict
    goal: int
    rooms: dict
    hallways: dict


def four_rooms(goal=HALLWAYS["east"], *, success=2 / 3, gamma=0.9):
    """The four-rooms domain (module docstring) with the goal at the cell ``goal`` (the east
    hallway by default, the paper's G1 kind; a room cell gives the G2 kind)."""
    free = [
        (r, c) for r, row in enumerate(FOUR_ROOMS_LAYOUT) for c, ch in enumerate(row) if ch == " "
    ]
    if len(free) != 104:  # the layout's invariant, checked
        raise AssertionError(f"four-rooms layout has {len(free)} free cells, expected 104")
    index = {cell: i for i, cell in enumerate(free)}
    goal = tuple(goal)
    if goal not in index:
        raise InvalidArgumentError(f"goal must be a free cell of the layout, got {goal}")
    S, g = len(free), index[goal]
    other = (1 - success) / 3
    P = np.zeros((4, S, S))
    for s, (r, c) in enumerate(free):
        if s == g:
            P[:, s, s] = 1.0
            continue
        for a in range(4):
            for m, (dr, dc) in enumerate(MOVES):
                target = (r + dr, c + dc)
                t = index.get(target, s)
                P[a, s, t] += success if m == a else other
    R = P[:, :, g].T.copy()  # +1 on entering the goal
    R[g] = 0.0
    mdp = FiniteMDP.from_dense(P, R, gamma)
    rooms = {}
    for name, ((r0, r1), (c0, c1), _) in ROOMS.items():
        rooms[name] = np.array(
            [index[(r, c)] for r in range(r0, r1 + 1) for c in range(c0, c1 + 1) if (r, c) in index]
        )
    hallways = {name: index[cell] for name, cell in HALLWAYS.items()}
    return FourRooms(mdp, tuple(free), index, g, rooms, hallways)


def _shortest_path_policy(domain, allowed, target):
    """Actions along deterministic shortest paths (breadth-first from ``target``) within the
    ``allowed`` states."""
    cells, index = domain.cells, domain.index
    distance = {target: 0}
    queue = deque([target])
    while queue:
        s = queue.popleft()
        r, c = cells[s]
        for dr, dc in MOVES:
            t = index.get((r - dr, c - dc))
            if t is not None and t in allowed and t not in distance:
                distance[t] = distance[s] + 1
                queue.append(t)
    policy = np.zeros(len(cells), dtype=np.int64)
    for s in allowed:
        if s == target:
            continue
        r, c = cells[s]
        best = min(
            (distance.get(index.get((r + dr, c + dc)), np.inf), a)
            for a, (dr, dc) in enumerate(MOVES)
        )
        policy[s] = best[1]
    return policy


def hallway_options(domain):
    """The eight hallway options of the four-rooms domain (module docstring); the goal stops
    every option."""
    S = domain.mdp.n_states
    options = []
    for room, (_, _, doors) in ROOMS.items():
        inside = set(domain.rooms[room].tolist())
        for target_name in doors:
            other_name = [d for d in doors if d != target_name][0]
            target, other = domain.hallways[target_name], domain.hallways[other_name]
            allowed = inside | {target, other}
            init = np.zeros(S, dtype=bool)
            init[list(inside - {domain.goal})] = True
            init[other] = other != domain.goal
            beta = np.ones(S)
            beta[list(inside)] = 0.0
            beta[domain.goal] = 1.0
            options.append(
                Option(
                    initiation=init,
                    policy=_shortest_path_policy(domain, allowed, target),
                    termination=beta,
                    name=f"{room} to {target_name}",
                )
            )
    return options
