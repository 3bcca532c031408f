"""The wall <-> board (and occluder) radiosity model (transport.orders): its wall quadrature
against closed forms and an independent adaptive quadrature, reciprocity, its series against
its solve, albedo and distance scaling, and the pair terms it adds."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from conftest import small_cfg
from scipy.integrate import dblquad

from nlos_render.config import ConfigError
from nlos_render.scene.geometry import WALL_NORMAL, Scene
from nlos_render.scene.spot import SpotProfile
from nlos_render.transport import interreflection
from nlos_render.transport.analytic import AnalyticTransport
from nlos_render.transport.interreflection import (
    Occluder,
    _covered,
    board_shadow,
    graded_breaks,
    transfer,
    wall_nodes,
)

FACING = -WALL_NORMAL  # a board node faces the wall


def _scene(distance: float, **overrides) -> Scene:
    cfg = small_cfg(**{"scene.target.distance": distance, **overrides})
    return Scene.from_config(cfg)


def _wall_integral(scene: Scene, x0: np.ndarray, x1: np.ndarray) -> float:
    """sum_k G(x0, w_k) G(w_k, x1) dA_k by the module's graded wall quadrature."""
    heights = np.array([x0[2], x1[2]])
    w, dA = wall_nodes(scene, heights)
    g0 = transfer(x0[None], w, FACING, WALL_NORMAL)[0]
    g1 = transfer(x1[None], w, FACING, WALL_NORMAL)[0]
    return float(np.sum(g0 * g1 * dA))


@pytest.mark.parametrize("d", [0.05, 0.1, 0.3])
def test_wall_quadrature_of_a_point_above_the_wall_is_the_closed_form(d):
    """A point facing an (effectively infinite) wall at height d: int G^2 dA = pi / (3 d^2)
    (the wall's finite size changes it by (d / R)^6, R >= 1 m: below 1e-3 here)."""
    scene = _scene(d)
    x = np.array([0.0, 0.0, d])
    exact = math.pi / (3 * d * d)
    assert _wall_integral(scene, x, x) == pytest.approx(exact, rel=1e-3)


def test_wall_quadrature_of_two_points_matches_an_adaptive_quadrature():
    """Two board points 0.2 m apart at 0.1 m and 0.15 m (a tilted board): the graded
    Gauss-Legendre panels against scipy's adaptive dblquad over the same finite wall."""
    scene = _scene(0.1)
    x0, x1 = np.array([-0.1, 0.05, 0.1]), np.array([0.1, -0.05, 0.15])
    hx, hy = scene.wall_half_size

    def integrand(y, x):
        w = np.array([x, y, 0.0])
        g = [max(p[2], 0) ** 2 / np.sum((w - p) ** 2) ** 2 for p in (x0, x1)]
        return g[0] * g[1]

    ref, err = dblquad(integrand, -hx, hx, -hy, hy, epsabs=0, epsrel=1e-8)
    assert _wall_integral(scene, x0, x1) == pytest.approx(ref, rel=1e-5)


