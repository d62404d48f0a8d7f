r"""Exact finite-horizon POMDP value iteration over α-vectors, and two fast approximations.

α-vectors
---------
The horizon-:math:`t` value of a belief :math:`b` is piecewise linear and convex (Smallwood &
Sondik 1973): :math:`V_t(b) = \max_{\alpha \in \Gamma_t} b^\top \alpha`, each :math:`\alpha`
the value, state by state, of one :math:`t`-step policy tree (a root action and one subtree
per observation). With :math:`\Gamma_0 = \{0\}` and

.. math::

    g^\alpha_{a,o}(s) = \sum_{s'} T(s' \mid s, a)\, O(o \mid s', a)\, \alpha(s'), \qquad
    \Gamma_{a,o} = \{R_a / Z + \gamma g^\alpha_{a,o} : \alpha \in \Gamma_{t-1}\},

the exact backup is :math:`\Gamma_t = \bigcup_a \bigoplus_o \Gamma_{a,o}` (:math:`\oplus` the
cross-sum :math:`\{x + y\}`). Without pruning, :math:`\Gamma_t` is the set of all policy trees
(:math:`|\Gamma_t| = A|\Gamma_{t-1}|^Z`); *incremental pruning* (Cassandra, Littman & Zhang
1997) prunes after every cross-sum, :math:`\Gamma_a = \mathrm{prune}(\dots\mathrm{prune}(
\Gamma_{a,1} \oplus \Gamma_{a,2}) \oplus \dots)`, and once more after the union.

Pruning
-------
A vector is kept if it is strictly best somewhere on the simplex. First a pointwise-dominance
pass (a vector :math:`w \le u` entrywise for another :math:`u` is best nowhere; of equal vectors
one stays), then Lark's filter: a vector :math:`w` is tested against the kept set :math:`W` by
the witness LP

.. math::

    \delta^* = \max_{b, \delta}\ \delta \quad\text{s.t.}\quad b^\top(w - u) \ge \delta\ \forall
    u \in W, \quad b \ge 0,\ \textstyle\sum_s b(s) = 1,

and if :math:`\delta^* > \tau` the best remaining vector *at the witness* :math:`b^*` joins
:math:`W`; otherwise :math:`w` is dropped. The LPs go through the project's LP layer
(:class:`solvers.lp.ReusableLP` on HiGHS by default, or :func:`solvers.lp.solve_lp` with the
``"clarabel"`` or ``"cvxpy"`` backend), and a witness LP that does not solve is an error.

Error bounds
------------
A dropped vector is best nowhere by more than :math:`\tau` (plus the LP's optimum error), so a
prune lowers the represented function by at most that much, and the losses of the two
operands of a cross-sum add up (:math:`\max(X \oplus Y) = \max X + \max Y`). One stage
prunes each of the :math:`Z` projections, each of the :math:`Z - 1` partial cross-sums of an
action and the union once, so :math:`V_t` is below the exact backup of :math:`V_{t-1}` by at
most :math:`2Z\tau`, and :math:`V_H` below the exact :math:`H`-step value by at most
:math:`2Z\tau\sum_{k<H}\gamma^k` (``pruning_loss_bound``). A vector is dropped only when the
dual side of its witness LP *proves* :math:`\delta^* \le \tau` (:class:`_WitnessLP`), and it
is kept when the LP's bracket straddles :math:`\tau`, so the bound does not rest on the
backend's tolerances. Independently of that
argument, every stage is *certified at sampled beliefs* (the simplex's vertices, its centre
and random points): ``backup_residual[t-1]`` is the largest
:math:`|V_t(b) - (HV_{t-1})(b)|`, with :math:`(HV)(b) = \max_a[b^\top R_a + \gamma \sum_o
P(o \mid b, a) V(b_{a,o})]` computed from the belief update, not from the α-vectors' backup.

Towards the infinite horizon, ``change`` is :math:`\sup_b |V_H(b) - V_{H-1}(b)|`, computed
exactly by witness LPs in both directions, and ``value_error_bound`` is :math:`\gamma\,
\mathrm{change}/(1-\gamma)` plus the pruning losses: the bound of value iteration on the belief
MDP (its Bellman operator is a :math:`\gamma`-contraction in the sup norm).

Approximations
--------------
:func:`qmdp` (Littman, Cassandra & Kaelbling 1995) uses the fully observable :math:`Q`:
:math:`V_{QMDP}(b) = \max_a b^\top Q(\cdot, a) \ge V^*(b)` (it assumes the state is revealed
after one step). :func:`pbvi` (Pineau, Gordon & Thrun 2003) backs up only at a finite belief
set; each of its vectors is the value of a real policy tree, so :math:`V_{PBVI} \le V^*`.
"""

