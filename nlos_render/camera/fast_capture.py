"""``noise.sampler=fast``: the Poisson-Gaussian capture as one compiled pass over the pixels.

Per value, with lam = n (k L + dark) mean electrons of the sum of n sensor pixels and
f = n read^2 (+ n q^2 / 12 binned) its Gaussian floor (nlos_render/camera/noise.py):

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
Saturation and rounding then follow as in ``exact``.

The draws: each image (the last two axes) has its own xoshiro256++ generator, seeded by four
64-bit words of the sample's numpy Generator, and normals from a 256-layer ziggurat on its
words, all in registers inside the loop (numba's calls into the Generator cost ~6 ns a normal
and keep the loop from overlapping its arithmetic; the ziggurat here ~2 ns: the capture of a
256 px stack in 10 instead of 19 ms). Integer arithmetic and IEEE float64 without fast-math:
a seed gives the same bytes on any CPU, and capturing a stack image by image from one
Generator gives the bytes of one call over the stack.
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


# ---------------------------------------------------------------- the generator
# xoshiro256++ (Blackman and Vigna 2019) in registers, and a 256-layer ziggurat (Marsaglia and
# Tsang 2000) on its 64-bit words: 8 bits pick the layer, 1 the sign, 53 the abscissa.
LAYERS, ZIG_R, ZIG_V = 256, 3.6541528853610088, 0.00492867323399  # base strip: r, layer area


def _ziggurat_tables():
    """X (257,) layer edges (X[0] = V / f(R) the base strip's virtual width, X[1] = R,
    X[256] = 0), F = f(X) with f(x) = exp(-x^2 / 2), W = X / 2^53, K[i] = the largest 53-bit
    abscissa of layer i under the curve: floor(2^53 X[i + 1] / X[i])."""
    X = np.zeros(LAYERS + 1)
    X[0], X[1] = ZIG_V / math.exp(-0.5 * ZIG_R * ZIG_R), ZIG_R
    for i in range(1, LAYERS - 1):
        X[i + 1] = math.sqrt(-2.0 * math.log(ZIG_V / X[i] + math.exp(-0.5 * X[i] * X[i])))
    F = np.exp(-0.5 * X * X)
    K = np.floor(X[1:] / X[:-1] * 2.0**53).astype(np.int64)
    return X, F, X[:-1] / 2.0**53, K


ZIG_X, ZIG_F, ZIG_W, ZIG_K = _ziggurat_tables()
TO_UNIT = 1.0 / 2.0**53  # a word's top 53 bits -> [0, 1)


@njit(**_JIT, inline="always")
def _next(s0, s1, s2, s3):
    """xoshiro256++: (word, new state)."""
    t = s0 + s3
    out = ((t << np.uint64(23)) | (t >> np.uint64(41))) + s0
    t = s1 << np.uint64(17)
    s2 ^= s0
    s3 ^= s1
    s1 ^= s2
    s0 ^= s3
    s2 ^= t
    s3 = (s3 << np.uint64(45)) | (s3 >> np.uint64(19))
    return out, s0, s1, s2, s3


@njit(**_JIT, inline="always")
def _uniform(s0, s1, s2, s3):
    """U[0, 1) from the top 53 bits of a word: (u, new state)."""
    w, s0, s1, s2, s3 = _next(s0, s1, s2, s3)
    return np.int64(w >> np.uint64(11)) * TO_UNIT, s0, s1, s2, s3


@njit(**_JIT, inline="always")
def _layer_point(s0, s1, s2, s3):
    """One word -> the ziggurat's layer i, 53-bit abscissa m and signed x = m W[i]:
    (i, m, x, new state); x is accepted at once when m < K[i]."""
    w, s0, s1, s2, s3 = _next(s0, s1, s2, s3)
    i, m = np.int64(w & np.uint64(0xFF)), np.int64(w >> np.uint64(11))
    x = m * ZIG_W[i]
    if (w >> np.uint64(8)) & np.uint64(1):
        x = -x
    return i, m, x, s0, s1, s2, s3


@njit(**_JIT)
def _normal_rare(s0, s1, s2, s3, i, x):
    """The ziggurat's rare paths (~1.3% of draws), out of line: layer i's wedge test for the
    abscissa x (rejected: draw again), or the tail beyond R (Marsaglia's exponential method)."""
    while True:
        if i == 0:
            while True:
                u, s0, s1, s2, s3 = _uniform(s0, s1, s2, s3)
                a = -math.log(1.0 - u) / ZIG_R
                u, s0, s1, s2, s3 = _uniform(s0, s1, s2, s3)
                if -2.0 * math.log(1.0 - u) > a * a:
                    return (ZIG_R + a if x > 0.0 else -(ZIG_R + a)), s0, s1, s2, s3
        u, s0, s1, s2, s3 = _uniform(s0, s1, s2, s3)
        if ZIG_F[i] + u * (ZIG_F[i + 1] - ZIG_F[i]) < math.exp(-0.5 * x * x):
            return x, s0, s1, s2, s3
        i, m, x, s0, s1, s2, s3 = _layer_point(s0, s1, s2, s3)
        if m < ZIG_K[i]:
            return x, s0, s1, s2, s3


@njit(**_JIT, inline="always")
def _normal(s0, s1, s2, s3):
    """N(0, 1): (z, new state); one word on ~98.7% of draws."""
    i, m, x, s0, s1, s2, s3 = _layer_point(s0, s1, s2, s3)
    if m < ZIG_K[i]:
        return x, s0, s1, s2, s3
    return _normal_rare(s0, s1, s2, s3, i, x)


@njit(**_JIT)
def normals_into(out, state):
    """out[:] = standard normal draws from ``state`` (4,) uint64, which is advanced."""
    s0, s1, s2, s3 = state[0], state[1], state[2], state[3]
    for i in range(out.size):
        out[i], s0, s1, s2, s3 = _normal(s0, s1, s2, s3)
    state[0], state[1], state[2], state[3] = s0, s1, s2, s3


# ---------------------------------------------------------------- the capture
@njit(**_JIT, inline="always")
def poisson_inverse(lam, u, inv):
    """The Poisson(lam) count at the uniform u in [0, 1) by inversion: a sequential search
    of the CDF from 0 (inv[j - 1] = 1 / j; lam <= 200)."""
    p = math.exp(-lam)
    cdf, j = p, 0
    # past top, only float rounding could keep cdf < u (lam <= 200: top < inv.size)
    top = lam + 40.0 * math.sqrt(lam) + 40.0
    while u > cdf and j < top:
        p *= lam * inv[j]
        j += 1
        cdf += p
    return j


@njit(**_JIT, inline="always")
def _draw(lam, exact_below, floor_sd, inv, s0, s1, s2, s3):
    """Pass 1 for one value: below ``exact_below`` the exact draw of Poisson(lam) +
    N(0, floor) in e- (inv[j - 1] = 1 / j), else the normal z of the Cornish-Fisher branch.
    (value, exact?, new state)."""
    if lam < exact_below:
        u, s0, s1, s2, s3 = _uniform(s0, s1, s2, s3)
        j = poisson_inverse(lam, u, inv)
        if floor_sd > 0.0:
            z, s0, s1, s2, s3 = _normal(s0, s1, s2, s3)
            return j + floor_sd * z, True, s0, s1, s2, s3
        return float(j), True, s0, s1, s2, s3
    z, s0, s1, s2, s3 = _normal(s0, s1, s2, s3)
    return z, False, s0, s1, s2, s3


@njit(**_JIT, inline="always")
def _electrons(lam, d, exact, floor):
    """Pass 2 for one value, branch-free (it vectorises): the exact draw d, or the
    Cornish-Fisher quantile at z = d, in e-."""
    var = lam + floor
    s = math.sqrt(var)
    inv_var = 1.0 / var  # the one division: s g = q, s c = q s / var, s g^2 = q^2 s / var
    q = lam * inv_var
    r = q * s * inv_var
    z2 = d * d
    skew = q * (1.0 / 6.0) * (z2 - 1.0)
    kurt = r * (1.0 / 24.0) * d * (z2 - 3.0) - q * r * (1.0 / 36.0) * d * (2.0 * z2 - 5.0)
    return d if exact else lam + s * d + skew + kurt


@njit(**_JIT, inline="always")
def _radiance(e, k, dark, n, full, step):
    """Electrons e of the sum of n sensor pixels -> the capture in radiance units: saturated
    at the full well, rounded to the 12-bit step (unbinned), the dark mean removed."""
    e = min(e, n * full)
    if step > 0.0 and n == 1:
        e = np.rint(e * (1.0 / step)) * step
    return (e * (1.0 / n) - dark) * (1.0 / k)


@njit(**_JIT, inline="always")
def _draw_pair(y, b, two, k, dark, n, exact_below, floor_sd, inv, s0, s1, s2, s3):
    """Pass 1 for one value of radiance y + b: its mean lam e- and draw (d, exact), then with
    ``two`` the background b's (lam_b, d_b, exact_b; else zeros): (those six, new state)."""
    lam = n * (k * (y + b) + dark)
    d, exact, s0, s1, s2, s3 = _draw(lam, exact_below, floor_sd, inv, s0, s1, s2, s3)
    lam_b, d_b, exact_b = 0.0, 0.0, False
    if two:
        lam_b = n * (k * b + dark)
        d_b, exact_b, s0, s1, s2, s3 = _draw(lam_b, exact_below, floor_sd, inv, s0, s1, s2, s3)
    return lam, d, exact, lam_b, d_b, exact_b, s0, s1, s2, s3


@njit(**_JIT)
def _captures(lam, d, exact, floor, k, dark, n, full, step, v):
    """Pass 2 over a block: v[i] = the capture (radiance units) of the drawn values d[i]
    (exact[i]: an exact draw, else the normal of the Cornish-Fisher branch) at mean lam[i] e-.
    Branch-free per value: the loop vectorises."""
    for i in range(lam.size):
        v[i] = _radiance(_electrons(lam[i], d[i], exact[i], floor), k, dark, n, full, step)


@njit(**_JIT)
def seeded(seeds):
    """The generator states of ``seeds`` (count, 4) uint64, a copy: the one state xoshiro
    cannot leave (all zero, p = 2^-256) replaced."""
    states = seeds.copy()
    for t in range(states.shape[0]):
        if not (states[t, 0] | states[t, 1] | states[t, 2] | states[t, 3]):
            states[t, 0] = np.uint64(1)
    return states


@njit(**_JIT)
def capture_into(y, b, given, subtract, k, dark, n, read, full, step, exact_below, seeds, out):
    """out[i] = capture of y[i] + b[i], minus: nothing, a second capture of b[i], given[i], or
    b[i] (``subtract`` = SUBTRACT_*). y, b, given, out: flat arrays of one length (given may be
    empty unless used), radiance, W m^-2 sr^-1, in blocks of ``y.size // len(seeds)`` values,
    block t drawn from the generator state ``seeds[t]`` (4 uint64): pass 1 draws a block's
    values in order (per value the measured capture's, then the background's), pass 2 turns
    them into captures (in float64, rounded to out's dtype last)."""
    floor = n * read * read + (n * step * step / 12.0 if n > 1 else 0.0)
    floor_sd = math.sqrt(floor)
    inv = RECIPROCALS
    size = y.size // seeds.shape[0]
    two = subtract == SUBTRACT_CAPTURE
    lam, d, v = np.empty(size), np.empty(size), np.empty(size)
    exact = np.empty(size, dtype=np.bool_)
    m = size if two else 0
    lam_b, d_b, v_b, exact_b = np.empty(m), np.empty(m), np.empty(m), np.empty(m, dtype=np.bool_)
    states = seeded(seeds)
    for t in range(seeds.shape[0]):
        o = t * size
        s0, s1, s2, s3 = states[t, 0], states[t, 1], states[t, 2], states[t, 3]
        for i in range(size):
            lam[i], d[i], exact[i], lb, db, eb, s0, s1, s2, s3 = _draw_pair(
                float(y[o + i]), b[o + i], two, k, dark, n, exact_below, floor_sd, inv,
                s0, s1, s2, s3,
            )  # fmt: skip
            if two:
                lam_b[i], d_b[i], exact_b[i] = lb, db, eb
        _captures(lam, d, exact, floor, k, dark, n, full, step, v)
        if two:
            _captures(lam_b, d_b, exact_b, floor, k, dark, n, full, step, v_b)
            for i in range(size):
                out[o + i] = v[i] - v_b[i]
        elif subtract == SUBTRACT_GIVEN:
            for i in range(size):
                out[o + i] = v[i] - given[o + i]
        elif subtract == SUBTRACT_EXPECTED:
            for i in range(size):
                out[o + i] = v[i] - b[o + i]
        else:
            for i in range(size):
                out[o + i] = v[i]


@njit(**_JIT)
def scratch(size):
    """The scratch of :func:`capture_run` for runs of <= ``size`` values: (work, flags)."""
    work = np.empty((6, size))
    work[5] = 0.0  # what nothing subtracted is
    return work, np.empty((2, size), dtype=np.bool_)


@njit(**_JIT)
def _captures_minus(lam, d, exact, floor, k, dark, n, full, step, minus, v):
    """:func:`_captures` of a run, minus minus[i]: v[i] = capture - minus[i]."""
    for i in range(v.size):
        e = _electrons(lam[i], d[i], exact[i], floor)
        v[i] = _radiance(e, k, dark, n, full, step) - minus[i]


@njit(**_JIT)
def capture_run(
    y, b, given, o, subtract, k, dark, n, read, full, step, exact_below, state, v, work, flags
):
    """:func:`capture_into` for a run of one block, in cache: v[:y.size] = the captures
    (float64, radiance) of y[i] + b[o + i] minus what ``subtract`` says (given[o + i], ...),
    y float32 or float64 (a run short enough for the cache), drawn in order from the
    xoshiro256++ ``state`` (4,)
    uint64, which is advanced: a block's runs in order give :func:`capture_into`'s values.
    work (6, >= y.size) float64 and flags (2, >= y.size) bool: :func:`scratch`."""
    floor = n * read * read + (n * step * step / 12.0 if n > 1 else 0.0)
    floor_sd = math.sqrt(floor)
    inv, size, two = RECIPROCALS, y.size, subtract == SUBTRACT_CAPTURE
    lam, d, lam_b, d_b, v_b, zeros = work[0], work[1], work[2], work[3], work[4], work[5]
    exact, exact_b = flags[0], flags[1]
    s0, s1, s2, s3 = state[0], state[1], state[2], state[3]
    for i in range(size):
        lam[i], d[i], exact[i], lb, db, eb, s0, s1, s2, s3 = _draw_pair(
            float(y[i]), b[o + i], two, k, dark, n, exact_below, floor_sd, inv,
            s0, s1, s2, s3,
        )  # fmt: skip
        if two:
            lam_b[i], d_b[i], exact_b[i] = lb, db, eb
    state[0], state[1], state[2], state[3] = s0, s1, s2, s3
    if two:  # the background's capture, then the measured one minus it
        minus = v_b[:size]
        _captures_minus(lam_b, d_b, exact_b, floor, k, dark, n, full, step, zeros, minus)
    elif subtract == SUBTRACT_GIVEN:
        minus = given[o : o + size]
    elif subtract == SUBTRACT_EXPECTED:
        minus = b[o : o + size]
    else:
        minus = zeros[:size]
    _captures_minus(lam, d, exact, floor, k, dark, n, full, step, minus, v)


def generator_states(rng: np.random.Generator, count: int, words: int = 4) -> np.ndarray:
    """``count`` generator states (count, words) uint64 from ``rng`` (xoshiro256++: 4 words;
    drawing them together or one state at a time gives the same states)."""
    return rng.integers(0, 2**64, size=(count, words), dtype=np.uint64)


def camera_args(model) -> tuple:
    """The model's values the kernels take, in their order: (k, dark, n, read, full, step,
    exact_below), as float and int."""
    m = model
    return (float(m.k), float(m.dark_current), int(m.pixels), float(m.read_noise),
            float(m.full_well), float(m.step), float(m.exact_below))  # fmt: skip


def fast_capture(model, y, b, rng, subtract=SUBTRACT_NONE, given=None, dtype=np.float64):
    """``model``'s capture of radiance y + b (y any shape, b broadcast to it) by the kernel,
    minus what ``subtract`` says; ``dtype`` of the result (computed in float64)."""
    y = np.ascontiguousarray(y)
    b = np.ascontiguousarray(np.broadcast_to(np.asarray(b, dtype=np.float64), y.shape))
    given = np.empty(0) if given is None else np.ascontiguousarray(given, dtype=np.float64).ravel()
    out = np.empty(y.shape, dtype=dtype)
    if y.size == 0:
        return out
    blocks = math.prod(y.shape[:-2]) if y.ndim > 2 else 1  # one per image
    capture_into(
        y.ravel(),
        b.ravel(),
        given,
        subtract,
        *camera_args(model),
        generator_states(rng, blocks),
        out.ravel(),
    )
    return out
