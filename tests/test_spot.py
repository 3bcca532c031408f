"""SpotProfile: power conservation, the Gaussian and Airy limits, oblique elongation."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import small_cfg, transport_for
from scipy.special import j1

from nlos_render.scene.spot import SpotProfile

LAM = 532e-9


def profile(a, w0, z, laser=None, power=0.1):
    laser = np.array([0.0, 0.0, z]) if laser is None else np.asarray(laser, float)
    return SpotProfile("diffraction", power, LAM, w0, a, laser)


@pytest.mark.parametrize(
    "a, w0, z",
    [
        (10e-3, 1e-3, 53.9),  # Gaussian beam, aperture irrelevant
        (2.5e-3, 1e-3, 53.9),  # default: clipped at 2.5 w0
        (1.5e-3, 1e-3, 0.5),  # near field, strong clipping
        (2.5e-3, 1e-3, 1500.0),
    ],
)
def test_propagation_conserves_transmitted_power(a, w0, z):
    sp = profile(a, w0, z)
    rho = np.linspace(0, 40 * sp.radius(z), 40001)
    power = np.trapezoid(2 * np.pi * rho * sp.beam_intensity(rho, z), rho)
    assert power == pytest.approx(0.1 * sp.transmission, rel=2e-3)


def test_large_aperture_is_the_gaussian_beam():
    w0, z = 1e-3, 53.9
    sp = profile(30e-3, w0, z)
    z_r = np.pi * w0**2 / LAM
    w = w0 * np.sqrt(1 + (z / z_r) ** 2)
    rho = np.linspace(0, 3 * w, 301)
    gauss = 2 * 0.1 / (np.pi * w**2) * np.exp(-2 * rho**2 / w**2)
    np.testing.assert_allclose(sp.beam_intensity(rho, z), gauss, rtol=1e-8, atol=1e-10 * gauss[0])


def test_small_aperture_far_field_is_airy():
    """Uniformly lit aperture (w0 >> a), Fresnel number a^2/(lam z) << 1: [2 J1(v)/v]^2."""
    a, z = 0.2e-3, 53.9
    sp = profile(a, 0.2, z)
    k = 2 * np.pi / LAM
    rho = np.linspace(1e-6, 0.5, 400)
    v = k * a * rho / z
    airy = (2 * j1(v) / v) ** 2
    got = sp.beam_intensity(rho, z) / sp.beam_intensity(np.zeros(1), z)[0]
    np.testing.assert_allclose(got, airy, atol=2e-4)


@pytest.mark.parametrize("theta_deg", [0.0, 45.0, 85.0])
def test_oblique_incidence_elongates_and_keeps_power(theta_deg):
    z = 20.0
    th = np.radians(theta_deg)
    spot = np.zeros(3)
    laser = spot + z * np.array([np.sin(th), 0.0, np.cos(th)])
    sp = profile(2.5e-3, 1e-3, z, laser=laser)
    nodes = sp.nodes(spot, 16)
    assert nodes.weights.sum() == pytest.approx(0.1 * sp.transmission, rel=1e-3)
    assert np.allclose(nodes.points[:, 2], 0.0, atol=1e-12)
    d = nodes.points - spot
    mxx = np.sum(nodes.weights * d[:, 0] ** 2)
    myy = np.sum(nodes.weights * d[:, 1] ** 2)
    assert mxx / myy == pytest.approx(1 / np.cos(th) ** 2, rel=1e-3)
    # the irradiance on the wall integrates to the same power
    r = sp.radius(z)
    u = np.linspace(-4 * r / np.cos(th), 4 * r / np.cos(th), 801)
    v = np.linspace(-4 * r, 4 * r, 401)
    uu, vv = np.meshgrid(u, v)
    pts = np.stack([uu.ravel(), vv.ravel(), np.zeros(uu.size)], axis=1)
    e = sp.irradiance(spot, pts).reshape(uu.shape)
    total = np.trapezoid(np.trapezoid(e, u, axis=1), v)
    assert total == pytest.approx(0.1 * sp.transmission, rel=2e-3)


def test_point_spot_error_scales_with_spot_size_over_distance():
    """The extended spot differs from the point by O((R/d)^2): halving R quarters it."""
    errs = []
    for waist in (4e-3, 2e-3):  # at z = 1 m the spot radius is ~ the waist
        cfgs = [
            small_cfg(
                **{
                    "scene.laser.profile": p,
                    "scene.laser.waist_radius": waist,
                    "scene.laser.aperture_diameter": 10 * waist,
                    "scene.laser.position": [0.5, -0.2, 1.0],
                    "scene.occluder.enabled": False,
                    "scene.target.distance": 0.1,
                    "scene.target.size": [0.1, 0.1],
                }
            )
            for p in ("point", "diffraction")
        ]
        y0, y1 = (
            transport_for(c, dtype="float64", spot_order=12).render(np.ones(16)).numpy()
            for c in cfgs
        )
        errs.append(np.linalg.norm(y1 - y0) / np.linalg.norm(y0))
    assert errs[0] / errs[1] == pytest.approx(4.0, rel=0.1)
    assert errs[0] < 0.05


def test_default_scene_point_spot_is_accurate_to_1e3():
    y = {}
    for p in ("point", "diffraction"):
        cfg = small_cfg(**{"scene.laser.profile": p})
        y[p] = transport_for(cfg, dtype="float64").render(np.ones(16)).numpy()
    rel = np.linalg.norm(y["diffraction"] - y["point"]) / np.linalg.norm(y["point"])
    assert 0 < rel < 1e-3


@pytest.mark.parametrize("z", [1.0, 53.9, 1500.0])
def test_edge_halo_asymptote_matches_the_fresnel_integral(z):
    """Beyond halo_radius the closed-form edge term replaces the integral: same ring-averaged
    level (2% measured; 5% asserted) just past the switch."""
    sp = profile(2.5e-3, 1e-3, z)
    rho = np.linspace(1.2, 3.0, 200) * sp.halo_radius(z)
    exact, asymptote = sp._fresnel(rho, z), sp._edge_halo(rho, z)
    assert asymptote.mean() / exact.mean() == pytest.approx(1.0, abs=0.05)
    whole = sp.beam_intensity(rho, z)
    np.testing.assert_array_equal(whole, asymptote)
