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
the radiosity model for this target at 16 x 16 pixels (:func:`omitted_light`), is within both
tolerances, and ``orders=-1`` otherwise. A model error is within them when it is at most
``transport.tolerance`` of the light and, with camera noise, its chi2 against that noise (the
sum over the stack of error^2 / variance) is at most ``transport.noise_tolerance``: what moves a
decoder is the error against the noise, not against the light (at 0.3 m the orders past depth 5
are 0.13-0.2% of the light, chi2 ~100-200, and they take the MAP from 80% of the targets to
47%; benchmarks/results/path_traced_posterior_03m_depth.md).

Otherwise Mitsuba's stock ``path`` estimator with background subtraction renders the scene, with
the smallest odd ``max_depth`` whose omitted orders (by the same model) are within both
tolerances, and with a point spot when the extended spot changes the closed-form stack by an
error within them (measured with the analytic transport at 16 x 16 pixels for this target).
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


@dataclass(frozen=True)
class OmittedLight:
    """The light a truncated transport leaves out, for one target, by the radiosity model at
    16 x 16 pixels (the scene's own field of view, spots and noise).

    ``eta``: what the three-bounce form omits, sum(y_all - y_3) / sum(y_3). ``tail[k]``:
    sum(y_all - y_k) / sum(y_all) for k extra wall bounces. ``chi2[k]``: the same omission
    against the camera noise, sum((y_all - y_k)^2 / var) over the stack at the config's
    resolution (the 16 px sum scaled by the pixel count: the omitted orders and the noise are
    smooth over the wall), var the noise model's at y_all; None without noise. A model error
    of chi2 c moves the truth's log-likelihood by c / 2 on average and sqrt(c) nats sd."""

    eta: float
    tail: list
    chi2: list | None

    def chi2_at(self, k: int) -> float | None:
        """chi2[k] (None without noise)."""
        return None if self.chi2 is None else self.chi2[k]


def omitted_light(cfg: DictConfig, f: np.ndarray, max_orders: int = 16) -> OmittedLight:
    """The light each order count omits for target f (J,): k = 0 ... until both the relative
    tail is below 1e-6 and chi2 below 1e-4 (or ``max_orders``); see :class:`OmittedLight`."""
    from nlos_render.transport.analytic import AnalyticTransport

    c = _closed_form_config(cfg, {})
    scene = Scene.from_config(c, log_warnings=False)
    spot = SpotProfile.from_config(c.scene.laser)
    full = AnalyticTransport(scene, spot, dtype="float64", orders=-1)
    y_all = full.render(f).numpy()
    if y_all.sum() <= 0:
        return OmittedLight(0.0, [0.0], None if not cfg.noise.enabled else [0.0])
    inv_var = inverse_noise_variance(cfg, c, scene, spot, y_all)
    tail, chi2, k = [], [], 0
    while k <= max_orders:
        d = y_all - full.with_orders(k).render(f).numpy()
        tail.append(max(0.0, float(d.sum() / y_all.sum())))
        chi2.append(float(np.sum(d * d * inv_var)) if inv_var is not None else 0.0)
        if tail[-1] < 1e-6 and chi2[-1] < 1e-4:
            break
        k += 1
    return OmittedLight(tail[0] / (1.0 - tail[0]), tail, chi2 if inv_var is not None else None)


def inverse_noise_variance(cfg, c, scene, spot, y):
    """1 / var of the 16 px stack ``y`` (c: its config) under ``cfg``'s noise, times the
    config's stack pixels per 16 px pixel (so that sums estimate the full stack's); None
    without noise."""
    from nlos_render.camera.noise import background, noise_from_config

    if not cfg.noise.enabled:
        return None
    b = background(scene, spot, float(c.noise.ambient_radiance))
    model = noise_from_config(c, y, b, scene.pixel_area, scene.fov_rectangle().center)
    h, w = cfg.scene.camera.resolution
    return (h * w / y[0].size) / model.variance(y, b)


def _closed_form_config(cfg: DictConfig, extra: dict) -> DictConfig:
    """The config's scene (and target, noise, seed) with the analytic transport at 16 x 16 px."""
    from nlos_render.config import load

    base = {"scene.camera.resolution": [16, 16], "transport": {"kind": "analytic"}}
    return load(
        OmegaConf.masked_copy(cfg, ["scene", "target", "noise", "render", "seed"]),
        **{**base, **extra},
    )


def orders_needed(omitted: OmittedLight, tolerance: float, noise_tolerance: float) -> int:
    """The fewest extra wall bounces k whose omitted orders are below ``tolerance`` of the
    light and (with noise) below ``noise_tolerance`` in chi2; one past the tail if none."""
    ok = (
        _within(t, omitted.chi2_at(k), tolerance, noise_tolerance)
        for k, t in enumerate(omitted.tail)
    )
    return next((k for k, good in enumerate(ok) if good), len(omitted.tail))


