"""``noise.sampler=fast``: the Poisson-Gaussian capture as one compiled pass over the pixels.

Per value, with lam = n (k L + dark) mean electrons of the sum of n sensor pixels and
f = n read^2 (+ n q^2 / 12 binned) its Gaussian floor (nlos_render/noise.py):

- lam < ``exact_below``: exact. Poisson(lam) by inversion (one uniform, a sequential search of
  the CDF from 0) plus sqrt(f) z.
- above: the second-order Cornish-Fisher quantile of the sum's law at a standard normal z,
  lam + s (z + g/6 (z^2 - 1) + c/24 (z^3 - 3z) - g^2/36 (2z^3 - 5z)), s^2 = lam + f, with the
  sum's own skewness g = lam / s^3 and excess kurtosis c = lam / s^4 (a Poisson's cumulants
  are all lam). Against the exact law (the Poisson pmf convolved with N(0, f)) its CDF is off
  by at most 3.2e-4 at lam >= 3 and f >= 1 e-^2 (5.1e-5 at the camera's read noise of 2 e-;
  8e-8 at lam >= 1000; tests/test_fast_sampler.py): central quantiles move by thousandths
  of an electron, far under the 12-bit step of 2.56 e-.

The read noise must be >= 1 e- rms: it smears the Poisson's integer lattice (a ripple of
exp(-2 pi^2 f) <= 3e-9 in the density), which the Cornish-Fisher branch does not draw.
Saturation and rounding then follow as in ``exact``. The draws come from the sample's
numpy Generator (its PCG64 stream, advanced as numpy would: ``rng.random()`` and
``rng.standard_normal()`` compiled by numba), so a seed gives the same bytes on any CPU.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# what the kernel subtracts from each capture
SUBTRACT_NONE, SUBTRACT_CAPTURE, SUBTRACT_GIVEN, SUBTRACT_EXPECTED = 0, 1, 2, 3


RECIPROCALS = 1.0 / np.arange(1, 1025, dtype=np.float64)  # 1 / j: the inversion's steps
# error_model="numpy": float division as IEEE, without numba's ZeroDivisionError branch (7%
# faster, the same bytes); no fast-math, so every operation rounds as numpy's would
_JIT = dict(cache=True, nogil=True, error_model="numpy")


@njit(**_JIT, inline="always")
def _electrons(lam, floor, floor_sd, exact_below, inv, rng):
    """One draw of Poisson(lam) + N(0, floor), e-; inv[j - 1] = 1 / j."""
    if lam < exact_below:
        u = rng.random()
        p = math.exp(-lam)
        cdf, j = p, 0
        # past top, only float rounding could keep cdf < u (lam <= 200: top < inv.size)
        top = lam + 40.0 * math.sqrt(lam) + 40.0
        while u > cdf and j < top:
            p *= lam * inv[j]
            j += 1
            cdf += p
        return j + floor_sd * rng.standard_normal() if floor_sd > 0.0 else float(j)
    z = rng.standard_normal()
    var = lam + floor
    s = math.sqrt(var)
    c = lam / (var * var)  # excess kurtosis
    g = c * s  # skewness, lam / var^1.5
    z2 = z * z
    w = z + g / 6.0 * (z2 - 1.0) + c / 24.0 * z * (z2 - 3.0) - g * g / 36.0 * z * (2.0 * z2 - 5.0)
    return lam + s * w


@njit(**_JIT, inline="always")
def _radiance(L, k, dark, n, floor, floor_sd, full, step, exact_below, inv, rng):
    """One capture of radiance L, returned in radiance units (the mean of n sensor pixels)."""
    lam = n * (k * L + dark)
    e = min(_electrons(lam, floor, floor_sd, exact_below, inv, rng), n * full)
    if step > 0.0 and n == 1:
        e = np.rint(e * (1.0 / step)) * step
    return (e * (1.0 / n) - dark) * (1.0 / k)


@njit(**_JIT)
def capture_into(y, b, given, subtract, k, dark, n, read, full, step, exact_below, rng, out):
    """out[i] = capture of y[i] + b[i], minus: nothing, a second capture of b[i], given[i], or
    b[i] (``subtract`` = SUBTRACT_*). y, b, given, out: flat arrays of one length (given may be
    empty unless used); radiance, W m^-2 sr^-1."""
    floor = n * read * read + (n * step * step / 12.0 if n > 1 else 0.0)
    floor_sd = math.sqrt(floor)
    inv = RECIPROCALS
    for i in range(y.size):
        L = float(y[i]) + b[i]
        v = _radiance(L, k, dark, n, floor, floor_sd, full, step, exact_below, inv, rng)
        if subtract == SUBTRACT_CAPTURE:
            v -= _radiance(b[i], k, dark, n, floor, floor_sd, full, step, exact_below, inv, rng)
        elif subtract == SUBTRACT_GIVEN:
            v -= given[i]
        elif subtract == SUBTRACT_EXPECTED:
            v -= b[i]
        out[i] = v


def fast_capture(model, y, b, rng, subtract=SUBTRACT_NONE, given=None, dtype=np.float64):
    """``model``'s capture of radiance y + b (y any shape, b broadcast to it) by the kernel,
    minus what ``subtract`` says; ``dtype`` of the result (computed in float64)."""
    y = np.ascontiguousarray(y)
    b = np.ascontiguousarray(np.broadcast_to(np.asarray(b, dtype=np.float64), y.shape))
    given = np.empty(0) if given is None else np.ascontiguousarray(given, dtype=np.float64).ravel()
    out = np.empty(y.shape, dtype=dtype)
    capture_into(
        y.ravel(),
        b.ravel(),
        given,
        subtract,
        float(model.k),
        float(model.dark_current),
        int(model.pixels),
        float(model.read_noise),
        float(model.full_well),
        float(model.step),
        float(model.exact_below),
        rng,
        out.ravel(),
    )
    return out
