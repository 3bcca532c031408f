"""AnalyticTransport against independent quadratures, and its invariants."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from conftest import small_cfg, transport_for

from nlos_render.scene.geometry import Scene


def brute_force_radiometric(
    scene: Scene, spot: np.ndarray, power: float, pixel: np.ndarray, cell: int, m: int = 400
) -> float:
    """L(w) for one point spot, one pixel centre and one unit cell, by an m x m midpoint rule
    over the cell, with every cosine from normalised vectors (no shared code); the target BRDF
    is albedo/pi plus the scene's normalised Phong lobe about the mirror direction."""
    ax = scene.cell_axes
    t = (np.arange(m) + 0.5) / m - 0.5
    pts = (scene.cells[cell] + t[:, None, None] * ax[0] + t[None, :, None] * ax[1]).reshape(-1, 3)
    n_w, n_t = np.array([0.0, 0.0, 1.0]), scene.target_normal
    to_x = (pts - spot) / np.linalg.norm(pts - spot, axis=1, keepdims=True)
    to_w = (pixel - pts) / np.linalg.norm(pixel - pts, axis=1, keepdims=True)
    cos_s, cos_in = np.maximum(to_x @ n_w, 0), np.maximum(-(to_x @ n_t), 0)
    cos_out, cos_w = np.maximum(to_w @ n_t, 0), np.maximum(-(to_w @ n_w), 0)
    e_x = (scene.wall_albedo / np.pi) * power * cos_s * cos_in / np.sum((pts - spot) ** 2, 1)
    mirror = 2.0 * ((-to_x) @ n_t)[:, None] * n_t + to_x  # incoming direction mirrored about n_t
    cos_a = np.maximum(np.sum(mirror * to_w, axis=1), 0.0)
    ks, n = scene.target_specular, scene.target_shininess
    brdf = scene.target_albedo / np.pi + ks * (n + 2) / (2 * np.pi) * cos_a**n
    radiance_x = brdf * e_x
    total = np.sum(radiance_x * cos_out * cos_w / np.sum((pixel - pts) ** 2, 1))
    e_w = total * scene.cell_area / len(pts)
    return scene.wall_albedo / np.pi * e_w


@pytest.mark.parametrize(
    "overrides",
    [
        {},
        {"scene.target.distance": 0.15},
        {"scene.target.yaw": 25.0, "scene.target.pitch": -10.0},
        {"scene.target.specular": 0.15, "scene.target.shininess": 20.0},
        {"scene.target.specular": 0.2, "scene.target.shininess": 5.0, "scene.target.yaw": 20.0},
    ],
)
def test_radiometric_matches_brute_force(overrides):
    cfg = small_cfg(**overrides)
    tr = transport_for(cfg, dtype="float64", cell_order=8)
    A = tr.basis().numpy()
    sc = tr.scene
    pix = sc.pixel_centers()
    power = sc.laser_power * tr.spot.transmission
    for l, (r, c), j in [(0, (0, 0), 0), (4, (7, 9), 5), (8, (15, 3), 15)]:
        ref = brute_force_radiometric(sc, sc.spots[l], power, pix[r, c], j)
        assert A[l, r, c, j] == pytest.approx(ref, rel=2e-4)


def test_render_equals_basis_times_f_and_adjoint(rng):
    tr = transport_for(small_cfg(), dtype="float64")
    A = tr.basis()
    f = rng.random(tr.scene.n_cells) * (rng.random(tr.scene.n_cells) > 0.4)
    y = tr.render(f)
    torch.testing.assert_close(y, A @ torch.as_tensor(f), rtol=1e-12, atol=0)
    v = torch.as_tensor(rng.standard_normal(y.shape))
    lhs = float((tr.A(f) * v).sum())
    rhs = float(tr.A_adjoint(v) @ torch.as_tensor(f))
    assert lhs == pytest.approx(rhs, rel=1e-10)


