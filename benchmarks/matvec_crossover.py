"""Serial against row-parallel CSR mat-vec (``theory._sparse.RowParallelMatrix``) by size: the
measurement behind ``PARALLEL_MIN_NNZ``, the number of non-zeros from which the products of
the DP solvers use every core.

Matrices: the transition matrix ``P`` (``S A`` rows, A = 4, 5 successor draws) of random MDPs
and a policy's ``P_pi`` (``S`` rows), at sizes around the crossover. Each timing is the best of
``--repeats`` means over ``--products`` products.

Usage::

    python benchmarks/matvec_crossover.py --states 10000 20000 40000 80000 160000
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import scipy.sparse as sp


def mean_time(matrix, x, products, repeats):
    matrix.matvec(x)
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(products):
            matrix.matvec(x)
        best = min(best, (time.perf_counter() - t0) / products)
    return best


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument(
        "--states", type=int, nargs="+", default=[15000, 25000, 40000, 60000, 80000, 160000]
    )
    ap.add_argument("--products", type=int, default=50)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)

    from theory._sparse import PARALLEL_MIN_NNZ, RowParallelMatrix, available_threads
    from theory.examples import random_mdp

    threads = available_threads()
    print(f"threads available: {threads}; PARALLEL_MIN_NNZ = {PARALLEL_MIN_NNZ:,}")
    print(f"{'matrix':>6} {'nnz':>10} {'serial ms':>10} {'parallel ms':>12} {'ratio':>6}")
    for S in args.states:
        mdp = random_mdp(np.random.default_rng(0), S, 4, n_successors=5, gamma=0.99)
        for name, M in (("P", mdp.P), ("P_pi", mdp.policy_matrix(np.zeros(S, dtype=int)))):
            M = sp.csr_array(M)
            x = np.random.default_rng(1).random(M.shape[1])
            serial = mean_time(RowParallelMatrix(M, n_threads=1), x, args.products, args.repeats)
            parallel = mean_time(
                RowParallelMatrix(M, n_threads=threads), x, args.products, args.repeats
            )
            print(
                f"{name:>6} {M.nnz:>10,} {serial * 1e3:>10.3f} {parallel * 1e3:>12.3f} "
                f"{parallel / serial:>6.2f}"
            )


if __name__ == "__main__":
    main()
