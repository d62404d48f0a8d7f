"""What the benchmark scripts share: the best of repeated timings, and a bare highspy solve,
the way its users call it."""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp


def best_of(repeats, run):
    """The shortest of ``repeats`` wall-clock timings of ``run()``, and its last result."""
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = run()
        times.append(time.perf_counter() - t0)
    return min(times), out


def bare_highs(c, A_ub, b_ub, lower, upper, options=None):
    """``min c x  s.t.  A_ub x <= b_ub, lower <= x <= upper`` with a new highspy model, the
    matrix passed column-wise; returns the solved ``highspy.Highs``."""
    import highspy

    A = sp.csc_array(A_ub)
    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    for key, value in (options or {}).items():
        h.setOptionValue(key, value)
    inf = highspy.kHighsInf
    model = highspy.HighsLp()
    model.num_col_, model.num_row_ = len(c), A.shape[0]
    model.col_cost_ = np.asarray(c, dtype=np.float64)
    model.col_lower_ = np.where(np.isfinite(lower), lower, -inf)
    model.col_upper_ = np.where(np.isfinite(upper), upper, inf)
    model.row_lower_ = np.full(A.shape[0], -inf)
    model.row_upper_ = np.asarray(b_ub, dtype=np.float64)
    model.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    model.a_matrix_.start_ = A.indptr.astype(np.int32)
    model.a_matrix_.index_ = A.indices.astype(np.int32)
    model.a_matrix_.value_ = A.data
    h.passModel(model)
    h.run()
    return h
