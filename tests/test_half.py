"""nlos_render/corpus/half.py against numpy's float16 cast: every rounding boundary of the half grid
(each float32 mantissa pattern at, next to and between the half midpoints, over all exponents
and both signs), random bit patterns, overflow, the stream's use of it (the round trip), the
corpus writer's (encode) and the readers' (decode), each by the CPU's conversion where it has
one and by the integer rounding (``software``), which a CPU without one compiles alone."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from nlos_render.corpus.half import HARDWARE, decode_half_into, encode_half_into, round_trip_into
from nlos_render.corpus.manifest import CorpusError
from nlos_render.corpus.sampler import encode


def reference(v: np.ndarray, factor: np.float32) -> np.ndarray:
    with np.errstate(over="ignore"):
        return v.astype(np.float16).astype(np.float32) * factor


def boundary_values() -> np.ndarray:
    """Every rounding boundary of the half grid, and random bit patterns (no NaN)."""
    high = np.arange(2**20, dtype=np.uint64) << 12  # sign, exponent, top 11 mantissa bits
    # low 12 bits around the half ulp's midpoint (0x1000) and its ends; the 13th bit (0x1000
    # of the next bit up) decides ties to even
    low = np.array([0, 1, 0xFFE, 0xFFF, 0x1000, 0x1001, 0x1FFF], dtype=np.uint64)
    bits = (high[:, None] | low).ravel().astype(np.uint32)
    rng = np.random.default_rng(0)
    bits = np.concatenate([bits, rng.integers(0, 2**32, 2**21, dtype=np.uint64).astype(np.uint32)])
    v = bits.view(np.float32)
    return v[~np.isnan(v)]


@pytest.mark.parametrize("software", [False, True])
def test_every_rounding_boundary_matches_numpy(software):
    v = boundary_values()
    out = np.empty_like(v)
    factor = np.float32(0.37)
    over = round_trip_into(v, factor, out, software=software)
    assert over  # the set holds values past 65504
    assert np.array_equal(out, reference(v, factor))


def test_overflow_flag_and_contiguity():
    out = np.empty(3, dtype=np.float32)
    assert not round_trip_into(np.array([0.0, -65504.0, 1e-9], np.float32), np.float32(1), out)
    assert round_trip_into(np.array([0.0, 65520.0, 1.0], np.float32), np.float32(1), out)
    with pytest.raises(ValueError, match="contiguous"):
        round_trip_into(np.zeros(3, np.float32), np.float32(1), np.empty(6, np.float32)[::2])


@pytest.mark.parametrize("software", [False, True])
@pytest.mark.parametrize("scale", [1.0, 2.0**-20, 0.37])
def test_encode_is_numpys_cast_of_the_float32_product(scale, software):
    """encode_half_into (what corpora store) against numpy: float16(float32(v) x float32(s))
    on every rounding boundary, the product's rounding and overflow included."""
    v = boundary_values()
    with np.errstate(over="ignore", invalid="ignore"):
        want = (v * np.float32(scale)).astype(np.float16)
    out = np.empty(v.shape, np.float16)
    over = encode_half_into(v, np.float32(scale), out, software=software)
    assert np.array_equal(out.view(np.uint16), want.view(np.uint16))
    assert over == (not np.all(np.isfinite(want)))


def test_encode_into_a_slot_and_its_errors():
    stack = np.array([[1.5, -3.0], [1e-6, 2.0]], np.float64)
    slot = np.zeros((2, 2, 2), np.float16)
    encode(stack, "float16", 4.0, out=slot[1])  # into a view, as a shard's chunk
    assert np.array_equal(slot[1], (stack.astype(np.float32) * 4).astype(np.float16))
    assert np.all(slot[0] == 0)
    assert np.array_equal(encode(stack, "float32", 0.5), stack.astype(np.float32) * 0.5)
    with pytest.raises(CorpusError, match="overflows float16 at scale 4"):
        encode(np.array([2e4], np.float32), "float16", 4.0)
    with pytest.raises(CorpusError, match="overflows float32"):
        encode(np.array([np.inf]), "float32", 1.0)
    with pytest.raises(ValueError, match="contiguous"):
        encode_half_into(np.zeros(4, np.float32), np.float32(1), np.zeros(8, np.float16)[::2])


def test_decode_every_half_matches_numpy():
    """float32(h) x factor for all 2^16 halves (NaNs stay NaN), into an image of a stack."""
    halves = np.arange(2**16, dtype=np.uint16).view(np.float16).reshape(4, 128, 128)
    factor = np.float32(0.37)
    with np.errstate(invalid="ignore", over="ignore"):
        want = halves.astype(np.float32) * factor
    out = np.full((2, 4, 128, 128), 7.0, np.float32)
    for l in range(4):
        decode_half_into(halves[l], factor, out[1, l])
    assert np.array_equal(out[1], want, equal_nan=True)
    assert np.all(out[0] == 7.0)
    with pytest.raises(ValueError, match="contiguous"):
        decode_half_into(halves[0], factor, out[1, :, 0])


def test_without_the_cpus_conversion_the_same_halves(tmp_path):
    """A target without F16C (numba told the CPU is "generic", as a portable cache would be)
    compiles the integer rounding alone, and it still links and rounds as numpy does."""
    code = (
        "import numpy as np; from nlos_render.corpus import half; assert not half.HARDWARE;"
        "v = np.random.default_rng(1).normal(0, 3e4, 20000).astype(np.float32);"
        "out = np.empty(v.shape, np.float16); over = half.encode_half_into(v, np.float32(2), out);"
        "want = (v * np.float32(2)).astype(np.float16); assert over;"
        "assert np.array_equal(out.view(np.uint16), want.view(np.uint16));"
        "r = np.empty_like(v); half.decode_half_into(out, np.float32(0.5), r);"
        "assert np.array_equal(r, want.astype(np.float32) * np.float32(0.5)); print('ok')"
    )
    env = {**os.environ, "NUMBA_CPU_NAME": "generic", "NUMBA_CACHE_DIR": str(tmp_path)}
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr[-2000:]


@pytest.mark.skipif(not HARDWARE, reason="this CPU has no half conversion")
def test_the_cpus_conversion_is_used_where_present():
    """Where the CPU converts halves, a loop of to_half compiles to its conversion
    instructions (a fresh, uncached compile's assembly), not to the integer rounding."""
    import re

    from numba import njit

    from nlos_render.corpus.half import to_half

    @njit
    def cast(x, out):
        for i in range(x.size):
            out[i] = to_half(x[i])

    out = np.empty(3, np.uint16)
    cast(np.array([1.0, -2.5, 1e-6], np.float32), out)
    assert np.array_equal(out, np.array([1.0, -2.5, 1e-6], np.float16).view(np.uint16))
    assert re.search(r"cvtps2ph|cvtss2sh|fcvt", "".join(cast.inspect_asm().values()))
