"""One render: config -> scene -> target f -> stack y (and noisy y) -> files with provenance."""

from __future__ import annotations

import hashlib
import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from omegaconf import DictConfig, OmegaConf

from nlos_render import io
from nlos_render.camera.noise import NoiseModel, background, noise_from_config
from nlos_render.scene.geometry import Scene
from nlos_render.scene.spot import SpotProfile
from nlos_render.scene.targets import make_target

if TYPE_CHECKING:  # torch is imported where a transport is made
    from nlos_render.transport.analytic import AnalyticTransport

log = logging.getLogger(__name__)

# Independent random streams derived from the one global seed (numpy SeedSequence entropy
# [seed, stream]): changing how one is used never shifts another.
STREAM_TARGET, STREAM_NOISE = 0, 1


def rng_for(seed: int, stream: int) -> np.random.Generator:
    return np.random.default_rng([int(seed), stream])


@dataclass
class Rendered:
    cfg: DictConfig
    scene: Scene
    spot: SpotProfile
    transport: AnalyticTransport  # or MitsubaTransport, same interface
    f: np.ndarray  # (rows, cols)
    y: np.ndarray  # (L, H, W) float32, W m^-2 sr^-1, before noise
    y_noisy: np.ndarray | None = None  # (L, H, W) float32, background-subtracted
    background: np.ndarray | None = None  # (L, H, W) float64
    noise: NoiseModel | None = None
    singular_values: dict | None = None
    mesh: object | None = None  # TargetMesh when a glyph is path traced as a mesh
    choice: object | None = None  # TransportChoice of transport=auto
    timings: dict = field(default_factory=dict)


def make_transport(cfg: DictConfig, scene: Scene):
    """The transport named by ``cfg.transport.kind``: AnalyticTransport or MitsubaTransport."""
    if cfg.transport.kind == "mitsuba":
        from nlos_render.mitsuba.transport import MitsubaTransport

        return MitsubaTransport.from_config(cfg, scene)
    import torch  # here: a corpus composed from the cached basis never needs torch

    from nlos_render.transport.analytic import AnalyticTransport

    if cfg.transport.threads:
        torch.set_num_threads(int(cfg.transport.threads))
    return AnalyticTransport.from_config(cfg, scene)


def glyph_mesh_for(cfg: DictConfig, scene: Scene):
    """The foam-board mesh a path-traced glyph target uses (None: the target is cells f)."""
    from nlos_render.scene.meshes import glyph_mesh, renders_glyph_mesh

    if renders_glyph_mesh(cfg):
        return glyph_mesh(cfg, scene)
    return None


