"""noise.sampler=vector (camera/vector_capture.py): its generator (64 xoshiro256++ lanes,
checked word for word against a plain-Python xoshiro256++), its normals (the polynomial
quantile against scipy's erfinv over the words, and KS, moment, tail-rate and correlation
tests of the kernel's draws), that no byte depends on the tiling, the vector width or the
CPU's FMA unit (a generic x86-64 target in a subprocess), and the extremes. Its law against
the exact sampler and the Poisson-Gaussian CDF: tests/test_fast_sampler.py (both kernels)."""

from __future__ import annotations

import hashlib
import importlib.util
import math
import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from numba import njit
from scipy import special, stats

from nlos_render.camera import vector_capture as vc
from nlos_render.camera.fast_capture import SUBTRACT_CAPTURE, SUBTRACT_GIVEN, SUBTRACT_NONE
from nlos_render.camera.noise import NoiseModel

ROOT = Path(__file__).resolve().parents[1]
MASK = (1 << 64) - 1


@njit(cache=True)
def normals_of(words, tail):
    """The kernel's normals of ``words`` (uint32): ``tail`` False the vectorised pass's."""
    z = np.empty(words.size, dtype=np.float32)
    for i in range(words.size):
        z[i], _ = vc.normal_of(words[i], tail)
    return z


def reference_z(words: np.ndarray) -> np.ndarray:
    """sqrt(2) erfcinv(q) with the word's sign, q = (m + 1/2) 2^-31, in float64."""
    q = ((words & 0x7FFFFFFF).astype(np.float64) + 0.5) * 2.0**-31
    return np.sqrt(2.0) * special.erfcinv(q) * np.where(words >> 31, -1.0, 1.0)


def test_normal_quantile_matches_scipy():
    """|dz| <= 1.3e-6 over 4 million random words, the 10^4 words at either end of the
    magnitude (the tails to 6.34 and the centre) and those around the switch at w = 5; the
    vectorised pass (central polynomial only) agrees wherever w < 5."""
    rng = np.random.default_rng(0)
    ends = np.concatenate([np.arange(10_000), 2**31 - 1 - np.arange(10_000)])
    # words whose q puts w = -ln(q (2 - q)) within 1e-4 of 5
    q5 = 1.0 - math.sqrt(1.0 - math.exp(-5.0))
    m5 = int(q5 * 2**31)
    split = np.arange(m5 - 20_000, m5 + 20_000)
    mags = np.concatenate([rng.integers(0, 2**31, 4_000_000), ends, split]).astype(np.uint64)
    words = (mags | (rng.integers(0, 2, mags.size).astype(np.uint64) << np.uint64(31))).astype(
        np.uint32
    )
    z, want = normals_of(words, True), reference_z(words)
    assert np.abs(z - want).max() < 1.3e-6
    assert abs(np.abs(z).max() - 6.3379576) < 1e-5  # P(|Z| > 6.338) = 2^-32: the last word
    q = ((words & 0x7FFFFFFF).astype(np.float64) + 0.5) * 2.0**-31
    central = -np.log(q * (2.0 - q)) < 4.999
    assert np.array_equal(normals_of(words, False)[central], z[central])
    assert 0.002 < np.mean(~central[:4_000_000]) < 0.005  # the tail pass's share: ~0.34%


def test_fit_script_gives_the_module_polynomials():
    """scripts/fit_normal_quantile.py reproduces the module's literals (to LAPACK's last
    digits), so they are what the script says they are."""
    spec = importlib.util.spec_from_file_location("fit", ROOT / "scripts/fit_normal_quantile.py")
    fit = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(fit)
    got = fit.polynomials()
    for name, literal in (("CENTRAL", vc._CENTRAL), ("TAIL", vc._TAIL), ("LOG", vc._LOG)):
        np.testing.assert_allclose(got[name], literal, rtol=1e-7, atol=1e-12)


def xoshiro(state: list[int]):
    """xoshiro256++ (Blackman and Vigna) in Python integers: (word, next state)."""
    s0, s1, s2, s3 = state

    def rotl(x, k):
        return ((x << k) | (x >> (64 - k))) & MASK

    word = (rotl((s0 + s3) & MASK, 23) + s0) & MASK
    t = (s1 << 17) & MASK
    s2 ^= s0
    s3 ^= s1
    s1 ^= s2
    s0 ^= s3
    s2 ^= t
    return word, [s0, s1, s2, rotl(s3, 45)]