@pytest.mark.parametrize("d", [0.1, 0.3, 0.5])
def test_cell_to_occluder_through_the_wall_matches_the_visible_wall_integrated(d, monkeypatch):
    """sum_k G(n, k) dA_k G(k, o) V(k, o), the board's shadow cutting V, for two occluder nodes
    (of a 12 x 12 rule): the exchange's (the whole wall minus the shadow's quadrature) against
    scipy's dblquad on the visible wall split into rectangles (an untilted board's shadow is
    one), the shadow inside the wall at 0.1 and 0.3 m and clipped by it at 0.5 m. The wall
    panels alone, V evaluated at their nodes (the rule before), miss the reference by > 1%."""
    monkeypatch.setattr(interreflection, "occluder_nodes", lambda scene: 12)
    scene = _scene(d)
    hx, hy = scene.wall_half_size
    spot = SpotProfile.from_config(small_cfg().scene.laser)
    ex = AnalyticTransport(scene, spot, dtype="float64", orders=1).exchange()
    n = 5  # a cell node
    x = ex.x[n]
    c = scene.board.corners
    nodes = transfer(x[None], ex.w, FACING, WALL_NORMAL)[0] * ex.dA
    worst = 0.0
    for i in (0, 100):
        o = ex.occluder.x[i]
        p = o[:2] + (c[:, :2] - o[:2]) * (o[2] / (o[2] - c[:, 2]))[:, None]
        x0, y0 = np.maximum(p.min(0), [-hx, -hy])
        x1, y1 = np.minimum(p.max(0), [hx, hy])

        def integrand(yy, xx, o=o):
            w = np.array([xx, yy, 0.0])
            return x[2] ** 2 * o[2] ** 2 / (np.sum((w - x) ** 2) * np.sum((w - o) ** 2)) ** 2

        parts = [(-hx, x0, -hy, hy), (x1, hx, -hy, hy), (x0, x1, -hy, y0), (x0, x1, y1, hy)]
        ref = sum(
            dblquad(integrand, a, b, lo, hi, epsabs=0, epsrel=1e-9)[0]
            for a, b, lo, hi in parts
            if b > a and hi > lo
        )
        got = ex.T_co[n, i] / (scene.wall_albedo / math.pi * ex.occluder.a[i])
        assert got == pytest.approx(ref, rel=1e-4), (i, got / ref)
        at_nodes = nodes @ transfer(o[None], ex.w, FACING, WALL_NORMAL, [scene.board])[0]
        worst = max(worst, abs(at_nodes / ref - 1))
    assert worst > 0.01, worst


@pytest.mark.parametrize("distance", [0.3, 0.5])
def test_the_board_shadow_is_where_the_board_blocks_and_its_rule_has_its_area(distance):
    """A tilted board (yaw 10, pitch 6 deg): wall points are blocked from an occluder node
    (``transfer``'s segment test) exactly where they lie in the projected quadrilateral, and
    the shadow's quadrature weights sum to its area on the wall (clipped there at 0.5 m)."""
    scene = _scene(distance, **{"scene.target.yaw": 10.0, "scene.target.pitch": 6.0})
    hx, hy = scene.wall_half_size
    o = scene.occluder.center + 0.6 * scene.occluder.half_u - 0.3 * scene.occluder.half_v
    q, wq = board_shadow(scene.board, o, 0.05, (hx, hy))
    c = scene.board.corners
    quad = o[:2] + (c[:, :2] - o[:2]) * (o[2] / (o[2] - c[:, 2]))[:, None]
    rng = np.random.default_rng(3)
    pts = np.column_stack([rng.uniform(-hx, hx, 4000), rng.uniform(-hy, hy, 4000), np.zeros(4000)])
    blocked = transfer(pts, o[None], WALL_NORMAL, FACING, [scene.board])[:, 0] == 0
    edges = np.roll(quad, -1, axis=0) - quad
    rel = pts[:, None, :2] - quad[None]
    cross = edges[None, :, 0] * rel[..., 1] - edges[None, :, 1] * rel[..., 0]
    inside = np.all(cross > 0, axis=1) | np.all(cross < 0, axis=1)
    assert 0.05 < inside.mean() and np.array_equal(blocked, inside)
    assert np.all(np.abs(q[:, 0]) <= hx) and np.all(np.abs(q[:, 1]) <= hy)
    area = 4 * hx * hy * inside.mean()  # Monte Carlo over the wall, against the rule's
    se = 4 * hx * hy * np.sqrt(inside.mean() * (1 - inside.mean()) / len(pts))
    assert abs(wq.sum() - area) < 4 * se, (wq.sum(), area, se)


