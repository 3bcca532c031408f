"""Does the default closed form send the light of every preset scene? The default analytic
transport (every wall <-> board order, ``transport.orders=-1``) and the three-bounce form
against Mitsuba's stock ``path`` integrator (background subtracted) in each preset scene.

    .venv/bin/python benchmarks/bench_presets.py              # ~3 min on 2 cores
    .venv/bin/python benchmarks/bench_presets.py --quick      # 2 x 1024 spp, a smoke run

Per preset (conf/scene: paper, attainable, close_range) the corpus's seed-0 random-units
target at ``--res`` px, ``--seeds`` independent renders at ``--spp`` each, ``max_depth``
``--depth``. Columns: the path tracer's total signal over the three-bounce form's (with its
standard error from the spread of the renders), the default model's, their difference in
standard errors, and the per-pixel agreement (``crosscheck.agreement``) of the renders with
the default and with the three-bounce form; the same for the default at the closed form's
converged pixel and spot rules (bench_interreflection.FINE: the default's unbinned pixel rule,
each pixel's centre, is 0.33% of the attainable scene's light off at 16 px). Writes
benchmarks/results/presets.{md,json}.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _common import quiet, table, write_results
from bench_interreflection import FINE, _agreement, _passed, total_ratio

from nlos_render.corpus.config import compose
from nlos_render.pipeline import STREAM_TARGET, rng_for
from nlos_render.scene.geometry import Scene
from nlos_render.scene.spot import SpotProfile
from nlos_render.scene.targets import make_target
from nlos_render.transport.analytic import AnalyticTransport

PRESETS = ("paper", "attainable", "close_range")


def cfg_overrides(preset: str, args) -> list[str]:
    """The preset scene at ``--res`` px."""
    return [f"scene={preset}", f"scene.camera.resolution=[{args.res},{args.res}]"]


def row(preset: str, args) -> dict:
    """The record of one preset scene (its default transport as composed, untouched)."""
    from nlos_render.mitsuba.transport import MitsubaTransport

    cfg = compose(cfg_overrides(preset, args))
    scene, spot = Scene.from_config(cfg), SpotProfile.from_config(cfg.scene.laser)
    f = np.asarray(make_target(cfg, rng_for(0, STREAM_TARGET)), np.float64).reshape(-1)
    default = AnalyticTransport.from_config(cfg, scene, dtype="float64")
    fine_cfg = compose(
        [*cfg_overrides(preset, args), *(f"transport.{k}={v}" for k, v in FINE.items())]
    )
    fine = AnalyticTransport.from_config(fine_cfg, scene, dtype="float64")
    y, yf = default.render(f).numpy(), fine.render(f).numpy()
    y3 = fine.with_orders(0).render(f).numpy()  # every total over the fine three-bounce light
    path = MitsubaTransport(
        scene, spot, estimator="path", spp=args.spp, max_depth=args.depth, background="subtract"
    )
    t0 = time.perf_counter()
    mc = np.stack([path.render(f, seed=1000 * s + 1) for s in range(args.seeds)])
    path_seconds = time.perf_counter() - t0
    # every path through a lit cell, next-event estimation toward the cells: the same light
    # as path minus its background, with far lighter tails (the stock path tracer finds a spot
    # 0.1 m away by a BSDF sample, so at 0.1 m a pixel's 8 renders are mostly 0 or a spike)
    cells = MitsubaTransport(
        scene, spot, estimator="cell_paths", spp=args.cell_spp, max_depth=args.depth
    )
    cp = np.stack([cells.render(f, seed=1000 * s + 7) for s in range(args.seeds)])
    (ratio, se), (cp_ratio, cp_se) = total_ratio(mc, y3), total_ratio(cp, y3)
    rec = {
        "preset": preset,
        "distance": float(cfg.scene.target.distance),
        "orders": int(cfg.transport.orders),
        "lit": int((f > 0).sum()),
        "path_ratio": ratio,
        "path_se": se,
        "default_ratio": float(y.sum() / y3.sum()),
        "fine_ratio": float(yf.sum() / y3.sum()),
        "agreement": _agreement(mc, y),
        "fine_agreement": _agreement(mc, yf),
        "agreement_three_bounce": _agreement(mc, y3),
        "cell_paths_ratio": cp_ratio,
        "cell_paths_se": cp_se,
        "cell_paths_agreement": _agreement(cp, y),
        "cell_paths_fine_agreement": _agreement(cp, yf),
        "cell_paths_agreement_three_bounce": _agreement(cp, y3),
        "path_seconds": path_seconds,
        "cell_paths_seconds": time.perf_counter() - t0 - path_seconds,
    }
    print(rec, flush=True)
    return rec


def report(rows: list[dict], args, seconds: float) -> str:
    out = []
    word = lambda ag: "agrees" if _passed(ag) else "differs"  # noqa: E731

    def diff(model, ratio, se):
        return f"{(model - ratio) / ratio:+.2%} ({(model - ratio) / se:+.1f} se)"

    for r in rows:
        ratio, se, model, fine = r["path_ratio"], r["path_se"], r["default_ratio"], r["fine_ratio"]
        cp, cp_se = r["cell_paths_ratio"], r["cell_paths_se"]
        ag, cp_ag = r["agreement"], r["cell_paths_agreement"]
        out.append(
            {
                "scene": r["preset"],
                "board (m)": r["distance"],
                f"path d{args.depth}": f"{ratio:.4f} ± {se:.4f}",
                "cell_paths": f"{cp:.4f} ± {cp_se:.4f}",
                "default model": model,
                "fine model": fine,
                "default vs path": diff(model, ratio, se),
                "fine vs path": diff(fine, ratio, se),
                "fine vs cell_paths": diff(fine, cp, cp_se),
                "per pixel vs path (default / fine)": f"{word(ag)} / {word(r['fine_agreement'])}",
                "NMSE / MC": ag["nmse"] / ag["nmse_expected"],
                "per pixel vs cell_paths (default / fine)": (
                    f"{word(cp_ag)} / {word(r['cell_paths_fine_agreement'])}"
                ),
                "cell_paths NMSE / MC": cp_ag["nmse"] / cp_ag["nmse_expected"],
                "3-bounce per pixel (path / cell_paths)": (
                    f"{word(r['agreement_three_bounce'])} / "
                    f"{word(r['cell_paths_agreement_three_bounce'])}"
                ),
            }
        )
    cols = list(out[0])
    fine = ", ".join(f"{k} {v}" for k, v in FINE.items())
    head = (
        "# The default closed form in every preset scene, against Mitsuba's stock path tracer\n\n"
        f"`benchmarks/bench_presets.py`: {args.res} px, {args.seeds} x {args.spp} spp, "
        f"max_depth {args.depth}, background subtracted; the seed-0 random-units target. "
        "Totals are over the three-bounce form's at the fine rule; `default model` is each "
        "preset's transport as composed (every wall <-> board order; at an unbinned 16 px "
        "camera its pixel rule is each pixel's centre), `fine model` the same at the closed "
        f"form's converged pixel and spot rules ({fine}); `per pixel` is "
        "crosscheck.agreement (per-pixel Bonferroni z, pooled t, NMSE within 2x its Monte "
        "Carlo expectation; `NMSE / MC` the default's); the `cell_paths` columns the same for "
        f"our estimator (every path through a lit cell, {args.cell_spp} spp a render), whose "
        "per-pixel noise is not the stock path tracer's heavy-tailed one.\n\n"
    )
    fmt = {"default model": "{:.4f}", "fine model": "{:.4f}", "NMSE / MC": "{:.2f}"}
    fmt |= {"board (m)": "{:.2f}", "cell_paths NMSE / MC": "{:.2f}"}
    return head + table(out, cols, fmt) + f"\n\nBenchmark wall time {seconds:.0f} s.\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--res", type=int, default=16)
    ap.add_argument("--spp", type=int, default=4096)
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--depth", type=int, default=9)
    ap.add_argument("--cell-spp", type=int, default=512)
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    if args.quick:
        args.spp, args.seeds, args.cell_spp = 1024, 2, 64
    quiet()
    t0 = time.perf_counter()
    rows = [row(p, args) for p in PRESETS]
    md = report(rows, args, time.perf_counter() - t0)
    if args.quick:
        print(md)
    else:
        write_results("presets", md, {"rows": rows, "args": vars(args)})


if __name__ == "__main__":
    main()
