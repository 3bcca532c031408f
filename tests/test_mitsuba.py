"""Path-traced stacks against the radiometric closed form, statistically."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import small_cfg

from nlos_render.config import ConfigError
from nlos_render.mitsuba.transport import MitsubaTransport
from nlos_render.transport.analytic import AnalyticTransport
from nlos_render.transport.crosscheck import agreement

SCENE = {"scene.scan.grid": [2, 2], "scene.camera.resolution": [32, 32]}
F = np.zeros(16)
F[[1, 6, 11]] = 1.0
F[12] = 0.5


class DroppedCosine(AnalyticTransport):
    """A deliberately wrong closed form: the spot's emission cosine is left out."""

    def _incoming_cells(self, cells):
        sc = self.scene
        d = self._x[cells][:, None, None] - self._s[None, :, :, None]
        r2 = (d * d).sum(-1)
        cos_in_r = np.maximum(-(d @ sc.target_normal), 0.0)
        g = np.sqrt(r2) * cos_in_r / r2**2  # cos_s * r replaced by r
        gin = np.einsum("ls,jlsq->jlq", self._omega, g) * self._a[cells, None, :]
        return sc.wall_albedo**2 * sc.target_albedo / np.pi**3 * gin


@pytest.fixture(scope="module")
def renders():
    out = {}
    for profile in ("point", "diffraction"):
        cfg = small_cfg(**SCENE, **{"scene.laser.profile": profile})
        mt = MitsubaTransport.from_config(cfg, spp=32)
        out[profile] = (cfg, np.stack([mt.render(F, seed=100 + k) for k in range(16)]))
    return out


@pytest.mark.parametrize("profile", ["point", "diffraction"])
def test_targeted_estimator_agrees_with_radiometric_closed_form(renders, profile):
    cfg, samples = renders[profile]
    ref = AnalyticTransport.from_config(cfg, dtype="float64", cell_order=6).render(F).numpy()
    result = agreement(samples, ref)
    assert result.passed, str(result)


def test_cross_check_fails_for_a_dropped_cosine(renders):
    cfg, samples = renders["point"]
    wrong = DroppedCosine.from_config(cfg, dtype="float64", cell_order=6).render(F).numpy()
    result = agreement(samples, wrong)
    assert not result.passed, str(result)
    assert result.max_abs_z > 3 * result.z_bound


def test_cross_check_catches_a_half_percent_global_bias(renders):
    """No pixel shows it (per-pixel noise ~5%); the pooled test does. (The 0.2% spawn-offset
    bias the estimator once had needed ~100x more samples: benchmarks, not CI.)"""
    cfg, samples = renders["point"]
    ref = AnalyticTransport.from_config(cfg, dtype="float64", cell_order=6).render(F).numpy()
    result = agreement(samples, ref * 1.005)
    assert not result.passed, str(result)


def test_same_seed_same_bytes_and_seeds_differ(renders):
    cfg, samples = renders["point"]
    mt = MitsubaTransport.from_config(cfg, spp=32)
    again = mt.render(F, seed=100)
    assert again.tobytes() == samples[0].tobytes()
    assert not np.array_equal(samples[0], samples[1])


def test_stack_layout_matches_analytic_spot_order(renders):
    """Spot l of the rendered stack is spot l of the analytic one (brightest spot agrees)."""
    cfg, samples = renders["point"]
    ref = AnalyticTransport.from_config(cfg).render(F).numpy()
    assert samples.shape[1:] == ref.shape
    np.testing.assert_array_equal(
        samples.mean(0).mean((1, 2)).argsort(), ref.mean((1, 2)).argsort()
    )


@pytest.fixture(scope="module")
def path_renders():
    """Stock path tracer, 2x2 spots, occluder in the scene, with and without background
    subtraction (8 seeds each, 256 spp)."""
    cfg = small_cfg(**SCENE)
    out = {"cfg": cfg}
    for background in ("none", "subtract"):
        mt = MitsubaTransport.from_config(cfg, spp=256, estimator="path", background=background)
        out[background] = np.stack([mt.render(F, seed=200 + k) for k in range(8)])
    return out


def test_path_with_background_subtraction_agrees_with_closed_form(path_renders):
    """Depth 3 minus the target-free render leaves the three-bounce signal (the target's shadow
    on the occluder's light is below this test's resolution: it is in the benchmark)."""
    cfg = path_renders["cfg"]
    ref = AnalyticTransport.from_config(cfg, dtype="float64", cell_order=6).render(F).numpy()
    result = agreement(path_renders["subtract"], ref)
    assert result.passed, str(result)


def test_path_without_subtraction_sees_the_occluders_light(path_renders):
    """Light reflected by the occluder reaches the wall whatever the target: the raw path
    stack is brighter than the closed form by far more than its noise."""
    cfg = path_renders["cfg"]
    ref = AnalyticTransport.from_config(cfg, dtype="float64", cell_order=6).render(F).numpy()
    raw = agreement(path_renders["none"], ref)
    assert not raw.passed and raw.pooled_z > 3 * raw.pooled_bound, str(raw)


def test_subtracting_an_empty_target_is_exactly_zero():
    cfg = small_cfg(**SCENE)
    mt = MitsubaTransport.from_config(cfg, spp=4, estimator="path", background="subtract")
    assert not np.any(mt.render(np.zeros(16)))


