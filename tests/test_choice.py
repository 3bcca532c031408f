"""transport=auto: the exactness checks, the orders it picks, and the radiosity model's
five-bounce light against path tracing."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import small_cfg

from nlos_render.config import load
from nlos_render.scene.geometry import Rectangle, Scene
from nlos_render.scene.spot import SpotProfile
from nlos_render.transport.analytic import AnalyticTransport
from nlos_render.transport.auto import (
    OmittedLight,
    choose,
    depth_for,
    hull_meets_rectangle,
    occluder_in_light_paths,
    omitted_light,
)

F = np.zeros(16)
F[[1, 6, 11]] = 1.0
F[12] = 0.5


def test_hull_test_matches_sampled_segments():
    """Segments between two point sets cross a rectangle iff the LP says their hull meets it."""
    rng = np.random.default_rng(3)
    rect = Rectangle(np.array([0.0, 0.0, 0.5]), np.array([0.1, 0, 0]), np.array([0, 0.1, 0]))
    outcomes = []
    for _ in range(40):
        ca, cb = rng.uniform(-0.4, 0.4, (2, 3)) * [1, 1, 0]
        a = ca + rng.uniform(-0.15, 0.15, (4, 3)) * [1, 1, 0]  # on the wall
        b = cb + rng.uniform(-0.15, 0.15, (4, 3)) * [1, 1, 0] + [0, 0, 1.0]  # beyond
        i = rng.integers(0, 4, (4000, 4))
        t = rng.random((4000, 2))
        p0 = a[i[:, 0]] * t[:, :1] + a[i[:, 1]] * (1 - t[:, :1])
        p1 = b[i[:, 2]] * t[:, 1:] + b[i[:, 3]] * (1 - t[:, 1:])
        outcomes.append(
            (bool(rect.blocks(p0, p1).any()), hull_meets_rectangle(np.vstack([a, b]), rect))
        )
    sampled, exact = np.array(outcomes).T
    assert not np.any(sampled & ~exact)  # every sampled crossing is one the LP finds
    assert 5 <= exact.sum() <= 35  # both outcomes occur
    assert np.sum(exact & ~sampled) <= 4  # sampling rarely misses a crossing the LP finds
    # a rectangle strictly beyond both sets is never met
    far = Rectangle(np.array([0.0, 0.0, 2.0]), rect.half_u, rect.half_v)
    assert not hull_meets_rectangle(np.vstack([a, b]), far)


def test_default_scene_is_analytic_and_reasons_are_given():
    cfg = load(**{"transport.kind": "auto"})
    scene = Scene.from_config(cfg, log_warnings=False)
    f = np.zeros(64)
    f[[3, 10, 20, 27, 40, 50, 60]] = 1
    c = choose(cfg, scene, f)
    assert c.kind == "analytic"
    assert c.checks["occluder"] == {"spot_to_target": False, "target_to_wall": False}
    # at 0.5 m the three-bounce form omits ~2-4% of the light: more than the 0.5% tolerance
    assert c.orders == -1 and 0.01 < c.interreflection < 0.06
    assert any("interreflection" in r and "every order" in r for r in c.reasons), c.reasons
    # ... and its chi2 against the camera noise (~1e4) more than the noise tolerance: three
    # bounces only where both are loosened
    assert c.checks["omitted_chi2_after_orders"][0] > 1e3
    for loosened in ({"transport.noise_tolerance": 1e6}, {"noise.enabled": False}):
        loose = choose(
            load(**{"transport.kind": "auto", "transport.tolerance": 0.1, **loosened}), scene, f
        )
        assert loose.kind == "analytic" and loose.orders == 0
    still = choose(load(**{"transport.kind": "auto", "transport.tolerance": 0.1}), scene, f)
    assert still.orders == -1 and "chi2" in still.reasons[-1]
    assert any("three bounces" in r for r in loose.reasons)


@pytest.mark.parametrize(
    "overrides, reason",
    [
        ({"target.kind": "glyph", "target.glyph": "K"}, "foam-board mesh"),
        ({"scene.occluder.center": [0.0, 0.0, 0.3], "scene.occluder.size": [0.2, 0.2]}, "occluder"),
    ],
)
def test_scenes_the_closed_form_misses_go_to_mitsuba(overrides, reason):
    cfg = load(**{"transport.kind": "auto", **overrides})
    scene = Scene.from_config(cfg, log_warnings=False)
    f = np.zeros(64)
    f[[3, 10, 20, 27, 40, 50, 60]] = 1
    c = choose(cfg, scene, f)
    assert c.kind == "mitsuba" and any(reason in r for r in c.reasons), c.reasons
    # the depth leaves omitted light within both tolerances (relative, chi2 against the camera
    # noise), and one less would not
    tail, tol = c.checks["omitted_after_orders"], cfg.transport.tolerance
    chi2, noise_tol = c.checks["omitted_chi2_after_orders"], cfg.transport.noise_tolerance
    k = (c.max_depth - 3) // 2
    assert tail[k] <= tol and chi2[k] <= noise_tol
    assert k == 0 or tail[k - 1] > tol or chi2[k - 1] > noise_tol
    # at 53.9 m the diffraction spot changes the stack by ~5e-5 of it, but at 256 x 256 px that
    # is chi2 ~0.2 against the camera noise: the extended spot stays; a point spot is enough
    # without noise (the relative tolerance alone)
    assert c.spot_error < tol and c.checks["point_spot_chi2"] > noise_tol
    assert c.spot_profile == "diffraction"
    quiet = choose(
        load(**{"transport.kind": "auto", "noise.enabled": False, **overrides}), scene, f
    )
    assert quiet.spot_profile == "point" and quiet.checks["point_spot_chi2"] is None


def _exact_chi2(cfg, f, orders: int) -> float:
    """sum((y_all - y_orders)^2 / var) of the radiosity model at the config's own resolution,
    var the config's noise model calibrated on y_all (no 16 px estimate)."""
    from nlos_render.camera.noise import background, noise_from_config

    scene = Scene.from_config(cfg, log_warnings=False)
    spot = SpotProfile.from_config(cfg.scene.laser)
    full = AnalyticTransport(scene, spot, dtype="float64", orders=-1)
    y = full.render(f).numpy()
    b = background(scene, spot, float(cfg.noise.ambient_radiance))
    noise = noise_from_config(cfg, y, b, scene.pixel_area, scene.fov_rectangle().center)
    d = y - full.with_orders(orders).render(f).numpy()
    return float(np.sum(d * d / noise.variance(y, b)))


