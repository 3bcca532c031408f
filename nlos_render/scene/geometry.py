"""The scene geometry derived from a validated config: pixels, spots, cells, occluder.

World frame (DESIGN.md): the wall is z = 0 with normal +z; camera and target are at z > 0.
Seen from the camera +x is right and +y is up. All arrays are float64, metres.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np
from omegaconf import DictConfig

from nlos_render.errors import ConfigError, plain

log = logging.getLogger(__name__)

WALL_NORMAL = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class Rectangle:
    """A planar rectangle: ``center`` (3,), half-edge vectors ``half_u``, ``half_v`` (3,)."""

    center: np.ndarray
    half_u: np.ndarray
    half_v: np.ndarray

    @property
    def normal(self) -> np.ndarray:
        n = np.cross(self.half_u, self.half_v)
        return n / np.linalg.norm(n)

    @property
    def corners(self) -> np.ndarray:
        """(4, 3) corners."""
        c, u, v = self.center, self.half_u, self.half_v
        return np.stack([c - u - v, c + u - v, c + u + v, c - u + v])

    def blocks(self, p0: np.ndarray, p1: np.ndarray, eps: float = 1e-9) -> np.ndarray:
        """(N,) bool: does the open segment p0 -> p1 ((N, 3) each) cross the rectangle?"""
        n = self.normal
        d = p1 - p0
        denom = d @ n
        crosses = np.abs(denom) > 0  # a segment parallel to the plane never crosses it
        t = ((self.center - p0) @ n) / np.where(crosses, denom, 1.0)
        hit = p0 + t[:, None] * d - self.center
        a = np.abs(hit @ self.half_u) / (self.half_u @ self.half_u)
        b = np.abs(hit @ self.half_v) / (self.half_v @ self.half_v)
        return crosses & (t > eps) & (t < 1 - eps) & (a <= 1) & (b <= 1)


@dataclass(frozen=True)
class Scene:
    """Geometry and materials of one NLOS scene.

    pixels: pixel (r, c) sees ``pixel_origin + (c + 0.5) du + (r + 0.5) dv``, shape (H, W).
    spots: (L, 3) spot centres in scan order; ``spot_grid`` (L, 2) their (row, col) in the scan
    grid, row 0 at the top as seen from the camera.
    cells: (J, 3) cell centres, row-major over ``cell_shape`` (rows, cols), row 0 at the top
    (largest y) and column 0 at the left (smallest x) as seen from the camera; each cell is the
    parallelogram centred at its centre spanned by ``cell_axes`` (2, 3) (full edge vectors).
    """

    wall_albedo: float
    wall_half_size: tuple[float, float]
    shape: tuple[int, int]
    pixel_origin: np.ndarray
    du: np.ndarray
    dv: np.ndarray
    camera_position: np.ndarray
    laser_position: np.ndarray
    laser_power: float
    spots: np.ndarray
    spot_grid: np.ndarray
    target_albedo: float
    target_specular: float  # normalised Phong weight (0: Lambertian), see BoardConfig
    target_shininess: float
    target_normal: np.ndarray
    cell_shape: tuple[int, int]
    cells: np.ndarray
    cell_axes: np.ndarray
    board: Rectangle
    occluder: Rectangle | None
    occluder_albedo: float
    warnings: list[str] = field(default_factory=list)

    # ----------------------------------------------------------------------------------------
    @property
    def n_spots(self) -> int:
        return len(self.spots)

    @property
    def n_cells(self) -> int:
        return len(self.cells)

    @property
    def cell_area(self) -> float:
        return float(np.linalg.norm(np.cross(self.cell_axes[0], self.cell_axes[1])))

    @property
    def pixel_area(self) -> float:
        return float(np.linalg.norm(np.cross(self.du, self.dv)))

    def pixel_centers(self) -> np.ndarray:
        """(H, W, 3) wall points seen by the pixel centres."""
        h, w = self.shape
        r = np.arange(h) + 0.5
        c = np.arange(w) + 0.5
        return (
            self.pixel_origin
            + c[None, :, None] * self.du[None, None, :]
            + r[:, None, None] * self.dv[None, None, :]
        )

    def fov_rectangle(self) -> Rectangle:
        h, w = self.shape
        center = self.pixel_origin + 0.5 * w * self.du + 0.5 * h * self.dv
        return Rectangle(center, 0.5 * w * self.du, -0.5 * h * self.dv)

    def incidence_angles(self) -> np.ndarray:
        """(L,) laser incidence angle on the wall at each spot, radians."""
        d = self.spots - self.laser_position
        return np.arccos(np.abs(d @ WALL_NORMAL) / np.linalg.norm(d, axis=1))

    def to_meta(self) -> dict:
        """The geometry block of meta.json (plain lists)."""
        return {
            "pixels": {
                "shape": list(self.shape),
                "origin": self.pixel_origin.tolist(),
                "du": self.du.tolist(),
                "dv": self.dv.tolist(),
            },
            "wall": {"albedo": self.wall_albedo, "normal": WALL_NORMAL.tolist()},
            "camera": {"position": self.camera_position.tolist()},
            "target": {
                "albedo": self.target_albedo,
                "specular": self.target_specular,
                "shininess": self.target_shininess,
                "normal": self.target_normal.tolist(),
                "cell_shape": list(self.cell_shape),
                "cells": self.cells.tolist(),
                "cell_axes": self.cell_axes.tolist(),
            },
            "occluder": None
            if self.occluder is None
            else {
                "corners": self.occluder.corners.tolist(),
                "albedo": self.occluder_albedo,
                "modelled_by_analytic": False,
            },
        }

    # ----------------------------------------------------------------------------------------
    @classmethod
    def from_config(cls, cfg: DictConfig, log_warnings: bool = True) -> Scene:
        """Derive the geometry from a render config; raise ConfigError on impossible layouts.
        Layouts the analytic transport only approximates are kept in ``warnings``."""
        s = cfg.scene
        wall_half = (0.5 * s.wall.width, 0.5 * s.wall.height)

        def on_wall(key: str, xy: np.ndarray, value) -> None:
            if np.any(np.abs(xy[..., 0]) > wall_half[0] + 1e-12) or np.any(
                np.abs(xy[..., 1]) > wall_half[1] + 1e-12
            ):
                raise ConfigError(key, value, "lies off the wall (scene.wall.width/height)")

        # pixels
        h, w = (int(v) for v in s.camera.resolution)
        fw, fh = (float(v) for v in s.camera.fov_size)
        fcx, fcy = (float(v) for v in s.camera.fov_center)
        origin = np.array([fcx - 0.5 * fw, fcy + 0.5 * fh, 0.0])
        du = np.array([fw / w, 0.0, 0.0])
        dv = np.array([0.0, -fh / h, 0.0])
        corners = np.array(
            [[fcx + sx * fw / 2, fcy + sy * fh / 2] for sx in (-1, 1) for sy in (-1, 1)]
        )
        on_wall("scene.camera.fov_center", corners, plain(s.camera.fov_center))

        # spots, in scan order
        rows, cols = (int(v) for v in s.scan.grid)
        dx, dy = (float(v) for v in s.scan.spacing)
        cx, cy = (float(v) for v in s.scan.center)
        grid = []
        if s.scan.order == "paper":  # bottom to top, then right to left
            for c in range(cols - 1, -1, -1):
                grid += [(r, c) for r in range(rows - 1, -1, -1)]
        else:  # raster: left to right, top to bottom
            grid = [(r, c) for r in range(rows) for c in range(cols)]
        spot_grid = np.array(grid, dtype=np.int64)
        spots = np.zeros((len(grid), 3))
        spots[:, 0] = cx + (spot_grid[:, 1] - (cols - 1) / 2) * dx
        spots[:, 1] = cy - (spot_grid[:, 0] - (rows - 1) / 2) * dy
        on_wall("scene.scan.center", spots[:, :2], plain(s.scan.center))

        # board and cells
        b = s.target
        yaw, pitch = math.radians(b.yaw), math.radians(b.pitch)
        ry = np.array(
            [[math.cos(yaw), 0, math.sin(yaw)], [0, 1, 0], [-math.sin(yaw), 0, math.cos(yaw)]]
        )
        rx = np.array(
            [
                [1, 0, 0],
                [0, math.cos(pitch), -math.sin(pitch)],
                [0, math.sin(pitch), math.cos(pitch)],
            ]
        )
        rot = ry @ rx
        ex, ey, normal = rot @ [1.0, 0, 0], rot @ [0, 1.0, 0], rot @ [0, 0, -1.0]
        bw, bh = (float(v) for v in b.size)
        crow, ccol = (int(v) for v in b.cells)
        center = np.array([float(b.center[0]), float(b.center[1]), float(b.distance)])
        board = Rectangle(center, 0.5 * bw * ex, 0.5 * bh * ey)
        if np.any(board.corners[:, 2] <= 0):
            raise ConfigError(
                "scene.target.distance", float(b.distance), "part of the board is behind the wall"
            )
        on_wall("scene.target.center", center[None, :2], plain(b.center))
        cell_axes = np.stack([bw / ccol * ex, bh / crow * ey])
        r = np.arange(crow)
        c = np.arange(ccol)
        cells = (
            center
            + ((c + 0.5) / ccol - 0.5)[None, :, None] * (bw * ex)[None, None, :]
            + (0.5 - (r + 0.5) / crow)[:, None, None] * (bh * ey)[None, None, :]
        ).reshape(-1, 3)

        occluder = None
        if s.occluder.enabled:
            oc = np.array([float(v) for v in s.occluder.center])
            if oc[2] <= 0:
                raise ConfigError("scene.occluder.center", oc.tolist(), "z must be > 0")
            ow, oh = (float(v) for v in s.occluder.size)
            occluder = Rectangle(oc, np.array([ow / 2, 0, 0]), np.array([0, oh / 2, 0]))

        scene = cls(
            wall_albedo=float(s.wall.albedo),
            wall_half_size=wall_half,
            shape=(h, w),
            pixel_origin=origin,
            du=du,
            dv=dv,
            camera_position=np.array([float(v) for v in s.camera.position]),
            laser_position=np.array([float(v) for v in s.laser.position]),
            laser_power=float(s.laser.power),
            spots=spots,
            spot_grid=spot_grid,
            target_albedo=float(b.albedo),
            target_specular=float(b.specular),
            target_shininess=float(b.shininess),
            target_normal=normal,
            cell_shape=(crow, ccol),
            cells=cells,
            cell_axes=cell_axes,
            board=board,
            occluder=occluder,
            occluder_albedo=float(s.occluder.albedo),
        )
        scene._check_paths(cfg)
        if log_warnings:
            for message in scene.warnings:
                log.warning(message)
        return scene

    def _check_paths(self, cfg: DictConfig) -> None:
        """Errors for blocked laser/camera lines of sight; warnings for what analytic omits."""
        fov = self.fov_rectangle()
        fov_pts = _rect_samples(fov, 5)
        lasers = np.broadcast_to(self.laser_position, self.spots.shape)
        cams = np.broadcast_to(self.camera_position, fov_pts.shape)
        blockers = [("scene.target.center", self.board, plain(cfg.scene.target.center))]
        if self.occluder is not None:
            blockers.append(
                ("scene.occluder.center", self.occluder, plain(cfg.scene.occluder.center))
            )
        for key, rect, value in blockers:
            if rect.blocks(lasers, self.spots).any():
                raise ConfigError(key, value, "blocks the laser's line of sight to a spot")
            if rect.blocks(cams, fov_pts).any():
                raise ConfigError(key, value, "blocks the camera's view of the wall")
        if (self.target_normal @ WALL_NORMAL) >= 0:
            raise ConfigError(
                "scene.target.yaw", float(cfg.scene.target.yaw), "the board does not face the wall"
            )
        spot_in_fov = _inside(fov, self.spots)
        if spot_in_fov.any():
            self.warnings.append(
                f"{int(spot_in_fov.sum())} laser spot(s) lie inside the camera's field of view"
            )
        board_pts = _rect_samples(self.board, 3)
        if self.occluder is not None:
            p0 = np.repeat(board_pts, len(self.spots) + len(fov_pts), axis=0)
            p1 = np.tile(np.concatenate([self.spots, fov_pts]), (len(board_pts), 1))
            if self.occluder.blocks(p0, p1).any():
                self.warnings.append(
                    "the occluder blocks some wall-target paths; the analytic transport ignores it"
                )
        cam = np.broadcast_to(self.camera_position, board_pts.shape)
        hidden = np.zeros(len(board_pts), bool)
        if self.occluder is not None:
            hidden |= self.occluder.blocks(cam, board_pts)
        if not hidden.all():
            self.warnings.append("the target is (partly) visible from the camera: not hidden")


def _rect_samples(rect: Rectangle, n: int) -> np.ndarray:
    """(n*n, 3) points on a rectangle, corners included."""
    t = np.linspace(-1.0, 1.0, n)
    return (
        rect.center
        + t[:, None, None] * rect.half_u[None, None, :]
        + t[None, :, None] * rect.half_v[None, None, :]
    ).reshape(-1, 3)


def _inside(rect: Rectangle, pts: np.ndarray) -> np.ndarray:
    d = pts - rect.center
    a = np.abs(d @ rect.half_u) / (rect.half_u @ rect.half_u)
    b = np.abs(d @ rect.half_v) / (rect.half_v @ rect.half_v)
    return (a <= 1) & (b <= 1) & (np.abs(d @ rect.normal) < 1e-9)