def test_the_covered_fraction_of_rectangles_is_shapely_s_intersection_area():
    """Random convex quadrilaterals (either orientation, one with an edge 1e-13 from
    vertical, one axis-aligned) over an uneven grid of rectangles: the covered fraction by
    Green's theorem equals shapely's polygon intersection area."""
    from shapely.geometry import Polygon, box

    rng = np.random.default_rng(0)
    e = np.sort(np.concatenate([[-1.0, 1.0], rng.uniform(-1, 1, 4)]))
    D = 60
    c, r = rng.uniform(-1.5, 1.5, (D, 2)), rng.uniform(0.05, 1.5, (D, 1))
    ang = np.sort(rng.uniform(0, 2 * np.pi, (D, 4)), axis=1)
    u, v = c[:, :1] + r * np.cos(ang), c[:, 1:] + r * np.sin(ang)
    u[::3], v[::3] = u[::3, ::-1], v[::3, ::-1]  # clockwise
    u[1], v[1] = [-0.3, 0.4, 0.4, -0.3], [-0.2, -0.2, 0.7, 0.7]
    u[2], v[2] = [0.1, 0.1 + 1e-13, 0.5, 0.5], [-0.9, 0.9, 0.9, -0.9]
    got = _covered(u, v, e[:-1], e[1:])
    n = len(e) - 1
    want = np.array(
        [
            [
                [
                    Polygon(np.column_stack([u[d], v[d]])).intersection(b).area / b.area
                    for d in range(D)
                ]
                for b in (box(e[i], e[j], e[i + 1], e[j + 1]) for j in range(n))
            ]
            for i in range(n)
        ]
    )
    assert 0 < want.mean() < 1 and np.abs(got - want).max() < 1e-12


@pytest.mark.parametrize("distance", [0.3, 0.5])
def test_the_occluder_patches_hidden_are_where_segments_cross_the_board(distance):
    """A tilted board (yaw 10, pitch 6 deg): the fraction of each occluder patch the board
    hides from a wall point is the limit of the fraction of a grid of the patch's points whose
    segment to that point ``transfer``'s segment test finds blocked (the grid's error on a
    patch the shadow's edge crosses falls as 1 / points a side)."""
    scene = _scene(distance, **{"scene.target.yaw": 10.0, "scene.target.pitch": 6.0})
    hx, hy = scene.wall_half_size
    rng = np.random.default_rng(1)
    pts = np.column_stack([rng.uniform(-hx, hx, 40), rng.uniform(-hy, hy, 40), np.zeros(40)])
    errors = []
    for sub in (40, 160):
        occ = Occluder.of(scene.occluder, 0.5, n=6, sub=sub)
        hidden = occ.hidden(pts, scene.board)
        seen = transfer(occ.x, pts, FACING, WALL_NORMAL, [scene.board], occ.patch)
        sampled = 1 - seen / transfer(occ.x, pts, FACING, WALL_NORMAL)
        assert np.sum((hidden > 0.05) & (hidden < 0.95)) > 50  # the edge crosses patches
        errors.append(np.abs(hidden - sampled).max())
        assert abs(np.mean(hidden - sampled)) < 1e-4
    assert errors[0] < 0.5 / 40 and errors[1] < errors[0] / 3, errors


def test_graded_breaks_cover_the_wall_finely_near_the_board():
    br = graded_breaks(-1.5, 1.5, -0.5, 0.5, 0.05)
    steps = np.diff(br)
    assert br[0] == -1.5 and br[-1] == 1.5 and np.all(steps > 0)
    inner = (br[:-1] >= -0.5 - 1e-12) & (br[1:] <= 0.5 + 1e-12)
    assert np.allclose(steps[inner], 0.05) and steps.max() < 0.5