def test_linearity(rng):
    tr = transport_for(small_cfg(), dtype="float64")
    f1, f2 = rng.random(16), rng.random(16)
    a, b = 0.3, 1.7
    torch.testing.assert_close(
        tr.render(a * f1 + b * f2), a * tr.render(f1) + b * tr.render(f2), rtol=1e-12, atol=1e-25
    )


def test_chunking_does_not_change_the_result():
    cfg = small_cfg()
    whole = transport_for(cfg, dtype="float64").basis()
    tiny = transport_for(cfg, dtype="float64", chunk_elements=50).basis()
    torch.testing.assert_close(whole, tiny, rtol=1e-13, atol=0)


def test_inverse_square_scaling_with_target_distance():
    """Scale the whole layout about the origin by s (cosines unchanged): E at a cell ~ s^-2,
    the wall irradiance from a cell of area ~ s^2 at range ~ s adds s^0, so radiance ~ s^-2."""
    base = {
        "scene.camera.position": [0.7, 0.0, 50.0],
        "scene.laser.position": [0.5, -0.2, 50.0],
        "scene.wall.width": 6.0,
        "scene.wall.height": 4.0,
    }
    vals = []
    for s in (1.0, 2.0):
        cfg = small_cfg(
            **base,
            **{
                "scene.camera.fov_center": [0.7 * s, 0.0],
                "scene.camera.fov_size": [0.6 * s] * 2,
                "scene.scan.center": [-0.6 * s, 0.0],
                "scene.scan.spacing": [0.1 * s] * 2,
                "scene.target.distance": 0.5 * s,
                "scene.target.size": [0.4 * s] * 2,
                "scene.occluder.enabled": False,
            },
        )
        vals.append(transport_for(cfg, dtype="float64", cell_order=4).basis().numpy())
    np.testing.assert_allclose(vals[1], vals[0] / 4.0, rtol=1e-10)


def test_inverse_square_in_target_distance_far_field():
    """Board far from a small layout: each leg ~ 1/d^2 and the cosines -> 1, so y ~ d^-4."""
    far = {
        "scene.scan.center": [0.0, 0.0],
        "scene.scan.spacing": [0.01, 0.01],
        "scene.camera.fov_center": [0.0, 0.0],
        "scene.camera.fov_size": [0.02, 0.02],
        "scene.laser.position": [0.0, -0.5, 50.0],
        "scene.camera.position": [0.3, 0, 50.0],
        "scene.target.size": [0.02, 0.02],
        "scene.occluder.enabled": False,
    }
    y = [
        float(
            transport_for(small_cfg(**far, **{"scene.target.distance": d}), dtype="float64")
            .render(np.ones(16))
            .mean()
        )
        for d in (4.0, 8.0)
    ]
    assert y[0] / y[1] == pytest.approx(16.0, rel=1e-4)


def test_symmetry_of_a_mirror_symmetric_layout():
    """Everything symmetric about x = 0: the stack of spot l equals the mirrored stack of the
    mirrored spot."""
    cfg = small_cfg(
        **{
            "scene.scan.center": [0.0, 0.5],
            "scene.camera.fov_center": [0.0, -0.5],
            "scene.camera.fov_size": [0.4, 0.4],
            "scene.target.distance": 0.4,
            "scene.laser.position": [0.0, 0.6, 53.9],
            "scene.camera.position": [0.0, -0.6, 53.9],
            "scene.occluder.enabled": False,
        }
    )
    tr = transport_for(cfg, dtype="float64", cell_order=3)
    A = tr.basis().numpy().reshape(9, 16, 16, 4, 4)
    sc = tr.scene
    mirror = {}
    for l, p in enumerate(sc.spots):
        mirror[l] = int(np.argmin(np.linalg.norm(sc.spots - p * [-1, 1, 1], axis=1)))
    for l, m in mirror.items():
        np.testing.assert_allclose(A[l], A[m][:, ::-1, :, ::-1], rtol=1e-10)


