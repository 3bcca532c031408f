"""The noise calibration's sums of a stack in one compiled pass, bitwise numpy's.

For each image l of a stack y (L, P) with background b: s2[l] = sum of s^2 and s1[l] = sum of
(y + b), s = y + b (``raw``) or y, in float64, and the largest y + b; numpy makes each of them
a pass over a float64 copy of the image (2.5-6 ms a 256 px stack here, the most when fresh
pages fault slowly), this one pass ~2.5 ms with no temporaries.

Each sum is numpy's pairwise summation of a contiguous float64 array (numpy's
``pairwise_sum``, which ``np.add.reduce`` runs on such an array in one call): below 8 values
in order; up to ``BLOCK`` = 128 values eight running sums r0..r7 of every eighth value, added
as ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7)), then the rest in order; above that the
two halves (the first of n // 2 values, rounded down to a multiple of 8) summed so and
added. Every value is the float64 numpy computes (y cast exactly, y + b and s * s each
rounded once), so the sums are numpy's to the bit (tests/test_noise.py).
"""

from __future__ import annotations

import numpy as np
from numba import njit

BLOCK = 128  # numpy's PW_BLOCKSIZE
_JIT = dict(cache=True, nogil=True, error_model="numpy")


@njit(**_JIT, inline="always")
def _values(y, b, i, raw):
    """(s^2, y + b) of value i, float64."""
    yb = np.float64(y[i]) + np.float64(b[i])
    s = yb if raw else np.float64(y[i])
    return s * s, yb


@njit(**_JIT, inline="always")
def _eight(y, b, j, raw):
    """(s^2 of values j..j+7, y + b of them, their largest y + b): 8 + 8 + 1 floats."""
    a0, w0 = _values(y, b, j, raw)
    a1, w1 = _values(y, b, j + 1, raw)
    a2, w2 = _values(y, b, j + 2, raw)
    a3, w3 = _values(y, b, j + 3, raw)
    a4, w4 = _values(y, b, j + 4, raw)
    a5, w5 = _values(y, b, j + 5, raw)
    a6, w6 = _values(y, b, j + 6, raw)
    a7, w7 = _values(y, b, j + 7, raw)
    top = max(max(max(w0, w1), max(w2, w3)), max(max(w4, w5), max(w6, w7)))
    return a0, a1, a2, a3, a4, a5, a6, a7, w0, w1, w2, w3, w4, w5, w6, w7, top


@njit(**_JIT)
def _block(y, b, lo, n, raw):
    """(sum s^2, sum y + b, max y + b) of the n <= BLOCK values from lo, as numpy sums them."""
    top = -np.inf
    s2 = s1 = 0.0
    i = 0
    if n >= 8:  # eight running sums (of s^2: q0..q7, of y + b: v0..v7), numpy's first 8 values
        q0, q1, q2, q3, q4, q5, q6, q7, v0, v1, v2, v3, v4, v5, v6, v7, top = _eight(y, b, lo, raw)
        for i in range(8, n - n % 8, 8):
            a0, a1, a2, a3, a4, a5, a6, a7, w0, w1, w2, w3, w4, w5, w6, w7, t = _eight(
                y, b, lo + i, raw
            )
            q0, q1, q2, q3 = q0 + a0, q1 + a1, q2 + a2, q3 + a3
            q4, q5, q6, q7 = q4 + a4, q5 + a5, q6 + a6, q7 + a7
            v0, v1, v2, v3 = v0 + w0, v1 + w1, v2 + w2, v3 + w3
            v4, v5, v6, v7 = v4 + w4, v5 + w5, v6 + w6, v7 + w7
            top = max(top, t)
        s2 = ((q0 + q1) + (q2 + q3)) + ((q4 + q5) + (q6 + q7))
        s1 = ((v0 + v1) + (v2 + v3)) + ((v4 + v5) + (v6 + v7))
        i = n - n % 8
    for k in range(lo + i, lo + n):  # the rest (all of a block under 8) in order
        qk, vk = _values(y, b, k, raw)
        s2 += qk
        s1 += vk
        top = max(top, vk)
    return s2, s1, top


@njit(**_JIT)
def _pairwise(y, b, n, raw, work):
    """(sum s^2, sum y + b, max y + b) of the n values of an image, numpy's pairwise way: the
    tree of halves walked in post-order with explicit stacks (a cached numba function may not
    recurse), ``work`` (6, 64) float64 scratch (depth <= 64)."""
    node_lo, node_n, stage, r2, r1, rt = work[0], work[1], work[2], work[3], work[4], work[5]
    node_lo[0], node_n[0], stage[0], sp, rp = 0, n, 0, 1, 0
    while sp > 0:
        t = sp - 1
        lo, m = int(node_lo[t]), int(node_n[t])
        half = m // 2 - (m // 2) % 8
        if m <= BLOCK:  # a leaf: its sums pushed
            r2[rp], r1[rp], rt[rp] = _block(y, b, lo, m, raw)
            rp += 1
            sp -= 1
        elif stage[t] < 2:  # the first half, then the second
            stage[t] += 1
            node_lo[sp] = lo if stage[t] == 1 else lo + half
            node_n[sp] = half if stage[t] == 1 else m - half
            stage[sp] = 0
            sp += 1
        else:  # both halves summed: first + second
            r2[rp - 2] += r2[rp - 1]
            r1[rp - 2] += r1[rp - 1]
            rt[rp - 2] = max(rt[rp - 2], rt[rp - 1])
            rp -= 1
            sp -= 1
    return r2[0], r1[0], rt[0]


@njit(**_JIT)
def _stack_sums(y, b, raw, s2, s1):
    top = -np.inf
    work = np.empty((6, 64))
    for l in range(y.shape[0]):
        s2[l], s1[l], t = _pairwise(y[l], b[l], y.shape[1], raw, work)
        top = max(top, t)
    return top


def stack_sums(y: np.ndarray, b, raw: bool) -> tuple[np.ndarray, np.ndarray, float]:
    """(s2, s1, peak) of a stack y (L, ...) float32 or float64 and background b (broadcast to
    it): s2 (L,) = sum of s^2 over each image, s = y + b if ``raw`` else y; s1 (L,) = sum of
    y + b; peak = max of y + b (-inf if empty); float64, bitwise numpy's sums of float64 copies."""
    y = np.asarray(y)
    if y.dtype not in (np.float32, np.float64):
        y = y.astype(np.float64)
    L = y.shape[0]
    flat = np.ascontiguousarray(y).reshape(L, -1)
    bb = np.broadcast_to(np.asarray(b, dtype=np.float64), y.shape).reshape(L, -1)
    s2, s1 = np.empty(L), np.empty(L)
    peak = _stack_sums(flat, bb, bool(raw), s2, s1) if flat.size else -np.inf
    return s2, s1, float(peak)
