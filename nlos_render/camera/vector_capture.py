"""``noise.sampler=vector``: the law of ``fast`` (nlos_render/camera/fast_capture.py: exact below
``exact_below`` e-, the second-order Cornish-Fisher quantile above) drawn by a kernel LLVM
vectorises, in float32 with fused multiply-adds. Its bytes are its own, not fast's.

The generator of an image (the last two axes): ``LANES`` = 64 xoshiro256++ lanes and two
spare xoshiro256++ generators, seeded by ``STATE`` = 4 LANES + 8 words of the sample's numpy
Generator. The image's values come in chunks of ``CHUNK`` = 2 LANES: every lane steps once,
value j of a chunk takes lane j's low 32 bits and value LANES + j its high 32 bits; with a
background captured per sample (SUBTRACT_CAPTURE) a second step gives the background's
values. A short last chunk uses the first values of a whole one.

The normal of a 32-bit word u: its top bit is the sign and its low 31 bits m give the
two-sided tail probability q = (m + 1/2) 2^-31 of |z|, so |z| = sqrt(2) erfinv(1 - q) <= 6.34.
With x = 1 - q and w = -ln(q (1 + x)): |z| = sqrt(2) x g(w), g a polynomial in w - 2.5 for
w < 5 (all but 0.34% of draws) and in sqrt(w) - 3 above (scripts/fit_normal_quantile.py
fits them); ln from the float's exponent and a polynomial on [sqrt(1/2), sqrt(2)). Against
scipy's erfinv |dz| <= 1.1e-6 over the words (tests/test_vector_sampler.py): the CDF moves
by < 5e-7, against the Cornish-Fisher formula's own 3.2e-4.

Per value, in float32: lam = k n (y + b) + n dark; the Cornish-Fisher quantile as a cubic in
z, lam + s (A0 + A1 z + A2 z^2 + A3 z^3) (fast's expression expanded, s^2 = lam + f); then
saturation at n full wells, rounding to the 12-bit step (unbinned) and the radiance,
DN step / (n k) - dark / k, minus what is subtracted (b and the given background capture in
float32). Values with lam < exact_below (drawn exactly, in float64: Poisson(lam) by inversion
at the word's uniform (u + 1/2) 2^-32, plus sqrt(f) times a ziggurat normal of a spare
generator) and tail normals (w >= 5) are redone by a scalar pass over the values in order
(the measured capture's spare apart from the background's), so no byte depends on the tiling.

IEEE float32, fused multiply-adds by llvm.fma (one rounding: the same result where the CPU
has no FMA unit, through libm's fmaf), no fast-math and elementwise operations only: the
same bytes for any vector width and CPU (tested against a generic x86-64 target).
"""

from __future__ import annotations

import math

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from nlos_render.camera.fast_capture import (
    RECIPROCALS,
    SUBTRACT_CAPTURE,
    SUBTRACT_EXPECTED,
    SUBTRACT_GIVEN,
    _next,
    _normal,
    generator_states,
    poisson_inverse,
)
from nlos_render.corpus.half import bits_of
from nlos_render.transport.basis_factors import TILE

LANES = 64  # xoshiro256++ lanes per image
CHUNK = 2 * LANES  # values per step of the lanes
SPARE = 4 * LANES  # offset of the spare generators in a state: the measured's, the background's
STATE = SPARE + 8  # uint64 words of an image's state
assert TILE % CHUNK == 0  # tiles start on a chunk

_JIT = dict(cache=True, nogil=True, error_model="numpy")
# inline="always" (numba's IR inlining) on the scalar helpers only: on the tile loops it
# doubled the cold compile (17 against 11 s) for the same speed and bytes; LLVM inlines them.
F = np.float32

# scripts/fit_normal_quantile.py: g(w) = erfinv(x) / x, lowest coefficient first
_CENTRAL = (1.5014093598347606, 0.24664075833220866, -0.004177389771098999,
            -0.0012537487735038595, 0.0002183469262305299, -4.3835690871317145e-06,
            -3.463359611470701e-06, 3.425181904323559e-07, 2.328615956145049e-08)  # fmt: skip
_TAIL = (2.8329770633713345, 1.0016765078810907, 0.009434349191990564, -0.007655714799272255,
         0.0057654493111365624, -0.003557536057663544, 0.001290359762059093,
         -3.311018105655956e-05, -0.00015112718748145728, 3.748804844188488e-05)  # fmt: skip
_LOG = (0.9999999742608913, -0.49999987026339326, 0.3333418350390514, -0.2500215415175845,
        0.1995697187079234, -0.16560675293763075, 0.1494913486728803, -0.1437750502104582,
        0.08744053144924602)  # fmt: skip