def test_float32_agrees_with_float64():
    cfg = small_cfg()
    a32 = transport_for(cfg, dtype="float32").basis().double()
    a64 = transport_for(cfg, dtype="float64").basis()
    assert float((a32 - a64).abs().max() / a64.abs().max()) < 1e-5


def test_cell_quadrature_converges():
    cfg = small_cfg(**{"scene.target.distance": 0.2})
    ref = transport_for(cfg, dtype="float64", cell_order=12).basis()
    errs = [
        float(
            (transport_for(cfg, dtype="float64", cell_order=n).basis() - ref).abs().max()
            / ref.abs().max()
        )
        for n in (1, 2, 4)
    ]
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 1e-5


def test_paper_form_reduces_to_its_equation_by_hand():
    """One cell (order 1), one point spot, one pixel: Eq. 6 evaluated by hand."""
    ka_t, kd_t, ks_t, g_t = 0.1, 0.7, 0.3, 5.0
    ka_w, kd_w, ks_w, g_w = 0.05, 0.8, 0.2, 3.0
    K = 2.0
    cfg = small_cfg(
        **{
            "scene.target.cells": [1, 1],
            "scene.scan.grid": [1, 1],
            "scene.camera.resolution": [1, 1],
            "transport.form": "paper",
        }
    )
    tr = transport_for(
        cfg,
        dtype="float64",
        cell_order=1,
        pixel_order=1,
        K=K,
        target_phong=(ka_t, kd_t, ks_t, g_t),
        wall_phong=(ka_w, kd_w, ks_w, g_w),
    )
    sc = tr.scene
    l, x, w, p = sc.spots[0], sc.cells[0], sc.pixel_centers()[0, 0], sc.camera_position
    n_x, n_w = sc.target_normal, np.array([0.0, 0.0, 1.0])

    def angle_cos(a, b):
        return float(a @ b / np.linalg.norm(a) / np.linalg.norm(b))

    def D(src, dst, n):
        return angle_cos(src - dst, n) / (K * np.sum((src - dst) ** 2))

    def rho(src, at, out, n, ka, kd, ks, g):
        u = (src - at) / np.linalg.norm(src - at)
        mirror = 2 * n * angle_cos(src - at, n) - u
        return ka + kd * angle_cos(src - at, n) + ks * max(angle_cos(out - at, mirror), 0) ** g

    I_l = sc.laser_power * tr.spot.transmission
    expected = (
        rho(x, w, p, n_w, ka_w, kd_w, ks_w, g_w)
        * D(x, w, n_w)
        * rho(l, x, w, n_x, ka_t, kd_t, ks_t, g_t)
        * D(l, x, n_x)
        * I_l
        * sc.cell_area
    )
    assert float(tr.basis()[0, 0, 0, 0]) == pytest.approx(expected, rel=1e-12)
    assert float(tr.render(np.ones(1))[0, 0, 0]) == pytest.approx(expected, rel=1e-12)


def test_paper_specular_block_matches_basis_and_render(rng):
    cfg = small_cfg(**{"transport.form": "paper"})
    tr = transport_for(
        cfg, dtype="float64", target_phong=(0.0, 0.5, 0.5, 20.0), wall_phong=(0.0, 1.0, 0.3, 10.0)
    )
    assert not tr.separable
    f = rng.random(16)
    torch.testing.assert_close(tr.render(f), tr.basis() @ torch.as_tensor(f), rtol=1e-11, atol=0)