from __future__ import annotations

import enum
import functools
import itertools
import time
from dataclasses import dataclass

import numpy as np

from solvers.result import ResultCore, finish
from theory.errors import InvalidArgumentError, SolverFailure
from theory.numerics import UNIT_ROUNDOFF
from theory.pomdp import check_pomdp
from theory.validation import check_rng, integer, real_number

__all__ = [
    "AlphaSet",
    "POMDPStatus",
    "POMDPValueIteration",
    "PRUNE_TOL",
    "belief_tree_value",
    "best_memoryless",
    "memoryless_value",
    "exact_backup",
    "pbvi",
    "prune",
    "qmdp",
    "reachable_beliefs",
    "sup_difference",
    "witness_bracket",
    "value_iteration",
]

# A vector is kept when it is best somewhere by more than PRUNE_TOL times the scale of the
# vectors (max(1, max |alpha|)): two orders of magnitude above HiGHS's optimality tolerances.
PRUNE_TOL = 1e-9
BACKENDS = ("highs", "clarabel", "cvxpy")
# interior probe beliefs of the pruning: a fixed set per number of states, so that a prune
# does not depend on the prunes before it
PROBE_POINTS = 16
PROBE_SEED = 20261216


@dataclass(frozen=True)
class AlphaSet:
    """A piecewise-linear convex value function: ``vectors`` ``(m, S)`` and the root action of
    each (``-1`` for the horizon-0 zero vector)."""

    vectors: np.ndarray
    actions: np.ndarray

    def __len__(self):
        return self.vectors.shape[0]

    def values(self, beliefs):
        """``max_alpha b^T alpha`` for each row of ``beliefs`` ``(n, S)``."""
        return (np.atleast_2d(beliefs) @ self.vectors.T).max(axis=1)

    def best(self, beliefs):
        """Index of the best vector at each belief (ties to the lowest index)."""
        return (np.atleast_2d(beliefs) @ self.vectors.T).argmax(axis=1)

    def policy(self, beliefs):
        """The action of the best vector at each belief."""
        return self.actions[self.best(beliefs)]


class POMDPStatus(enum.Enum):
    """Outcome of POMDP value iteration; the value is the message."""

    SOLVED = "solved: every stage backed up exactly and pruned with solved witness LPs"
    LP_FAILED = "a witness LP of the pruning did not solve"

    @classmethod
    def success_member(cls):
        return cls.SOLVED


@dataclass(frozen=True)
class POMDPValueIteration(ResultCore):
    """Result of :func:`value_iteration`.

    Attributes
    ----------
    alpha_sets : tuple of AlphaSet
        ``alpha_sets[t]`` represents :math:`V_t`, ``t = 0..horizon``.
    horizon : int
    candidates : ndarray of int (horizon,)
        Vectors produced by the cross-sums of each stage before its final prune (with
        ``prune=False``, the number of policy trees).
    stage_seconds : ndarray (horizon,)
        Wall time of each stage's backup and pruning (its certificate excluded).
    backup_residual : ndarray (horizon,)
        The sampled-belief certificate of each stage (module docstring).
    pruning_loss_bound : float
        Proven bound on how far pruning lowered :math:`V_H` (0 without pruning).
    change : float
        :math:`\\sup_b |V_H(b) - V_{H-1}(b)|` by witness LPs (NaN unless ``certify_change``).
    value_error_bound : float
        Bound on :math:`\\sup_b|V_H(b) - V^*(b)|` for the infinite-horizon :math:`V^*`.
    lp_solves : int
    status : POMDPStatus
    seconds : float
    detail : str
    """

    alpha_sets: tuple
    horizon: int
    candidates: np.ndarray
    stage_seconds: np.ndarray
    backup_residual: np.ndarray
    pruning_loss_bound: float
    change: float
    value_error_bound: float
    lp_solves: int
    status: POMDPStatus
    seconds: float
    detail: str = ""

    @property
    def value_function(self):
        """The horizon-``horizon`` α-set."""
        return self.alpha_sets[-1]

    def values(self, beliefs):
        return self.value_function.values(beliefs)

    def policy(self, beliefs):
        return self.value_function.policy(beliefs)