def test_exchange_is_reciprocal():
    """T[n, m] / a_m (the kernel between nodes n and m through the wall) is symmetric, and
    so are the cell <-> occluder kernels."""
    t = AnalyticTransport(_scene(0.1), SpotProfile.from_config(small_cfg().scene.laser), orders=1)
    ex = t.exchange()
    k_cc = ex.T_cc / ex.a[None, :]
    np.testing.assert_allclose(k_cc, k_cc.T, rtol=1e-12)
    assert ex.occluder is not None
    np.testing.assert_allclose(
        ex.T_co / ex.occluder.a[None, :], (ex.T_oc / ex.a[None, :]).T, rtol=1e-12
    )


@pytest.fixture(scope="module")
def close_board():
    """The small scene with the board 0.1 m from the wall, occluder in it, float64."""
    cfg = small_cfg(**{"scene.target.distance": 0.1})
    scene, spot = Scene.from_config(cfg), SpotProfile.from_config(cfg.scene.laser)
    base = AnalyticTransport(scene, spot, dtype="float64")
    models = {k: base.with_orders(k) for k in (1, 2, 16, -1)}  # one radiosity system
    return scene, spot, base, models


def test_orders_zero_is_the_three_bounce_form(close_board):
    scene, spot, base, _ = close_board
    f = np.arange(scene.n_cells) % 3 / 2
    zero = AnalyticTransport(scene, spot, dtype="float64", orders=0)
    np.testing.assert_array_equal(zero.render(f).numpy(), base.render(f).numpy())
    assert zero.to_meta()["orders"] == 0
    assert base.with_orders(1).with_orders(0).to_meta() == zero.to_meta()


def test_series_converges_to_the_solve_and_adds_light(close_board):
    scene, _, base, models = close_board
    f = np.ones(scene.n_cells)
    y = {k: m.render(f).numpy().sum() for k, m in models.items()}
    y0 = base.render(f).numpy().sum()
    assert y0 < y[1] < y[2] < y[16] <= y[-1] * (1 + 1e-12)
    assert y[16] == pytest.approx(y[-1], rel=1e-6)
    # each order is smaller than the last by about the same factor (a geometric series)
    r1, r2 = (y[1] - y0) / y0, (y[2] - y[1]) / (y[1] - y0)
    assert 0.05 < r1 < 1 and 0 < r2 < r1


def test_pairs_of_lit_cells_add_light_no_linear_model_has(close_board):
    """y(a + b) > y(a) + y(b) for two disjoint lit regions: the pair terms (cell -> wall ->
    cell), and the basis holds every cell's stack alone (all orders of it with itself)."""
    scene, _, base, models = close_board
    m = models[-1]
    a = np.zeros(scene.n_cells)
    a[:2] = 1
    b = np.zeros(scene.n_cells)
    b[-2:] = 1
    ya, yb, yab = (m.render(f).numpy() for f in (a, b, a + b))
    assert (yab - ya - yb).sum() > 1e-3 * yab.sum()
    A = m.basis().numpy()
    np.testing.assert_allclose(A[..., 0], m.render(np.eye(scene.n_cells)[0]).numpy(), rtol=1e-10)
    lin = base.basis().numpy()
    assert np.all(A.sum((0, 1, 2)) > lin.sum((0, 1, 2)))  # every cell's own orders add light
    # two neighbouring cells exchange more light than two far apart
    assert (ya - A[..., :2].sum(-1)).sum() > (yab - ya - yb).sum() > 0


def test_the_extra_light_scales_with_the_albedos_and_falls_with_distance():
    """Without the occluder the first extra order over the three-bounce signal is
    proportional to rho_w rho_t, and it falls as the board moves away from the wall."""
    cfg = small_cfg()
    spot = SpotProfile.from_config(cfg.scene.laser)
    f = np.ones(16)

    def extra(scene):
        y0 = AnalyticTransport(scene, spot, dtype="float64").render(f).numpy().sum()
        y1 = AnalyticTransport(scene, spot, dtype="float64", orders=1).render(f).numpy().sum()
        return (y1 - y0) / y0

    near = dataclasses.replace(_scene(0.1), occluder=None)
    dim = dataclasses.replace(near, target_albedo=near.target_albedo / 2)
    assert extra(dim) == pytest.approx(extra(near) / 2, rel=1e-9)
    far = dataclasses.replace(_scene(0.5), occluder=None)
    assert 0 < extra(far) < extra(near) / 3