def test_paper_and_radiometric_differ_by_the_documented_cosines():
    """With Ka = Ks = 0, Kd = 1, K = 1: paper / radiometric = pi^3 cos_in cos_w / (rho_w^2 rho_t
    cos_s cos_out) for a one-node cell, one spot, one pixel: the paper drops both emission
    cosines and squares both incidence cosines."""
    over = {
        "scene.target.cells": [1, 1],
        "scene.scan.grid": [1, 1],
        "scene.camera.resolution": [1, 1],
    }
    rad = transport_for(small_cfg(**over), dtype="float64", cell_order=1)
    pap = transport_for(
        small_cfg(**over, **{"transport.form": "paper"}), dtype="float64", cell_order=1
    )
    sc = rad.scene
    s, x, w = sc.spots[0], sc.cells[0], sc.pixel_centers()[0, 0]
    u_sx, u_xw = (x - s) / np.linalg.norm(x - s), (w - x) / np.linalg.norm(w - x)
    cos_s, cos_in = u_sx[2], -(sc.target_normal @ u_sx)
    cos_out, cos_w = sc.target_normal @ u_xw, -u_xw[2]
    ratio = float(pap.basis()[0, 0, 0, 0] / rad.basis()[0, 0, 0, 0])
    expected = np.pi**3 * cos_in * cos_w / (sc.wall_albedo**2 * sc.target_albedo * cos_s * cos_out)
    assert ratio == pytest.approx(expected, rel=1e-12)


def test_singular_values_match_dense_svd():
    tr = transport_for(small_cfg(), dtype="float64", chunk_elements=300)
    sv = tr.singular_values()
    A = tr.basis().numpy()
    dense = np.linalg.svd(A.reshape(-1, A.shape[-1]), compute_uv=False)
    np.testing.assert_allclose(sv["all"], dense, rtol=1e-9)
    one = np.linalg.svd(A[4].reshape(-1, A.shape[-1]), compute_uv=False)
    np.testing.assert_allclose(sv["per_spot"][4], one, rtol=1e-9)
    assert sv["all"][0] / sv["all"][-1] > 1e3  # the ill-conditioning the paper argues from


def test_bitwise_identical_across_thread_counts():
    cfg = small_cfg()
    f = np.linspace(0.0, 1.0, 16)
    results = []
    before = torch.get_num_threads()
    try:
        for n in (1, 2):
            torch.set_num_threads(n)
            tr = transport_for(cfg)
            results.append((tr.basis().numpy().tobytes(), tr.render(f).numpy().tobytes()))
    finally:
        torch.set_num_threads(before)
    assert results[0] == results[1]


def test_a_binned_pixel_is_rendered_as_its_mean():
    """A binned camera's stack value is the mean over its sensor pixels: the default pixel
    quadrature (transport.pixel_order=0) takes 2 x 2 nodes there and matches the mean over a
    64 px render (4 x 4 nodes a pixel) 100x better than the pixel's centre does; unbinned it
    stays the centre."""
    f = np.random.default_rng(3).uniform(size=16)
    fine = transport_for(small_cfg(**{"scene.camera.resolution": [64, 64]}), pixel_order=4)
    y = fine.render(f)
    mean = y.reshape(y.shape[0], 16, 4, 16, 4).mean(dim=(2, 4))
    binned = small_cfg(**{"scene.camera.resolution": [16, 16], "scene.camera.binning": 4})
    assert transport_for(binned).pixel_order == 2
    assert transport_for(small_cfg(**{"scene.camera.resolution": [16, 16]})).pixel_order == 1
    centre = (transport_for(binned, pixel_order=1).render(f) - mean).abs().max() / mean.max()
    two = (transport_for(binned).render(f) - mean).abs().max() / mean.max()
    assert 1e-6 < float(centre) < 1e-3 and float(two) < float(centre) / 100, (centre, two)


def test_pixel_centre_value_is_the_mean_over_a_binned_pixel():
    """The pixel centre (transport.pixel_order=1) is close to the mean over a pixel: the images
    are smooth on the pixel scale, to < 1e-3 of the peak (not close enough for a binned stack
    against its noise: the test above)."""
    f = np.random.default_rng(3).uniform(size=16)
    coarse = transport_for(small_cfg(**{"scene.camera.resolution": [16, 16]})).render(f)
    fine = transport_for(small_cfg(**{"scene.camera.resolution": [64, 64]})).render(f)
    L = coarse.shape[0]
    mean = fine.reshape(L, 16, 4, 16, 4).mean(dim=(2, 4))
    rel = (mean - coarse).abs().max() / coarse.abs().max()
    assert 0 < float(rel) < 1e-3
