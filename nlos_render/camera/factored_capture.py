"""A stored noisy stack in one compiled pass: y_clean from the basis's factors
(nlos_render/transport/basis_factors.py), its capture by ``noise.sampler=fast`` or ``vector``
against the corpus's one background capture (camera/fast_capture.py, camera/vector_capture.py)
and the float16 cast of the stored values (nlos_render/corpus/half.py), tile by tile while a tile is
in cache.

The three steps one after another stream ~95 MB a 256 px stack through memory (the float32
clean stack, each value's mean and draw written and read back, the float32 capture); here each
tile of ``TILE`` pixels of every image is composed, captured and rounded before the next (V's
tile staying in cache for all L images), and only the inputs and the stored halves move.
Each image's draws stay in pixel order (its generator's state is kept between tiles) and
every value is computed by the same operations in the same order, so the bytes are those of
``encode(model.apply(factors.stack(f), ...), "float16", scale)``
(tests/test_factored_capture.py).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from nlos_render.camera import vector_capture as vc
from nlos_render.camera.fast_capture import (
    SUBTRACT_CAPTURE,
    camera_args,
    capture_run,
    generator_states,
    scratch,
    seeded,
)
from nlos_render.corpus.half import to_half
from nlos_render.transport.basis_factors import GROUP, TILE, combine_group

_JIT = dict(cache=True, nogil=True, error_model="numpy")


@njit(**_JIT)
def _stored_half_stack(
    c, V, b, given, subtract, k, dark, n, read, full, step, exact_below, seeds, scale, out
):
    """out (L, P) uint16: float16 bits of float32(capture of y + b minus ...) x scale, with
    y[l] = sum_k c[l, k] V[k] (float32, k order); b, given (L P,) float64 as
    :func:`capture_run`'s; image l drawn from ``seeds[l]``. True if a value overflows."""
    L, P = out.shape
    states = seeded(seeds)
    ys = np.empty((GROUP, min(TILE, P)), dtype=np.float32)
    v = np.empty(ys.shape[1])
    work, flags = scratch(v.size)
    top = 0
    for p0 in range(0, P, TILE):
        m = min(TILE, P - p0)
        r = v[:m]
        for l0 in range(0, L, GROUP):
            for i in range(combine_group(c, V, p0, l0, ys[:, :m])):
                l = l0 + i
                capture_run(
                    ys[i, :m], b, given, l * P + p0, subtract, k, dark, n, read, full, step,
                    exact_below, states[l], r, work, flags,
                )  # fmt: skip
                top = max(top, _halves_into(r, scale, out[l, p0 : p0 + m]))
    return top >= 0x7C00  # an inf or NaN


@njit(**_JIT, inline="always")
def _halves_into(r, scale, out):
    """out[j] = float16 bits of float32(r[j]) x scale; returns the largest |bits|."""
    top = 0
    for j in range(out.size):
        h = to_half(np.float32(r[j]) * scale)
        top = max(top, h & 0x7FFF)
        out[j] = h
    return top


@njit(**_JIT)
def _stored_half_stack_vector(c, V, b, given, subtract, cam, seeds, scale, out):
    """:func:`_stored_half_stack` by ``noise.sampler=vector``'s kernel: b, given (L P,)
    float32; image l drawn from ``seeds[l]`` (STATE,) uint64."""
    L, P = out.shape
    states = vc.seeded(seeds)
    ys = np.empty((GROUP, min(TILE, P)), dtype=np.float32)
    r = np.empty(ys.shape[1], dtype=np.float32)
    words, values, flags = vc.scratch()
    two = subtract == SUBTRACT_CAPTURE
    top = 0
    for p0 in range(0, P, TILE):
        m = min(TILE, P - p0)
        for l0 in range(0, L, GROUP):
            for i in range(combine_group(c, V, p0, l0, ys[:, :m])):
                l, o = l0 + i, (l0 + i) * P + p0
                minus = vc.tile_minus(subtract, b, given, values, o, m)
                vc.capture_tile(
                    ys[i, :m], b[o : o + m], minus, two, cam, states[l], words, values, flags, r[:m]
                )
                top = max(top, _halves_into(r[:m], scale, out[l, p0 : p0 + m]))
    return top >= 0x7C00


def stored_half_stack(model, factors, flat, b, given, rng, scale, out) -> None:
    """out (L, H, W) float16, C-contiguous = the stored stack of cells ``flat`` (J,) from
    ``factors``: float16(float32(capture) x float32(scale)), the capture by ``model``
    (``sampler=fast`` or ``vector``) of y_clean + b, drawn from ``rng``, minus the
    background capture ``given`` (or what the model's background_subtraction says); b and
    given (L, H, W) radiance, as the sampler's kernel takes them (float32 for ``vector``:
    others are converted on each call).
    Raises OverflowError where float16 would overflow."""
    if out.dtype != np.float16 or not out.flags.c_contiguous or out.size != np.size(b):
        raise ValueError("out must be a C-contiguous float16 array of b's size")
    c, mode = factors.coefficients(flat), model.fast_subtraction(given is not None)
    L = c.shape[0]
    halves, scale = out.view(np.uint16).reshape(L, -1), np.float32(scale)
    if model.sampler == "vector":
        shape = np.shape(b)
        b = vc.as_float32(b, shape)
        given = np.empty(0, np.float32) if given is None else vc.as_float32(given, shape)
        bad = _stored_half_stack_vector(
            c, factors.V, b.reshape(-1), given.reshape(-1), mode, vc.camera(model),
            generator_states(rng, L, vc.STATE), scale, halves,
        )  # fmt: skip
    else:
        bad = _stored_half_stack(
            c,
            factors.V,
            np.ascontiguousarray(b, dtype=np.float64).reshape(-1),
            np.empty(0) if given is None else np.ascontiguousarray(given, np.float64).reshape(-1),
            mode,
            *camera_args(model),
            generator_states(rng, L),
            scale,
            halves,
        )
    if bad:
        raise OverflowError(f"a stack overflows float16 at scale {scale:g}")