class _WitnessLP:
    r"""The witness LP of the module docstring on one backend, certified by its own duality.

    Written as :math:`\max_{b \in \Delta, t}\ b^\top w - t` s.t. :math:`b^\top u \le t` for
    :math:`u \in W`, whose optimum is :math:`\delta^*`: the rows depend on :math:`W` only, so
    a Lark filter changes the objective between most solves and appends a row when :math:`W`
    grows, and HiGHS starts from the previous basis. :math:`\delta^* = \max_{b \in \Delta}
    \min_{u \in W} b^\top(w - u) = \min_{\lambda \in \Delta_W}\max_s (w - \lambda^\top W)_s`
    (LP duality), so the returned belief :math:`\hat b` proves :math:`\delta^* \ge \min_u \hat
    b^\top(w - u)` and the returned row duals, normalized to :math:`\hat\lambda \in \Delta_W`,
    prove :math:`\delta^* \le \max_s(w - \hat\lambda^\top W)_s`: both evaluated here, with the
    round-off of the sums, whatever the backend's tolerances."""

    def __init__(self, n_states, backend, options=None):
        if backend not in BACKENDS:
            raise InvalidArgumentError(f"backend must be one of {BACKENDS}, got {backend!r}")
        self.S = n_states
        self.backend = backend
        self.options = options
        self.solves = 0
        self.undecided = 0
        self.bounds = [(0.0, 1.0)] * n_states + [(None, None)]
        simplex = np.zeros((2, n_states + 1))
        simplex[0, :n_states], simplex[1, :n_states] = 1.0, -1.0
        self._simplex = simplex
        self._W = np.zeros((0, n_states))
        self._model = None
        if backend == "highs":
            from solvers.lp import ReusableLP

            self._model = ReusableLP(np.zeros(n_states + 1), self.bounds, options=options)

    @staticmethod
    def _rows(W):
        return np.hstack([W, -np.ones((W.shape[0], 1))])  # b^T u - t <= 0

    def reset(self, W):
        """Hold the rows of ``W`` (and the simplex)."""
        W = np.asarray(W, dtype=np.float64)
        self._W = W
        if self._model is not None:
            A = np.vstack([self._simplex, self._rows(W)])
            b = np.concatenate([[1.0, -1.0], np.zeros(W.shape[0])])
            self._model.solve(A, b, throw=False, certify=False)

    def add(self, u):
        """Append the row of one more vector ``u``."""
        u = np.asarray(u, dtype=np.float64)[None, :]
        self._W = np.vstack([self._W, u])
        if self._model is not None:
            self._model.append_rows(self._rows(u), np.zeros(1), validate=False)

    def solve(self, w):
        """``(lower, upper, b)``: the proven bracket of the witness value of ``w`` against the
        rows held, and the witness belief."""
        from solvers.lp import LinearProgram, solve_lp

        S, W = self.S, self._W
        m = W.shape[0]
        c = np.append(-w, 1.0)
        self.solves += 1
        result = None
        if self._model is not None:
            self._model.set_objective(c)
            result = self._model.resolve(throw=False, certify=False)
            row_duals = None if result.duals is None else result.duals.ineq[2:]
        if result is None or not result.success:
            # a warm start that fails numerically is retried from scratch before giving up
            lp = LinearProgram(
                c,
                A_ub=self._rows(W),
                b_ub=np.zeros(m),
                A_eq=self._simplex[:1],
                b_eq=[1.0],
                bounds=self.bounds,
            )
            result = solve_lp(lp, self.backend, throw=False, options=self.options)
            row_duals = None if result.duals is None else result.duals.ineq
        if not result.success:
            raise SolverFailure(
                f"witness LP ({self.backend}) against {m} vectors: {result.message}"
                + (" (after a warm start, and from scratch)" if self._model is not None else ""),
                status=result.status,
                result=result,
            )
        b = np.clip(result.x[:S], 0.0, None)
        b = b / b.sum()
        weights = np.clip(-row_duals, 0.0, None) if row_duals is not None else np.zeros(m)
        lower, upper = _witness_bounds(w, W, b, weights)
        return lower, upper, b


