"""``corpus.factor_tol``: y_clean = A f from a low-rank factorisation of the basis.

The light that leaves the hidden board reaches the wall smoothly, so the basis is nearly low
rank: as a (J L, P) matrix (cell j's image under spot l, P = H W pixels) the 256 px units_paper
basis (64 cells x 25 spots) has singular values 1e-7 of its largest by rank ~40. With

    A[j, l] ~= sum_k U[j, l, k] V[k]          U (J, L, r), V (r, P) float32,

a stack is y[l] = sum_k c[l, k] V[k] with c = sum_j f_j U[j] (the lit cells, in index order,
in float64, then rounded to float32): L r P multiply-adds over a V of r P values, instead of
reading every lit cell's L P basis values (at 256 px ~4-6 instead of ~12-17 ms a stack on one
core).

The rank r is the least for which the stack of every cell alone, composed by :func:`combine`,
is within ``tol`` x the basis's largest value of that cell's basis stack (checked for every
cell, so the bound covers the float32 rounding too); a stack of n lit cells is then within
n tol of the basis sum. U and V come from a randomised range finder (a fixed Gaussian test
matrix, seed 0) and the SVD of the projected basis: the same factors for the same basis on
one machine. Bases that are not low rank (path-traced ones carry Monte Carlo noise) fail
with :class:`FactorError` once the rank would pass ``MAX_RANK`` or half the full rank.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

MAX_RANK = 256  # above this a factorisation saves nothing worth its error
ROWS = 256  # basis rows per block when reading the memory-mapped basis
TILE = 1024  # pixels per tile of combine: V's tile (r x 4 kB) stays in cache for all L images
GROUP = 4  # images a tile of V is combined into at once (combine_group)
_JIT = dict(cache=True, nogil=True, error_model="numpy")
# combine_tile and its kin stay inline="always": called, their loops do not vectorise (4 -> 18 ms
# a 256 px stack of rank 40)


class FactorError(ValueError):
    """The basis has no factorisation within the tolerance below MAX_RANK (or half its full
    rank)."""


@njit(**_JIT, inline="always")
def combine_tile(c, V, p0, a):
    """a[p] = sum_k c[k] V[k, p0 + p] for the a.size pixels from p0, summed in k order in
    float32 (the same bytes on any CPU: no fused multiply-adds, no reassociation).
    c (r,), V (r, P), a (<= TILE,) float32."""
    n, r = a.size, c.size
    v, c0 = V[0, p0 : p0 + n], c[0]
    for p in range(n):
        a[p] = c0 * v[p]
    k = 1
    while k + 4 <= r:  # four terms a pass over a (added one by one, in k order, as below)
        v1, v2, v3, v4 = (
            V[k, p0 : p0 + n],
            V[k + 1, p0 : p0 + n],
            V[k + 2, p0 : p0 + n],
            V[k + 3, p0 : p0 + n],
        )
        c1, c2, c3, c4 = c[k], c[k + 1], c[k + 2], c[k + 3]
        for p in range(n):
            a[p] = (((a[p] + c1 * v1[p]) + c2 * v2[p]) + c3 * v3[p]) + c4 * v4[p]
        k += 4
    for j in range(k, r):
        v, cj = V[j, p0 : p0 + n], c[j]
        for p in range(n):
            a[p] += cj * v[p]


@njit(**_JIT, inline="always")
def _combine_tile4(c, V, p0, a, b, d, e):
    """:func:`combine_tile` of four images at once, c (4, r) their coefficients and a, b, d, e
    their tiles: each V value is loaded once for the four (~1/3 less time than four calls
    here); every image's sum is combine_tile's, term by term, so the same bits."""
    n, r = a.size, c.shape[1]
    ca, cb, cd, ce = c[0], c[1], c[2], c[3]
    v = V[0, p0 : p0 + n]
    for p in range(n):
        x = v[p]
        a[p], b[p], d[p], e[p] = ca[0] * x, cb[0] * x, cd[0] * x, ce[0] * x
    k = 1
    while k + 4 <= r:
        v1, v2 = V[k, p0 : p0 + n], V[k + 1, p0 : p0 + n]
        v3, v4 = V[k + 2, p0 : p0 + n], V[k + 3, p0 : p0 + n]
        a1, a2, a3, a4 = ca[k], ca[k + 1], ca[k + 2], ca[k + 3]
        b1, b2, b3, b4 = cb[k], cb[k + 1], cb[k + 2], cb[k + 3]
        d1, d2, d3, d4 = cd[k], cd[k + 1], cd[k + 2], cd[k + 3]
        e1, e2, e3, e4 = ce[k], ce[k + 1], ce[k + 2], ce[k + 3]
        for p in range(n):
            x1, x2, x3, x4 = v1[p], v2[p], v3[p], v4[p]
            a[p] = (((a[p] + a1 * x1) + a2 * x2) + a3 * x3) + a4 * x4
            b[p] = (((b[p] + b1 * x1) + b2 * x2) + b3 * x3) + b4 * x4
            d[p] = (((d[p] + d1 * x1) + d2 * x2) + d3 * x3) + d4 * x4
            e[p] = (((e[p] + e1 * x1) + e2 * x2) + e3 * x3) + e4 * x4
        k += 4
    for j in range(k, r):
        v = V[j, p0 : p0 + n]
        for p in range(n):
            x = v[p]
            a[p] += ca[j] * x
            b[p] += cb[j] * x
            d[p] += cd[j] * x
            e[p] += ce[j] * x


@njit(**_JIT, inline="always")
def combine_group(c, V, p0, l0, rows):
    """The tiles from pixel p0 of images l0, l0 + 1, ... (up to GROUP, while l0 + i < L) into
    rows[i] (rows (>= GROUP, n) float32), by :func:`combine_tile`'s sums; returns how many."""
    g = min(GROUP, c.shape[0] - l0)
    if g == GROUP:
        _combine_tile4(c[l0 : l0 + GROUP], V, p0, rows[0], rows[1], rows[2], rows[3])
    else:
        for i in range(g):
            combine_tile(c[l0 + i], V, p0, rows[i])
    return g