def test_background_subtraction_needs_the_path_estimator():
    with pytest.raises(ConfigError, match="transport.background='subtract'"):
        small_cfg(**{"transport.kind": "mitsuba", "transport.background": "subtract"})


@pytest.mark.parametrize("shininess", [5.0, 60.0])
def test_specular_target_agrees_with_the_phong_closed_form(shininess):
    """nlos_phong cells (targeted estimator) vs the radiometric closed form with the same
    normalised lobe; the Lambertian closed form (lobe dropped) is rejected."""
    spec = {"scene.target.specular": 0.15, "scene.target.shininess": shininess}
    cfg = small_cfg(**SCENE, **spec)
    mt = MitsubaTransport.from_config(cfg, spp=32)
    samples = np.stack([mt.render(F, seed=400 + k) for k in range(12)])
    ref = AnalyticTransport.from_config(cfg, dtype="float64", cell_order=8).render(F).numpy()
    result = agreement(samples, ref)
    assert result.passed, str(result)
    lambertian = AnalyticTransport.from_config(small_cfg(**SCENE), dtype="float64", cell_order=8)
    assert not agreement(samples, lambertian.render(F).numpy()).passed


def test_targeted_basis_agrees_with_the_closed_form_basis():
    """One scene load, one pass per cell (no recompiles): every column A_j within noise."""
    cfg = small_cfg(**SCENE)
    mt = MitsubaTransport.from_config(cfg, spp=16)
    samples = np.stack([mt.basis(seed=k) for k in range(6)])  # (K, L, H, W, J)
    ref = AnalyticTransport.from_config(cfg, dtype="float64", cell_order=6).basis().numpy()
    result = agreement(
        np.moveaxis(samples, -1, 1).reshape(6, -1, 32, 32),
        np.moveaxis(ref, -1, 0).reshape(-1, 32, 32),
    )
    assert result.passed, str(result)


def test_basis_needs_the_targeted_estimator():
    cfg = small_cfg(**SCENE)
    with pytest.raises(ConfigError, match="transport.estimator='path'"):
        MitsubaTransport.from_config(cfg, estimator="path").basis()


@pytest.mark.parametrize("estimator", ["targeted", "path"])
def test_no_kernel_is_compiled_again_for_new_seeds_targets_or_spots(estimator):
    """Dr.Jit's kernel history: after a first stack, another seed and another target (and, for
    path, every spot of the stack) reuse the compiled kernels."""
    import drjit as dr

    cfg = small_cfg(**SCENE, **{"scene.laser.profile": "diffraction"})
    mt = MitsubaTransport.from_config(cfg, spp=4, estimator=estimator)
    mt.render(F, seed=1)
    other = np.zeros(16)
    other[[0, 5, 9, 14]] = 1.0
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        dr.kernel_history_clear()
        mt.render(other, seed=2)
        history = dr.kernel_history()
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    launched = [k for k in history if k.get("type") == dr.KernelType.JIT]
    assert launched, "no kernel launched"
    assert not [k for k in launched if not k.get("cache_hit", False)]


def test_the_scene_blocks_occluder_light_where_the_model_board_does():
    """Segments wall -> occluder, cast in the loaded scene of a cell target (Mitsuba's
    ray_test), are blocked exactly where the radiosity model's board blocks them: the cells
    tile the board, so no separate board lies behind them. A board 1 mm behind the cells (the
    scene before, which took ~0.26% of the 0.3 m scene's interreflection) disagrees on
    ~0.2% of these segments (measured: 0 and 45 of 20 000)."""
    from nlos_render.mitsuba.variant import mitsuba
    from nlos_render.scene.geometry import WALL_NORMAL, Rectangle
    from nlos_render.transport.interreflection import transfer

    mi = mitsuba()
    cfg = small_cfg(**{"scene.target.distance": 0.3})
    mt = MitsubaTransport.from_config(cfg, spp=1)
    sc = mt.scene
    rng = np.random.default_rng(5)
    n = 20_000
    o = sc.occluder
    occ = o.center + rng.uniform(-1, 1, (n, 1)) * o.half_u + rng.uniform(-1, 1, (n, 1)) * o.half_v
    wall = np.column_stack([rng.uniform(-0.7, 0.7, (n, 2)), np.zeros(n)])
    d = occ - wall
    dist = np.linalg.norm(d, axis=1)
    u = d / dist[:, None]
    start = wall + 1e-5 * u  # off the wall's (and the spots') surface
    ray = mi.Ray3f(mi.Point3f(*start.T), mi.Vector3f(*u.T))
    ray.maxt = mi.Float(dist * (1 - 1e-4))
    scene = mt.loaded_scene(np.zeros(sc.n_cells))
    blocked = np.asarray(scene.ray_test(ray), dtype=bool)

    def model(board):  # the segments the model's board cuts (the diagonal of each chunk)
        g = [
            np.diag(transfer(wall[c], occ[c], WALL_NORMAL, -WALL_NORMAL, [board]))
            for c in np.array_split(np.arange(n), n // 1000)
        ]
        return np.concatenate(g) == 0

    assert 0.2 < blocked.mean() < 0.8  # the sample straddles the board's shadow
    exact = np.sum(blocked != model(sc.board))
    assert exact <= 2, exact
    b = sc.board
    behind = Rectangle(b.center - 1e-3 * np.asarray(sc.target_normal), b.half_u, b.half_v)
    shifted = np.sum(blocked != model(behind))
    assert shifted > 25, shifted