def render(cfg: DictConfig) -> Rendered:
    """Render the stack of a validated config (see :func:`nlos_render.config.load`)."""
    t = cfg.transport
    timings = {}
    t0 = time.perf_counter()
    scene = Scene.from_config(cfg)
    f = make_target(cfg, rng_for(cfg.seed, STREAM_TARGET))
    choice = None
    if t.kind == "auto":
        from nlos_render.transport.auto import resolve

        cfg_used, choice = resolve(cfg, scene, f)
    else:
        cfg_used = cfg
    spot = SpotProfile.from_config(cfg_used.scene.laser)
    transport = make_transport(cfg_used, scene)
    timings["setup_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    mesh = glyph_mesh_for(cfg_used, scene)
    if mesh is not None:
        y = transport.render_mesh(mesh, value=float(cfg.target.value))
    else:
        y = np.asarray(transport.render(f), dtype=np.float32)
    timings["transport_s"] = time.perf_counter() - t0
    out = Rendered(cfg, scene, spot, transport, f, y, mesh=mesh, choice=choice, timings=timings)
    if cfg.noise.enabled:
        t0 = time.perf_counter()
        out.background = background(scene, spot, float(cfg.noise.ambient_radiance))
        fov = scene.fov_rectangle().center
        out.noise = noise_from_config(cfg, y, out.background, scene.pixel_area, fov)
        noisy = out.noise.apply(y, out.background, rng_for(cfg.seed, STREAM_NOISE))
        out.y_noisy = noisy.astype(np.float32)
        timings["noise_s"] = time.perf_counter() - t0
    if cfg_used.transport.kind == "analytic" and cfg_used.transport.report_conditioning:
        t0 = time.perf_counter()
        out.singular_values = transport.singular_values()
        timings["conditioning_s"] = time.perf_counter() - t0
    return out


def meta(r: Rendered, outputs: dict[str, str]) -> dict:
    """meta.json: everything needed to recompute the stack independently, plus provenance."""
    sc = r.scene
    geometry = sc.to_meta()
    geometry["target"]["values"] = r.f.reshape(-1).tolist()
    if r.mesh is not None:  # the stack shows the mesh; values are its rasterisation
        geometry["target"]["mesh"] = r.mesh.to_meta()
    m = {
        "units": {"length": "m", "power": "W", "value": "W m^-2 sr^-1", "angle": "rad"},
        **geometry,
        "laser": {
            "power": sc.laser_power,
            "position": sc.laser_position.tolist(),
            "spots": sc.spots.tolist(),
            "spot_grid": sc.spot_grid.tolist(),
            "scan_order": str(r.cfg.scene.scan.order),
            "incidence": sc.incidence_angles().tolist(),
            "profile": r.spot.to_meta(sc.spots, r.transport.spot_order),
        },
        "transport": {
            **r.transport.to_meta(),
            **({"auto": r.choice.to_meta()} if r.choice is not None else {}),
        },
        "stack": {
            "channels": io.channel_names(sc.n_spots),
            "peak": float(np.max(np.abs(r.y))),
            "mean": float(np.mean(r.y)),
        },
        "seed": int(r.cfg.seed),
        "seed_streams": {
            "target": [int(r.cfg.seed), STREAM_TARGET],
            "noise": [int(r.cfg.seed), STREAM_NOISE],
            "derivation": "numpy.random.default_rng([seed, stream])",
        },
        "warnings": list(sc.warnings),
        "outputs": outputs,
        "config": OmegaConf.to_container(r.cfg, resolve=True),
        "versions": io.versions(),
        "git": io.git_state(),
    }
    if r.noise is not None:
        m["noise"] = {
            "electrons_per_radiance": r.noise.k,
            "calibrated_to_snr_db": r.cfg.noise.snr_db,
            "snr_db_per_image": r.noise.snr_db(r.y, r.background).tolist(),
            "mean_signal_electrons": float(r.noise.k * np.mean(r.y)),
            "background_peak": float(np.max(r.background)),
            "background_subtraction": r.noise.background_subtraction,
        }
    if r.singular_values is not None:
        sv = r.singular_values
        m["conditioning"] = {
            "singular_values_all_spots": sv["all"].tolist(),
            "cond_all_spots": float(sv["all"][0] / sv["all"][-1]),
            "cond_per_spot": (sv["per_spot"][:, 0] / sv["per_spot"][:, -1]).tolist(),
        }
    return m


def write(r: Rendered, outdir: Path | str) -> dict[str, str]:
    """Write stack.exr (+ stack_noisy.exr), pictures and meta.json (last) into ``outdir``.

    Returns {file name: sha256}."""
    outdir = Path(outdir)
    files = {"stack.exr": lambda p: io.write_stack_exr(p, r.y)}
    if r.y_noisy is not None:
        files["stack_noisy.exr"] = lambda p: io.write_stack_exr(p, r.y_noisy)
    if r.cfg.pictures:
        unit = "W m^-2 sr^-1"
        files["stack.png"] = lambda p: _png(
            p,
            io.contact_sheet(
                r.y,
                r.scene.spot_grid,
                "stack y (before noise), spots as seen from the camera",
                unit,
            ),
        )
        if r.y_noisy is not None:
            files["stack_noisy.png"] = lambda p: _png(
                p,
                io.contact_sheet(
                    r.y_noisy, r.scene.spot_grid, "noisy stack, background subtracted", unit
                ),
            )
        files["target.png"] = lambda p: _png(
            p,
            io.target_figure(
                r.f, f"target f ({r.cfg.target.kind}), {r.f.shape[0]}x{r.f.shape[1]} cells"
            ),
        )
    digests = {}
    for name, writer in files.items():
        writer(outdir / name)
        digests[name] = hashlib.sha256((outdir / name).read_bytes()).hexdigest()
    io.write_json(outdir / "meta.json", meta(r, digests))
    return digests


def _png(path: Path, fig) -> None:
    import matplotlib.pyplot as plt

    io.write_png(path, fig)
    plt.close(fig)