@pytest.mark.parametrize("distance", [0.3, 0.5])
def test_omitted_chi2_estimate_matches_the_full_resolution_sum(distance):
    """omitted_light's chi2 (16 px, scaled by the pixel count) against the sum at the stack's
    own 48 px, for the first two order counts: within 5%."""
    over = {"scene.camera.resolution": [48, 48], "scene.target.distance": distance}
    f = np.zeros(64)
    f[[3, 10, 20, 27, 40, 50, 60]] = 1
    est = omitted_light(load(**{"transport.kind": "auto", **over}), f)
    exact = load(**over)
    for k in (0, 1):
        ref = _exact_chi2(exact, f, k)
        assert ref > 0.01 and abs(est.chi2[k] / ref - 1) < 0.05, (k, est.chi2[k], ref)
    # the relative tail is the same light: chi2 falls with it, order by order
    assert all(a > b for a, b in zip(est.chi2, est.chi2[1:], strict=False))
    assert all(a > b for a, b in zip(est.tail, est.tail[1:], strict=False))
    # without noise there is no chi2
    assert (
        omitted_light(load(**{"transport.kind": "auto", "noise.enabled": False, **over}), f).chi2
        is None
    )


def test_noise_tolerance_decides_where_the_relative_one_does_not():
    """At 0.3 m the orders past depth 5 are ~0.1% of the light (within the 0.5% tolerance) but
    chi2 ~100 against the camera noise: auto renders a mesh to depth 9, or to depth 5 without
    noise; at 0.1 m the cap binds and the choice says so."""
    mesh = {"transport.kind": "auto", "target.kind": "glyph", "target.glyph": "K"}
    f = np.zeros(64)
    f[[3, 10, 20, 27, 40, 50, 60]] = 1
    picks = {}
    for noise in (True, False):
        cfg = load(**mesh, **{"scene.target.distance": 0.3, "noise.enabled": noise})
        picks[noise] = choose(cfg, Scene.from_config(cfg, log_warnings=False), f)
    tail = picks[True].checks["omitted_after_orders"]
    chi2 = picks[True].checks["omitted_chi2_after_orders"]
    assert tail[1] < 0.005 < chi2[1] and chi2[3] < 0.01
    assert picks[True].max_depth == 3 + 2 * next(k for k, c in enumerate(chi2) if c <= 0.01)
    assert picks[True].max_depth >= 7 and picks[False].max_depth == 5
    close = load(**mesh, **{"scene.target.distance": 0.1})
    c = choose(close, Scene.from_config(close, log_warnings=False), f)
    assert c.max_depth == 9 and any("capped at transport.max_depth" in r for r in c.reasons)


