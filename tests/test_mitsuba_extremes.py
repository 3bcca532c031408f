"""The path-traced transport at the extremes: range 0.5 m and 1.5 km (float32 rays), target
1 cm from the wall, grazing laser incidence, a spot inside the field of view."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import small_cfg
from test_extremes import EXTREMES

from nlos_render.mitsuba.transport import MitsubaTransport
from nlos_render.transport.analytic import AnalyticTransport
from nlos_render.transport.crosscheck import agreement

SMALL = {"scene.scan.grid": [2, 2], "scene.camera.resolution": [24, 24]}
F = np.linspace(0.2, 1.0, 16)

CASES = {
    "camera 0.5 m": EXTREMES["camera 0.5 m"],
    "camera 1.5 km": EXTREMES["camera 1.5 km"],
    "target 1 cm": EXTREMES["target 1 cm"],
    "incidence 85 deg": {**EXTREMES["incidence 85 deg"], "scene.scan.grid": [1, 1]},
}


@pytest.mark.parametrize("case", list(CASES))
def test_targeted_estimator_agrees_with_closed_form_at_extremes(case):
    cfg = small_cfg(**{**SMALL, **CASES[case]})
    mt = MitsubaTransport.from_config(cfg, spp=16)
    samples = np.stack([mt.render(F, seed=700 + k) for k in range(8)])
    assert np.isfinite(samples).all() and samples.max() > 0
    # 1 cm: the integrand peaks within a cell; a finer cell rule is the converged reference
    ref = AnalyticTransport.from_config(cfg, dtype="float64", cell_order=12).render(F).numpy()
    result = agreement(samples, ref)
    assert result.passed, str(result)


def test_spot_inside_the_field_of_view_is_seen_with_its_radiance():
    """Direct view (path, max_depth 1) of a spot centred in the field of view: the camera sees
    radiance rho_w E / pi, so the image integrates to rho_w / pi times the spot power inside
    the emitter's window (diffraction spot at 53.9 m, ~10 mm radius, 2.3 mm pixels)."""
    cfg = small_cfg(
        **{
            "scene.scan.grid": [1, 1],
            "scene.scan.center": [0.7, 0.0],
            "scene.camera.resolution": [256, 256],
            "scene.laser.profile": "diffraction",
        }
    )
    mt = MitsubaTransport.from_config(cfg, estimator="path", max_depth=1, spp=16)
    y = mt.render(np.zeros(16))[0]
    sc = mt.scene
    window = mt.spot.nodes(sc.spots[0], mt.spot_order).weights.sum()  # W inside the bitmap
    seen = y.sum() * sc.pixel_area * np.pi / sc.wall_albedo
    assert seen == pytest.approx(window, rel=2e-3)
    # and the peak sits on the spot's pixel
    r, c = np.unravel_index(np.argmax(y), y.shape)
    w = sc.pixel_centers()[r, c]
    assert np.linalg.norm(w[:2] - sc.spots[0][:2]) < 2 * np.linalg.norm(sc.du)