def _witness_bounds(w, W, b, weights):
    """The bracket of the witness value of ``w`` against the rows of ``W`` that a belief ``b``
    and nonnegative row weights prove (:class:`_WitnessLP`), round-off included."""
    S, m = W.shape[1], W.shape[0]
    roundoff = (S + 2) * UNIT_ROUNDOFF * float((np.abs(w) + np.abs(W)).max())
    lower = float(((w - W) @ b).min()) - roundoff
    if weights.sum() <= 0:  # no dual information: nothing proves the vector is best nowhere
        return lower, np.inf
    weights = weights / weights.sum()
    excess = w - weights @ W
    spread = np.abs(w) + weights @ np.abs(W)
    return lower, float((excess + (m + 2) * UNIT_ROUNDOFF * spread).max())


def _simplex_points(n_states, n, rng):
    """The simplex's vertices, its centre and ``n`` uniform random points."""
    points = [np.eye(n_states), np.full((1, n_states), 1.0 / n_states)]
    if n:
        points.append(rng.dirichlet(np.ones(n_states), size=n))
    return np.vstack(points)


@functools.lru_cache(maxsize=64)
def _probe_beliefs(n_states):
    """The simplex's vertices, its centre and ``PROBE_POINTS`` fixed interior points."""
    points = _simplex_points(n_states, PROBE_POINTS, np.random.default_rng(PROBE_SEED))
    points.setflags(write=False)
    return points


