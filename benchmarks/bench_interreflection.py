"""The light the three-bounce closed form omits, and the radiosity model that puts it back,
against Mitsuba's stock ``path`` integrator (background subtracted).

    .venv/bin/python benchmarks/bench_interreflection.py              # ~40 min on 2 cores
    .venv/bin/python benchmarks/bench_interreflection.py --quick      # 0.1 m, 2 targets
    .venv/bin/python benchmarks/bench_interreflection.py --report     # tables from the json

The default scene's geometry (occluder included, diffraction spot), 16 x 16 px, the board at
0.1, 0.2, 0.3 and 0.5 m; targets: one cell, a 4 x 4 block top left, the same bottom right, both
blocks, random units (the corpus's seed-0 target). Per row ``--seeds`` independent renders at
``--spp`` each (max_depth 7: two extra wall bounces). Columns: the path tracer's total signal
over the three-bounce closed form's, with its standard error from the spread of the renders;
the same ratio for the model at ``orders`` 1, 2 and -1 (all); the relative difference of
the total, model (orders 2, the same depth) against the path tracer, in standard errors; and
the per-pixel agreement (``crosscheck.agreement``: per-pixel Bonferroni z, pooled t, NMSE
within 2x its Monte Carlo expectation). Writes benchmarks/results/interreflection.{md,json,png}.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from _common import RESULTS, quiet, table, write_results

from nlos_render.config import load
from nlos_render.pipeline import STREAM_TARGET, rng_for
from nlos_render.scene.geometry import Scene
from nlos_render.scene.spot import SpotProfile
from nlos_render.scene.targets import make_target
from nlos_render.transport.analytic import AnalyticTransport
from nlos_render.transport.crosscheck import agreement

DISTANCES = (0.1, 0.2, 0.3, 0.5)
ORDERS = (1, 2, -1)
DEPTH = 7


def targets(cfg) -> dict[str, np.ndarray]:
    """name -> f (64,) on the 8 x 8 board."""
    out = {}
    one = np.zeros((8, 8))
    one[3, 3] = 1
    tl, br = np.zeros((8, 8)), np.zeros((8, 8))
    tl[:4, :4], br[4:, 4:] = 1, 1
    out["one cell (3, 3)"] = one
    out["block top left"] = tl
    out["block bottom right"] = br
    out["both blocks"] = tl + br
    out["random units"] = make_target(cfg, rng_for(0, STREAM_TARGET))
    return {k: np.asarray(v, np.float64).reshape(-1) for k, v in out.items()}


def measure(args) -> list[dict]:
    """One record per (distance, target): the path tracer's totals and agreement with each
    model; and per distance the model's build time."""
    from nlos_render.mitsuba.transport import MitsubaTransport

    data = []
    for dist in (0.1,) if args.quick else DISTANCES:
        cfg = load(**{"scene.target.distance": dist, "scene.camera.resolution": [args.res] * 2})
        scene, spot = Scene.from_config(cfg), SpotProfile.from_config(cfg.scene.laser)
        three = AnalyticTransport(scene, spot, dtype="float64")
        t0 = time.perf_counter()
        first = AnalyticTransport(scene, spot, dtype="float64", orders=ORDERS[0])
        first.exchange()
        build = time.perf_counter() - t0
        models = {k: first.with_orders(k) for k in ORDERS}  # one radiosity system per scene
        path = MitsubaTransport(
            scene, spot, estimator="path", spp=args.spp, max_depth=DEPTH, background="subtract"
        )
        items = list(targets(cfg).items())
        for name, f in items[:2] if args.quick else items:
            ref = three.render(f).numpy()
            t1 = time.perf_counter()
            mc = np.stack([path.render(f, seed=1000 * s + 1) for s in range(args.seeds)])
            seconds = time.perf_counter() - t1
            totals = mc.reshape(args.seeds, -1).sum(1) / ref.sum()
            rec = {
                "distance": dist,
                "target": name,
                "path_ratio": float(totals.mean()),
                "path_se": float(totals.std(ddof=1) / np.sqrt(args.seeds)),
                "path_seconds": seconds,
                "agreement_three_bounce": _agreement(mc, ref),
            }
            for k in ORDERS:
                y = models[k].render(f).numpy()
                rec[f"orders_{k}"] = float(y.sum() / ref.sum())
                if k == 2:
                    rec["agreement"] = _agreement(mc, y)
            data.append(rec)
            print(rec, flush=True)
        data.append({"distance": dist, "model_build_seconds": build})
    return data


