"""Pick the Mitsuba variant this machine can run: ``llvm_ad_mono``, else ``scalar_rgb``.

Dr.Jit's LLVM backend needs libLLVM >= 16; with LLVM 15 it aborts the process while compiling
its first kernel ("Cannot select ... fminimum"), so the check runs a tiny kernel in a child
process. ``make`` installs Debian's libllvm19 where it can (scripts/ensure_llvm.sh).
"""

from __future__ import annotations

import functools
import logging
import os
import subprocess
import sys

log = logging.getLogger(__name__)

PREFERRED, FALLBACK = "llvm_ad_mono", "scalar_rgb"
_PROBE = (
    "import drjit as dr\n"
    "from drjit.llvm import Float\n"
    "x = dr.minimum(dr.arange(Float, 16), 3.0) * 2.0\n"
    "assert dr.sum(x)[0] == 84.0\n"
)


def llvm_backend_works(env: dict | None = None, timeout: float = 120.0) -> bool:
    """True if Dr.Jit's LLVM backend compiles and runs a kernel (in a child process)."""
    try:
        proc = subprocess.run(
            [sys.executable, "-c", _PROBE], env=env, capture_output=True, timeout=timeout
        )
    except (OSError, subprocess.TimeoutExpired):
        return False
    return proc.returncode == 0


@functools.lru_cache(maxsize=1)
def select_variant() -> str:
    """The variant to pass to ``mi.set_variant`` (warns once when falling back)."""
    if llvm_backend_works(dict(os.environ)):
        return PREFERRED
    log.warning(
        "Dr.Jit's LLVM backend is unavailable (needs libLLVM >= 16, e.g. Debian's "
        "libllvm19, or DRJIT_LIBLLVM_PATH); using the slow %s variant",
        FALLBACK,
    )
    return FALLBACK


def mitsuba():
    """The mitsuba module with a variant set (:func:`select_variant` unless one is already)."""
    import mitsuba as mi

    if mi.variant() is None:
        mi.set_variant(select_variant())
    return mi
