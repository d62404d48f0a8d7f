r"""Scenario programs (Calafiore & Campi 2005; Campi & Garatti 2008) and the sampled ALP.

A scenario LP draws ``N`` IID constraints ("scenarios") :math:`g_i(x) \le 0`, each a group of
linear rows, and solves :math:`\min c^\top x` subject to all of them. For each named problem the
exact violation probability :math:`V(x) = P\{g(x) > 0\}` of a fresh scenario is available in
closed form (or by deterministic quadrature), so :math:`V(\hat x_N)` is computed, not estimated.

Support constraints
-------------------
A scenario is a support constraint if removing it changes the solution. Method: the scenarios
with an active row (slack at most ``1e-9`` times the data scale) are the candidates; each
candidate is removed in turn, the program re-solved, and the candidate is a support constraint
when the optimal value or the solution moves by more than ``1e-7`` (relative). Inactive
scenarios are never support constraints (the solution is still feasible and optimal without
them), so this finds exactly the support set of a program with a unique solution.

Fully-supported problems (Campi & Garatti 2008) with ``d`` decision variables, uniform data:

* ``threshold`` (``d = 1``): :math:`\min x` s.t. :math:`x \ge \delta_i`;
  :math:`V = 1 - \max\delta_i`.
* ``interval`` (``d = 2``): :math:`\min b - a` s.t. :math:`a \le \delta_i \le b`;
  :math:`V = a + 1 - b`.
* ``chebyshev`` (any ``d >= 2``): the minimax fit of a polynomial of degree ``d - 2`` to points
  :math:`(x_i, y_i)` uniform on :math:`[-1, 1]^2`: :math:`\min t` s.t.
  :math:`|y_i - p(x_i)| \le t`; ``d`` support points by the alternation theorem (generically).
  :math:`V = E_x[1 - |[-1,1] \cap [p(x) - t, p(x) + t]|/2]`, integrated exactly (up to
  round-off) by Gauss-Legendre on the polynomial pieces between the kinks, the real roots of
  :math:`p(x) \pm t = \pm 1` (checked against fine composite rules in the tests).

Solves reuse one HiGHS model (:class:`solvers.lp.ReusableLP`): only the rows change.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from solvers.lp import LPStatus, ReusableLP
from solvers.result import ResultCore, finish
from theory.errors import InvalidArgumentError
from theory.validation import check_rng, integer

__all__ = [
    "ScenarioProblem",
    "ScenarioResult",
    "ScenarioSolver",
    "chebyshev_problem",
    "interval_problem",
    "threshold_problem",
]


@dataclass(frozen=True)
class ScenarioProblem:
    """A scenario LP family: ``d`` variables, objective ``c``, bounds, a sampler of ``N``
    scenarios returning ``(A, b, group)`` (rows ``A x <= b``, ``group[r]`` = scenario of row
    ``r``), and the exact violation probability ``violation(x)``; where that is computed by
    more than a closed form, ``reference_violation(x)`` is a second, independent computation
    and a proven bound on how far it may be from the exact value, ``(value, bound)``."""

    name: str
    d: int
    c: np.ndarray
    bounds: object
    sample: object
    violation: object
    fully_supported: bool = True
    reference_violation: object = None


def threshold_problem():
    def sample(rng, N):
        delta = rng.random(N)
        return np.full((N, 1), -1.0), -delta, np.arange(N)

    def violation(x):
        return float(1.0 - np.clip(x[0], 0.0, 1.0))

    return ScenarioProblem("threshold", 1, np.array([1.0]), (None, None), sample, violation)


def interval_problem():
    def sample(rng, N):
        delta = rng.random(N)
        A = np.zeros((2 * N, 2))
        A[:N, 0] = 1.0  # a <= delta
        A[N:, 1] = -1.0  # -b <= -delta
        return A, np.concatenate([delta, -delta]), np.tile(np.arange(N), 2)

    def violation(x):
        a, b = np.clip(x, 0.0, 1.0)
        return float(a + 1.0 - b) if b >= a else 1.0

    return ScenarioProblem("interval", 2, np.array([-1.0, 1.0]), (None, None), sample, violation)


_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(16)


def _chebyshev_violation(coef, t, panels=None):
    """E_x[1 - |[-1, 1] cap [p(x) - t, p(x) + t]| / 2] for x uniform on [-1, 1].

    The integrand is a polynomial of degree ``len(coef) - 1`` between the real roots of
    ``p(x) +- t -+ 1`` in (-1, 1), so Gauss-Legendre with 16 nodes on each piece is exact up to
    round-off. ``panels`` instead uses that many equal panels (for tests of the former).
    """
    if panels is None:
        breaks = [-1.0, 1.0]
        for shift in (t - 1.0, -t + 1.0, t + 1.0, -t - 1.0):
            poly = np.array(coef, dtype=float)
            poly[0] += shift
            if np.abs(poly[1:]).max(initial=0.0) == 0:
                continue
            roots = np.polynomial.polynomial.polyroots(poly)
            real = roots[np.abs(roots.imag) <= 1e-12].real
            breaks.extend(real[(real > -1) & (real < 1)])
        edges = np.unique(np.array(breaks))
    else:
        edges = np.linspace(-1.0, 1.0, panels + 1)
    mid = (edges[1:] + edges[:-1]) / 2
    half = (edges[1:] - edges[:-1]) / 2
    x = (mid[:, None] + half[:, None] * _GL_NODES[None, :]).ravel()
    w = (half[:, None] * _GL_WEIGHTS[None, :]).ravel()
    p = np.polynomial.polynomial.polyval(x, coef)
    covered = np.clip(np.minimum(p + t, 1.0) - np.maximum(p - t, -1.0), 0.0, 2.0)
    return float((w * (1.0 - covered / 2.0)).sum() / 2.0)


def chebyshev_problem(d):
    """The minimax polynomial fit with ``d`` decision variables (degree ``d - 2`` and ``t``)."""
    integer(d, "d", minimum=2, phrase="an integer >= 2 for the Chebyshev fit")
    q = d - 1  # number of polynomial coefficients

    def sample(rng, N):
        x = rng.uniform(-1, 1, N)
        y = rng.uniform(-1, 1, N)
        X = np.vander(x, q, increasing=True)
        ones = np.ones((N, 1))
        A = np.vstack([np.hstack([-X, -ones]), np.hstack([X, -ones])])
        return A, np.concatenate([-y, y]), np.tile(np.arange(N), 2)

    def violation(z):
        return _chebyshev_violation(z[:q], z[q])

    def reference_violation(z):
        return chebyshev_violation_by_panels(z[:q], z[q])

    c = np.zeros(d)
    c[-1] = 1.0
    return ScenarioProblem(
        f"chebyshev-{d}",
        d,
        c,
        [(None, None)] * q + [(0, None)],
        sample,
        violation,
        reference_violation=reference_violation,
    )


CHEBYSHEV_REFERENCE_PANELS = 20_000


def chebyshev_violation_by_panels(coef, t, panels=CHEBYSHEV_REFERENCE_PANELS):
    r"""The Chebyshev violation probability by ``panels`` equal panels (no breakpoints), and a
    proven bound on its error: ``(value, bound)``.

    The integrand :math:`f = 1 - \text{covered}/2` is a polynomial of degree at most
    :math:`q - 1 \le 31` on every panel without a kink, where 16-point Gauss-Legendre is exact;
    it is Lipschitz with constant :math:`L = \max|p'| \le \sum_k k|c_k|`, so on a panel of width
    :math:`h` that holds a kink both the integral and the rule (positive weights summing to
    :math:`h`) lie within :math:`Lh^2` of :math:`h f(x_m)`: an error of at most :math:`2Lh^2`.
    A kink is a root of :math:`p \pm t \mp 1` in :math:`(-1, 1)`, at most :math:`4(q - 1)` of
    them, each in at most two panels; with the normalisation by 2 the error is at most
    :math:`8(q - 1)Lh^2`, plus the round-off of summing :math:`16\,\text{panels}` terms,
    :math:`32\,\text{panels}\,u`."""
    coef = np.asarray(coef, dtype=float)
    q = coef.size
    h = 2.0 / panels
    lipschitz = float(np.abs(np.arange(q) * coef).sum())
    bound = 8 * max(q - 1, 1) * lipschitz * h**2 + 32 * panels * np.finfo(float).eps / 2
    return _chebyshev_violation(coef, t, panels=panels), bound


@dataclass(frozen=True)
class ScenarioResult(ResultCore):
    """One scenario solve: the solution, its exact violation probability, the support
    constraints (if asked), the LP certificate and the wall time (support search included)."""

    x: np.ndarray | None
    objective: float
    status: LPStatus
    violation: float
    support: np.ndarray | None
    lp_result: object
    seconds: float


class ScenarioSolver:
    """Solves many scenario programs of one family on one reusable HiGHS model.

    Examples
    --------
    >>> import numpy as np
    >>> solver = ScenarioSolver(interval_problem())
    >>> result = solver.solve(np.random.default_rng(0), 50, find_support=True)
    >>> len(result.support)
    2
    """

    def __init__(self, problem, options=None):
        if not isinstance(problem, ScenarioProblem):
            raise InvalidArgumentError(
                f"problem must be a ScenarioProblem, got {type(problem).__name__}"
            )
        self.problem = problem
        self._model = ReusableLP(problem.c, bounds=problem.bounds, options=options)

    def solve(self, rng, N, *, find_support=False, throw=True):
        """Draw ``N`` scenarios with ``rng`` and solve (``throw`` as in :func:`solve_lp`)."""
        check_rng(rng)
        integer(N, "N")
        A, b, group = self.problem.sample(rng, int(N))
        return self.solve_scenarios(A, b, group, find_support=find_support, throw=throw)

    def solve_scenarios(self, A, b, group, *, find_support=False, throw=True):
        """Solve the program with the given scenario rows."""
        start = time.perf_counter()
        res = self._model.solve(A, b, throw=False)
        if res.status is not LPStatus.OPTIMAL:
            result = ScenarioResult(
                None, np.nan, res.status, np.nan, None, res, time.perf_counter() - start
            )
        else:
            support = self._support(A, b, group, res) if find_support else None
            violation = self.problem.violation(res.x)
            result = ScenarioResult(
                res.x,
                res.objective,
                res.status,
                violation,
                support,
                res,
                time.perf_counter() - start,
            )
        return finish(result, throw, f"ScenarioSolver({self.problem.name!r})")

    def _support(self, A, b, group, res):
        """The scenarios whose removal changes the solution.

        Candidates are the scenarios with a row of nonzero dual: removing a row of zero dual
        leaves the solution and its duals optimal, so that scenario is not support. Each
        candidate is removed and the program solved again; the solutions compared are the
        exact vertices of HiGHS's optimal bases (:meth:`ReusableLP.basic_solution`), not the
        returned ``x``, which is accurate only to the feasibility tolerance: compared at 1e-7,
        a removal that moved the interval's end by 8.5e-8 (two of 84 uniform samples that
        close) counted as no move. Two vertices differ when they are further apart than the
        forward error of their LU solves, ``d max(cond) eps (1 + |x|)``; a removal that keeps
        the basis gives the same vertex bit for bit.
        """
        A = sp.csr_array(A)
        x, cond = self._model.basic_solution()
        candidates = np.unique(group[res.duals.ineq != 0])
        d = len(x)
        support = []
        for scenario in candidates:
            keep = np.flatnonzero(group != scenario)
            again = self._model.solve(A[keep], b[keep], throw=False)
            if again.status is not LPStatus.OPTIMAL:
                support.append(int(scenario))
                continue
            x_again, cond_again = self._model.basic_solution()
            resolution = d * max(cond, cond_again) * np.finfo(float).eps * (1 + np.abs(x).max())
            if np.abs(x_again - x).max() > resolution:
                support.append(int(scenario))
        self._model.solve(A, b, throw=False)  # leave the model holding the full program
        return np.array(support, dtype=np.int64)
