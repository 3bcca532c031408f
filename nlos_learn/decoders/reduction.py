"""Lattice basis reduction by fplll (the ``fpylll`` package: LLL and BKZ 2.0), to compare
with and replace the hand-written LLL of :func:`nlos_learn.decoders.lattice.lll_reduce`.

fplll works on integer bases: the basis is scaled to ``BITS`` bits and rounded, reduced, and
the unimodular transform T it found is applied to the exact float basis (B T): the rounding
can only make the reduction less good, never change the lattice.
"""

from __future__ import annotations

import numpy as np

BITS = 40  # integer precision of the scaled basis (fplll's long double GSO holds 64 bits)


def fplll_reduce(
    B: np.ndarray, block_size: int = 0, delta: float = 0.99, max_loops: int = 8
) -> tuple[np.ndarray, np.ndarray]:
    """(B T, T) for the basis columns of B (m, n) float64: fplll's LLL (``delta``), then
    BKZ 2.0 with ``block_size`` (0: LLL only; at most ``max_loops`` tours). T (n, n) int64."""
    try:
        from fpylll import BKZ, GSO, LLL, IntegerMatrix
        from fpylll.algorithms.bkz2 import BKZReduction
    except ImportError as err:  # an optional dependency: pip install fpylll cysignals
        raise ImportError(f"fplll reduction needs fpylll ({err}): pip install fpylll") from None
    B = np.asarray(B, dtype=np.float64)
    n = B.shape[1]
    scale = 2.0**BITS / float(np.abs(B).max())
    A = IntegerMatrix.from_matrix(np.rint(B.T * scale).astype(np.int64).tolist())
    U = IntegerMatrix.identity(n)
    M = GSO.Mat(A, U=U, float_type="long double")
    LLL.Reduction(M, delta=delta)()
    if block_size >= 2:
        flags = BKZ.AUTO_ABORT | BKZ.MAX_LOOPS
        BKZReduction(M)(BKZ.Param(min(block_size, n), max_loops=max_loops, flags=flags))
    T = np.array([[U[i, j] for j in range(n)] for i in range(n)], dtype=np.int64).T
    return B @ T, T
