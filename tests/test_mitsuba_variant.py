"""The Mitsuba variant probe: LLVM when libLLVM >= 16 works, scalar_rgb (with a warning) else."""

from __future__ import annotations

import glob
import logging
import os
import subprocess
import sys

import pytest

from nlos_render.mitsuba import variant as mitsuba_variant


def test_selected_variant_runs_in_mitsuba():
    import mitsuba as mi

    variant = mitsuba_variant.select_variant()
    assert variant in (mitsuba_variant.PREFERRED, mitsuba_variant.FALLBACK)
    mi.set_variant(variant)
    scene = mi.load_dict({"type": "scene", "shape": {"type": "sphere"}})
    ray = mi.Ray3f(mi.Point3f(0, 0, -5), mi.Vector3f(0, 0, 1))
    si = scene.ray_intersect(ray)
    assert abs(float(si.t[0] if hasattr(si.t, "__len__") else si.t) - 4.0) < 1e-5


def test_llvm_15_is_detected_and_falls_back(monkeypatch, caplog):
    old = sorted(glob.glob("/usr/lib/*/libLLVM-15.so*") + glob.glob("/usr/lib/*/libLLVM.so.15*"))
    if not old:
        pytest.skip("no libLLVM 15 on this machine to demonstrate the abort")
    env = {**os.environ, "DRJIT_LIBLLVM_PATH": old[0]}
    assert not mitsuba_variant.llvm_backend_works(env)
    monkeypatch.setattr(mitsuba_variant, "llvm_backend_works", lambda *a, **k: False)
    mitsuba_variant.select_variant.cache_clear()
    with caplog.at_level(logging.WARNING):
        assert mitsuba_variant.select_variant() == "scalar_rgb"
    assert "libLLVM >= 16" in caplog.text
    mitsuba_variant.select_variant.cache_clear()


def test_targeted_estimator_refuses_the_scalar_fallback_in_one_line():
    """In scalar_rgb (no libLLVM >= 16) the stock path tracer runs; the targeted estimator
    (a vectorised Python integrator) is refused with a config error naming the fix."""
    code = (
        "import mitsuba as mi; mi.set_variant('scalar_rgb')\n"
        "import numpy as np\n"
        "from nlos_render.config import ConfigError, load\n"
        "from nlos_render.mitsuba.transport import MitsubaTransport\n"
        "cfg = load(**{'scene.scan.grid': [1, 1], 'scene.camera.resolution': [4, 4],"
        " 'scene.laser.profile': 'point', 'noise.enabled': False})\n"
        "f = np.zeros(64); f[0] = 1\n"
        "assert MitsubaTransport.from_config(cfg, spp=1, estimator='path').render(f).shape\n"
        "try:\n"
        "    MitsubaTransport.from_config(cfg, spp=1).render(f)\n"
        "except ConfigError as e:\n"
        "    print(e)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "transport.estimator='targeted': needs a JIT variant" in out.stdout
