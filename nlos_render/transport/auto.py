"""``transport=auto``: the cheapest transport that is accurate enough for the scene, and why.

The closed form (radiometric :class:`AnalyticTransport`) is exact for three-bounce light
wall -> planar Lambertian-or-Phong cells -> spot with nothing in between. It is chosen when

1. the target is cells (units, patterns, rasterised glyphs), not a foam-board mesh (its edges
   and thickness are not in the closed form);
2. the occluder is clear of every light path: it does not meet the convex hull of the spots'
   quadrature nodes and the board (all spot -> cell segments lie in it) nor that of the board
   and the field of view (all cell -> wall segments), tested exactly by a linear program;
3. the light it omits is below ``transport.tolerance``: higher bounces, eta = the wall -> target
   round trip (:func:`interreflection_estimate`) plus the occluder relaying the target's light
   on the wall back to the field of view (:func:`occluder_relay_estimate`).

Otherwise Mitsuba's stock ``path`` estimator with background subtraction renders the scene, with
the smallest odd ``max_depth`` whose omitted bounces are below the tolerance (each extra
wall-target round trip scales the signal by at most the estimate eta), and with a point spot
when the extended spot changes the closed-form stack by less than the tolerance (measured with
the analytic transport at 16 x 16 pixels for this target).
"""

from __future__ import annotations

import copy
import dataclasses
import logging
import math
from dataclasses import dataclass, field

import numpy as np
from omegaconf import DictConfig, OmegaConf, open_dict
from scipy.optimize import linprog

from nlos_render.scene.geometry import WALL_NORMAL, Rectangle, Scene
from nlos_render.scene.spot import SpotProfile

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TransportChoice:
    kind: str  # "analytic" or "mitsuba"
    reasons: list[str]
    interreflection: float  # estimated relative size of the first omitted bounce order
    max_depth: int = 3
    spot_profile: str = "diffraction"
    spot_error: float | None = None  # measured point-vs-extended relative L2 (None: not needed)
    checks: dict = field(default_factory=dict)

    def to_meta(self) -> dict:
        return {
            "chosen": self.kind,
            "reasons": list(self.reasons),
            "interreflection_estimate": self.interreflection,
            "max_depth": self.max_depth,
            "spot_profile": self.spot_profile,
            "point_spot_error": self.spot_error,
            "checks": dict(self.checks),
        }


def hull_meets_rectangle(points: np.ndarray, rect: Rectangle) -> bool:
    """Does the convex hull of ``points`` (N, 3) intersect the rectangle? (LP feasibility:
    sum_i lam_i p_i = c + a u + b v, lam >= 0, sum lam = 1, |a|, |b| <= 1.)"""
    n = len(points)
    a_eq = np.zeros((4, n + 2))
    a_eq[:3, :n] = points.T
    a_eq[:3, n] = -rect.half_u
    a_eq[:3, n + 1] = -rect.half_v
    a_eq[3, :n] = 1.0
    b_eq = np.append(rect.center, 1.0)
    bounds = [(0, None)] * n + [(-1, 1), (-1, 1)]
    res = linprog(np.zeros(n + 2), A_eq=a_eq, b_eq=b_eq, bounds=bounds, method="highs")
    return res.status == 0


def occluder_in_light_paths(scene: Scene, spot: SpotProfile, order: int = 4) -> dict:
    """{"spot_to_target": bool, "target_to_wall": bool} for the scene's occluder."""
    if scene.occluder is None:
        return {"spot_to_target": False, "target_to_wall": False}
    board = scene.board.corners
    spots = np.concatenate([spot.nodes(s, order).points for s in scene.spots])
    fov = scene.fov_rectangle().corners
    return {
        "spot_to_target": hull_meets_rectangle(np.vstack([spots, board]), scene.occluder),
        "target_to_wall": hull_meets_rectangle(np.vstack([board, fov]), scene.occluder),
    }