CENTRAL, TAIL, LOG = (tuple(F(c) for c in p) for p in (_CENTRAL, _TAIL, _LOG))
W_SPLIT = F(5.0)  # w of the switch from CENTRAL to TAIL
SQRT2, SQRT_HALF, LN2 = F(math.sqrt(2.0)), F(math.sqrt(0.5)), F(math.log(2.0))
TO_UNIT31 = F(2.0**-31)


@intrinsic
def fma(typingctx, a, b, c):
    """a b + c in float32, rounded once (llvm.fma)."""
    if not (a == b == c == types.float32):
        return None
    return types.float32(a, b, c), lambda ctx, builder, sig, args: builder.fma(*args)


@intrinsic
def float_of_bits(typingctx, u):
    """The float32 of uint32 bits."""
    if u != types.uint32:
        return None
    return types.float32(u), lambda ctx, b, sig, args: b.bitcast(args[0], ir.FloatType())


@njit(**_JIT, inline="always")
def _horner(p, c, t):
    """p t^8 + c[7] t^7 + ... + c[0] by Horner's rule with fused multiply-adds."""
    p = fma(p, t, c[7])
    p = fma(p, t, c[6])
    p = fma(p, t, c[5])
    p = fma(p, t, c[4])
    p = fma(p, t, c[3])
    p = fma(p, t, c[2])
    p = fma(p, t, c[1])
    return fma(p, t, c[0])


@njit(**_JIT, inline="always")
def _poly9(c, t):
    """c[0] + c[1] t + ... + c[8] t^8."""
    return _horner(c[8], c, t)


@njit(**_JIT, inline="always")
def _poly10(c, t):
    """c[0] + c[1] t + ... + c[9] t^9."""
    return _horner(fma(c[9], t, c[8]), c, t)


@njit(**_JIT, inline="always")
def _neg_log(y):
    """-ln y of a normal float32 y > 0: the exponent times ln 2 plus t LOG(t), t = m - 1 for
    the mantissa m brought into [sqrt(1/2), sqrt(2))."""
    bits = bits_of(y)
    e = np.int32(np.int32(bits >> np.uint32(23)) - np.int32(127))
    m = float_of_bits(np.uint32((bits & np.uint32(0x7FFFFF)) | np.uint32(0x3F800000)))
    high = m > SQRT2
    m = m * F(0.5) if high else m
    e = np.int32(e + np.int32(1)) if high else e
    t = m - F(1.0)
    return -fma(t, _poly9(LOG, t), F(e) * LN2)


@njit(**_JIT, inline="always")
def normal_of(u, tail):
    """(z, w) of the word u (uint32): the standard normal and its w = -ln(q (2 - q)).
    ``tail`` False: the central polynomial at any w (exact only where w < W_SPLIT; the
    vectorised pass), True: the tail's where w >= W_SPLIT."""
    m = np.int32(u & np.uint32(0x7FFFFFFF))
    q = (F(m) + F(0.5)) * TO_UNIT31
    x = (F(np.int32(np.int32(0x7FFFFFFF) - m)) + F(0.5)) * TO_UNIT31
    w = _neg_log(q * (F(1.0) + x))
    g = _poly9(CENTRAL, w - F(2.5))
    if tail and w >= W_SPLIT:
        g = _poly10(TAIL, np.sqrt(w) - F(3.0))
    z = SQRT2 * x * g
    return (-z if u >> np.uint32(31) else z), w


@njit(**_JIT, inline="always")
def _electrons(lam, z, floor):
    """The Cornish-Fisher quantile at z of the sum's law (mean lam e-, floor f): float32."""
    var = lam + floor
    s = np.sqrt(var)
    r = F(1.0) / s
    g = lam * r * r * r  # skewness lam / s^3
    c = g * r  # excess kurtosis lam / s^4
    g2 = g * g
    a0, a2 = g * F(-1.0 / 6.0), g * F(1.0 / 6.0)
    a1 = fma(g2, F(5.0 / 36.0), fma(c, F(-1.0 / 8.0), F(1.0)))
    a3 = fma(g2, F(-1.0 / 18.0), c * F(1.0 / 24.0))
    return fma(s, fma(fma(fma(a3, z, a2), z, a1), z, a0), lam)


@njit(**_JIT, inline="always")
def _radiance(e, cam):
    """Electrons e (float32) -> the capture in radiance units: saturated, rounded to the step
    when ``cam`` says so, DN step / (n k) - dark / k."""
    _, _, _, nfull, inv_step, per_dn, dark_k, rounds, _, _ = cam
    e = min(e, nfull)
    if rounds:
        e = np.rint(e * inv_step)
    return fma(e, per_dn, -dark_k)