def depth_for(omitted: OmittedLight, tolerance: float, noise_tolerance: float, cap: int) -> int:
    """Smallest odd max_depth >= 3 whose omitted orders (:func:`orders_needed`) are below both
    tolerances, at most ``cap``."""
    return min(3 + 2 * orders_needed(omitted, tolerance, noise_tolerance), cap - (cap + 1) % 2)


def point_spot_error(cfg: DictConfig, f: np.ndarray) -> tuple[float, float | None]:
    """(relative L2 difference, its chi2 against the camera noise as in :class:`OmittedLight`,
    None without noise) of the closed-form stack with a point spot vs the configured extended
    spot, for target f, at 16 x 16 pixels (measured, not modelled)."""
    from nlos_render.transport.analytic import AnalyticTransport

    c_point, c = (
        _closed_form_config(cfg, {"scene.laser.profile": profile})
        for profile in ("point", cfg.scene.laser.profile)
    )
    extended = AnalyticTransport.from_config(c, dtype="float64")
    y = extended.render(f).numpy()
    ref = np.linalg.norm(y)
    if ref <= 0:
        return 0.0, None if not cfg.noise.enabled else 0.0
    d = AnalyticTransport.from_config(c_point, dtype="float64").render(f).numpy() - y
    inv_var = inverse_noise_variance(cfg, c, extended.scene, extended.spot, y)
    return float(np.linalg.norm(d) / ref), None if inv_var is None else float(
        np.sum(d * d * inv_var)
    )


def _within(rel: float, chi2: float | None, tol: float, noise_tol: float) -> bool:
    """Is a model error of relative size ``rel`` and noise chi2 ``chi2`` within both tolerances?"""
    return rel <= tol and (chi2 is None or chi2 <= noise_tol)


def _size(rel: float, chi2: float | None) -> str:
    """A model error in words: its relative size and, with noise, its chi2."""
    return f"{rel:.2g} of the signal" + ("" if chi2 is None else f" (chi2 {chi2:.2g})")


def choose(cfg: DictConfig, scene: Scene, f: np.ndarray) -> TransportChoice:
    """The transport for a ``transport.kind=auto`` config and target f (J,)."""
    t = cfg.transport
    tol, noise_tol = float(t.tolerance), float(t.noise_tolerance)
    bounds = f"tolerance {tol:g}" + (f", chi2 {noise_tol:g}" if cfg.noise.enabled else "")
    spot = SpotProfile.from_config(cfg.scene.laser)
    omitted = omitted_light(cfg, f)
    eta, chi2_3 = omitted.eta, omitted.chi2_at(0)
    blocked = occluder_in_light_paths(scene, spot)
    mesh = cfg.target.kind == "glyph" and bool(cfg.target.mesh)
    checks = {
        "glyph_mesh": mesh,
        "occluder": blocked,
        "tolerance": tol,
        "noise_tolerance": noise_tol,
        "omitted_by_three_bounce": eta,
        "omitted_after_orders": omitted.tail,
        "omitted_chi2_after_orders": omitted.chi2,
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
    size = _size(eta, chi2_3)
    if not reasons:
        orders = 0 if _within(eta, chi2_3, tol, noise_tol) else -1
        why = [
            "target is planar cells",
            "occluder clear of the three-bounce paths"
            if scene.occluder is not None
            else "no occluder",
            f"interreflection {size} within {bounds}: three bounces"
            if orders == 0
            else f"interreflection {size} exceeds {bounds}: every order (transport.orders=-1)",
        ]
        return TransportChoice(
            "analytic", why, eta, spot_profile=cfg.scene.laser.profile, checks=checks, orders=orders
        )
    depth = 3
    if t.estimator == "path":
        depth = depth_for(omitted, tol, noise_tol, int(t.max_depth))
        if depth > 3:
            reasons.append(f"interreflection {size}: max_depth {depth}")
        if 3 + 2 * orders_needed(omitted, tol, noise_tol) > depth:  # the cap binds
            k = (depth - 3) // 2
            left = _size(omitted.tail[k], omitted.chi2_at(k))
            reasons.append(f"capped at transport.max_depth: depth {depth} omits {left}")
    profile, err = cfg.scene.laser.profile, None
    if profile != "point":
        err, err_chi2 = point_spot_error(cfg, f)
        checks["point_spot_chi2"] = err_chi2
        if _within(err, err_chi2, tol, noise_tol):
            profile = "point"
            reasons.append(
                f"point spot: the extended spot changes the stack by {_size(err, err_chi2)}"
            )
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
