"""float16 storage, compiled (numba has no float16 type): the corpus writer's cast,
``float16(float32(v) * scale)`` (:func:`encode_half_into`), and the round trip a stream item
computes from a stored value, ``float32(float16(v)) * factor`` (:func:`round_trip_into`), and
a reader's ``float32(h) * factor`` of stored halves (:func:`decode_half_into`), each in one
pass.

The float32 -> float16 step rounds to nearest, ties to even, as numpy's cast does (subnormal
halves included; overflow to +-inf); the float16 -> float32 step is exact. Where the CPU
converts halves itself (x86 F16C, arm64: :data:`HARDWARE`) LLVM's ``fptrunc``/``fpext`` do it
(IEEE, ~6x faster here than the integer rounding); elsewhere :func:`half_bits` rounds the
float32's bits. tests/test_half.py compares both ways with numpy on every rounding boundary of
the half grid.
"""

from __future__ import annotations

import platform

import llvmlite.binding as llvm
import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import config as numba_config
from numba.extending import intrinsic

_JIT = dict(cache=True, nogil=True, error_model="numpy")


def _hardware_half() -> bool:
    """Whether numba's target converts halves in hardware: the host CPU (not one named by
    NUMBA_CPU_NAME, e.g. a portable "generic" cache) with F16C on x86-64, or arm64.
    Elsewhere LLVM would call a runtime routine numba does not link."""
    if numba_config.CPU_NAME not in (None, "host") or numba_config.CPU_FEATURES:
        return False
    if platform.machine().lower() in ("aarch64", "arm64"):
        return True
    try:
        return "+f16c" in llvm.get_host_cpu_features().flatten().split(",")
    except RuntimeError:  # features unknown on this platform
        return False


HARDWARE = _hardware_half()


@intrinsic
def bits_of(typingctx, x):
    """The uint32 bits of a float32."""
    if x != types.float32:
        return None
    return types.uint32(types.float32), lambda ctx, b, sig, args: b.bitcast(args[0], ir.IntType(32))


@intrinsic
def half_of(typingctx, x):
    """The uint16 bits of the float16 nearest (ties to even) a float32: LLVM's fptrunc
    (only where :data:`HARDWARE`)."""
    if x != types.float32:
        return None

    def codegen(ctx, builder, sig, args):
        return builder.bitcast(builder.fptrunc(args[0], ir.HalfType()), ir.IntType(16))

    return types.uint16(types.float32), codegen


@intrinsic
def float_of(typingctx, h):
    """The float32 (exact) of float16 bits: LLVM's fpext (only where :data:`HARDWARE`)."""
    if h != types.uint16:
        return None

    def codegen(ctx, builder, sig, args):
        return builder.fpext(builder.bitcast(args[0], ir.HalfType()), ir.FloatType())

    return types.float32(types.uint16), codegen


_SIGN, _ABS_INF, _HALF_OVER = 0x80000000, 0x7F800000, 0x47800000  # |v| >= 65536: inf
_HALF_NORMAL = 0x38800000  # 2^-14, the smallest normal half


@njit(**_JIT, inline="always")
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


@njit(**_JIT, inline="always")
def software_half(x):
    """uint16 bits of the float16 nearest (ties to even) a float32, by :func:`half_bits`."""
    return np.uint16(half_bits(np.int64(bits_of(x))))


@njit(**_JIT, inline="always")
def to_half(x):
    """uint16 bits of the float16 nearest (ties to even) a float32 (:data:`HARDWARE`: the
    CPU's conversion, else :func:`software_half`; numba compiles only the branch taken)."""
    if HARDWARE:
        return half_of(x)
    return software_half(x)


@njit(**_JIT, inline="always")
def software_value(h, values):
    """The float32 of float16 bits ``h`` from the table ``values`` (:data:`HALF_VALUES`)."""
    return values[h]


@njit(**_JIT, inline="always")
def from_half(h, values):
    """The float32 of float16 bits ``h`` (:data:`HARDWARE`: the CPU's, else ``values[h]``)."""
    if HARDWARE:
        return float_of(h)
    return software_value(h, values)


@njit(**_JIT)
def _round_trip(values, factor, table, out, software) -> bool:
    over = False
    for i in range(values.size):
        if software:
            v = software_value(software_half(values[i]), table)
        else:
            v = from_half(to_half(values[i]), table)
        over |= np.isinf(v)
        out[i] = v * factor
    return over


def round_trip_into(
    scaled: np.ndarray, factor: np.float32, out: np.ndarray, software=False
) -> bool:
    """out = float32(float16(scaled)) * factor, all float32, flat, contiguous, of one size;
    True if some value overflows float16. ``software``: by :func:`half_bits` even where the
    CPU converts halves (for tests)."""
    if not out.flags.c_contiguous:
        raise ValueError("out must be C-contiguous")
    return _round_trip(scaled.reshape(-1), factor, HALF_VALUES, out.reshape(-1), software)


@njit(**_JIT)
def _decode_half(bits, factor, table, out):
    for i in range(bits.size):
        out[i] = from_half(bits[i], table) * factor


def decode_half_into(stored: np.ndarray, factor: np.float32, out: np.ndarray) -> None:
    """out = float32(stored) * factor (float32 arithmetic, as numpy's), stored float16 and
    out float32, C-contiguous, of one size."""
    if not (stored.flags.c_contiguous and out.flags.c_contiguous) or stored.size != out.size:
        raise ValueError("stored and out must be C-contiguous, of one size")
    bits = stored.view(np.uint16).reshape(-1)
    _decode_half(bits, np.float32(factor), HALF_VALUES, out.reshape(-1))


@njit(**_JIT)
def _encode_half(values, scale, out, software) -> bool:
    top = 0
    for i in range(values.size):
        x = values[i] * scale
        h = software_half(x) if software else to_half(x)
        top = max(top, h & 0x7FFF)
        out[i] = h
    return top >= 0x7C00  # an inf or NaN


def encode_half_into(
    values: np.ndarray, scale: np.float32, out: np.ndarray, software=False
) -> bool:
    """out = float16(values x scale), the product in float32 as numpy's, rounded as numpy's
    cast; values float32 and out float16 (or its uint16 bits), C-contiguous, of one size.
    True if some value is not finite in float16 (overflow, inf or NaN). ``software``: by
    :func:`half_bits` even where the CPU converts halves (for tests)."""
    if not (values.flags.c_contiguous and out.flags.c_contiguous):
        raise ValueError("values and out must be C-contiguous")
    return _encode_half(
        values.reshape(-1), np.float32(scale), out.view(np.uint16).reshape(-1), bool(software)
    )
