"""``transport=auto``: the cheapest transport that is accurate enough for the scene, and why.

The closed form (radiometric :class:`AnalyticTransport`) is exact for wall -> planar Lambertian
cells -> spot light with nothing in between, and with ``transport.orders=-1`` for every wall
<-> board (and occluder) exchange as well (transport/interreflection.py). It is chosen when

1. the target is cells (units, patterns, rasterised glyphs), not a foam-board mesh (its edges
   and thickness are not in the closed form);
2. the occluder is clear of the three-bounce light paths: it does not meet the convex hull of
   the spots' quadrature nodes and the board (all spot -> cell segments lie in it) nor that of
   the board and the field of view (all cell -> wall segments), tested exactly by a linear
   program;

with ``orders=0`` (the three-bounce form, linear in f) where the light it omits, measured by
the radiosity model for this target at 16 x 16 pixels (:func:`omitted_light`), is at most
``transport.tolerance``, and ``orders=-1`` otherwise.

Otherwise Mitsuba's stock ``path`` estimator with background subtraction renders the scene, with
the smallest odd ``max_depth`` whose omitted orders (by the same model) are below the tolerance,
and with a point spot when the extended spot changes the closed-form stack by less than the
tolerance (measured with the analytic transport at 16 x 16 pixels for this target).
"""

from __future__ import annotations

import copy
import logging
from dataclasses import dataclass, field

import numpy as np
from omegaconf import DictConfig, OmegaConf, open_dict
from scipy.optimize import linprog

from nlos_render.scene.geometry import Rectangle, Scene
from nlos_render.scene.spot import SpotProfile

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TransportChoice:
    kind: str  # "analytic" or "mitsuba"
    reasons: list[str]
    interreflection: float  # light the three-bounce form omits, over its signal (the model's)
    max_depth: int = 3
    spot_profile: str = "diffraction"
    spot_error: float | None = None  # measured point-vs-extended relative L2 (None: not needed)
    checks: dict = field(default_factory=dict)
    orders: int = 0  # the analytic choice's transport.orders

    def to_meta(self) -> dict:
        return {
            "chosen": self.kind,
            "reasons": list(self.reasons),
            "interreflection": self.interreflection,
            "orders": self.orders,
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


def omitted_light(cfg: DictConfig, f: np.ndarray, max_orders: int = 16) -> tuple[float, list]:
    """(eta, tail): eta = the light the three-bounce form omits for target f, sum(y_all -
    y_3) / sum(y_3), and tail[k] = sum(y_all - y_k) / sum(y_all) for k extra wall bounces
    (k = 0 ... until below 1e-6 or ``max_orders``), by the radiosity model at 16 x 16 pixels
    (the scene's own field of view and spots)."""
    from nlos_render.transport.analytic import AnalyticTransport

    c = _closed_form_config(cfg, {})
    scene = Scene.from_config(c, log_warnings=False)
    spot = SpotProfile.from_config(c.scene.laser)
    full = AnalyticTransport(scene, spot, dtype="float64", orders=-1)
    y_all = float(full.render(f).sum())
    if y_all <= 0:
        return 0.0, [0.0]
    tail, k = [], 0
    while k <= max_orders:
        part = full.with_orders(k)
        tail.append(max(0.0, (y_all - float(part.render(f).sum())) / y_all))
        if tail[-1] < 1e-6:
            break
        k += 1
    return tail[0] / (1.0 - tail[0]), tail


def _closed_form_config(cfg: DictConfig, extra: dict) -> DictConfig:
    """The config's scene (and target, noise, seed) with the analytic transport at 16 x 16 px."""
    from nlos_render.config import load

    base = {"scene.camera.resolution": [16, 16], "transport": {"kind": "analytic"}}
    return load(
        OmegaConf.masked_copy(cfg, ["scene", "target", "noise", "render", "seed"]),
        **{**base, **extra},
    )


def depth_for(tail: list, tolerance: float, cap: int) -> int:
    """Smallest odd max_depth >= 3 whose omitted orders (``tail`` of :func:`omitted_light`)
    are below ``tolerance``, at most ``cap``."""
    k = next((k for k, t in enumerate(tail) if t <= tolerance), len(tail))
    return min(3 + 2 * k, cap - (cap + 1) % 2)


def point_spot_error(cfg: DictConfig, f: np.ndarray) -> float:
    """Relative L2 difference of the closed-form stack with a point spot vs the configured
    extended spot, for target f, at 16 x 16 pixels (measured, not modelled)."""
    from nlos_render.transport.analytic import AnalyticTransport

    stacks = []
    for profile in ("point", cfg.scene.laser.profile):
        c = _closed_form_config(cfg, {"scene.laser.profile": profile})
        stacks.append(AnalyticTransport.from_config(c, dtype="float64").render(f).numpy())
    ref = np.linalg.norm(stacks[1])
    return float(np.linalg.norm(stacks[0] - stacks[1]) / ref) if ref > 0 else 0.0


def choose(cfg: DictConfig, scene: Scene, f: np.ndarray) -> TransportChoice:
    """The transport for a ``transport.kind=auto`` config and target f (J,)."""
    t = cfg.transport
    tol = float(t.tolerance)
    spot = SpotProfile.from_config(cfg.scene.laser)
    eta, tail = omitted_light(cfg, f)
    blocked = occluder_in_light_paths(scene, spot)
    mesh = cfg.target.kind == "glyph" and bool(cfg.target.mesh)
    checks = {
        "glyph_mesh": mesh,
        "occluder": blocked,
        "tolerance": tol,
        "omitted_by_three_bounce": eta,
        "omitted_after_orders": tail,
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
    if not reasons:
        orders = 0 if eta <= tol else -1
        why = [
            "target is planar cells",
            "occluder clear of the three-bounce paths"
            if scene.occluder is not None
            else "no occluder",
            f"interreflection {eta:.2g} of the signal <= tolerance {tol:g}: three bounces"
            if orders == 0
            else f"interreflection {eta:.2g} of the signal > tolerance {tol:g}: every order "
            "(transport.orders=-1)",
        ]
        return TransportChoice(
            "analytic", why, eta, spot_profile=cfg.scene.laser.profile, checks=checks, orders=orders
        )
    depth = depth_for(tail, tol, int(t.max_depth)) if t.estimator == "path" else 3
    if depth > 3:
        reasons.append(f"interreflection {eta:.2g} of the signal: max_depth {depth}")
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
            out.transport = OmegaConf.structured(AnalyticTransportConfig(orders=choice.orders))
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
