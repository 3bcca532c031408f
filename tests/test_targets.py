"""Targets: the paper's random units, font-outline glyphs, explicit patterns."""

from __future__ import annotations

import numpy as np
import pytest

from nlos_render.config import GLYPHS, ConfigError, load
from nlos_render.scene.targets import (
    glyph_outline,
    make_target,
    place_glyph,
    rasterize,
    units_target,
)


def test_units_protocol(rng):
    counts = [int(units_target((8, 8), rng, 5, 20).sum()) for _ in range(400)]
    assert min(counts) == 5 and max(counts) == 20
    f = units_target((8, 8), np.random.default_rng(3), 5, 20)
    assert set(np.unique(f)) <= {0.0, 1.0}
    assert np.array_equal(f, units_target((8, 8), np.random.default_rng(3), 5, 20))


@pytest.mark.parametrize("glyph", GLYPHS)
def test_glyph_raster_is_exact_area_coverage(glyph):
    board = (0.4, 0.4)
    shape = place_glyph(glyph, board, height=0.8)
    f = rasterize(shape, board, (32, 32))
    assert 0.0 <= f.min() and f.max() <= 1.0
    cell_area = board[0] * board[1] / 32**2
    assert f.sum() * cell_area == pytest.approx(shape.area, rel=1e-9)
    assert f.sum() > 20  # not empty


def test_glyph_orientation_and_holes():
    board = (0.4, 0.4)
    h = rasterize(place_glyph("H", board), board, (32, 32))
    np.testing.assert_allclose(h, h[:, ::-1], atol=0.05)  # mirror-symmetric
    zero = rasterize(place_glyph("0", board), board, (16, 16))
    assert zero[7:9, 7:9].max() == 0.0  # the counter is a hole
    f = rasterize(place_glyph("F", board), board, (16, 16))
    assert f[2, 3:12].mean() > 0.8 and f[13, 8:12].max() < 0.05  # top bar, open bottom right
    l_ = rasterize(place_glyph("L", board), board, (16, 16))
    assert l_[13, 6:11].mean() > 0.8 and l_[3, 8:12].max() < 0.05  # bar at the bottom


def test_glyph_rotation_and_shift():
    board = (0.4, 0.4)
    h = rasterize(place_glyph("H", board), board, (32, 32))
    h90 = rasterize(place_glyph("H", board, rotation=90.0), board, (32, 32))
    np.testing.assert_allclose(h90, np.rot90(h), atol=0.05)
    shifted = rasterize(place_glyph("H", board, height=0.4, shift=(0.25, 0.0)), board, (32, 32))
    cols = np.nonzero(shifted.sum(0))[0]
    assert cols.min() > 16


def test_unknown_glyph():
    with pytest.raises(ConfigError, match="target.glyph='Q'"):
        glyph_outline("Q")


def test_outline_has_holes_for_extrusion():
    assert any(len(p.interiors) == 1 for p in glyph_outline("A").geoms)
    assert sum(len(p.interiors) for p in glyph_outline("8").geoms) == 2


def test_make_target_kinds(rng):
    cfg = load(**{"target.kind": "glyph", "target.glyph": "K", "scene.target.cells": [16, 16]})
    assert make_target(cfg, rng).shape == (16, 16)
    pattern = [[0.0, 1.0], [0.5, 0.0]]
    cfg = load(**{"target.kind": "pattern", "target.rows": pattern, "scene.target.cells": [2, 2]})
    np.testing.assert_array_equal(make_target(cfg, rng), pattern)
