"""The sparse LP form, its results and statuses, and the certificate recomputed from a
backend's returned vectors (the conventions are in :mod:`solvers.lp`)."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from solvers.result import ResultCore
from theory.errors import InvalidArgumentError, SolverFailure
from theory.validation import real_array


class LPStatus(enum.Enum):
    """Outcome of an LP solve; the value is the message."""

    OPTIMAL = "optimal: the point satisfies the backend's feasibility and optimality tolerances"
    INFEASIBLE = "infeasible: no point satisfies the constraints"
    UNBOUNDED = "unbounded: the objective decreases without bound on the feasible set"
    ITERATION_LIMIT = "iteration limit reached before the backend's tolerances were met"
    TIME_LIMIT = "time limit reached before the backend's tolerances were met"
    INACCURATE = "solved to reduced accuracy: the backend's tolerances were not all met"
    NUMERICAL_ERROR = "numerical error: the backend stopped without a reliable answer"

    @classmethod
    def success_member(cls):
        return cls.OPTIMAL


@dataclass(frozen=True)
class LPDuals:
    """Duals in the sensitivity convention of the module docstring."""

    ineq: np.ndarray
    eq: np.ndarray
    lower: np.ndarray
    upper: np.ndarray


@dataclass(frozen=True)
class LPResult(ResultCore):
    """Result of :func:`solve_lp`.

    Attributes
    ----------
    x : ndarray or None
        Primal point (None when the backend returned none).
    objective : float
        :math:`c^\\top x` (NaN without a point).
    duals : LPDuals or None
    status : LPStatus
    backend : str
    seconds : float
        Wall time of the backend call, model building included.
    primal_residual, dual_residual, complementarity, duality_gap : float
        Recomputed from the returned vectors (module docstring); NaN where undefined.
    dual_objective : float
    optimum_error_bound : float
        Bound on ``|objective - p*|`` from the residuals and their round-off (module
        docstring); NaN without duals.
    dual_bound : float
        A lower bound on ``p*`` from the returned duals alone: the dual objective less what
        keeps them from proving it (module docstring); NaN without duals. With any feasible
        point's objective ``F`` (one the caller can construct), ``[dual_bound, F]`` brackets
        ``p*`` without the primal term's stand-in duals.
    info : dict
        Backend specifics: raw status, iterations, method.
    """

    x: np.ndarray | None
    objective: float
    duals: LPDuals | None
    status: LPStatus
    backend: str
    seconds: float
    primal_residual: float = np.nan
    dual_residual: float = np.nan
    complementarity: float = np.nan
    duality_gap: float = np.nan
    dual_objective: float = np.nan
    optimum_error_bound: float = np.nan
    dual_bound: float = np.nan
    info: dict = field(default_factory=dict)


def _as_sparse(matrix, name, n_cols):
    if matrix is None:
        return sp.csr_array((0, n_cols))
    if sp.issparse(matrix):
        M = sp.csr_array(matrix, dtype=np.float64)
    else:
        M = real_array(matrix, name)
        if M.ndim != 2:
            raise InvalidArgumentError(f"{name} must be 2-D, got shape {M.shape}")
        M = sp.csr_array(M)
    if M.shape[1] != n_cols:
        raise InvalidArgumentError(f"{name} has {M.shape[1]} columns but c has {n_cols} entries")
    if M.nnz and not np.isfinite(M.data).all():
        k = int(np.argmax(~np.isfinite(M.data)))
        row = int(np.searchsorted(M.indptr, k, side="right") - 1)
        raise InvalidArgumentError(f"{name}[{row}, {M.indices[k]}] = {M.data[k]} is not finite")
    return M


def _as_rhs(vector, name, n_rows, matrix_name):
    if vector is None:
        if n_rows:
            raise InvalidArgumentError(f"{matrix_name} is given but {name} is None")
        return np.zeros(0)
    b = real_array(vector, name).reshape(-1)
    if b.shape != (n_rows,):
        raise InvalidArgumentError(
            f"{name} has shape {np.shape(vector)} but {matrix_name} has {n_rows} rows"
        )
    if not np.isfinite(b).all():
        i = int(np.argmax(~np.isfinite(b)))
        raise InvalidArgumentError(f"{name}[{i}] = {b[i]} is not finite")
    return b


def _as_bounds(bounds, n):
    """Normalize linprog-style bounds to two float arrays with -inf/inf for missing sides."""
    if bounds is None:
        return np.zeros(n), np.full(n, np.inf)
    arr = np.asarray(bounds, dtype=object)
    if arr.shape == (2,) and not any(isinstance(b, (tuple, list, np.ndarray)) for b in bounds):
        pairs = [tuple(bounds)] * n
    elif arr.ndim == 2 and arr.shape == (n, 2):
        pairs = [tuple(p) for p in arr]
    else:
        raise InvalidArgumentError(
            f"bounds must be None, one (lower, upper) pair, or {n} pairs; got an object of shape "
            f"{arr.shape}"
        )
    lower = np.array([-np.inf if p[0] is None else float(p[0]) for p in pairs])
    upper = np.array([np.inf if p[1] is None else float(p[1]) for p in pairs])
    if np.isnan(lower).any() or np.isnan(upper).any():
        i = int(np.argmax(np.isnan(lower) | np.isnan(upper)))
        raise InvalidArgumentError(f"bounds[{i}] = {pairs[i]} contains NaN")
    bad = lower > upper
    if bad.any():
        i = int(np.argmax(bad))
        raise InvalidArgumentError(f"bounds[{i}] = ({lower[i]}, {upper[i]}) has lower > upper")
    if (lower == np.inf).any() or (upper == -np.inf).any():
        i = int(np.argmax((lower == np.inf) | (upper == -np.inf)))
        raise InvalidArgumentError(f"bounds[{i}] = ({lower[i]}, {upper[i]}) is empty")
    return lower, upper


class LinearProgram:
    """``min c @ x  s.t.  A_ub @ x <= b_ub, A_eq @ x == b_eq, lower <= x <= upper``.

    Parameters
    ----------
    c : array_like, shape (n,)
    A_ub, A_eq : sparse matrix or array_like, optional
        Kept sparse (CSR).
    b_ub, b_eq : array_like, optional
    bounds : None, (lower, upper) or sequence of n pairs
        As in ``scipy.optimize.linprog``: ``None`` means ``x >= 0``; ``None`` inside a pair means
        no bound on that side. ``lower`` and ``upper`` may also be given directly as arrays.
    """

    def __init__(
        self, c, A_ub=None, b_ub=None, A_eq=None, b_eq=None, bounds=None, *, lower=None, upper=None
    ):
        c = real_array(c, "c").reshape(-1)
        if c.size == 0:
            raise InvalidArgumentError("c is empty: the LP needs at least one variable")
        if not np.isfinite(c).all():
            i = int(np.argmax(~np.isfinite(c)))
            raise InvalidArgumentError(f"c[{i}] = {c[i]} is not finite")
        n = c.size
        self.c = c
        self.A_ub = _as_sparse(A_ub, "A_ub", n)
        self.b_ub = _as_rhs(b_ub, "b_ub", self.A_ub.shape[0], "A_ub")
        self.A_eq = _as_sparse(A_eq, "A_eq", n)
        self.b_eq = _as_rhs(b_eq, "b_eq", self.A_eq.shape[0], "A_eq")
        if lower is not None or upper is not None:
            if bounds is not None:
                raise InvalidArgumentError("give either bounds or lower/upper, not both")
            lo = np.full(n, -np.inf) if lower is None else np.asarray(lower, float).reshape(-1)
            hi = np.full(n, np.inf) if upper is None else np.asarray(upper, float).reshape(-1)
            if lo.shape != (n,) or hi.shape != (n,):
                raise InvalidArgumentError(
                    f"lower and upper must have shape ({n},), got {lo.shape} and {hi.shape}"
                )
            self.lower, self.upper = _as_bounds(np.stack([lo, hi], axis=1).tolist(), n)
        else:
            self.lower, self.upper = _as_bounds(bounds, n)

    @property
    def n_vars(self):
        return self.c.size

    @property
    def n_ub(self):
        return self.A_ub.shape[0]

    @property
    def n_eq(self):
        return self.A_eq.shape[0]

    def with_objective(self, c):
        """The same constraints with another objective."""
        return LinearProgram(
            c, self.A_ub, self.b_ub, self.A_eq, self.b_eq, lower=self.lower, upper=self.upper
        )

    def __repr__(self):
        return (
            f"LinearProgram(n_vars={self.n_vars}, n_ub={self.n_ub}, n_eq={self.n_eq}, "
            f"nnz={self.A_ub.nnz + self.A_eq.nnz})"
        )


def _entry_rows(A):
    """The row of every stored entry of the CSR ``A``."""
    return np.repeat(np.arange(A.shape[0]), np.diff(A.indptr))


def _transposed_product(A, y, absolute=False):
    """``A.T @ y`` (``|A|.T @ y`` with ``absolute``) for CSR ``A``: the entries' products summed
    into their columns in storage order, the order scipy's transposed product sums them, without
    building the transpose (whose construction was most of a small program's certificate)."""
    data = np.abs(A.data) if absolute else A.data
    return np.bincount(A.indices, weights=data * y[_entry_rows(A)], minlength=A.shape[1])


def _absolute_product(A, v):
    """``|A| @ v`` for CSR ``A``, summed row by row in storage order as scipy's product."""
    return np.bincount(_entry_rows(A), weights=np.abs(A.data) * v[A.indices], minlength=A.shape[0])


def certificate(lp, x, duals):
    """Residuals of a primal-dual pair (module docstring), as a dict of floats."""
    # the row residuals, computed once: the violation, complementarity and optimum bound read them
    res_ub = lp.A_ub @ x - lp.b_ub
    res_eq = lp.A_eq @ x - lp.b_eq
    viol = [0.0]
    if lp.n_ub:
        viol.append(float(np.max(res_ub, initial=-np.inf)))
    if lp.n_eq:
        viol.append(float(np.abs(res_eq).max()))
    viol.append(float(np.max(lp.lower - x)))
    viol.append(float(np.max(x - lp.upper)))
    primal = max(0.0, *viol)
    objective = float(lp.c @ x)
    if duals is None:
        return {"primal_residual": primal, "objective": objective}
    y_ub, y_eq, z_l, z_u = duals.ineq, duals.eq, duals.lower, duals.upper
    stationarity = (
        lp.c - _transposed_product(lp.A_ub, y_ub) - _transposed_product(lp.A_eq, y_eq) - z_l - z_u
    )
    finite_l, finite_u = np.isfinite(lp.lower), np.isfinite(lp.upper)
    sign = [
        np.max(y_ub, initial=0.0),
        np.max(-z_l, initial=0.0),
        np.max(z_u, initial=0.0),
        np.max(np.abs(z_l[~finite_l]), initial=0.0),
        np.max(np.abs(z_u[~finite_u]), initial=0.0),
    ]
    dual = max(float(np.abs(stationarity).max()), *map(float, sign))
    comp = [0.0]
    if lp.n_ub:
        comp.append(float(np.abs(y_ub * res_ub).max()))
    comp.append(float(np.max(np.abs(z_l[finite_l] * (x - lp.lower)[finite_l]), initial=0.0)))
    comp.append(float(np.max(np.abs(z_u[finite_u] * (x - lp.upper)[finite_u]), initial=0.0)))
    dual_objective = float(
        lp.b_ub @ y_ub
        + lp.b_eq @ y_eq
        + lp.lower[finite_l] @ z_l[finite_l]
        + lp.upper[finite_u] @ z_u[finite_u]
    )
    gap = abs(objective - dual_objective)
    # what keeps the returned duals from proving d <= p* exactly: the stationarity residual
    # (times |x|, standing in for |x*|), a dual of the wrong sign times its row's slack (the
    # Lagrangian bound's other term), and the round-off of the two objective sums
    dual_shortfall = (
        _objective_roundoff(lp, x, duals)
        + float((np.abs(stationarity) + _dual_roundoff(lp, duals)) @ np.abs(x))
        + float(np.maximum(y_ub, 0.0) @ np.abs(res_ub))
    )
    optimum_error = gap + dual_shortfall + _primal_perturbation(lp, x, duals, res_ub, res_eq)
    return {
        "primal_residual": primal,
        "dual_residual": dual,
        "complementarity": max(comp),
        "duality_gap": gap,
        "dual_objective": dual_objective,
        "dual_bound": dual_objective - dual_shortfall,
        "objective": objective,
        "optimum_error_bound": optimum_error,
    }


_U = np.finfo(float).eps / 2


def _primal_perturbation(lp, x, duals, res_ub, res_eq):
    """``|y|_1 (v + d)``: the largest violation ``v`` of a row or bound and the largest round-off
    ``d = (k + 2) u (|A||x| + |b|)_i`` of computing one, times the dual norm (an optimum moves
    by at most ``|y*|_1`` times a perturbation of the right-hand sides). The norm form, not a
    row-by-row sum: the returned duals stand in for optimal ones, and a violated row whose
    returned dual is 0 (outside the working set of constraint generation) may carry optimal
    dual mass; summed row by row, two methods' optima differed by 400 times the bound."""
    absx = np.abs(x)
    worst = 0.0
    for A, b, violation in (
        (lp.A_ub, lp.b_ub, np.maximum(res_ub, 0.0)),
        (lp.A_eq, lp.b_eq, np.abs(res_eq)),
    ):
        if A.shape[0]:
            entries = np.diff(A.indptr)
            roundoff = (entries + 2) * _U * (_absolute_product(A, absx) + np.abs(b))
            worst = max(worst, float((violation + roundoff).max()))
    finite_l, finite_u = np.isfinite(lp.lower), np.isfinite(lp.upper)
    worst = max(
        worst,
        float(np.where(finite_l, lp.lower - x, 0.0).max(initial=0.0)),
        float(np.where(finite_u, x - lp.upper, 0.0).max(initial=0.0)),
    )
    y_norm = float(
        np.abs(duals.ineq).sum()
        + np.abs(duals.eq).sum()
        + np.abs(duals.lower).sum()
        + np.abs(duals.upper).sum()
    )
    return y_norm * worst


def _dual_roundoff(lp, duals):
    """Per variable, the round-off of the computed stationarity residual: ``(k_j + 3) u`` times
    ``(|c| + |A^T||y| + |z|)_j`` for ``k_j`` entries in column ``j``."""
    n = lp.n_vars
    entries = np.bincount(lp.A_ub.indices, minlength=n) + np.bincount(lp.A_eq.indices, minlength=n)
    scale = (
        np.abs(lp.c)
        + _transposed_product(lp.A_ub, np.abs(duals.ineq), absolute=True)
        + _transposed_product(lp.A_eq, np.abs(duals.eq), absolute=True)
        + np.abs(duals.lower)
        + np.abs(duals.upper)
    )
    return (entries + 3) * _U * scale


def _objective_roundoff(lp, x, duals):
    """Round-off of the sums ``c^T x`` and ``b^T y + l^T z_l + u^T z_u``."""
    n = lp.n_vars + lp.n_ub + lp.n_eq
    finite_l, finite_u = np.isfinite(lp.lower), np.isfinite(lp.upper)
    total = (
        float(np.abs(lp.c) @ np.abs(x))
        + float(np.abs(lp.b_ub) @ np.abs(duals.ineq))
        + float(np.abs(lp.b_eq) @ np.abs(duals.eq))
        + float(np.abs(lp.lower[finite_l]) @ np.abs(duals.lower[finite_l]))
        + float(np.abs(lp.upper[finite_u]) @ np.abs(duals.upper[finite_u]))
    )
    return (n + 1) * _U * total


def _split_bound_duals(z, lp):
    """Split reduced costs into the lower-bound (>= 0) and upper-bound (<= 0) parts."""
    lower = np.where(np.isfinite(lp.lower), np.maximum(z, 0.0), 0.0)
    upper = np.where(np.isfinite(lp.upper), np.minimum(z, 0.0), 0.0)
    # A fixed variable (lower == upper) takes the whole reduced cost on one side.
    fixed = lp.lower == lp.upper
    lower[fixed] = np.maximum(z[fixed], 0.0)
    upper[fixed] = np.minimum(z[fixed], 0.0)
    return lower, upper


def _result(lp, backend, status, x, duals, info, seconds, throw):
    cert = certificate(lp, x, duals) if x is not None else {}
    result = LPResult(
        x=x,
        objective=cert.get("objective", np.nan),
        duals=duals,
        status=status,
        backend=backend,
        seconds=seconds,
        primal_residual=cert.get("primal_residual", np.nan),
        dual_residual=cert.get("dual_residual", np.nan),
        complementarity=cert.get("complementarity", np.nan),
        duality_gap=cert.get("duality_gap", np.nan),
        dual_objective=cert.get("dual_objective", np.nan),
        dual_bound=cert.get("dual_bound", np.nan),
        optimum_error_bound=cert.get("optimum_error_bound", np.nan),
        info=info,
    )
    return _checked(result, throw)


def _checked(result, throw):
    """``result``, or with ``throw`` a :class:`SolverFailure` naming its backend and statuses."""
    if throw and not result.success:
        raise SolverFailure(
            f"backend {result.backend!r}: {result.status.value} (backend status: "
            f"{result.info.get('raw_status')})",
            status=result.status,
            result=result,
        )
    return result
