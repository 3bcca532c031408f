"""Hidden targets f: cell values (rows, cols) in [0, 1] on the board's cell grid.

Row 0 is the top of the board and column 0 its left, as seen from the camera (the same
orientation as the camera image), so a glyph reads correctly in ``target.png``.
"""

from __future__ import annotations

import functools
import threading

import numpy as np
import shapely
from matplotlib.font_manager import FontProperties
from matplotlib.textpath import TextPath
from omegaconf import DictConfig, OmegaConf
from shapely import affinity
from shapely.geometry import MultiPolygon, Polygon

from nlos_render.config import GLYPHS, ConfigError


def units_target(
    shape: tuple[int, int],
    rng: np.random.Generator,
    min_units: int,
    max_units: int,
    value: float = 1.0,
) -> np.ndarray:
    """The paper's random target: ``min_units``-``max_units`` distinct cells set to ``value``."""
    rows, cols = shape
    n = int(rng.integers(min_units, max_units + 1))
    f = np.zeros(rows * cols)
    f[rng.choice(rows * cols, size=n, replace=False)] = value
    return f.reshape(rows, cols)


# matplotlib's font objects are shared and not thread-safe: outlines are made one at a time
# (a corpus's calibration makes its stacks in threads; cached outlines take no lock)
_FONT_LOCK = threading.Lock()


@functools.lru_cache(maxsize=64)
def glyph_outline(glyph: str, font: str = "DejaVu Sans:bold") -> MultiPolygon:
    """The glyph's font outline as polygons with holes, in font units, centred on its box.

    The same outline is what a foam-board mesh extrudes (``trimesh.creation.extrude_polygon``).
    """
    if glyph not in GLYPHS:
        raise ConfigError("target.glyph", glyph, f"unknown glyph; choose from {''.join(GLYPHS)}")
    family, _, weight = font.partition(":")
    with _FONT_LOCK:
        props = FontProperties(family=family, weight=weight or "normal")
        path = TextPath((0, 0), glyph, size=1.0, prop=props)
    rings = [Polygon(p) for p in path.to_polygons(closed_only=True) if len(p) >= 4]
    # Even-odd fill: rings nested an odd number of times are holes.
    shape = Polygon()
    for ring in sorted(rings, key=lambda r: -abs(r.area)):
        ring = ring.buffer(0)
        shape = shape.symmetric_difference(ring)
    minx, miny, maxx, maxy = shape.bounds
    shape = affinity.translate(shape, -(minx + maxx) / 2, -(miny + maxy) / 2)
    return shape if isinstance(shape, MultiPolygon) else MultiPolygon([shape])


def place_glyph(
    glyph: str,
    board_size: tuple[float, float],
    *,
    font: str = "DejaVu Sans:bold",
    height: float = 0.8,
    rotation: float = 0.0,
    shift=(0.0, 0.0),
) -> MultiPolygon:
    """The outline in board coordinates (m, origin at the board centre, +x right, +y up as
    seen from the camera): scaled to ``height`` x board height, rotated (deg, CCW), shifted
    by ``shift`` x board size."""
    outline = glyph_outline(glyph, font)
    minx, miny, maxx, maxy = outline.bounds
    scale = height * board_size[1] / (maxy - miny)
    shape = affinity.scale(outline, scale, scale, origin=(0, 0))
    shape = affinity.rotate(shape, rotation, origin=(0, 0))
    return affinity.translate(shape, shift[0] * board_size[0], shift[1] * board_size[1])


def rasterize(shape, board_size: tuple[float, float], cells: tuple[int, int]) -> np.ndarray:
    """Exact area coverage (rows, cols) in [0, 1] of each cell by ``shape`` (board coords)."""
    rows, cols = cells
    bw, bh = board_size
    x0 = -bw / 2 + np.arange(cols) * bw / cols
    y1 = bh / 2 - np.arange(rows) * bh / rows
    xx, yy = np.meshgrid(x0, y1)
    boxes = shapely.box(xx, yy - bh / rows, xx + bw / cols, yy)
    cover = shapely.area(shapely.intersection(boxes, shape)) / (bw * bh / (rows * cols))
    return np.clip(cover, 0.0, 1.0)


def make_target(cfg: DictConfig, rng: np.random.Generator) -> np.ndarray:
    """f (rows, cols) float64 for the render config ``cfg`` (``cfg.target``, board in
    ``cfg.scene.target``)."""
    t = cfg.target
    shape = tuple(int(v) for v in cfg.scene.target.cells)
    size = tuple(float(v) for v in cfg.scene.target.size)
    if t.kind == "units":
        return units_target(shape, rng, t.min_units, t.max_units, t.value)
    if t.kind == "glyph":
        outline = place_glyph(
            t.glyph, size, font=t.font, height=t.height, rotation=t.rotation, shift=tuple(t.shift)
        )
        return t.value * rasterize(outline, size, shape)
    if t.kind == "pattern":
        return np.array(OmegaConf.to_container(t.rows), dtype=np.float64)
    raise ConfigError("target.kind", t.kind, "unknown target kind")
