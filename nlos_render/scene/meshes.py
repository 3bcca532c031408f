"""Foam-board glyph meshes for path tracing, cached on disk by content hash.

A glyph target is a cut-out of white foam board: the outline of :func:`targets.place_glyph`
(board coordinates, m) extruded by ``thickness`` away from the wall, so it has a front face
(in the board plane, facing the wall), a back face and edge faces. The mesh is split into the
faces that can see some point of the camera's field of view on the wall and those that cannot
(exactly: a planar face sees a convex region iff n . (c - v) > 0 for some corner c of the region
and vertex v of the face). The targeted estimator area-samples only the first set; the second
still blocks light in the scene but adds nothing to a three-bounce path, so leaving it out of
the sampling is unbiased and saves the samples.

Meshes are written once as binary PLY under ``cache_dir()`` (``$NLOS_CACHE`` or
``~/.cache/nlos``) with a name that is the sha256 of everything that determines them, so a
stack of 25 spots, a sweep or a corpus reuses one file per pose.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from omegaconf import DictConfig

from nlos_render.io import atomic_path
from nlos_render.scene.geometry import Rectangle, Scene
from nlos_render.scene.targets import place_glyph

MESH_FORMAT = 1  # bump when the construction changes: old cache entries are then not reused


def renders_glyph_mesh(cfg: DictConfig) -> bool:
    """Does this config path trace its glyph as a foam-board mesh (not as cells f)?"""
    t = cfg.target
    return t.kind == "glyph" and bool(t.mesh) and cfg.transport.kind == "mitsuba"


def cache_dir() -> Path:
    """Where meshes are cached: ``$NLOS_CACHE/meshes`` or ``~/.cache/nlos/meshes``."""
    root = os.environ.get("NLOS_CACHE") or Path.home() / ".cache" / "nlos"
    return Path(root) / "meshes"


@dataclass(frozen=True)
class TargetMesh:
    """A posed glyph mesh in world coordinates (m), as two PLY files."""

    facing: Path  # faces that see part of the field of view (area-sampled)
    hidden: Path | None  # the other faces (None when there are none)
    facing_area: float  # m^2
    total_area: float  # m^2
    digest: str  # sha256 of the inputs; the file names derive from it
    thickness: float  # m, extrusion away from the wall
    standoff: float  # m, back face to the black board

    def to_meta(self) -> dict:
        return {
            "kind": "glyph_mesh",
            "sha256_inputs": self.digest,
            "facing_area_m2": self.facing_area,
            "total_area_m2": self.total_area,
            "thickness_m": self.thickness,
            "standoff_m": self.standoff,
        }


def glyph_solid(outline, thickness: float):
    """The outline (shapely, board coordinates) extruded to a closed trimesh, z in [0, thickness]
    (z = 0 is the face toward the wall), outward normals."""
    import trimesh

    parts = [trimesh.creation.extrude_polygon(p, thickness) for p in outline.geoms]
    mesh = trimesh.util.concatenate(parts)
    if not mesh.is_watertight:
        raise ValueError("glyph extrusion is not watertight")
    return mesh


def board_frame(scene: Scene) -> np.ndarray:
    """4x4 board-local -> world: x right, y up (as seen from the camera), z away from the wall,
    origin at the board centre."""
    b = scene.board
    ex = b.half_u / np.linalg.norm(b.half_u)
    ey = b.half_v / np.linalg.norm(b.half_v)
    ez = -scene.target_normal
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2] = ex, ey, ez
    m[:3, 3] = b.center
    return m


def faces_seeing(vertices: np.ndarray, faces: np.ndarray, normals: np.ndarray, region: Rectangle):
    """(F,) bool: which planar faces see some point of the convex ``region`` in front of them."""
    corners = region.corners  # (4, 3)
    tri = vertices[faces]  # (F, 3, 3)
    # n . (c - v) for every corner and vertex; linear in both, so its max is at a vertex pair.
    s = np.einsum("fk,cfvk->fcv", normals, corners[:, None, None, :] - tri[None])
    return (s > 1e-12).any(axis=(1, 2))


def _digest(payload: dict) -> str:
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()


def _write_ply(mesh, path: Path) -> None:
    with atomic_path(path) as tmp:
        mesh.export(tmp, file_type="ply", encoding="binary")


def glyph_mesh(cfg: DictConfig, scene: Scene, directory: Path | None = None) -> TargetMesh:
    """The posed, split glyph mesh of a ``target.kind=glyph`` render config (built or cached)."""
    import trimesh

    t = cfg.target
    size = tuple(float(v) for v in cfg.scene.target.size)
    frame = board_frame(scene)
    fov = scene.fov_rectangle()
    payload = {
        "format": MESH_FORMAT,
        "trimesh": trimesh.__version__,
        "glyph": t.glyph,
        "font": t.font,
        "height": float(t.height),
        "rotation": float(t.rotation),
        "shift": [float(v) for v in t.shift],
        "thickness": float(t.thickness),
        "board_size": list(size),
        "frame": np.round(frame, 12).tolist(),
        "fov": np.round(fov.corners, 12).tolist(),
    }
    digest = _digest(payload)
    directory = Path(directory) if directory is not None else cache_dir()
    facing_path = directory / f"{digest}.facing.ply"
    hidden_path = directory / f"{digest}.hidden.ply"
    info_path = directory / f"{digest}.json"
    if not (facing_path.exists() and info_path.exists()):
        outline = place_glyph(
            t.glyph, size, font=t.font, height=t.height, rotation=t.rotation, shift=tuple(t.shift)
        )
        mesh = glyph_solid(outline, float(t.thickness))
        mesh.apply_transform(frame)
        sees = faces_seeing(mesh.vertices, mesh.faces, mesh.face_normals, fov)
        facing = mesh.submesh([np.flatnonzero(sees)], append=True)
        _write_ply(facing, facing_path)
        hidden_area = 0.0
        if not sees.all():
            hidden = mesh.submesh([np.flatnonzero(~sees)], append=True)
            _write_ply(hidden, hidden_path)
            hidden_area = float(hidden.area)
        info = {**payload, "facing_area": float(facing.area), "hidden_area": hidden_area}
        with atomic_path(info_path) as tmp:
            tmp.write_text(json.dumps(info, indent=1))
    info = json.loads(info_path.read_text())
    return TargetMesh(
        facing=facing_path,
        hidden=hidden_path if info["hidden_area"] > 0 else None,
        facing_area=info["facing_area"],
        total_area=info["facing_area"] + info["hidden_area"],
        digest=digest,
        thickness=float(t.thickness),
        standoff=float(t.standoff),
    )


def wall_mesh(half_size, holes, directory: Path | None = None) -> Path:
    """The wall (z = 0, normal +z, +-half_size m) with a rectangular hole (cx, cy, hx, hy) under
    each spot emitter, as a cached PLY. The emitters lie in the wall plane, filling the holes:
    no lift above the wall (a lift h biases the three-bounce signal by ~2 h / d for a target d
    from the wall) and no coplanar overlap for rays to tell apart."""
    import shapely
    import trimesh

    hx, hy = (float(v) for v in half_size)
    holes = [tuple(float(v) for v in h) for h in holes]
    payload = {"format": MESH_FORMAT, "wall": [hx, hy], "holes": np.round(holes, 12).tolist()}
    path = (
        Path(directory) if directory is not None else cache_dir()
    ) / f"{_digest(payload)}.wall.ply"
    if path.exists():
        return path
    cut = shapely.union_all(
        [shapely.box(cx - ax, cy - ay, cx + ax, cy + ay) for cx, cy, ax, ay in holes]
    )
    wall = shapely.box(-hx, -hy, hx, hy).difference(cut)
    parts = []
    for poly in getattr(wall, "geoms", [wall]):
        v2, faces = trimesh.creation.triangulate_polygon(poly, engine="earcut")
        mesh = trimesh.Trimesh(np.column_stack([v2, np.zeros(len(v2))]), faces, process=False)
        if mesh.face_normals[:, 2].mean() < 0:
            mesh.invert()
        parts.append(mesh)
    _write_ply(trimesh.util.concatenate(parts), path)
    return path
