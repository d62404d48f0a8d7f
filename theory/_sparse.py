"""Row-parallel sparse matrix-vector products.

A CSR mat-vec with random column access is bound by memory latency, and scipy's kernel runs on
one core. SciPy's compiled ``csr_matvec`` releases the GIL, so splitting the rows into blocks of
equal non-zero count and running one block per thread uses both cores of the machine. Each row's
dot product is computed by the same kernel in the same order whatever the number of threads, so
results are bit-for-bit identical for any thread count (tested).
"""

from __future__ import annotations

import os
import threading
from concurrent.futures import ThreadPoolExecutor

import numpy as np

try:  # the compiled kernel behind ``csr_array @ vector``; stable across SciPy releases
    from scipy.sparse._sparsetools import csr_matvec as _csr_matvec
except ImportError:  # pragma: no cover - a SciPy without it still gets correct, serial products
    _csr_matvec = None

# serial below, every core above: the measured crossover on this 2-core machine is between
# 2e5 (threads 13 % slower) and 3e5 non-zeros (3-9 % faster); benchmarks/matvec_crossover.py
PARALLEL_MIN_NNZ = 300_000
_pool = None
_pool_lock = threading.Lock()


def available_threads():
    """Cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def _executor(n):
    global _pool
    with _pool_lock:
        if _pool is None or _pool._max_workers < n:
            _pool = ThreadPoolExecutor(max_workers=n, thread_name_prefix="theorem-check-matvec")
        return _pool


class RowParallelMatrix:
    """A CSR matrix whose product with a vector runs on several threads.

    Parameters
    ----------
    matrix : scipy.sparse.csr_array
        Not copied; must not be modified afterwards.
    n_threads : int, optional
        Default: the cores available, and 1 for matrices under ``PARALLEL_MIN_NNZ`` non-zeros.
    """

    def __init__(self, matrix, n_threads=None):
        self.matrix = matrix
        self.shape = matrix.shape
        if n_threads is None:
            n_threads = available_threads() if matrix.nnz >= PARALLEL_MIN_NNZ else 1
        n_threads = max(1, min(int(n_threads), matrix.shape[0] or 1))
        if _csr_matvec is None:
            n_threads = 1
        targets = np.linspace(0, matrix.nnz, n_threads + 1)
        cuts = np.searchsorted(matrix.indptr, targets[1:-1])
        self.bounds = np.unique(np.concatenate([[0], cuts, [matrix.shape[0]]]))
        self.n_threads = len(self.bounds) - 1

    def _block(self, i, x, out):
        lo, hi = self.bounds[i], self.bounds[i + 1]
        M = self.matrix
        out[lo:hi] = 0.0
        _csr_matvec(hi - lo, M.shape[1], M.indptr[lo : hi + 1], M.indices, M.data, x, out[lo:hi])

    def matvec(self, x, out=None):
        """``matrix @ x`` (into ``out`` when given)."""
        if self.n_threads == 1 or _csr_matvec is None:
            y = self.matrix @ x
            if out is None:
                return y
            out[:] = y
            return out
        x = np.ascontiguousarray(x, dtype=np.float64)
        if out is None:
            out = np.empty(self.shape[0])
        pool = _executor(self.n_threads)
        futures = [pool.submit(self._block, i, x, out) for i in range(1, self.n_threads)]
        self._block(0, x, out)
        for f in futures:
            f.result()
        return out

    __matmul__ = matvec