def test_orders_are_refused_where_the_model_does_not_hold():
    scene = _scene(0.1)
    spot = SpotProfile.from_config(small_cfg().scene.laser)
    with pytest.raises(ConfigError, match="transport.orders"):
        AnalyticTransport(scene, spot, form="paper", orders=1)
    with pytest.raises(ConfigError, match="transport.orders"):
        AnalyticTransport(scene, spot, orders=-2)
    # 128 x 128 cells x 4 nodes: a 65536^2 exchange (32 GiB a matrix), refused before any is
    # taken, in one line naming the key; the three-bounce form of the same board still builds
    fine = small_cfg(**{"scene.target.cells": [128, 128], "transport.orders": -1})
    with pytest.raises(ConfigError, match=r"^transport\.orders=-1: .*65536 cell nodes") as err:
        AnalyticTransport.from_config(fine)
    assert "\n" not in str(err.value)
    assert AnalyticTransport.from_config(fine, orders=0).shape[-1] == 128 * 128


def test_a_radiosity_corpus_is_the_render_and_equals_the_stream(tmp_path):
    """transport.orders=-1 corpora compose from the radiosity factors: every stored stack is
    the float64 render within the factors' bound, the stream gives the same bytes, and the
    manifest says how the stacks were made."""
    import json

    from test_background_capture import SMALL

    from nlos_learn.data import BasisStream, CorpusDataset
    from nlos_render.corpus.config import compose
    from nlos_render.corpus.sampler import Sampler
    from nlos_render.corpus.writer import generate

    cfg = compose(
        [*SMALL, f"corpus.basis_cache={tmp_path / 'b'}", "scene.target.distance=0.1"]
        + ["transport.orders=-1", "noise.enabled=false"]
    )
    out = tmp_path / "corpus"
    generate(cfg, out)
    rec = json.loads((out / "manifest.json").read_text())["composition"]
    assert rec["factors"]["kind"] == "radiosity" and rec["factors"]["max_error"] <= 1e-6
    sampler = Sampler(cfg)
    exact = AnalyticTransport.from_config(cfg, dtype="float64")
    three = AnalyticTransport.from_config(cfg, dtype="float64", orders=0)
    stored, stream = CorpusDataset(out, split=None), BasisStream(cfg)
    for i in (0, 7):
        f = sampler.target_of(i)[1].reshape(-1)
        y = exact.render(f).numpy()
        got = sampler.stack(f)
        assert np.abs(got - y).max() <= 1e-5 * np.abs(y).max()
        assert got.sum() > 1.1 * three.render(f).numpy().sum()  # the light it adds is there
        assert np.array_equal(stored[i][0].numpy(), stream[i][0].numpy())


def test_the_radiosity_tangent_is_the_derivative(close_board):
    """RadiosityFactors.tangent: the coefficients' exact derivative by each cell's value
    against central differences of the model itself (float64), at a continuous f."""
    from nlos_render.transport.radiosity_factors import RadiosityFactors

    scene, _, _, models = close_board
    factors = RadiosityFactors(models[-1], 1e-6)
    f = np.random.default_rng(5).random(scene.n_cells)
    c, dc = factors.tangent(f)
    np.testing.assert_allclose(c, factors.coefficients(f), rtol=1e-6, atol=1e-6 * abs(c).max())
    h = 1e-4
    for j in (0, 7, scene.n_cells - 1):
        up, down = f.copy(), f.copy()
        up[j] += h
        down[j] -= h
        numeric = (factors.tangent(up)[0] - factors.tangent(down)[0]) / (2 * h)
        np.testing.assert_allclose(dc[j], numeric, atol=1e-7 * abs(dc[j]).max())
