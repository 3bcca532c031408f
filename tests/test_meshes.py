"""Foam-board glyph meshes: geometry, the facing/hidden split, the cache, and their render."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from nlos_render.config import load
from nlos_render.scene.geometry import Scene
from nlos_render.scene.meshes import faces_seeing, glyph_mesh
from nlos_render.scene.targets import make_target, place_glyph
from nlos_render.transport.analytic import AnalyticTransport
from nlos_render.transport.crosscheck import agreement

GLYPH = {
    "target.kind": "glyph",
    "target.glyph": "K",
    "scene.camera.resolution": [24, 24],
    "scene.scan.grid": [2, 2],
    "scene.laser.profile": "point",
    "noise.enabled": False,
    "transport.orders": 0,  # the targeted estimator traces the three-bounce paths
}


def built(tmp_path, **overrides):
    cfg = load(**{**GLYPH, **overrides})
    scene = Scene.from_config(cfg)
    return cfg, scene, glyph_mesh(cfg, scene, tmp_path)


def test_mesh_is_the_extruded_outline_posed_on_the_board(tmp_path):
    cfg, scene, m = built(tmp_path, **{"target.glyph": "8", "target.rotation": 20.0})
    whole = trimesh.util.concatenate([trimesh.load(m.facing), trimesh.load(m.hidden)])
    outline = place_glyph("8", (0.4, 0.4), rotation=20.0)
    t = cfg.target.thickness
    # closed prism: front + back + edges (the glyph 8 has two holes, all edges meshed)
    assert whole.area == pytest.approx(
        2 * outline.area + outline.length * t, rel=1e-6
    )  # PLY stores float32
    # front face in the board plane (z = distance), back face thickness further from the wall
    z = whole.vertices[:, 2]
    assert z.min() == pytest.approx(0.5) and z.max() == pytest.approx(0.5 + t)
    front = whole.face_normals[:, 2] < -0.999
    assert whole.area_faces[front].sum() == pytest.approx(outline.area, rel=1e-6)
    # the back face (normal +z) cannot see the wall: it is in the hidden part
    back = trimesh.load(m.hidden)
    assert back.area_faces[back.face_normals[:, 2] > 0.999].sum() == pytest.approx(
        outline.area, rel=1e-6
    )


def test_faces_seeing_matches_sampling(tmp_path):
    """The vertex-pair criterion against random points on each face and on the FOV."""
    cfg, scene, m = built(tmp_path, **{"scene.target.yaw": 30.0})
    mesh = trimesh.util.concatenate([trimesh.load(m.facing), trimesh.load(m.hidden)])
    fov = scene.fov_rectangle()
    sees = faces_seeing(mesh.vertices, mesh.faces, mesh.face_normals, fov)
    rng = np.random.default_rng(0)
    ab = rng.random((400, 2))
    ab = np.where(ab.sum(1, keepdims=True) > 1, 1 - ab, ab)
    uv = rng.random((400, 2)) * 2 - 1
    wall = fov.center + uv[:, :1] * fov.half_u + uv[:, 1:] * fov.half_v
    tri = mesh.vertices[mesh.faces]
    pts = (
        tri[:, :1]
        + ab[None, :, :1] * (tri[:, 1:2] - tri[:, :1])
        + ab[None, :, 1:] * (tri[:, 2:] - tri[:, :1])
    )
    sampled = (np.einsum("fk,fnk->fn", mesh.face_normals, wall[None] - pts) > 0).any(1)
    assert sampled.any() and (~sampled).any()
    assert np.array_equal(sees, sampled)


def test_meshes_are_cached_by_content(tmp_path):
    _, scene, m1 = built(tmp_path)
    stamp = m1.facing.stat().st_mtime_ns
    cfg, scene, m2 = built(tmp_path)
    assert m2 == m1 and m2.facing.stat().st_mtime_ns == stamp
    _, _, m3 = built(tmp_path, **{"target.rotation": 5.0})
    assert m3.digest != m1.digest and m3.facing.exists()


@pytest.fixture(scope="module")
def glyph_renders(tmp_path_factory):
    from nlos_render.mitsuba.transport import MitsubaTransport

    out = {}
    for thickness in (1e-5, 0.01):
        cfg, _, m = built(tmp_path_factory.mktemp("mesh"), **{"target.thickness": thickness})
        mt = MitsubaTransport.from_config(cfg, spp=32)
        out[thickness] = np.stack([mt.render_mesh(m, seed=k) for k in range(16)])
    fine = load(**{**GLYPH, "scene.target.cells": [128, 128]})
    f = make_target(fine, None)
    out["analytic"] = AnalyticTransport.from_config(fine, dtype="float64").render(f).numpy()
    return out


def test_thin_glyph_mesh_agrees_with_its_fine_rasterisation(glyph_renders):
    result = agreement(glyph_renders[1e-5], glyph_renders["analytic"])
    assert result.passed, str(result)


def test_glyph_edges_add_light_beyond_monte_carlo_noise(glyph_renders):
    """1 cm thick foam board: its edges facing the field of view reflect extra light."""
    thick, ref = glyph_renders[0.01], glyph_renders["analytic"]
    totals = thick.sum(axis=(1, 2, 3))
    excess = totals.mean() / ref.sum() - 1
    se = totals.std(ddof=1) / np.sqrt(len(totals)) / ref.sum()
    assert excess > 5 * se and excess > 0.005


def test_path_traced_glyph_with_background_subtraction(tmp_path):
    """The stock path tracer on the mesh, minus the board alone at the same depth: positive
    light where the closed form has it, and zero for a black glyph."""
    from nlos_render.mitsuba.transport import MitsubaTransport

    cfg, _, m = built(tmp_path)
    mt = MitsubaTransport.from_config(cfg, estimator="path", background="subtract", spp=64)
    y = mt.render_mesh(m, seed=3)
    assert np.isfinite(y).all() and y.sum() > 0
    assert not np.any(mt.render_mesh(m, value=0.0, seed=3))