@njit(**_JIT)
def combine(c, V, out):
    """out[l] = sum_k c[l, k] V[k] by :func:`combine_tile`'s sums, tile by tile and GROUP
    images at once (V's tile, r x 4 kB, stays in cache for all L images). c (L, r), V (r, P),
    out (L, P) float32."""
    L, P = c.shape[0], V.shape[1]
    ys = np.empty((GROUP, min(TILE, P)), dtype=np.float32)  # contiguous tiles: vectorised
    for p0 in range(0, P, TILE):
        n = min(TILE, P - p0)
        for l0 in range(0, L, GROUP):
            for i in range(combine_group(c, V, p0, l0, ys[:, :n])):
                out[l0 + i, p0 : p0 + n] = ys[i, :n]


@njit(**_JIT)
def _coefficients(flat, U, out):
    """out (L, r) float32 = sum over j with flat[j] != 0, in index order, of flat[j] U[j],
    summed in float64."""
    J, L, r = U.shape
    acc = np.zeros((L, r))
    for j in range(J):
        v = flat[j]
        if v != 0.0:
            for l in range(L):
                for k in range(r):
                    acc[l, k] += v * np.float64(U[j, l, k])
    for l in range(L):
        for k in range(r):
            out[l, k] = acc[l, k]


@dataclass
class BasisFactors:
    """A ~= U V: U (J, L, r), V (r, P) float32; ``max_error``: the largest error of a single
    cell's stack over the basis's largest value (<= ``tol``)."""

    U: np.ndarray
    V: np.ndarray
    tol: float
    max_error: float

    @property
    def rank(self) -> int:
        return int(self.V.shape[0])

    def coefficients(self, flat: np.ndarray) -> np.ndarray:
        """c (L, r) float32 of cell values ``flat`` (J,): y_clean[l] = sum_k c[l, k] V[k]."""
        J, L, r = self.U.shape
        c = np.empty((L, r), dtype=np.float32)
        _coefficients(np.asarray(flat, dtype=np.float64), self.U, c)
        return c

    def stack(self, flat: np.ndarray) -> np.ndarray:
        """y_clean (L, P) float32 of cell values ``flat`` (J,)."""
        c = self.coefficients(flat)
        L = c.shape[0]
        out = np.empty((L, self.V.shape[1]), dtype=np.float32)
        combine(c, self.V, out)
        return out

    def meta(self) -> dict:
        J, L, r = self.U.shape
        return {
            "rank": r,
            "tol": self.tol,
            "max_error": self.max_error,
            "shape": {"U": [J, L, r], "V": [r, int(self.V.shape[1])]},
        }


