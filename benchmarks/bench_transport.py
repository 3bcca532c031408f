"""The speed/accuracy trade of the transports: path vs targeted vs analytic, side by side.

    .venv/bin/python benchmarks/bench_transport.py            # 256x256, ~10 min on 2 cores
    .venv/bin/python benchmarks/bench_transport.py --res 64   # a quick look

Default scene (25 spots, diffraction spot, occluder), one units target (seed 0). Reference: the
radiometric closed form in float64 at cell_order 6, spot_order 12, pixel_order 2 (converged to
~1e-7). For every method and setting: wall-clock time of one stack, the relative L2 error
||y - ref|| / ||ref|| and the per-pixel error (rms of (y - ref) / ref over pixels brighter than
10% of their spot's peak; for Monte Carlo this is the per-pixel noise), and camera samples per
second. The stock ``path`` estimator renders with background subtraction (the render without
the target from the same seed is subtracted; both renders are timed), max_depth 3: its
expectation is the closed form up to the target's shadow on the occluder's light. Efficiency =
1 / (error^2 x time); the variance ratio at equal time is the ratio of efficiencies.

Then: the unit basis (64 cells x 25 spots) by the targeted estimator, and the differences the
models have by design (measured, not hidden): higher bounces, the occluder's light, glyph
edges, the paper form, the point spot. Writes benchmarks/results/transport.{md,json,png}.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch
from _common import RESULTS, quiet, table

from nlos_render.config import load
from nlos_render.pipeline import STREAM_TARGET, rng_for
from nlos_render.scene.targets import make_target
from nlos_render.transport.analytic import AnalyticTransport
from nlos_render.transport.crosscheck import agreement

THREADS = 2


def errors(y: np.ndarray, ref: np.ndarray) -> dict:
    """Relative L2 and per-pixel rms relative error over the bright pixels."""
    bright = ref > 0.1 * ref.max(axis=(1, 2), keepdims=True)
    rel = (y[bright] - ref[bright]) / ref[bright]
    return {
        "rel_l2": float(np.linalg.norm(y - ref) / np.linalg.norm(ref)),
        "pixel_err": float(np.sqrt(np.mean(rel**2))),
    }


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def analytic_rows(cfg, f, ref) -> list[dict]:
    rows = []
    for cell_order, spot_order in ((1, 2), (1, 4), (2, 4), (2, 8), (4, 8)):
        tr = AnalyticTransport.from_config(cfg, cell_order=cell_order, spot_order=spot_order)
        tr.render(f)  # warm-up (allocator, kernels)
        y, dt = timed(lambda tr=tr: tr.render(f).numpy())
        rows.append(
            {
                "method": "analytic f32",
                "setting": f"cell {cell_order}, spot {spot_order}",
                "time_s": dt,
                "samples_per_s": float("nan"),
                **errors(y, ref),
            }
        )
    return rows


def mitsuba_rows(cfg, f, ref, estimator, sampler, spps, **kw) -> list[dict]:
    from nlos_render.mitsuba.transport import MitsubaTransport

    H, W = cfg.scene.camera.resolution
    L = len(ref)
    rows = []
    # Compile first: the independent sampler's kernels do not depend on spp (one warm-up at
    # the first row's spp serves every row); other samplers bake the sample count in (warm-up
    # per row). Every time below is of a second, warm render.
    if sampler == "independent":
        warm = MitsubaTransport.from_config(cfg, estimator=estimator, spp=spps[0], **kw)
        warm.render(f, seed=999)
    for spp in spps:
        mt = MitsubaTransport.from_config(
            cfg, estimator=estimator, sampler=sampler, spp=spp, threads=THREADS, **kw
        )
        if sampler != "independent":
            mt.render(f, seed=999)
        y, dt = timed(lambda mt=mt: mt.render(f, seed=1))
        camera_samples = H * W * spp * (1 if estimator == "targeted" else L)
        if kw.get("background") == "subtract":
            camera_samples *= 2
        rows.append(
            {
                "method": f"{estimator} {sampler}",
                "setting": f"{spp} spp",
                "spp": spp,
                "time_s": dt,
                "samples_per_s": camera_samples / dt,
                **errors(y, ref),
            }
        )
    return rows


def basis_rows(cfg, ref_basis, spps, sampler) -> list[dict]:
    from nlos_render.mitsuba.transport import MitsubaTransport

    rows = []
    for spp in spps:
        mt = MitsubaTransport.from_config(cfg, spp=spp, sampler=sampler, threads=THREADS)
        A, dt = timed(mt.basis)
        bright = ref_basis > 0.1 * ref_basis.max(axis=(1, 2), keepdims=True)
        rel = (A[bright] - ref_basis[bright]) / ref_basis[bright]
        rows.append(
            {
                "basis": f"targeted {sampler}",
                "spp": spp,
                "time_s": dt,
                "pixel_noise": float(np.sqrt(np.mean(rel**2))),
                "rel_l2": float(np.linalg.norm(A - ref_basis) / np.linalg.norm(ref_basis)),
                "mean_ratio": float(A.sum() / ref_basis.sum()),
            }
        )
    return rows


def by_design_rows(res: int) -> list[dict]:
    """Differences between models that are there by design, at res x res (seed 0 target)."""
    from nlos_render.mitsuba.transport import MitsubaTransport
    from nlos_render.scene.geometry import Scene
    from nlos_render.scene.meshes import glyph_mesh

    # the three-bounce closed form, what the targeted estimator traces
    base = {"scene.camera.resolution": [res, res], "noise.enabled": False, "transport.orders": 0}
    cfg = load(**base)
    f = make_target(cfg, rng_for(0, STREAM_TARGET)).reshape(-1)
    ref = AnalyticTransport.from_config(cfg, dtype="float64", cell_order=6).render(f).numpy()
    rows = []

    def ratio_row(what, totals, note):
        """totals: per-seed total signal relative to its reference."""
        se = totals.std(ddof=1) / np.sqrt(len(totals))
        rows.append(
            {"difference": what, "value": float(totals.mean()), "se": float(se), "note": note}
        )

    # The path estimator's noise is heavy-tailed (rare paths that find the small target carry
    # all the signal): many samples per pixel and 8 seeds; the differences between settings
    # come from the same seeds, so they share paths and are far more precise than each ratio.
    seeds, spp = range(8), 2048
    totals = {}
    for depth, background in ((3, "none"), (3, "subtract"), (5, "subtract")):
        mt = MitsubaTransport.from_config(
            cfg, estimator="path", spp=spp, max_depth=depth, background=background
        )
        totals[depth, background] = np.array([mt.render(f, seed=10 + k).sum() for k in seeds])
        totals[depth, background] /= ref.sum()
    ratio_row("path depth 3, no subtraction / analytic", totals[3, "none"], "raw capture")
    ratio_row(
        "path depth 3, background subtracted / analytic",
        totals[3, "subtract"],
        "expectation 1: cells on the board cast no extra shadow (see docs/benchmarks.md)",
    )
    ratio_row(
        "occluder light: (no subtraction - subtracted) / analytic",
        totals[3, "none"] - totals[3, "subtract"],
        "removed by background subtraction",
    )
    ratio_row(
        "higher bounces: (depth 5 - depth 3) / analytic",
        totals[5, "subtract"] - totals[3, "subtract"],
        "five-bounce light",
    )
    five = AnalyticTransport.from_config(cfg, dtype="float64", cell_order=6, orders=1)
    rows.append(
        {
            "difference": "the radiosity model's five-bounce light (transport.orders=1) / analytic",
            "value": float(five.render(f).numpy().sum() / ref.sum() - 1),
            "se": float("nan"),
            "note": "predicts the row above (transport/interreflection.py)",
        }
    )
    seeds = range(4)
    glyph = {**base, "target.kind": "glyph", "target.glyph": "K"}
    for thickness in (0.005, 0.02):
        gcfg = load(**{**glyph, "target.thickness": thickness})
        mesh = glyph_mesh(gcfg, Scene.from_config(gcfg, log_warnings=False))
        mt = MitsubaTransport.from_config(gcfg, spp=64)
        fine = load(**{**glyph, "scene.target.cells": [128, 128]})
        gref = AnalyticTransport.from_config(fine).render(make_target(fine, None)).numpy()
        ratio_row(
            f"glyph K mesh {thickness * 1000:.0f} mm / rasterised (128^2 cells)",
            np.array([mt.render_mesh(mesh, seed=20 + k).sum() for k in seeds]) / gref.sum(),
            "edge faces facing the wall",
        )
    paper = AnalyticTransport.from_config(cfg, form="paper").render(f).numpy()
    rows.append(
        {
            "difference": "paper form (Eq. 6, K=1) / radiometric",
            "value": float(paper.sum() / ref.sum()),
            "se": float("nan"),
            "note": "different function: missing cosines and 1/pi^3; shape differs too",
        }
    )
    point = load(**{**base, "scene.laser.profile": "point"})
    yp = AnalyticTransport.from_config(point, dtype="float64", cell_order=6).render(f).numpy()
    rows.append(
        {
            "difference": "point spot vs diffraction spot, relative L2",
            "value": float(np.linalg.norm(yp - ref) / np.linalg.norm(ref)),
            "se": float("nan"),
            "note": "53.9 m range, 10 mm spot, board 0.5 m",
        }
    )
    return rows


def plots(rows: list[dict]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    for method in dict.fromkeys(r["method"] for r in rows):
        pts = [r for r in rows if r["method"] == method]
        t = [r["time_s"] for r in pts]
        axes[0].loglog(t, [max(r["rel_l2"], 1e-12) for r in pts], "o-", label=method)
        axes[1].loglog(t, [max(r["pixel_err"], 1e-12) for r in pts], "o-", label=method)
    labels = ("relative L2 error", "per-pixel error (rms, bright pixels)")
    for ax, what in zip(axes, labels, strict=True):
        ax.set_xlabel("wall-clock time of one 25-spot stack (s)")
        ax.set_ylabel(f"{what} vs converged closed form")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[0].set_title("speed vs accuracy, 256x256, 2 threads")
    RESULTS.mkdir(exist_ok=True)
    fig.savefig(RESULTS / "transport.png", dpi=110)


def speed_section(cfg, f, ref) -> dict:
    rows = analytic_rows(cfg, f, ref)
    rows += mitsuba_rows(cfg, f, ref, "targeted", "independent", (4, 16, 64))
    rows += mitsuba_rows(cfg, f, ref, "targeted", "ldsampler", (4, 16, 64))
    rows += mitsuba_rows(cfg, f, ref, "path", "independent", (16, 64, 256), background="subtract")

    def efficiency(r):
        return 1.0 / (r["rel_l2"] ** 2 * r["time_s"])

    path_best = max((r for r in rows if r["method"].startswith("path")), key=efficiency)
    ratios = [
        {
            "estimator": r["method"] + ", " + r["setting"],
            "variance_ratio_vs_path": efficiency(r) / efficiency(path_best),
        }
        for r in rows
        if r["method"].startswith("targeted")
    ]
    # Monte Carlo agreement at full resolution: 4 seeds of the targeted estimator
    from nlos_render.mitsuba.transport import MitsubaTransport

    mt = MitsubaTransport.from_config(cfg, spp=16, threads=THREADS)
    agree = agreement(np.stack([mt.render(f, seed=50 + k) for k in range(4)]), ref)
    return {
        "rows": rows,
        "variance_ratios": ratios,
        "path_best": path_best["setting"],
        "agreement": str(agree),
        "agreement_passed": bool(agree.passed),
    }


def report(p: dict) -> str:
    res, design_res = p["res"], p["design_res"]
    md = f"### Transport speed vs accuracy ({res}x{res}, 25 spots, {p['variant']}, "
    md += f"{p['threads']} threads)\n\n"
    md += table(
        p["rows"],
        ["method", "setting", "time_s", "rel_l2", "pixel_err", "samples_per_s"],
        {"time_s": "{:.2f}", "rel_l2": "{:.2e}", "pixel_err": "{:.2e}", "samples_per_s": "{:.3g}"},
    )
    best = (
        p.get("path_best")
        or max(
            (r for r in p["rows"] if r["method"].startswith("path")),
            key=lambda r: 1.0 / (r["rel_l2"] ** 2 * r["time_s"]),
        )["setting"]
    )
    md += f"\nVariance ratio at equal time, vs the best `path` row ({best}):\n\n"
    md += table(
        p["variance_ratios"],
        ["estimator", "variance_ratio_vs_path"],
        {"variance_ratio_vs_path": "{:.3g}"},
    )
    verdict = {True: " -> agrees within Monte Carlo noise", False: " -> DISAGREES"}
    md += (
        f"\nTargeted 16 spp, 4 seeds vs the closed form: {p['agreement']}"
        f"{verdict.get(p.get('agreement_passed'), '')}\n"
    )
    md += f"\n### Unit basis (64 cells x 25 spots, {res}x{res}) by path tracing\n\n"
    md += table(
        p["basis"],
        ["basis", "spp", "time_s", "pixel_noise", "rel_l2", "mean_ratio"],
        {"time_s": "{:.1f}", "pixel_noise": "{:.2e}", "rel_l2": "{:.2e}", "mean_ratio": "{:.5f}"},
    )
    md += f"\n### Differences by design ({design_res}x{design_res}, total signal)\n\n"
    md += table(
        p["by_design"], ["difference", "value", "se", "note"], {"value": "{:.4g}", "se": "{:.2g}"}
    )
    return md


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--res", type=int, default=256)
    ap.add_argument("--design-res", type=int, default=16)
    ap.add_argument(
        "--sections",
        default="speed,basis,design",
        help="comma-separated subset to rerun; the others are kept from results/transport.json",
    )
    args = ap.parse_args()
    sections = set(args.sections.split(","))
    quiet()
    torch.set_num_threads(THREADS)
    import drjit as dr

    from nlos_render.mitsuba.variant import mitsuba as _mi

    dr.set_thread_count(THREADS)
    out = RESULTS / "transport.json"
    payload = json.loads(out.read_text()) if sections != {"speed", "basis", "design"} else {}
    payload.update(variant=_mi().variant(), threads=THREADS, res=args.res)
    payload["design_res"] = args.design_res
    cfg = load(
        **{
            "scene.camera.resolution": [args.res, args.res],
            "noise.enabled": False,
            "transport.orders": 0,  # the three-bounce operator against the targeted estimator
        }
    )
    f = make_target(cfg, rng_for(0, STREAM_TARGET)).reshape(-1)
    if "speed" in sections:
        reference = AnalyticTransport.from_config(
            cfg, dtype="float64", cell_order=6, spot_order=12, pixel_order=2
        )
        payload.update(speed_section(cfg, f, reference.render(f).numpy()))
    if "basis" in sections:
        ref_basis = AnalyticTransport.from_config(cfg, dtype="float64", cell_order=6).basis()
        ref_basis = ref_basis.numpy()
        payload["basis"] = basis_rows(cfg, ref_basis, (4, 16), "ldsampler")
        payload["basis"] += basis_rows(cfg, ref_basis, (16,), "independent")
        del ref_basis
    if "design" in sections:
        payload["by_design"] = by_design_rows(args.design_res)
    md = report(payload)
    print(md)
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "transport.md").write_text(md)
    out.write_text(json.dumps(payload, indent=1))
    plots(payload["rows"])


if __name__ == "__main__":
    main()