def _agreement(mc: np.ndarray, y: np.ndarray) -> dict:
    return vars(agreement(mc, y))


def _passed(ag: dict) -> bool:
    """crosscheck.Agreement.passed of its stored fields."""
    return bool(
        ag["max_abs_z"] < ag["z_bound"]
        and abs(ag["pooled_z"]) < ag["pooled_bound"]
        and ag["nmse"] < ag["nmse_factor"] * ag["nmse_expected"]
    )


def report(data: list[dict], args) -> str:
    rows = []
    for r in (r for r in data if "target" in r):
        ratio, se, model = r["path_ratio"], r["path_se"], r["orders_2"]
        ag, ag3 = r["agreement"], r["agreement_three_bounce"]
        rows.append(
            {
                "d (m)": r["distance"],
                "target": r["target"],
                "path d7": f"{ratio:.4f} ± {se:.4f}",
                **{f"orders {k}": r[f"orders_{k}"] for k in ORDERS},
                "total diff": f"{(model - ratio) / ratio:+.2%} ({(model - ratio) / se:+.1f} se)",
                "per pixel": "agrees" if _passed(ag) else "differs",
                "NMSE / MC": ag["nmse"] / ag["nmse_expected"],
                "3-bounce per pixel": "agrees" if _passed(ag3) else "differs",
            }
        )
    cols = ["d (m)", "target", "path d7", *[f"orders {k}" for k in ORDERS]]
    cols += ["total diff", "per pixel", "NMSE / MC", "3-bounce per pixel"]
    fmt = {"d (m)": "{:.1f}", "NMSE / MC": "{:.2f}", **{f"orders {k}": "{:.4f}" for k in ORDERS}}
    return (
        "# Interreflection: the radiosity model against Mitsuba's stock path tracer\n\n"
        f"`benchmarks/bench_interreflection.py` ({args.res} px, {args.seeds} x {args.spp} spp, "
        f"max_depth {DEPTH}, background subtracted). Every number is a total signal over the "
        "three-bounce closed form's (orders 0); `path d7` carries its standard error from the "
        "spread of the renders. `total diff`: the model at orders 2 (the same depth) against "
        "the path tracer; `per pixel`: crosscheck.agreement of the renders with the model "
        "(per-pixel z, pooled t, NMSE within 2x its Monte Carlo expectation); "
        "`3-bounce per pixel`: the same test against the three-bounce form (it can fail).\n\n"
        + table(rows, cols, fmt)
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--spp", type=int, default=4096)
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--res", type=int, default=16)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--report", action="store_true", help="re-write the tables from the json")
    args = ap.parse_args()
    quiet()
    stem = "interreflection_quick" if args.quick else "interreflection"
    if args.report:
        data = json.loads((RESULTS / f"{stem}.json").read_text())["rows"]
    else:
        data = measure(args)
    write_results(stem, report(data, args), {"rows": data, "args": vars(args)})
    if not args.quick:
        plot(data)


def plot(data: list[dict]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for name in dict.fromkeys(r["target"] for r in data if "target" in r):
        rs = [r for r in data if r.get("target") == name]
        d = [r["distance"] for r in rs]
        ax.errorbar(
            d, [r["path_ratio"] - 1 for r in rs], [r["path_se"] for r in rs], fmt="o", label=name
        )
        ax.plot(d, [r["orders_2"] - 1 for r in rs], "k--", lw=0.8)
    ax.set_xlabel("board distance from the wall (m)")
    ax.set_ylabel("light omitted by the three-bounce form")
    ax.set_title("points: Mitsuba path (depth 7); dashes: radiosity model")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(RESULTS / "interreflection.png", dpi=120)


if __name__ == "__main__":
    main()
