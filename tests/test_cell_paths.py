"""The cell_paths estimator (every path through a lit cell, the occluder's relay included)
against the radiosity closed form truncated at the same depth, statistically."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import small_cfg

from nlos_render.config import ConfigError
from nlos_render.mitsuba.cell_paths import integrator_dict
from nlos_render.mitsuba.shared_paths import SHARED_FRACTIONS
from nlos_render.mitsuba.transport import CLOSED_ORDERS, MitsubaTransport
from nlos_render.transport.analytic import AnalyticTransport
from nlos_render.transport.crosscheck import agreement, paired_agreement

# board 0.1 m from the wall: the orders after three bounces are ~40% of the light
SCENE = {"scene.target.distance": 0.1, "scene.camera.resolution": [8, 8]}
F = np.zeros(16)
F[[0, 5, 6, 9, 15]] = 1.0
DEPTH = 5  # one extra wall bounce: transport.orders=1


@pytest.fixture(scope="module")
def setup():
    cfg = small_cfg(**SCENE)
    mt = MitsubaTransport.from_config(
        cfg, estimator="cell_paths", max_depth=DEPTH, spp=64, sampler="independent"
    )
    samples = np.stack([mt.render(F, seed=10 + k) for k in range(8)])
    model = AnalyticTransport.from_config(cfg, dtype="float64", orders=-1)
    return cfg, samples, model


def test_cell_paths_agrees_with_the_radiosity_model_at_its_depth(setup):
    _, samples, model = setup
    ref = model.with_orders((DEPTH - 3) // 2).render(F).numpy()
    result = agreement(samples, ref)
    assert result.passed, str(result)
    totals = samples.sum((1, 2, 3))
    se = totals.std(ddof=1) / np.sqrt(len(totals))
    assert abs(totals.mean() - ref.sum()) < 4 * se, (totals.mean(), ref.sum(), se)


def test_the_same_renders_tell_the_depths_apart(setup):
    """The power of the test above: the three-bounce form (30% less light) fails it, and the
    next order (depth 7, 4.5% more light) lies > 4 standard errors from the depth-5 renders."""
    _, samples, model = setup
    three = model.with_orders(0).render(F).numpy()
    totals = samples.sum((1, 2, 3))
    se = totals.std(ddof=1) / np.sqrt(len(totals))
    assert totals.mean() - three.sum() > 10 * se, (totals.mean(), three.sum(), se)
    assert not agreement(samples, three).passed
    seven = model.with_orders(2).render(F).numpy()
    assert seven.sum() - totals.mean() > 4 * se, (totals.mean(), seven.sum(), se)


def test_the_shared_renders_sampling_keeps_the_expectation_and_cuts_the_variance(setup):
    """cell_choice "seen" (a cell by its form factor from the vertex) at the shared render's
    fractions estimates what the default sampling does (the model at its depth), on F and on a
    grey F (the albedo pmf's path), at a lower variance per pixel (measured 0.52 of the
    default's for F here: the wall under the board sees the cell above it best)."""
    cfg, samples, model = setup
    mt = MitsubaTransport.from_config(
        cfg, estimator="cell_paths", max_depth=DEPTH, spp=64, sampler="independent"
    )
    mt.sampling = {"fractions": SHARED_FRACTIONS, "cell_choice": "seen"}
    grey = F * np.linspace(0.3, 1.0, F.size)
    ref = model.with_orders((DEPTH - 3) // 2)
    for f in (F, grey):
        seen = np.stack([mt.render(f, seed=30 + k) for k in range(8)])
        expect = ref.render(f).numpy()
        assert agreement(seen, expect).passed
        totals = seen.sum((1, 2, 3))
        se = totals.std(ddof=1) / np.sqrt(len(totals))
        assert abs(totals.mean() - expect.sum()) < 4 * se
        if f is F:
            ratio = seen.var(axis=0, ddof=1).mean() / samples.var(axis=0, ddof=1).mean()
            assert ratio < 0.75, ratio
    with pytest.raises(ValueError, match="cell_choice='nearest'"):
        integrator_dict(25, DEPTH, [0, 0, 0.1], [0, 0, -1], 1e-4, None, None, cell_choice="nearest")


def renders(cfg, three_bounce, k=8, depth=DEPTH):
    """k renders of F (seeds 10.., 64 spp), (k, L, H, W)."""
    mt = MitsubaTransport.from_config(
        cfg,
        estimator="cell_paths",
        max_depth=depth,
        spp=64,
        sampler="independent",
        three_bounce=three_bounce,
    )
    return np.stack([mt.render(F, seed=10 + i) for i in range(k)])


@pytest.mark.parametrize("distance", [0.1, 0.3])
def test_the_closed_three_bounce_agrees_with_every_path_traced(setup, distance):
    """three_bounce=closed (the three-bounce paths from the closed form, the longer ones traced)
    estimates what tracing every path does: per pixel, pooled and NMSE, against independent
    renders. At 0.3 m, where the three-bounce light dominates, it removes most of the noise
    (measured: the per-pixel variance 6.7x lower; at 0.1 m 1.4x)."""
    cfg = small_cfg(**{**SCENE, "scene.target.distance": distance})
    traced = setup[1] if distance == 0.1 else renders(cfg, "traced")
    closed = renders(cfg, "closed")
    result = paired_agreement(closed, traced)
    assert result.passed, str(result)
    if distance == 0.3:
        ratio = traced.var(0, ddof=1).mean() / closed.var(0, ddof=1).mean()
        assert ratio > 3.0, ratio


def test_at_three_bounces_the_closed_estimator_traces_nothing():
    """max_depth 3 leaves only the paths the closed form replaces: the stack is the closed form,
    to float32 rounding, whatever the seed; and the closed form's quadrature (CLOSED_ORDERS)
    lies within 1e-5 of the brightest pixel of orders (8, 8, 24) (measured: 1.1e-8 here, 3e-6
    in the attainable scene)."""
    cfg = small_cfg(**SCENE)
    mt = MitsubaTransport.from_config(
        cfg, estimator="cell_paths", max_depth=3, three_bounce="closed"
    )
    closed = mt.closed_form().render(F).numpy()
    for seed in (1, 2):
        np.testing.assert_allclose(mt.render(F, seed=seed), closed, rtol=1e-6, atol=0)
    fine = (
        AnalyticTransport(
            mt.scene, mt.spot, dtype="float64", cell_order=6, pixel_order=6, spot_order=16
        )
        .render(F)
        .numpy()
    )
    assert CLOSED_ORDERS == (4, 4, 12)
    assert np.abs(closed - fine).max() < 1e-5 * fine.max()


def test_a_wall_to_cell_step_weighs_the_segment_not_the_offset_ray():
    """One lit cell, board 0.1 m away, every three-bounce path traced (max_depth 3): the total
    is the closed form's within 0.1% (measured 0.99968 +- 0.00007; the targeted estimator
    0.99970 +- 0.00014). Mitsuba lifts the traced ray's origin ~1e-4 m off the wall; the two
    cosines taken along that ray instead of the segment wall -> cell read 0.997 here (each
    short by offset / distance: measured 0.99697 +- 0.00007), > 10 standard errors and 2x the
    tolerance away."""
    cfg = small_cfg(**{"scene.target.distance": 0.1})
    f = np.zeros(16)
    f[5] = 1.0
    mt = MitsubaTransport.from_config(
        cfg, estimator="cell_paths", max_depth=3, spp=512, sampler="independent"
    )
    closed = mt.closed_form().render(f).numpy().sum()
    ratio = np.array([mt.render(f, seed=10 + k).sum() / closed for k in range(4)])
    se = ratio.std(ddof=1) / np.sqrt(len(ratio))
    assert se < 2e-4, se
    assert abs(ratio.mean() - 1.0) < 1e-3, (ratio.mean(), se)


# Spots beside a board 0.1 m from the wall, their emitting rectangles ~10 cm wide (the laser
# 200 m away), no occluder: ~12% of the interreflection lands on the rectangles
BESIDE = {
    "scene.laser.profile": "diffraction",
    "scene.laser.position": [0.5, -0.2, 200.0],
    "scene.scan.grid": [3, 1],
    "scene.scan.center": [-0.26, 0.0],
    "scene.target.distance": 0.1,
    "scene.occluder.enabled": False,
    "scene.camera.resolution": [8, 8],
}


def _holes(scene, spot):
    """A wall_nodes that leaves out the spots' rectangles (negative Gauss-Legendre weights over
    each): the wall of a scene whose spot rectangles absorb."""
    from nlos_render.mitsuba.transport import spot_half_extent
    from nlos_render.transport import interreflection

    whole = interreflection.wall_nodes

    def wall_nodes(s, heights):
        pts, dA = whole(s, heights)
        parts = [(pts, dA)]
        for l, c in enumerate(scene.spots):
            (hx, hy), seg = spot_half_extent(scene, spot, l), interreflection.gauss_segment
            (x, wx), (y, wy) = seg(c[0] - hx, c[0] + hx, 6), seg(c[1] - hy, c[1] + hy, 6)
            p = np.stack(np.broadcast_arrays(x[:, None], y[None, :], 0.0), axis=-1)
            parts.append((p.reshape(-1, 3), -np.outer(wx, wy).reshape(-1)))
        return np.concatenate([p for p, _ in parts]), np.concatenate([w for _, w in parts])

    return wall_nodes


def test_the_spots_reflect_as_the_wall_they_fill(monkeypatch):
    """Light from the board that reaches a spot's emitting rectangle (it fills a hole in the
    wall mesh) reflects as on the wall: the traced interreflection (three-bounce part closed)
    matches the radiosity model's within 4 standard errors, and a wall with absorbing spot
    rectangles (the scene before: measured z = -18.5 against the model, -0.1 against this
    holed one) lies > 8 away."""
    from nlos_render.transport import interreflection

    cfg = small_cfg(**BESIDE)
    f = np.zeros(16)
    f[[0, 4, 8, 12]] = 1.0  # the column of cells beside the spots
    mt = MitsubaTransport.from_config(
        cfg,
        estimator="cell_paths",
        max_depth=5,
        spp=256,
        sampler="independent",
        three_bounce="closed",
    )
    three = mt.closed_form().render(f).numpy()
    traced = np.array([(mt.render(f, seed=10 + k) - three).sum() for k in range(8)])
    se = traced.std(ddof=1) / np.sqrt(len(traced))

    def model():
        m = AnalyticTransport.from_config(cfg, dtype="float64", orders=1)
        return float(m.render(f).numpy().sum() - m.with_orders(0).render(f).numpy().sum())

    whole = model()
    assert abs(traced.mean() - whole) < 4 * se, (traced.mean(), whole, se)
    monkeypatch.setattr(interreflection, "wall_nodes", _holes(mt.scene, mt.spot))
    holed = model()
    assert whole - holed > 8 * se, (whole, holed, se)


def test_the_closed_three_bounce_needs_cell_paths():
    with pytest.raises(ConfigError, match="transport.three_bounce"):
        MitsubaTransport.from_config(small_cfg(), estimator="targeted", three_bounce="closed")
    with pytest.raises(ConfigError, match="transport.three_bounce"):
        small_cfg(**{"transport.kind": "mitsuba", "transport.three_bounce": "closed"})
    with pytest.raises(ConfigError, match="transport.three_bounce"):
        small_cfg(
            **{
                "transport.kind": "mitsuba",
                "transport.estimator": "cell_paths",
                "transport.three_bounce": "analytic",
            }
        )
    cfg = small_cfg(
        **{
            "transport.kind": "mitsuba",
            "transport.estimator": "cell_paths",
            "transport.three_bounce": "closed",
        }
    )
    assert MitsubaTransport.from_config(cfg).to_meta()["three_bounce"] == "closed"
    # an occluder between the board and the wall the camera sees: the closed form is not exact
    blocking = small_cfg(**{"scene.occluder.center": [0.0, 0.0, 0.2]})
    with pytest.raises(ConfigError, match="occluder meets"):
        MitsubaTransport.from_config(blocking, estimator="cell_paths", three_bounce="closed")


def test_cell_paths_refuses_background_subtraction_and_meshes():
    cfg = small_cfg(**SCENE)
    with pytest.raises(ConfigError, match="transport.background"):
        MitsubaTransport.from_config(cfg, estimator="cell_paths", background="subtract")
    mt = MitsubaTransport.from_config(cfg, estimator="cell_paths", max_depth=DEPTH)
    with pytest.raises(ConfigError, match="cell targets only"):
        mt.render_mesh(None)


def test_cell_paths_refuses_low_discrepancy_samplers():
    """With ldsampler it reads 1.1% high (two protocol targets, 6 seeds each: 5-8 se)."""
    with pytest.raises(ConfigError, match="render.sampler"):
        small_cfg(
            **{
                "transport.kind": "mitsuba",
                "transport.estimator": "cell_paths",
                "render.sampler": "ldsampler",
            }
        )
    with pytest.raises(ConfigError, match="render.sampler"):
        MitsubaTransport.from_config(small_cfg(), estimator="cell_paths", sampler="ldsampler")


def test_config_accepts_cell_paths_and_names_bad_estimators():
    cfg = small_cfg(**{"transport.kind": "mitsuba", "transport.estimator": "cell_paths"})
    assert cfg.transport.estimator == "cell_paths"
    with pytest.raises(ConfigError, match="transport.estimator"):
        small_cfg(**{"transport.kind": "mitsuba", "transport.estimator": "cells"})
