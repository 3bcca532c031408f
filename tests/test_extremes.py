"""Numerical stability at the extremes: no NaN/Inf, no silent over/underflow, float32 within
a stated tolerance of float64.

Tolerance: max |y32 - y64| / max |y64| <= 1e-4 (float32 has 6e-8 unit roundoff; the kernels
lose at most ~3 digits to cancellation at grazing angles and 1 cm separations).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import small_cfg, transport_for

from nlos_render.camera.noise import NoiseModel
from nlos_render.config import ConfigError

F32_TOL = 1e-4


def _laser_at_incidence(deg: float, rng_m: float = 10.0) -> list[float]:
    """A scanner position giving incidence ``deg`` at the scan centre (-0.6, 0)."""
    th = math.radians(deg)
    return [-0.6 - rng_m * math.sin(th), 0.0, rng_m * math.cos(th)]


EXTREMES = {
    "camera 0.5 m": {"scene.camera.position": [0.7, 0.0, 0.5]},
    "camera 1.5 km": {
        "scene.camera.position": [0.7, 0.0, 1500.0],
        "scene.laser.position": [0.5, -0.2, 1500.0],
    },
    "target 1 cm": {"scene.target.distance": 0.01},
    "target 5 m": {"scene.target.distance": 5.0, "scene.occluder.center": [0.0, 0.0, 5.2]},
    "incidence 85 deg": {
        "scene.laser.position": _laser_at_incidence(85.0),
        "scene.laser.profile": "diffraction",
        "scene.occluder.enabled": False,
    },
    "power 1 pW": {"scene.laser.power": 1e-12},
    "power 1 MW": {"scene.laser.power": 1e6},
}
PAPER_SPECULAR = {
    "transport.form": "paper",
    "transport.target_phong": [0.1, 0.6, 0.4, 1000.0],
    "transport.wall_phong": [0.0, 0.8, 0.2, 1000.0],
}


@pytest.mark.parametrize("form", ["radiometric", "paper-gamma-1000"])
@pytest.mark.parametrize("case", list(EXTREMES))
def test_float32_within_tolerance_of_float64(case, form):
    over = dict(EXTREMES[case])
    if form != "radiometric":
        over.update(PAPER_SPECULAR)
    cfg = small_cfg(**over)
    f = np.linspace(0.1, 1.0, 16)
    y64 = transport_for(cfg, dtype="float64").render(f).numpy()
    y32 = transport_for(cfg, dtype="float32").render(f).numpy().astype(np.float64)
    assert np.isfinite(y64).all() and np.isfinite(y32).all()
    assert y64.max() > 0
    assert np.abs(y32 - y64).max() / np.abs(y64).max() < F32_TOL


def test_incidence_85_deg_spot_is_elongated():
    cfg = small_cfg(**EXTREMES["incidence 85 deg"])
    tr = transport_for(cfg, dtype="float64")
    assert np.degrees(tr.scene.incidence_angles()[4]) == pytest.approx(85.0, abs=0.01)
    pts = tr._s[4] + tr._origin
    spread = pts.std(axis=0)
    assert spread[0] / spread[1] == pytest.approx(1 / math.cos(math.radians(85.0)), rel=0.02)


def test_gamma_1000_lobe_is_finite_and_sharp():
    cfg = small_cfg(**PAPER_SPECULAR)
    A = transport_for(cfg, dtype="float32").basis().numpy()
    assert np.isfinite(A).all() and A.min() >= 0


@pytest.mark.parametrize("power, kind", [(1e-36, "underflows"), (1e45, "overflows")])
def test_out_of_range_power_is_an_error_in_float32_not_in_float64(power, kind):
    cfg = small_cfg(**{"scene.laser.power": power})
    with pytest.raises(ConfigError, match=rf"^scene\.laser\.power=.*{kind} float32"):
        transport_for(cfg, dtype="float32").render(np.ones(16))
    y = transport_for(cfg, dtype="float64").render(np.ones(16)).numpy()
    assert np.isfinite(y).all() and y.max() > 0
    ref = transport_for(small_cfg(), dtype="float64").render(np.ones(16)).numpy()
    np.testing.assert_allclose(y, ref * power / 0.1, rtol=1e-12)  # linear in the power


@pytest.mark.parametrize("mean_electrons", [1e-6, 1e-3, 0.1])
def test_photon_counts_far_below_one(mean_electrons, rng):
    model = NoiseModel(k=mean_electrons, read_noise=1.0, dark_current=0.0, bits=12)
    y = np.ones((4, 64, 64))
    out = model.apply(y, 0.2 * y, rng)
    assert np.isfinite(out).all()
    assert np.isfinite(model.snr_db(y, 0.2 * y)).all()
    assert model.snr_db(y, 0.2 * y).mean() < 0  # noise dominates, and is reported as such