def _transfer(src: np.ndarray, dst: np.ndarray, n_src, n_dst, blockers) -> np.ndarray:
    """(S, D) cos_src cos_dst / r^2 between point sets with normals, 0 where a blocker
    (Rectangles) cuts the segment or a cosine is negative."""
    d = dst[None, :, :] - src[:, None, :]
    r2 = (d * d).sum(-1)
    cs = np.maximum(d @ n_src, 0.0) / np.sqrt(r2)
    cd = np.maximum(-(d @ n_dst), 0.0) / np.sqrt(r2)
    g = cs * cd / r2
    p0 = np.broadcast_to(src[:, None, :], d.shape).reshape(-1, 3)
    p1 = np.broadcast_to(dst[None, :, :], d.shape).reshape(-1, 3)
    for rect in blockers:
        g = np.where(rect.blocks(p0, p1).reshape(g.shape), 0.0, g)
    return g


def interreflection_estimate(scene: Scene, f: np.ndarray, n: int = 16) -> float:
    """eta: the factor by which one more wall -> target round trip scales the three-bounce
    signal, rho_w rho_t' <F(w' -> lit cells)>, the average form factor from the wall points
    that a lit cell sees (cosine-weighted, as its irradiance weighs them) to the lit target,
    averaged over the lit cells by their first-order irradiance. rho_t' = albedo + specular.
    (Assumes the spot irradiance varies little over the board; see the benchmark for its
    measured accuracy against path tracing.)"""
    f = np.asarray(f, dtype=np.float64).reshape(-1)
    lit = np.flatnonzero(f)
    if lit.size == 0:
        return 0.0
    # cosine-weighted directions from a cell toward the wall: sin^2(theta) and phi midpoints
    u = (np.arange(n) + 0.5) / n
    phi = (np.arange(2 * n) + 0.5) * math.pi / n
    sin_t = np.sqrt(u)[:, None]
    nt = scene.target_normal
    e1 = np.cross(nt, [0.0, 1.0, 0.0] if abs(nt[1]) < 0.9 else [1.0, 0.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(nt, e1)
    dirs = (
        (sin_t * np.cos(phi))[..., None] * e1
        + (sin_t * np.sin(phi))[..., None] * e2
        + np.sqrt(1 - sin_t**2)[..., None] * nt
    ).reshape(-1, 3)
    going = dirs[:, 2] < -1e-9  # toward the wall (z decreasing)
    spot_c = scene.spots.mean(axis=0)
    means, weights = [], []
    for j in lit:
        x = scene.cells[j]
        t = -x[2] / dirs[going, 2]
        w = x + t[:, None] * dirs[going]
        # directions that miss the wall plane (parallel) carry no light: count them as 0
        g = _transfer(w, scene.cells, WALL_NORMAL, scene.target_normal, [])  # (P, J)
        form = (g @ f) * scene.cell_area / math.pi  # F(w -> cells weighted by f)
        means.append(form.sum() / len(dirs))
        d = x - spot_c
        r2 = d @ d
        weights.append(f[j] * max(d[2], 0.0) * max(-(d @ nt), 0.0) / r2**2)
    weights = np.asarray(weights)
    mean_form = float(np.average(means, weights=weights)) if weights.sum() > 0 else 0.0
    return scene.wall_albedo * (scene.target_albedo + scene.target_specular) * mean_form


def _closed_form_at(scene: Scene, spot: SpotProfile, f, center, size, n: int = 16):
    """(patch scene, L3) with L3 (n, n) the all-spots three-bounce radiance (W m^-2 sr^-1,
    closed form) on an n x n pixel grid covering ``size`` (m) around ``center`` (x, y) on the
    wall (the scene with only its pixel grid replaced: no camera is involved)."""
    from nlos_render.transport.analytic import AnalyticTransport

    (cx, cy), (sx, sy) = center, size
    patch = dataclasses.replace(
        scene,
        shape=(n, n),
        pixel_origin=np.array([cx - sx / 2, cy + sy / 2, 0.0]),
        du=np.array([sx / n, 0.0, 0.0]),
        dv=np.array([0.0, -sy / n, 0.0]),
    )
    y = AnalyticTransport(patch, spot, dtype="float64").render(f).numpy().sum(axis=0)
    return patch, y


def occluder_relay_estimate(scene: Scene, spot: SpotProfile, f: np.ndarray, n: int = 8) -> float:
    """eta_occ: five-bounce light through the occluder, relative to the three-bounce signal in
    the field of view, for its two orders (closed-form quadratures; the occluder as n x n nodes,
    diffuse on its wall-facing side; the black board blocks what it hides):

    - relay: the target's light on the wall reaches the occluder and comes back to the FOV,
      camera <- FOV <- occluder <- wall <- target <- spot;
    - indirect light on the target: spot light reflected by the occluder onto the wall lights
      the target, camera <- FOV <- target <- wall <- occluder <- spot (background subtraction
      keeps it: it needs the target).

    The target's light on the wall is the closed form on a 2 m x 2 m patch around the occluder
    (clipped to the wall); the same patch carries the occluder's light."""
    o = scene.occluder
    if o is None or not np.any(f):
        return 0.0
    f = np.asarray(f, dtype=np.float64).reshape(-1)
    hx, hy = scene.wall_half_size
    lo = np.maximum(o.center[:2] - 1.0, [-hx, -hy])
    hi = np.minimum(o.center[:2] + 1.0, [hx, hy])
    patch, l3_patch = _closed_form_at(scene, spot, f, (lo + hi) / 2, hi - lo)
    t = (np.arange(n) + 0.5) / n * 2 - 1
    nodes = (o.center + t[:, None, None] * o.half_u + t[None, :, None] * o.half_v).reshape(-1, 3)
    a_o = 4 * np.linalg.norm(o.half_u) * np.linalg.norm(o.half_v) / len(nodes)
    down = np.array([0.0, 0.0, -1.0])  # the occluder's wall-facing side
    wall_pts = patch.pixel_centers().reshape(-1, 3)
    g_wo = _transfer(wall_pts, nodes, WALL_NORMAL, down, [scene.board])  # (P, O)
    fov = scene.fov_rectangle()
    fov_size = 2 * np.abs([fov.half_u[0], fov.half_v[1]])
    fsc, l3_fov = _closed_form_at(scene, spot, f, fov.center[:2], fov_size)
    fov_pts = fsc.pixel_centers().reshape(-1, 3)
    rho_w, rho_o = scene.wall_albedo, scene.occluder_albedo
    # relay: E(o) from the target light on the wall, back to the FOV
    e_occ = (l3_patch.reshape(-1) @ g_wo) * patch.pixel_area  # (O,) W m^-2
    g_of = _transfer(nodes, fov_pts, down, WALL_NORMAL, [scene.board])  # (O, F)
    relay = rho_w * rho_o / math.pi**2 * (e_occ @ g_of).sum() * a_o
    # indirect: spot -> occluder -> wall patch -> cells -> FOV, against spot -> cells -> FOV
    power = spot.power * spot.transmission  # W per spot, as a point
    g_so = _transfer(scene.spots, nodes, WALL_NORMAL, down, [scene.board])  # (L, O)
    e_o = rho_w * power / math.pi * g_so  # (L, O) irradiance at the occluder
    l_wall = rho_w * rho_o / math.pi**2 * (e_o @ g_wo.T) * a_o  # (L, P) wall radiance
    cells = scene.cells
    g_wc = _transfer(wall_pts, cells, WALL_NORMAL, scene.target_normal, [])  # (P, J)
    e_ind = (l_wall @ g_wc) * patch.pixel_area  # (L, J)
    e_dir = (
        rho_w
        * power
        / math.pi
        * _transfer(scene.spots, cells, WALL_NORMAL, scene.target_normal, [])
    )
    g_cf = _transfer(cells, fov_pts, scene.target_normal, WALL_NORMAL, []).sum(-1)  # (J,)
    indirect = (e_ind @ (f * g_cf)).sum() / (e_dir @ (f * g_cf)).sum()
    return float(relay / l3_fov.sum() + indirect)


def depth_for(eta: float, tolerance: float, cap: int) -> int:
    """Smallest odd max_depth >= 3 whose first omitted order (eta^k) is below ``tolerance``."""
    depth, omitted = 3, eta
    while omitted > tolerance and depth + 2 <= cap:
        depth, omitted = depth + 2, omitted * eta
    return depth


def point_spot_error(cfg: DictConfig, f: np.ndarray) -> float:
    """Relative L2 difference of the closed-form stack with a point spot vs the configured
    extended spot, for target f, at 16 x 16 pixels (measured, not modelled)."""
    from nlos_render.config import load
    from nlos_render.transport.analytic import AnalyticTransport

    base = {"scene.camera.resolution": [16, 16], "transport": {"kind": "analytic"}}
    stacks = []
    for profile in ("point", cfg.scene.laser.profile):
        c = load(
            OmegaConf.masked_copy(cfg, ["scene", "target", "noise", "render", "seed"]),
            **{
                **base,
                "scene.laser.profile": profile,
            },
        )
        stacks.append(AnalyticTransport.from_config(c, dtype="float64").render(f).numpy())
    ref = np.linalg.norm(stacks[1])
    return float(np.linalg.norm(stacks[0] - stacks[1]) / ref) if ref > 0 else 0.0


def choose(cfg: DictConfig, scene: Scene, f: np.ndarray) -> TransportChoice:
    """The transport for a ``transport.kind=auto`` config and target f (J,)."""
    t = cfg.transport
    tol = float(t.tolerance)
    spot = SpotProfile.from_config(cfg.scene.laser)
    eta_target = interreflection_estimate(scene, f)
    eta_occluder = occluder_relay_estimate(scene, spot, f)
    eta = eta_target + eta_occluder
    blocked = occluder_in_light_paths(scene, spot)
    mesh = cfg.target.kind == "glyph" and bool(cfg.target.mesh)
    checks = {
        "glyph_mesh": mesh,
        "occluder": blocked,
        "tolerance": tol,
        "eta_target": eta_target,
        "eta_occluder": eta_occluder,
    }
    reasons = []
    if mesh:
        reasons.append(
            f"the glyph is a foam-board mesh {cfg.target.thickness} m thick: its edges are not "
            "in the closed form"
        )
    for path, hit in blocked.items():
        if hit:
            reasons.append(f"the occluder meets the {path.replace('_', ' ')} light paths")
    if eta > tol:
        reasons.append(f"higher bounces, estimated {eta:.2g} of the signal, exceed {tol:g}")
    if not reasons:
        why = [
            "target is planar cells",
            "occluder clear of all light paths" if scene.occluder is not None else "no occluder",
            f"higher bounces estimated {eta:.2g} <= tolerance {tol:g}",
        ]
        return TransportChoice(
            "analytic", why, eta, spot_profile=cfg.scene.laser.profile, checks=checks
        )
    depth = depth_for(eta, tol, int(t.max_depth)) if t.estimator == "path" else 3
    profile, err = cfg.scene.laser.profile, None
    if profile != "point":
        err = point_spot_error(cfg, f)
        if err < tol:
            profile = "point"
            reasons.append(f"point spot: the extended spot changes the stack by {err:.2g}")
    return TransportChoice("mitsuba", reasons, eta, depth, profile, err, checks)


def resolve(cfg: DictConfig, scene: Scene, f: np.ndarray) -> tuple[DictConfig, TransportChoice]:
    """A copy of ``cfg`` whose transport is the chosen concrete one, and the choice (logged)."""
    from nlos_render.config import AnalyticTransportConfig, MitsubaTransportConfig

    choice = choose(cfg, scene, f)
    out = copy.deepcopy(cfg)
    with open_dict(out):
        if choice.kind == "analytic":
            out.transport = OmegaConf.structured(AnalyticTransportConfig)
        else:
            out.transport = OmegaConf.structured(
                MitsubaTransportConfig(
                    estimator=cfg.transport.estimator,
                    max_depth=choice.max_depth,
                    background="subtract" if cfg.transport.estimator == "path" else "none",
                )
            )
            out.scene.laser.profile = choice.spot_profile
    log.info("transport=auto chose %s: %s", choice.kind, "; ".join(choice.reasons))
    return out, choice