def test_occluder_checks_see_both_legs():
    cfg = small_cfg(**{"scene.occluder.center": [0.5, 0.0, 0.2], "scene.occluder.size": [0.1, 0.1]})
    scene = Scene.from_config(cfg, log_warnings=False)
    hit = occluder_in_light_paths(scene, SpotProfile.from_config(cfg.scene.laser))
    assert hit == {"spot_to_target": False, "target_to_wall": True}


def test_depth_for():
    tail = [0.3, 0.09, 0.027, 0.008, 0.0024]  # omitted after 0, 1, 2, ... extra bounces
    light = OmittedLight(0.43, tail, None)
    assert depth_for(light, 0.5, 1.0, 9) == 3
    assert depth_for(light, 0.05, 1.0, 9) == 7
    assert depth_for(light, 0.01, 1.0, 64) == 9
    assert depth_for(light, 0.01, 1.0, 7) == 7  # capped
    assert depth_for(light, 0.01, 1.0, 8) == 7  # capped at an odd depth
    assert depth_for(light, 1e-4, 1.0, 64) == 13  # past the tail: one order more than it holds
    noisy = OmittedLight(0.43, tail, [900.0, 30.0, 2.0, 0.05, 0.004])
    assert depth_for(noisy, 0.05, 1.0, 64) == 9  # chi2 2 > 1 at depth 7
    assert depth_for(noisy, 0.05, 0.01, 64) == 11
    assert depth_for(noisy, 0.5, 1e3, 64) == 3


@pytest.mark.parametrize("occluder", [False, True])
def test_radiosity_model_matches_path_traced_five_bounce_light(occluder):
    """The model's first extra order against Mitsuba: (depth 5 - depth 3) / depth 3, same
    seeds (the difference is the five-bounce light: the wall-target round trip, and with the
    occluder its relay and the target lit by the occluder's light), background subtracted,
    2x2 spots."""
    from nlos_render.mitsuba.transport import MitsubaTransport

    cfg = small_cfg(
        **{
            "scene.scan.grid": [2, 2],
            "scene.camera.resolution": [32, 32],
            "scene.occluder.enabled": occluder,
        }
    )
    totals = {}
    for depth in (3, 5):
        mt = MitsubaTransport.from_config(
            cfg, spp=256, estimator="path", max_depth=depth, background="subtract"
        )
        totals[depth] = np.array([mt.render(F, seed=300 + k).sum() for k in range(4)])
    ratio = totals[5] / totals[3] - 1
    measured, se = ratio.mean(), ratio.std(ddof=1) / 2
    y0, y1 = (
        AnalyticTransport.from_config(cfg, dtype="float64", orders=k).render(F).numpy().sum()
        for k in (0, 1)
    )
    model = (y1 - y0) / y0
    assert measured > 5 * se
    assert abs(model - measured) < 4 * se, (model, measured, se)