def test_lanes_are_xoshiro256pp():
    """words_into: value j of chunk c is lane j's c-th word's low half, value LANES + j its
    high half; a short last chunk steps every lane and keeps its first values."""
    seed = vc.generator_states(np.random.default_rng(4), 1, vc.STATE)[0]
    state = vc.seeded(seed[None])[0]
    out = np.empty(3 * vc.CHUNK - 50, dtype=np.uint32)  # two chunks and most of a third
    vc.words_into(state, out)
    L = vc.LANES
    lanes = [[int(seed[j + i * L]) for i in range(4)] for j in range(L)]
    want = np.empty(3 * vc.CHUNK, dtype=np.uint64)
    for c in range(3):
        for j in range(L):
            word, lanes[j] = xoshiro(lanes[j])
            want[c * vc.CHUNK + j], want[c * vc.CHUNK + L + j] = word & 0xFFFFFFFF, word >> 32
    assert np.array_equal(out, want[: out.size].astype(np.uint32))
    assert [int(state[j + i * L]) for j in range(L) for i in range(4)] == [
        w for lane in lanes for w in lane
    ]
    assert np.array_equal(state[vc.SPARE :], seed[vc.SPARE :])  # spares untouched
    zero = np.zeros((1, vc.STATE), dtype=np.uint64)
    fixed = vc.seeded(zero)[0]  # the all-zero lane, which xoshiro cannot leave, is moved
    assert np.all(fixed[:L] == 1) and np.all(fixed[L : 4 * L] == 0)
    assert fixed[vc.SPARE] == fixed[vc.SPARE + 4] == 1


def test_vector_normals_are_standard():
    """4 million normals from the lanes, as the kernel draws them: a KS test against N(0, 1),
    skewness and kurtosis, z-tests of the rates past the tail pass's switch (|z| ~ 2.93), past
    4.5 and 5.5, and no correlation between a word's two halves or neighbouring values."""
    state = vc.seeded(vc.generator_states(np.random.default_rng(9), 1, vc.STATE))[0]
    words = np.empty(4 * 2**20, dtype=np.uint32)
    vc.words_into(state, words)
    z = normals_of(words, True).astype(np.float64)
    assert stats.kstest(z, "norm").pvalue > 1e-4
    assert abs(stats.skew(z)) < 5 * math.sqrt(6 / z.size)
    assert abs(stats.kurtosis(z)) < 5 * math.sqrt(24 / z.size)
    for lo in (2.93, 4.5, 5.5):
        p = 2 * stats.norm.sf(lo)
        seen = np.count_nonzero(np.abs(z) >= lo)
        assert abs(seen - p * z.size) < 5 * math.sqrt(p * z.size) + 1, (lo, seen)
    chunks = z.reshape(-1, vc.CHUNK)
    low, high = chunks[:, : vc.LANES].ravel(), chunks[:, vc.LANES :].ravel()
    bound = 5 / math.sqrt(low.size)
    assert abs(np.corrcoef(low, high)[0, 1]) < bound
    assert abs(np.corrcoef(z[:-1], z[1:])[0, 1]) < 5 / math.sqrt(z.size)


@njit(cache=True)
def _capture_in_tiles(y, b, two, cam, seeds, tile, out):
    """One image's captures by capture_tile in tiles of ``tile`` values (a chunk multiple)."""
    states = vc.seeded(seeds)
    words, values, flags = vc.scratch()
    for p0 in range(0, y.size, tile):
        p1 = min(p0 + tile, y.size)
        minus = values[1, : p1 - p0]
        vc.capture_tile(
            y[p0:p1], b[p0:p1], minus, two, cam, states[0], words, values, flags, out[p0:p1]
        )


@pytest.mark.parametrize("two", [False, True], ids=["nothing subtracted", "captured twice"])
def test_no_byte_depends_on_the_tiling(two):
    """An image captured in tiles of 128, 384 or TILE values gives the same bytes: the exact
    draws (a third of the values here, with their spare generators' normals) and the tails
    are redone in value order whatever the tile."""
    rng = np.random.default_rng(2)
    P = 2500  # not a multiple of any tile
    y = rng.uniform(0.0, 6.0, P).astype(np.float32)
    b = rng.uniform(0.0, 1.0, P).astype(np.float32)
    model = NoiseModel(k=1.0, dark_current=0.0, exact_below=3.0)
    cam = vc.camera(model)
    seeds = vc.generator_states(np.random.default_rng(3), 1, vc.STATE)
    assert 0.2 < np.mean(y + b < 3.0) < 0.6
    outs = []
    for tile in (128, 384, vc.TILE):
        out = np.empty(P, dtype=np.float32)
        _capture_in_tiles(y, b, two, cam, seeds, tile, out)
        outs.append(out)
    assert all(np.array_equal(o, outs[0]) for o in outs[1:])
    mode = SUBTRACT_CAPTURE if two else SUBTRACT_NONE
    whole = vc.vector_capture(model, y[None], b[None], np.random.default_rng(3), mode, None)
    assert np.array_equal(whole[0].astype(np.float32), outs[0])