def _dominated(candidates, members, chunk_elements=4_000_000):
    """Mask over the rows of ``candidates``: pointwise dominated by some row of ``members``
    (``>=`` everywhere; the rows are distinct), compared in chunks of at most
    ``chunk_elements`` booleans."""
    out = np.zeros(candidates.shape[0], dtype=bool)
    if members.shape[0] == 0:
        return out
    rows = max(1, chunk_elements // max(1, members.size))
    for lo in range(0, candidates.shape[0], rows):
        block = candidates[lo : lo + rows]
        out[lo : lo + rows] = (members[None, :, :] >= block[:, None, :]).all(axis=2).any(axis=1)
    return out


def _best_at(V, indices, b):
    """The index among ``indices`` of the vector best at ``b``, ties broken lexicographically
    (so that the chosen vector is best in a neighbourhood of ``b`` when one is)."""
    values = V[indices] @ b
    top = values.max()
    scale = max(1.0, float(np.abs(values).max()))
    tied = [indices[k] for k in np.flatnonzero(values >= top - 64 * UNIT_ROUNDOFF * scale)]
    return max(tied, key=lambda i: tuple(V[i]))


def prune(vectors, *, tol=PRUNE_TOL, backend="highs", options=None, witness=None):
    """Indices of the vectors that are best somewhere on the simplex by more than
    ``tol * max(1, max |vectors|)`` (module docstring: dominance pass, then Lark's filter).

    Parameters
    ----------
    vectors : array_like (m, S)
    tol : float
        Relative witness threshold.
    backend : {"highs", "clarabel", "cvxpy"}
        The LP backend of the witness LPs.

    Returns
    -------
    ndarray of int
        Sorted indices of the kept vectors.

    Examples
    --------
    >>> prune(np.array([[1.0, 0.0], [0.0, 1.0], [0.4, 0.4], [0.6, 0.6]])).tolist()
    [0, 1, 3]
    """
    V = np.asarray(vectors, dtype=np.float64)
    if V.ndim != 2 or V.shape[0] == 0:
        raise InvalidArgumentError(f"vectors must be a non-empty (m, S) array, got {V.shape}")
    if not np.isfinite(V).all():
        raise InvalidArgumentError("vectors must be finite")
    tol = real_number(tol, "tol")
    if not tol >= 0:
        raise InvalidArgumentError(f"tol must be >= 0, got {tol!r}")
    lp = witness if witness is not None else _WitnessLP(V.shape[1], backend, options)
    S = V.shape[1]
    threshold = tol * max(1.0, float(np.abs(V).max()))
    # distinct vectors only (the first of equal ones stays)
    F = np.sort(np.unique(V, axis=0, return_index=True)[1]).tolist()
    if len(F) == 1:
        return np.array(F)
    # the best vector at a probe belief is best somewhere: the vertices, the centre and a fixed
    # set of interior points seed the kept set without an LP
    W = []
    for b in _probe_beliefs(S):
        k = _best_at(V, F, b)
        if k not in W:
            W.append(k)
    F = [i for i in F if i not in W]
    if F:
        F = [i for i, gone in zip(F, _dominated(V[F], V[W]), strict=True) if not gone]
    if F:
        lp.reset(V[W])
    while F:
        j = F[-1]
        lower, upper, b = lp.solve(V[j])
        if upper <= threshold:  # proven best nowhere by more than the threshold
            F.pop()
            continue
        if lower > threshold:  # proven best at b: the best remaining vector there joins
            k = _best_at(V, F, b)
            F.remove(k)
        else:  # within the LP's accuracy of the threshold: kept, which never lowers the value
            lp.undecided += 1
            k = F.pop()
        W.append(k)
        lp.add(V[k])
        if F:
            F = [i for i, gone in zip(F, _dominated(V[F], V[[k]]), strict=True) if not gone]
    return np.array(sorted(W))


def _projections(pomdp, alpha):
    """``Gamma_{a,o}`` of the module docstring: an ``(A, Z, m, S)`` array."""
    A, Z = pomdp.n_actions, pomdp.n_observations
    out = np.empty((A, Z) + alpha.vectors.shape)
    for a in range(A):
        T = pomdp.transition(a)
        O = pomdp.observation(a)
        for o in range(Z):
            g = np.asarray(T @ (alpha.vectors * O[:, o]).T).T
            out[a, o] = pomdp.R[:, a] / Z + pomdp.gamma * g
    return out


def _cross_sum(X, Y):
    return (X[:, None, :] + Y[None, :, :]).reshape(-1, X.shape[1])


def _stage(pomdp, alpha, stage, pruning, tol, lp, max_vectors):
    """One exact backup, the ``stage``-th: ``(AlphaSet, candidates)``; a witness LP that fails
    is reported with the stage, action and observation it was pruning."""
    G = _projections(pomdp, alpha)
    A, Z = pomdp.n_actions, pomdp.n_observations
    parts, actions, candidates = [], [], 0

    def kept(where, X):
        """The indices of ``X`` that pruning keeps; a failed witness LP names the place."""
        if not pruning:
            return np.arange(X.shape[0])
        try:
            return prune(X, tol=tol, witness=lp)
        except SolverFailure as exc:
            raise SolverFailure(
                f"stage {stage}, {where}: {exc}", status=exc.status, result=exc.result
            ) from None

    def pruned(where, X):
        return X[kept(where, X)]

    for a in range(A):
        acc = pruned(f"action {a}, observation 0", G[a, 0])
        for o in range(1, Z):
            size = acc.shape[0] * len(G[a, o])
            if size > max_vectors:
                raise InvalidArgumentError(
                    f"the cross-sum of stage {stage} (action {a}, observation {o}) would hold "
                    f"{size} vectors ({acc.shape[0]} x {len(G[a, o])}), more than "
                    f"max_vectors={max_vectors}; prune, or lower the horizon"
                )
            where = f"action {a}, observation {o}"
            acc = pruned(where, _cross_sum(acc, pruned(where, G[a, o])))
        candidates += acc.shape[0]
        parts.append(acc)
        actions.append(np.full(acc.shape[0], a))
    vectors, acts = np.vstack(parts), np.concatenate(actions)
    keep = kept("the union over actions", vectors)
    vectors, acts = vectors[keep], acts[keep]
    return AlphaSet(vectors, acts), candidates


def exact_backup(pomdp, value, beliefs):
    """:math:`(HV)(b) = \\max_a [b^\\top R_a + \\gamma\\sum_o P(o\\mid b,a) V(b_{a,o})]` at each
    belief, from the belief update (observations of probability 0 contribute 0); ``value`` is
    a callable on an ``(n, S)`` array, row by row, called once with the successor beliefs of
    every action and observation stacked (so a recursion of depth ``H`` makes ``H`` calls, not
    :math:`(AZ)^H`)."""
    B = pomdp.check_beliefs(beliefs)
    A, Z = pomdp.n_actions, pomdp.n_observations
    successors, probabilities, seen_masks = [], [], []
    for a in range(A):
        predicted = pomdp.predict(B, a, validate=False)
        for o in range(Z):
            joint = predicted * pomdp.observation(a)[:, o]
            p = joint.sum(axis=1)
            seen = p > 0
            successors.append(joint[seen] / p[seen, None])
            probabilities.append(p)
            seen_masks.append(seen)
    stacked = np.concatenate(successors) if successors else np.zeros((0, pomdp.n_states))
    futures = value(stacked) if stacked.shape[0] else np.zeros(0)
    best = np.full(B.shape[0], -np.inf)
    offset = 0
    for a in range(A):
        total = B @ pomdp.R[:, a]
        for o in range(Z):
            k = a * Z + o
            seen = seen_masks[k]
            if seen.any():
                future = np.zeros(B.shape[0])
                future[seen] = futures[offset : offset + successors[k].shape[0]]
                offset += successors[k].shape[0]
                total = total + pomdp.gamma * probabilities[k] * future
        best = np.maximum(best, total)
    return best


def witness_bracket(w, W, *, backend="highs", options=None):
    r"""The proven bracket ``(lower, upper)`` of :math:`\delta^* = \max_{b \in \Delta}\min_{u \in
    W} b^\top(w - u)` (how much ``w`` beats the rows of ``W`` where it does best) and the
    witness belief, from one witness LP (:class:`_WitnessLP`): ``lower`` is evaluated at the
    LP's belief, ``upper`` at its normalized duals."""
    W = np.atleast_2d(np.asarray(W, dtype=np.float64))
    w = np.asarray(w, dtype=np.float64).reshape(-1)
    lp = _WitnessLP(w.size, backend, options)
    lp.reset(W)
    return lp.solve(w)


def sup_difference(first, second, *, backend="highs", options=None, witness=None):
    r"""A proven upper bound on :math:`\sup_b (V_1(b) - V_2(b))` over the simplex for two
    α-sets, by one witness LP per vector of ``first`` (the dual side of each LP's bracket);
    ``witness`` reuses a caller's witness LP (its solves are counted there)."""
    lp = witness if witness is not None else _WitnessLP(first.vectors.shape[1], backend, options)
    lp.reset(second.vectors)
    return max(lp.solve(w)[1] for w in first.vectors)


def value_iteration(
    pomdp,
    horizon,
    *,
    prune_vectors=True,
    tol=PRUNE_TOL,
    backend="highs",
    options=None,
    certify_beliefs=64,
    certify_change=True,
    rng=None,
    max_vectors=2_000_000,
    throw=True,
):
    """Exact finite-horizon value iteration over α-vectors (module docstring).

    Parameters
    ----------
    pomdp : FinitePOMDP
    horizon : int
        Number of backups from :math:`V_0 = 0`.
    prune_vectors : bool
        Incremental pruning (default); ``False`` enumerates every policy tree.
    tol : float
        Relative witness threshold of :func:`prune`.
    backend : {"highs", "clarabel", "cvxpy"}
        The witness LPs' backend.
    certify_beliefs : int
        Random beliefs (besides the vertices and the centre) at which each stage is certified.
    certify_change : bool
        Compute ``change`` and ``value_error_bound`` (two witness-LP sweeps at the end).
    rng : numpy.random.Generator, optional
        For the certificate's beliefs (a fixed seed by default: the result is deterministic).
    max_vectors : int
        Refuse a cross-sum larger than this (the unpruned sets grow as :math:`A m^Z`).
    throw : bool
        Raise :class:`~theory.errors.SolverFailure` if a witness LP fails.

    Returns
    -------
    POMDPValueIteration

    Examples
    --------
    >>> from theory.pomdp import tiger
    >>> result = value_iteration(tiger(), 2)  # listen twice: -1 - 0.95
    >>> round(float(result.values([0.5, 0.5])[0]), 12)
    -1.95
    """
    start = time.perf_counter()
    check_pomdp(pomdp)
    H = integer(horizon, "horizon", minimum=1)
    integer(certify_beliefs, "certify_beliefs", minimum=0)
    integer(max_vectors, "max_vectors")
    rng = np.random.default_rng(0) if rng is None else check_rng(rng)
    S, Z = pomdp.n_states, pomdp.n_observations
    lp = _WitnessLP(S, backend, options)
    sets = [AlphaSet(np.zeros((1, S)), np.array([-1]))]
    candidates, residuals, stage_seconds = [], [], []
    beliefs = _simplex_points(S, certify_beliefs, rng)
    status, detail = POMDPStatus.SOLVED, ""
    try:
        for _ in range(H):
            began = time.perf_counter()
            stage = len(sets)
            alpha, count = _stage(pomdp, sets[-1], stage, prune_vectors, tol, lp, max_vectors)
            stage_seconds.append(time.perf_counter() - began)
            previous = sets[-1]
            backed_up = exact_backup(pomdp, previous.values, beliefs)
            residuals.append(float(np.abs(alpha.values(beliefs) - backed_up).max()))
            sets.append(alpha)
            candidates.append(count)
    except SolverFailure as exc:
        status, detail = POMDPStatus.LP_FAILED, str(exc)
    gamma = pomdp.gamma
    scale = max(1.0, max(float(np.abs(s.vectors).max()) for s in sets))
    loss = 0.0
    if prune_vectors:
        loss = 2 * Z * tol * scale * sum(gamma**k for k in range(len(sets) - 1))
    change = bound = np.nan
    solves = lp.solves
    if certify_change and status is POMDPStatus.SOLVED:
        try:
            # a fresh witness LP per direction: no basis carried over from the pruning
            forward, backward = _WitnessLP(S, backend, options), _WitnessLP(S, backend, options)
            change = max(
                sup_difference(sets[-1], sets[-2], witness=forward),
                sup_difference(sets[-2], sets[-1], witness=backward),
            )
            solves += forward.solves + backward.solves
            bound = gamma * change / (1 - gamma) + loss / (1 - gamma) if gamma < 1 else np.inf
        except SolverFailure as exc:
            status, detail = POMDPStatus.LP_FAILED, str(exc)
    result = POMDPValueIteration(
        alpha_sets=tuple(sets),
        horizon=len(sets) - 1,
        candidates=np.array(candidates, dtype=np.int64),
        stage_seconds=np.array(stage_seconds),
        backup_residual=np.array(residuals),
        pruning_loss_bound=loss,
        change=change,
        value_error_bound=bound,
        lp_solves=solves,
        status=status,
        seconds=time.perf_counter() - start,
        detail=detail,
    )
    return finish(result, throw, "value_iteration")


# The belief-tree recursion's last level, in beliefs (each S floats): 2e7 Tiger beliefs are
# 320 MB; past it the alpha-vector solver is the way to an exact value.
BELIEF_TREE_MAX_BELIEFS = 20_000_000


def belief_tree_value(pomdp, belief, horizon):
    """The optimal ``horizon``-step value at ``belief`` by the exact recursion over actions and
    observations (cost :math:`(AZ)^H`): the best policy tree at that belief, found without
    α-vectors."""
    check_pomdp(pomdp)
    H = integer(horizon, "horizon", minimum=0)
    B = pomdp.check_beliefs(belief)
    deepest = B.shape[0] * (pomdp.n_actions * pomdp.n_observations) ** max(H - 1, 0)
    if deepest > BELIEF_TREE_MAX_BELIEFS:
        raise InvalidArgumentError(
            f"the belief tree of horizon {H} holds up to {deepest:,} beliefs at its last level "
            f"((A Z)^(H-1) = ({pomdp.n_actions} x {pomdp.n_observations})^{H - 1} per starting "
            f"belief), more than BELIEF_TREE_MAX_BELIEFS={BELIEF_TREE_MAX_BELIEFS:,}: use "
            "value_iteration (alpha-vectors, exact at every belief) or a shorter horizon"
        )

    def value(beliefs, t):
        if t == 0:
            return np.zeros(beliefs.shape[0])
        return exact_backup(pomdp, lambda b: value(b, t - 1), beliefs)

    return value(B, H)


def qmdp(pomdp, horizon=None):
    """The QMDP α-set: one vector :math:`Q(\\cdot, a)` per action, from the fully observable
    model: finite-horizon :math:`Q_t` by exact backups from 0, or the certified infinite-horizon
    :math:`Q^*` (policy iteration) for ``horizon=None``. Returns ``(AlphaSet, error_bound)``,
    the bound on the error of the vectors (0 for a finite horizon up to round-off)."""
    check_pomdp(pomdp)
    mdp = pomdp.mdp
    if horizon is None:
        from solvers.dp import policy_iteration

        exact = policy_iteration(mdp)
        Q = mdp.q_values(exact.V)
        error = mdp.gamma * exact.value_error_bound
    else:
        H = integer(horizon, "horizon", minimum=1)
        V = np.zeros(mdp.n_states)
        for _ in range(H):
            Q = mdp.q_values(V)
            V = Q.max(axis=1)
        error = 0.0
    return AlphaSet(np.ascontiguousarray(Q.T), np.arange(mdp.n_actions)), error


def reachable_beliefs(pomdp, n, rng, *, depth=10):
    """``n`` beliefs reached from the initial belief by random actions and sampled
    observations (each walk restarts after ``depth`` steps); the first is the initial belief."""
    check_pomdp(pomdp)
    n = integer(n, "n")
    depth = integer(depth, "depth")
    rng = check_rng(rng)
    out = [pomdp.initial]
    b = pomdp.initial
    steps = 0
    while len(out) < n:
        if steps == depth:
            b, steps = pomdp.initial, 0
        a = int(rng.integers(pomdp.n_actions))
        p = pomdp.observation_probabilities(b[None, :], a, validate=False)[0]
        o = int(rng.choice(p.size, p=p / p.sum()))
        b = pomdp.update(b[None, :], a, o, validate=False).beliefs[0]
        out.append(b)
        steps += 1
    return np.vstack(out)


def pbvi(pomdp, beliefs, horizon):
    """Point-based value iteration (Pineau, Gordon & Thrun 2003) over a fixed belief set:
    ``horizon`` point-based backups from :math:`\\{0\\}`; returns the α-sets ``t = 0..H``.
    Every vector is the value of a policy tree, so :math:`V_{PBVI,t} \\le V_t`."""
    check_pomdp(pomdp)
    B = pomdp.check_beliefs(beliefs)
    H = integer(horizon, "horizon", minimum=1)
    S = pomdp.n_states
    sets = [AlphaSet(np.zeros((1, S)), np.array([-1]))]
    for _ in range(H):
        G = _projections(pomdp, sets[-1])  # (A, Z, m, S)
        # for each belief, action and observation: the projected vector best at the belief
        scores = np.einsum("azms,ns->nazm", G, B)
        choice = scores.argmax(axis=3)  # (n, A, Z)
        A, Z = pomdp.n_actions, pomdp.n_observations
        per_action = np.zeros((B.shape[0], A, S))
        for a, o in itertools.product(range(A), range(Z)):
            per_action[:, a] += G[a, o][choice[:, a, o]]
        best = np.einsum("nas,ns->na", per_action, B).argmax(axis=1)
        vectors = per_action[np.arange(B.shape[0]), best]
        first = np.sort(np.unique(vectors, axis=0, return_index=True)[1])
        sets.append(AlphaSet(vectors[first], best[first]))
    return sets


def memoryless_value(pomdp, policy, horizon, belief=None):
    """The exact ``horizon``-step expected return, from ``belief`` (the initial one by default),
    of a memoryless policy: ``policy[0]`` is the first action, ``policy[1 + o]`` the action
    after observation ``o``. Computed forward on the joint distribution of (state, last
    observation), with no sampling."""
    check_pomdp(pomdp)
    H = integer(horizon, "horizon", minimum=1)
    Z, A = pomdp.n_observations, pomdp.n_actions
    policy = np.asarray(policy)
    if policy.shape != (Z + 1,) or not np.issubdtype(policy.dtype, np.integer):
        raise InvalidArgumentError(f"policy must be {Z + 1} ints (start, then one per observation)")
    if policy.min() < 0 or policy.max() >= A:
        raise InvalidArgumentError(f"policy actions must be in [0, {A}), got {policy.tolist()}")
    b = pomdp.initial if belief is None else pomdp.check_beliefs(belief)[0]
    a = int(policy[0])
    total = float(b @ pomdp.R[:, a])
    joint = pomdp.predict(b[None, :], a, validate=False)[0][:, None] * pomdp.observation(a)
    discount = 1.0
    for _ in range(H - 1):
        discount *= pomdp.gamma
        nxt = np.zeros_like(joint)
        for o in range(Z):
            a = int(policy[1 + o])
            mass = joint[:, o]
            total += discount * float(mass @ pomdp.R[:, a])
            nxt += pomdp.predict(mass[None, :], a, validate=False)[0][:, None] * pomdp.observation(
                a
            )
        joint = nxt
    return total


def best_memoryless(pomdp, horizon, belief=None):
    """The best memoryless policy by enumeration of all :math:`A^{Z+1}` of them:
    ``(value, policy)``."""
    check_pomdp(pomdp)
    Z, A = pomdp.n_observations, pomdp.n_actions
    best = (-np.inf, None)
    for policy in itertools.product(range(A), repeat=Z + 1):
        value = memoryless_value(pomdp, np.array(policy), horizon, belief)
        if value > best[0]:
            best = (value, np.array(policy))
    return best