def factorise(cols: np.ndarray, L: int, tol: float, max_rank: int = MAX_RANK) -> BasisFactors:
    """The factors of a basis ``cols`` (J, L P) float32 (corpus.basis_columns) within ``tol``.

    The range of the (J L, P) matrix B is found from B Omega, Omega (P, k) standard normal
    (k = 64, doubled until the rank fits); B's projection on it is decomposed by SVD; r is
    the least rank that passes the per-cell check (found by bisection). Raises FactorError."""
    J = cols.shape[0]
    P = cols.shape[1] // L
    B = cols.reshape(J * L, P)
    peak = max(float(np.abs(B[a : a + ROWS]).max()) for a in range(0, J * L, ROWS))
    if peak == 0.0:
        raise FactorError("the basis is zero")
    top = min(min(J * L, P) // 2, max_rank)  # at half the full rank it saves nothing
    if top < 1:
        raise FactorError(f"a ({J * L}, {P}) basis is too small to factor")
    k = min(64, top)
    while True:
        parts = _decompose(B, k)
        errors: dict[int, float] = {}  # rank -> per-cell error, each computed once

        def error(r: int, parts=parts, errors=errors) -> float:
            if r not in errors:
                errors[r] = _error(cols, L, *parts, r, peak)
            return errors[r]

        if error(k) <= tol:
            lo, hi = 1, k
            while lo < hi:  # least passing rank: the error falls with r
                mid = (lo + hi) // 2
                if error(mid) <= tol:
                    hi = mid
                else:
                    lo = mid + 1
            U, V = _factors(*parts, lo, J, L)
            return BasisFactors(U, V, float(tol), error(lo))
        if k == top:
            raise FactorError(
                f"rank {top} leaves an error of {error(k):.2g} x the basis peak, above "
                f"{tol:g}: this basis is not low rank"
            )
        k = min(2 * k, top)


def _decompose(B: np.ndarray, k: int):
    """Q (M, k) orthonormal spanning B's range (randomised), and the SVD U s Vt of Q^T B."""
    M, P = B.shape
    omega = np.random.default_rng(0).standard_normal((P, k))
    Y = np.empty((M, k))
    for a in range(0, M, ROWS):
        Y[a : a + ROWS] = B[a : a + ROWS].astype(np.float64) @ omega
    Q, _ = np.linalg.qr(Y)
    W = np.zeros((k, P))
    for a in range(0, M, ROWS):
        W += Q[a : a + ROWS].T @ B[a : a + ROWS].astype(np.float64)
    Uw, s, Vt = np.linalg.svd(W, full_matrices=False)
    return Q, Uw, s, Vt


def _factors(Q, Uw, s, Vt, r: int, J: int, L: int) -> tuple[np.ndarray, np.ndarray]:
    U = np.ascontiguousarray((Q @ (Uw[:, :r] * s[:r])).reshape(J, L, r), dtype=np.float32)
    return U, np.ascontiguousarray(Vt[:r], dtype=np.float32)


def _error(cols, L, Q, Uw, s, Vt, r, peak) -> float:
    J = cols.shape[0]
    return _error_of(cols, L, *_factors(Q, Uw, s, Vt, r, J, L), peak)


def _error_of(cols, L: int, U: np.ndarray, V: np.ndarray, peak: float) -> float:
    """max over cells j of max |stack of cell j alone by the factors - A_j| / peak."""
    J, P = cols.shape[0], V.shape[1]
    out = np.empty((L, P), dtype=np.float32)
    worst = 0.0
    for j in range(J):
        combine(np.ascontiguousarray(U[j]), V, out)
        worst = max(worst, float(np.abs(out - cols[j].reshape(L, P)).max()))
    return worst / peak