GENERIC_SCRIPT = """
import hashlib, numpy as np, re
from nlos_render.camera import vector_capture as vc
from nlos_render.camera.fast_capture import SUBTRACT_CAPTURE, SUBTRACT_GIVEN, SUBTRACT_NONE
from nlos_render.camera.noise import NoiseModel
h = hashlib.sha256()
rng = np.random.default_rng(0)
y = rng.uniform(0.0, 8.0, (3, 40, 40)) * rng.uniform(0.0, 1.0, (3, 1, 1)) ** 2
b = rng.uniform(0.0, 1.0, (3, 40, 40))
for pixels, exact_below, bits in ((1, 3.0, 12), (4, 1.0, 12), (1, 1.0, 0)):
    model = NoiseModel(k=2.0, pixels=pixels, exact_below=exact_below, bits=bits)
    for mode, given in ((SUBTRACT_NONE, None), (SUBTRACT_CAPTURE, None), (SUBTRACT_GIVEN, b)):
        out = vc.vector_capture(model, y, b, np.random.default_rng(1), mode, given, np.float32)
        h.update(out.tobytes())
asm = "".join(vc._capture_blocks.inspect_asm(s) for s in vc._capture_blocks.signatures)
print(h.hexdigest(), len(re.findall(r"vfmadd", asm)), len(re.findall(r"fmaf", asm)))
"""


def test_vector_bytes_are_the_same_on_a_generic_cpu(tmp_path):
    """The same captures (every subtraction, the exact branch, binning, no rounding) from a
    fresh compile for a generic x86-64 target (SSE2 vectors, no FMA unit: llvm.fma becomes
    libm's fmaf) as from the host's (its widest vectors and, where it has one, its FMA unit:
    llvm.fma lowers to it): the bytes depend on IEEE float32 alone. The host's bytes come
    from this process (its compiled kernels, possibly cached); only the generic build needs a
    fresh process."""
    import contextlib
    import io

    out = io.StringIO()
    with contextlib.redirect_stdout(out), warnings.catch_warnings():
        warnings.simplefilter("ignore")  # cached code cannot be inspected: no asm counts here
        exec(GENERIC_SCRIPT, {})
    host = out.getvalue().split()
    env = dict(os.environ, NUMBA_CPU_NAME="generic", NUMBA_CACHE_DIR=str(tmp_path / "generic"))
    generic = subprocess.run(
        [sys.executable, "-c", GENERIC_SCRIPT], env=env, capture_output=True, text=True, check=True
    ).stdout.split()
    assert host[0] == generic[0]
    assert generic[1] == "0" and int(generic[2]) > 0  # the generic build had no FMA to use


def test_vector_extremes():
    """From no light to far past the full well: every value finite, the exact branch at
    lam = 0 gives the read noise only, saturated values sit at the full well's radiance, and
    a background given equal to the capture's mean leaves a zero-mean difference."""
    model = NoiseModel(k=1.0, dark_current=0.0, exact_below=3.0)
    lam = np.array([0.0, 1e-6, 0.5, 2.999, 3.0, 1e3, model.full_well, 1e6, 1e12])
    y = np.broadcast_to(lam, (20_000, lam.size)).copy()
    out = vc.vector_capture(model, y, 0.0, np.random.default_rng(0), SUBTRACT_NONE)
    assert np.all(np.isfinite(out))
    full = np.float32(np.rint(np.float32(model.full_well) / np.float32(model.step)))
    assert np.all(out[:, -2:] == np.float32(full * np.float32(model.step)))
    dark = out[:, 0]  # Poisson(0) = 0 plus the 2 e- read noise, rounded to the 2.56 e- step
    assert abs(dark.mean()) < 5 * 2.0 / math.sqrt(dark.size) + 0.05
    given = np.full_like(y, 1e3)
    diff = vc.vector_capture(model, y, 0.0, np.random.default_rng(1), SUBTRACT_GIVEN, given)
    assert abs(diff[:, 5].mean()) < 5 * math.sqrt(1e3 / diff.shape[0])


def test_vector_seeds_give_their_own_bytes():
    """The same seed gives the same bytes, another seed others, and vector's bytes are not
    fast's (the two kernels share a law, not a stream)."""
    rng = np.random.default_rng(0)
    y, b = rng.uniform(0, 50, (4, 16, 16)), rng.uniform(0, 2, (4, 16, 16))
    vector, fast = NoiseModel(k=1.0, sampler="vector"), NoiseModel(k=1.0, sampler="fast")
    one = vector.apply(y, b, np.random.default_rng(5))
    digest = hashlib.sha256(one.tobytes()).hexdigest()
    assert hashlib.sha256(vector.apply(y, b, np.random.default_rng(5)).tobytes()).hexdigest() == (
        digest
    )
    assert not np.array_equal(one, vector.apply(y, b, np.random.default_rng(6)))
    assert not np.array_equal(one, fast.apply(y, b, np.random.default_rng(5)))
