"""float16 storage, compiled (numba has no float16): the corpus writer's cast,
``float16(float32(v) * scale)`` (:func:`encode_half_into`, ~2x numpy's own cast here), and the
round trip a stream item computes from a stored value, ``float32(float16(v)) * factor``
(:func:`round_trip_into`), each in one pass.

The float32 -> float16 step rounds to nearest, ties to even, as numpy's cast does (subnormal
halves included; overflow to +-inf); the float16 -> float32 step is exact. tests/test_half.py
compares both with numpy on every rounding boundary of the half grid.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_SIGN, _ABS_INF, _HALF_OVER = 0x80000000, 0x7F800000, 0x47800000  # |v| >= 65536: inf
_HALF_NORMAL = 0x38800000  # 2^-14, the smallest normal half


@njit(cache=True, nogil=True, inline="always")
def half_bits(u):
    """uint16 bits (as int) of the float16 nearest (ties to even) the float32 of bits ``u``."""
    sign = (u & _SIGN) >> 16
    a = u & ~_SIGN
    if a >= _HALF_OVER:
        h = 0x7E00 if a > _ABS_INF else 0x7C00  # NaN, or +-inf (also from [65520, 65536))
    elif a < _HALF_NORMAL:  # a subnormal half: the count of 2^-24, rounded half to even
        e = a >> 23  # 0: zero or a float32 subnormal, far below 2^-25
        m = 1.0 + (a & 0x7FFFFF) / 8388608.0  # |v| = m 2^(e - 127), exactly
        h = int(np.rint(m * 2.0 ** (e - 127 + 24))) if e else 0
    else:  # drop 13 mantissa bits, rounding half to even; a carry may raise the exponent
        h = (a - (112 << 23) + 0xFFF + ((a >> 13) & 1)) >> 13
    return h | sign


# every float16's value (exact in float32; inf for the infinities and NaNs), by its bits
_e, _m = (np.arange(2**16) >> 10) & 0x1F, np.arange(2**16) & 0x3FF
HALF_VALUES = np.where(_e == 0, _m * 2.0**-24, (1024 + _m) * 2.0 ** (np.maximum(_e, 1) - 25))
HALF_VALUES = np.where(_e == 31, np.inf, HALF_VALUES)
HALF_VALUES = np.where(np.arange(2**16) & 0x8000, -HALF_VALUES, HALF_VALUES).astype(np.float32)
del _e, _m


@njit(cache=True, nogil=True)
def _round_trip(bits, values, factor, out) -> bool:
    over = False
    for i in range(bits.size):
        v = values[half_bits(int(bits[i]))]
        over |= np.isinf(v)
        out[i] = v * factor
    return over


def round_trip_into(scaled: np.ndarray, factor: np.float32, out: np.ndarray) -> bool:
    """out = float32(float16(scaled)) * factor, all float32, flat, contiguous, of one size;
    True if some value overflows float16."""
    if not out.flags.c_contiguous:
        raise ValueError("out must be C-contiguous")
    return _round_trip(scaled.view(np.uint32).reshape(-1), HALF_VALUES, factor, out.reshape(-1))


BLOCK = 4096  # values scaled at a time (in L1) before their rounding to float16


@njit(cache=True, nogil=True)
def _encode_half(values, scale, scaled, scaled_bits, out) -> bool:
    top = 0
    for o in range(0, values.size, BLOCK):
        n = min(BLOCK, values.size - o)
        for j in range(n):
            scaled[j] = values[o + j] * scale
        for j in range(n):
            h = half_bits(np.int64(scaled_bits[j]))
            top = max(top, h & 0x7FFF)
            out[o + j] = np.uint16(h)
    return top >= 0x7C00  # an inf or NaN


def encode_half_into(values: np.ndarray, scale: np.float32, out: np.ndarray) -> bool:
    """out = float16(values x scale), the product in float32 as numpy's, rounded as numpy's
    cast; values float32 and out float16 (or its uint16 bits), C-contiguous, of one size.
    True if some value is not finite in float16 (overflow, inf or NaN)."""
    if not (values.flags.c_contiguous and out.flags.c_contiguous):
        raise ValueError("values and out must be C-contiguous")
    scaled = np.empty(min(BLOCK, values.size), dtype=np.float32)
    return _encode_half(
        values.reshape(-1),
        np.float32(scale),
        scaled,
        scaled.view(np.uint32),
        out.view(np.uint16).reshape(-1),
    )