@njit(**_JIT)
def _captures(y, b, U, minus, cam, v, flags):
    """The vectorised pass: v[i] = capture of y[i] + b[i] at the word U[i] minus minus[i],
    by the Cornish-Fisher branch and the central normal; flags[i]: to redo (exact or tail)."""
    kn, ndark, floor, exact_below = cam[0], cam[1], cam[2], cam[8]
    for i in range(v.size):
        z, w = normal_of(U[i], False)
        lam = fma(kn, y[i] + b[i], ndark)
        v[i] = _radiance(_electrons(lam, z, floor), cam) - minus[i]
        flags[i] = (w >= W_SPLIT) | (lam < exact_below)


@njit(**_JIT)
def _redo(y, b, U, minus, cam, v, flags, state, spare):
    """The scalar pass over the flagged values in order: the exact draw below exact_below
    (its floor's normal from the spare generator at state[spare:spare + 4]), else the tail.
    flags: TILE bools (the first v.size this tile's), read 8 a word: ~0.3% are set."""
    kn, ndark, floor, exact_below, floor_sd = cam[0], cam[1], cam[2], cam[8], cam[9]
    s0, s1, s2, s3 = state[spare], state[spare + 1], state[spare + 2], state[spare + 3]
    packed, m = flags.view(np.uint64), v.size
    for word in range((m + 7) // 8):
        if not packed[word]:
            continue
        for i in range(8 * word, min(8 * word + 8, m)):
            if not flags[i]:
                continue
            lam = fma(kn, y[i] + b[i], ndark)
            if lam < exact_below:
                u = (float(U[i]) + 0.5) * 2.0**-32
                e = float(poisson_inverse(float(lam), u, RECIPROCALS))
                if floor_sd > 0.0:
                    zf, s0, s1, s2, s3 = _normal(s0, s1, s2, s3)
                    e += floor_sd * zf
                v[i] = _radiance(F(e), cam) - minus[i]
            else:
                z, _ = normal_of(U[i], True)
                v[i] = _radiance(_electrons(lam, z, floor), cam) - minus[i]
    state[spare], state[spare + 1], state[spare + 2], state[spare + 3] = s0, s1, s2, s3


@njit(**_JIT, inline="always")
def _step_lanes(state, out):
    """Every lane of ``state`` steps once: out[j] = lane j's low 32 bits, out[LANES + j] its
    high 32 bits (out: CHUNK uint32)."""
    for j in range(LANES):
        a0, a1 = state[j], state[LANES + j]
        a2, a3 = state[2 * LANES + j], state[3 * LANES + j]
        word, a0, a1, a2, a3 = _next(a0, a1, a2, a3)
        state[j], state[LANES + j], state[2 * LANES + j], state[3 * LANES + j] = a0, a1, a2, a3
        out[j] = np.uint32(word & np.uint64(0xFFFFFFFF))
        out[LANES + j] = np.uint32(word >> np.uint64(32))


@njit(**_JIT)
def words_into(state, out):
    """out[:] = the next words of the lanes of ``state`` (STATE,) uint64, chunk by chunk (a
    short last chunk drawn whole, its first values used); ``state`` is advanced."""
    buf = np.empty(CHUNK, dtype=np.uint32)
    for c0 in range(0, out.size, CHUNK):
        _step_lanes(state, buf)
        n = min(CHUNK, out.size - c0)
        out[c0 : c0 + n] = buf[:n]


@njit(**_JIT)
def scratch():
    """The scratch of :func:`capture_tile`: words (2, TILE) uint32 (the measured capture's,
    the background's), values (2, TILE) float32 (row 0 the background's capture, row 1
    zeros, never written) and flags (TILE,) bool."""
    return (np.empty((2, TILE), dtype=np.uint32), np.zeros((2, TILE), dtype=np.float32),
            np.empty(TILE, dtype=np.bool_))  # fmt: skip


@njit(**_JIT)
def capture_tile(y, b, minus, two, cam, state, words, values, flags, v):
    """v[:m] = captures (float32 radiance) of y + b minus ``minus`` (or, ``two``, minus a
    capture of b) for a tile of m = y.size <= TILE values of one image that starts on a
    chunk: y, b, minus, v float32 (m,); drawn from the image's ``state`` (STATE,) uint64, which
    is advanced; words, values, flags: :func:`scratch`."""
    m = y.size
    U, Ub, zeros, vb, flag = words[0], words[1], values[1], values[0], flags[:m]  # flags: TILE
    for c0 in range(0, m, CHUNK):
        _step_lanes(state, U[c0 : c0 + CHUNK])
        if two:
            _step_lanes(state, Ub[c0 : c0 + CHUNK])
    if two:  # the background's capture first: it is subtracted
        vb = vb[:m]
        _captures(b, zeros, Ub, zeros, cam, vb, flag)
        _redo(b, zeros, Ub, zeros, cam, vb, flags, state, SPARE + 4)
        minus = vb
    _captures(y, b, U, minus, cam, v, flag)
    _redo(y, b, U, minus, cam, v, flags, state, SPARE)


@njit(**_JIT)
def tile_minus(subtract, b, given, values, o, m):
    """What :func:`capture_tile` subtracts from the m values at o of flat b and given:
    given's (SUBTRACT_GIVEN), b's (SUBTRACT_EXPECTED), else zeros (values' row 1; with
    SUBTRACT_CAPTURE the tile's background capture replaces it)."""
    if subtract == SUBTRACT_GIVEN:
        return given[o : o + m]
    if subtract == SUBTRACT_EXPECTED:
        return b[o : o + m]
    return values[1, :m]


@njit(**_JIT)
def seeded(seeds):
    """The states (count, STATE) of ``seeds``, a copy: a lane or spare left in the one state
    xoshiro cannot leave (all zero, p = 2^-256) set to 1 in its first word."""
    states = seeds.copy()
    for t in range(states.shape[0]):
        s = states[t]
        for j in range(LANES):
            if not (s[j] | s[LANES + j] | s[2 * LANES + j] | s[3 * LANES + j]):
                s[j] = np.uint64(1)
        for o in (SPARE, SPARE + 4):
            if not (s[o] | s[o + 1] | s[o + 2] | s[o + 3]):
                s[o] = np.uint64(1)
    return states


@njit(**_JIT)
def _capture_blocks(y, b, given, subtract, cam, seeds, out):
    """out = the captures of y + b minus what ``subtract`` says, flat float32 arrays of
    ``seeds.shape[0]`` images (blocks), block t drawn from seeds[t], tile by tile."""
    states = seeded(seeds)
    P = y.size // seeds.shape[0]
    words, values, flags = scratch()
    two = subtract == SUBTRACT_CAPTURE
    for t in range(seeds.shape[0]):
        for p0 in range(t * P, (t + 1) * P, TILE):
            p1 = min(p0 + TILE, (t + 1) * P)
            minus = tile_minus(subtract, b, given, values, p0, p1 - p0)
            capture_tile(
                y[p0:p1], b[p0:p1], minus, two, cam, states[t], words, values, flags, out[p0:p1]
            )


def camera(model) -> tuple:
    """The model's constants the kernel takes: (k n, n dark, floor f, n full, 1 / step,
    radiance per DN (or per e-), dark / k, rounds, exact_below) float32 and bool, and the
    floor's sd float (for the exact branch)."""
    m, n = model, int(model.pixels)
    step, rounds = float(m.step), m.step > 0 and n == 1
    floor = n * m.read_noise**2 + (n * step * step / 12.0 if n > 1 else 0.0)
    per_dn = (step if rounds else 1.0) / (n * m.k)
    return (F(m.k * n), F(n * m.dark_current), F(floor), F(n * m.full_well),
            F(1.0 / step if rounds else 1.0), F(per_dn), F(m.dark_current / m.k), bool(rounds),
            F(m.exact_below), math.sqrt(floor))  # fmt: skip


def as_float32(a, shape) -> np.ndarray:
    """``a`` broadcast to ``shape``, C-contiguous float32 (the kernel's b and background):
    ``a`` itself where it already is."""
    a = np.asarray(a, dtype=np.float32)
    if a.shape == tuple(shape) and a.flags.c_contiguous:
        return a
    return np.ascontiguousarray(np.broadcast_to(a, shape))


def vector_capture(model, y, b, rng, subtract, given=None, dtype=np.float64) -> np.ndarray:
    """``model``'s capture of radiance y + b (y any shape, b broadcast to it) by the kernel,
    minus what ``subtract`` says (fast_capture's SUBTRACT_*; ``given`` the background capture
    for SUBTRACT_GIVEN); computed in float32, returned as ``dtype``. Each image (the last two
    axes) is drawn from its own state, STATE words of ``rng`` each."""
    y = np.ascontiguousarray(y, dtype=np.float32)
    out = np.empty(y.shape, dtype=np.float32)
    if y.size == 0:
        return out.astype(dtype)
    images = math.prod(y.shape[:-2]) if y.ndim > 2 else 1
    given = np.empty(0, np.float32) if given is None else as_float32(given, y.shape)
    _capture_blocks(
        y.reshape(-1),
        as_float32(b, y.shape).reshape(-1),
        given.reshape(-1),
        subtract,
        camera(model),
        generator_states(rng, images, STATE),
        out.reshape(-1),
    )
    return out.astype(dtype, copy=False)
