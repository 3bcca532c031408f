"""Benchmark of the analytic transport: speed, memory, quadrature accuracy, spot model, cond(A).

    .venv/bin/python benchmarks/bench_analytic.py            # everything (~2 min on 2 cores)
    .venv/bin/python benchmarks/bench_analytic.py --quick    # smaller quadrature study

Prints markdown tables and writes benchmarks/results/analytic.{md,json} and two plots.
Each timing case runs in a fresh child process so its peak RSS is its own; times are the
median of 3 runs after one warm-up in that process.
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import time

import numpy as np
from _common import RESULTS, quiet, table


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _cfg(**over):
    from nlos_render.config import load

    # the three-bounce operator (its quadrature and speed; every order: bench_interreflection*)
    return load(**{"noise.enabled": False, "transport.orders": 0, **over})


def case(name: str) -> dict:
    """One timing case, run inside a child process."""
    import torch

    from nlos_render.transport.analytic import AnalyticTransport

    torch.set_num_threads(2)
    base = _rss_mb()
    if name.startswith("basis"):
        dtype = name.split("-")[1]
        cfg = _cfg(**{"transport.dtype": dtype})
        tr = AnalyticTransport.from_config(cfg)

        def job():
            return tr.basis()
    elif name == "glyph32":
        cfg = _cfg(**{"target.kind": "glyph", "target.glyph": "K", "scene.target.cells": [32, 32]})
        from nlos_render.pipeline import STREAM_TARGET, rng_for
        from nlos_render.scene.targets import make_target

        tr = AnalyticTransport.from_config(cfg)
        f = make_target(cfg, rng_for(0, STREAM_TARGET))

        def job():
            return tr.render(f)
    elif name == "conditioning":
        cfg = _cfg(**{"scene.camera.resolution": [128, 128]})
        tr = AnalyticTransport.from_config(cfg)

        def job():
            return tr.singular_values()
    else:
        raise SystemExit(f"unknown case {name}")
    t0 = time.perf_counter()
    out = job()
    first = time.perf_counter() - t0
    times = []
    for _ in range(3):
        del out
        t0 = time.perf_counter()
        out = job()
        times.append(time.perf_counter() - t0)
    result = {
        "case": name,
        "first_s": first,
        "median_s": statistics.median(times),
        "peak_rss_mb": _rss_mb(),
        "rss_before_mb": base,
    }
    if isinstance(out, dict):
        result["cond_all"] = float(out["all"][0] / out["all"][-1])
        per = out["per_spot"][:, 0] / out["per_spot"][:, -1]
        result["cond_per_spot_median"] = float(np.median(per))
    else:
        result["bytes"] = out.numel() * out.element_size()
    return result


def run_case(name: str) -> dict:
    proc = subprocess.run(
        [sys.executable, __file__, "--case", name], capture_output=True, text=True, check=True
    )
    return json.loads(proc.stdout.strip().splitlines()[-1])


def quadrature_study(quick: bool) -> list[dict]:
    """Max relative error of each quadrature order against a converged reference (float64).

    One knob at a time: the others stay at their defaults (cell 2, pixel 1, spot 8) in both the
    test and the reference, so each error is that knob's own."""
    res = [64, 64] if quick else [128, 128]
    converged = {"cell_order": 12, "pixel_order": 6, "spot_order": 24}
    orders = {
        "cell_order": [1, 2, 3, 4, 6],
        "pixel_order": [1, 2, 3],
        "spot_order": [1, 2, 4, 8, 16],
    }
    rows = []
    for label, over in [
        ("default (board 0.5 m)", {}),
        ("board 0.1 m", {"scene.target.distance": 0.1, "scene.occluder.center": [0.0, 0.0, 0.2]}),
    ]:
        cfg = _cfg(
            **{
                "scene.camera.resolution": res,
                "transport.dtype": "float64",
                "scene.laser.profile": "diffraction",
                **over,
            }
        )
        f = np.ones(64)
        for knob, values in orders.items():
            ref = _rebuilt(cfg, **{knob: converged[knob]}).render(f).numpy()
            for n in values:
                tr = _rebuilt(cfg, **{knob: n})
                t0 = time.perf_counter()
                y = tr.render(f).numpy()
                dt = time.perf_counter() - t0
                err = float(np.abs(y - ref).max() / np.abs(ref).max())
                rows.append(
                    {"scene": label, "knob": knob, "order": n, "time_s": dt, "max_rel_err": err}
                )
    return rows


def _rebuilt(cfg, **kw):
    from nlos_render.transport.analytic import AnalyticTransport

    return AnalyticTransport.from_config(cfg, **kw)


