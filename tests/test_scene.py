"""Scene geometry: the conventions of DESIGN.md and README.md."""

from __future__ import annotations

import numpy as np
import pytest

from nlos_render.config import load
from nlos_render.scene.geometry import Scene


@pytest.fixture(scope="module")
def scene():
    return Scene.from_config(load())


def test_paper_scan_order_bottom_to_top_then_right_to_left(scene):
    s = scene.spots
    assert s[0, 0] == s[:, 0].max() and s[0, 1] == s[:, 1].min()  # l00: bottom right
    assert s[4, 0] == s[0, 0] and s[4, 1] == s[:, 1].max()  # l04: top of the same column
    assert s[5, 0] < s[0, 0] and s[5, 1] == s[0, 1]  # l05: bottom of the next column left
    np.testing.assert_allclose(s[12, :2], [-0.6, 0.0])  # l12 (paper's 13): the centre
    assert s[24, 0] == s[:, 0].min() and s[24, 1] == s[:, 1].max()  # l24: top left
    assert np.all(s[:, 2] == 0)


def test_pixels_row0_top_col0_left(scene):
    pix = scene.pixel_centers()
    assert pix.shape == (256, 256, 3)
    assert pix[0, 0, 1] > pix[-1, 0, 1] and pix[0, 0, 0] < pix[0, -1, 0]
    np.testing.assert_allclose(pix[0, 0, :2], [0.4 + 0.3 / 256, 0.3 - 0.3 / 256])
    assert scene.pixel_area == pytest.approx((0.6 / 256) ** 2)


def test_cells_tile_the_board_row0_top(scene):
    assert scene.cells.shape == (64, 3)
    assert scene.cells[0, 1] > scene.cells[8, 1] and scene.cells[0, 0] < scene.cells[1, 0]
    assert scene.cell_area * 64 == pytest.approx(0.4 * 0.4)
    np.testing.assert_allclose(scene.cells.mean(0), [0.0, 0.0, 0.5], atol=1e-12)
    np.testing.assert_allclose(scene.target_normal, [0, 0, -1])


def test_tilted_board_stays_orthonormal_and_faces_the_wall():
    sc = Scene.from_config(load(**{"scene.target.yaw": 30.0, "scene.target.pitch": -20.0}))
    u, v = sc.cell_axes / np.linalg.norm(sc.cell_axes, axis=1, keepdims=True)
    assert abs(u @ v) < 1e-12 and abs(u @ sc.target_normal) < 1e-12
    assert sc.target_normal[2] < 0
    np.testing.assert_allclose(np.cross(u, v), -sc.target_normal, atol=1e-12)


def test_default_scene_has_no_warnings(scene):
    assert scene.warnings == []
    assert scene.incidence_angles().max() < np.radians(2.0)
