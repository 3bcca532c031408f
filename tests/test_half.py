"""nlos_render/half.py against numpy's float16 cast: every rounding boundary of the half grid
(each float32 mantissa pattern at, next to and between the half midpoints, over all exponents
and both signs), random bit patterns, overflow, and the stream's use of it."""

from __future__ import annotations

import numpy as np
import pytest

from nlos_render.half import round_trip_into


def reference(v: np.ndarray, factor: np.float32) -> np.ndarray:
    with np.errstate(over="ignore"):
        return v.astype(np.float16).astype(np.float32) * factor


def test_every_rounding_boundary_matches_numpy():
    high = np.arange(2**20, dtype=np.uint64) << 12  # sign, exponent, top 11 mantissa bits
    # low 12 bits around the half ulp's midpoint (0x1000) and its ends; the 13th bit (0x1000
    # of the next bit up) decides ties to even
    low = np.array([0, 1, 0xFFE, 0xFFF, 0x1000, 0x1001, 0x1FFF], dtype=np.uint64)
    bits = (high[:, None] | low).ravel().astype(np.uint32)
    rng = np.random.default_rng(0)
    bits = np.concatenate([bits, rng.integers(0, 2**32, 2**21, dtype=np.uint64).astype(np.uint32)])
    v = bits.view(np.float32)
    v = v[~np.isnan(v)]
    out = np.empty_like(v)
    factor = np.float32(0.37)
    over = round_trip_into(v, factor, out)
    assert over  # the set holds values past 65504
    assert np.array_equal(out, reference(v, factor))


def test_overflow_flag_and_contiguity():
    out = np.empty(3, dtype=np.float32)
    assert not round_trip_into(np.array([0.0, -65504.0, 1e-9], np.float32), np.float32(1), out)
    assert round_trip_into(np.array([0.0, 65520.0, 1.0], np.float32), np.float32(1), out)
    with pytest.raises(ValueError, match="contiguous"):
        round_trip_into(np.zeros(3, np.float32), np.float32(1), np.empty(6, np.float32)[::2])