def spot_model_study() -> list[dict]:
    """Relative L2 difference of the point spot from the diffraction spot vs range."""
    from nlos_render.scene.spot import SpotProfile

    rows = []
    for rng_m in (1.0, 10.0, 53.9, 200.0, 500.0, 1500.0):
        for dist in (0.1, 0.5):
            over = {
                "scene.camera.position": [0.7, 0.0, rng_m],
                "scene.laser.position": [-0.6, 0.0, rng_m],
                "scene.target.distance": dist,
                "scene.camera.resolution": [64, 64],
                "transport.dtype": "float64",
                "transport.spot_order": 12,
                "scene.occluder.enabled": False,
            }
            ys = {}
            for p in ("point", "diffraction"):
                cfg = _cfg(**over, **{"scene.laser.profile": p})
                ys[p] = _rebuilt(cfg).render(np.ones(64)).numpy()
            radius = SpotProfile.from_config(cfg.scene.laser).radius(rng_m)
            err = np.linalg.norm(ys["point"] - ys["diffraction"]) / np.linalg.norm(
                ys["diffraction"]
            )
            rows.append(
                {
                    "range_m": rng_m,
                    "target_distance_m": dist,
                    "spot_radius_m": radius,
                    "radius_over_distance": radius / dist,
                    "rel_l2_point_vs_diffraction": float(err),
                }
            )
    return rows


def plots(quad: list[dict], spot: list[dict]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    for (scene, knob), marker in zip(
        sorted({(r["scene"], r["knob"]) for r in quad}), "os^vD<>", strict=False
    ):
        pts = [r for r in quad if r["scene"] == scene and r["knob"] == knob]
        axes[0].loglog(
            [r["time_s"] for r in pts],
            [max(r["max_rel_err"], 1e-16) for r in pts],
            marker=marker,
            label=f"{knob}, {scene}",
        )
    axes[0].set_xlabel("render time (s), 25 spots")
    axes[0].set_ylabel("max relative error vs converged")
    axes[0].legend(fontsize=7)
    axes[0].set_title("quadrature order: speed vs accuracy")
    for dist in sorted({r["target_distance_m"] for r in spot}):
        pts = [r for r in spot if r["target_distance_m"] == dist]
        axes[1].loglog(
            [r["radius_over_distance"] for r in pts],
            [r["rel_l2_point_vs_diffraction"] for r in pts],
            "o-",
            label=f"board {dist} m from wall",
        )
    axes[1].set_xlabel("spot radius / board distance")
    axes[1].set_ylabel("relative L2 error of the point spot")
    axes[1].legend(fontsize=8)
    axes[1].set_title("when is the point spot enough?")
    RESULTS.mkdir(exist_ok=True)
    fig.savefig(RESULTS / "analytic.png", dpi=110)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--case")
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    quiet()
    if args.case:
        print(json.dumps(case(args.case)))
        return
    timing = [run_case(n) for n in ("basis-float32", "basis-float64", "glyph32", "conditioning")]
    quad = quadrature_study(args.quick)
    spot = spot_model_study()
    md = "### Analytic transport: time and peak memory (2 threads)\n\n"
    md += table(
        timing,
        ["case", "first_s", "median_s", "peak_rss_mb", "rss_before_mb"],
        {
            "first_s": "{:.3f}",
            "median_s": "{:.3f}",
            "peak_rss_mb": "{:.0f}",
            "rss_before_mb": "{:.0f}",
        },
    )
    cond = next(r for r in timing if r["case"] == "conditioning")
    md += (
        f"\ncond(A), default scene at 128x128 px: all 25 spots stacked "
        f"{cond['cond_all']:.3g}, one spot (median) {cond['cond_per_spot_median']:.3g}\n"
    )
    md += "\n### Quadrature order vs converged reference (float64, f = all 64 cells)\n\n"
    md += table(
        quad,
        ["scene", "knob", "order", "time_s", "max_rel_err"],
        {"time_s": "{:.3f}", "max_rel_err": "{:.2e}"},
    )
    md += "\n### Point spot vs diffraction-limited spot\n\n"
    md += table(
        spot,
        [
            "range_m",
            "target_distance_m",
            "spot_radius_m",
            "radius_over_distance",
            "rel_l2_point_vs_diffraction",
        ],
        {
            "spot_radius_m": "{:.2e}",
            "radius_over_distance": "{:.2e}",
            "rel_l2_point_vs_diffraction": "{:.2e}",
        },
    )
    print(md)
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "analytic.md").write_text(md)
    (RESULTS / "analytic.json").write_text(
        json.dumps({"timing": timing, "quadrature": quad, "spot_model": spot}, indent=1)
    )
    plots(quad, spot)
    print(f"wrote {RESULTS / 'analytic.md'}, analytic.json, analytic.png")


if __name__ == "__main__":
    main()
