"""The light the three-bounce closed form omits, and the radiosity model that puts it back,
against Mitsuba's stock ``path`` integrator (background subtracted).

    .venv/bin/python benchmarks/bench_interreflection.py              # ~20 min on 2 cores
    .venv/bin/python benchmarks/bench_interreflection.py --quick      # 0.1 m, 2 targets
    .venv/bin/python benchmarks/bench_interreflection.py --report     # tables from the json
    .venv/bin/python benchmarks/bench_interreflection.py --only glyph # the mesh rows, ~25 min

The default scene's geometry (occluder included, diffraction spot), 16 x 16 px, the board at
0.1, 0.2, 0.3 and 0.5 m; targets: one cell, a 4 x 4 block top left, the same bottom right, both
blocks, random units (the corpus's seed-0 target), and the glyph K as a foam-board mesh (thin,
and the default 5 mm thick), its models the glyph corpus's: its area coverage on 32 x 32 cells.
``--only glyph`` measures the glyph rows alone and puts them into the existing json. Per row
``--seeds`` independent renders at ``--spp`` each (max_depth 7: two extra wall bounces).
Columns: the path tracer's total signal over the three-bounce closed form's, with its
standard error from the spread of the renders; the same ratio for the model at ``orders`` 1,
2 and -1 (all); the relative difference of the total, model (orders 2, the same depth)
against the path tracer, in standard errors; and the per-pixel agreement
(``crosscheck.agreement``: per-pixel Bonferroni z, pooled t, NMSE within 2x its Monte Carlo
expectation). The models are at the FINE pixel and spot rules (a 16 px pixel's area, as the
path tracer integrates it); ``centre rule`` is the package's unbinned default against it.
The cell targets are also rendered by ``cell_paths`` (``--cell-spp``, the same depth), whose
totals are ~10x tighter than the stock path tracer's.
Writes benchmarks/results/interreflection.{md,json,png}.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np
from _common import RESULTS, quiet, table, write_results

from nlos_render.config import load
from nlos_render.mitsuba.transport import CLOSED_ORDERS
from nlos_render.pipeline import STREAM_TARGET, rng_for
from nlos_render.scene.geometry import Scene
from nlos_render.scene.spot import SpotProfile
from nlos_render.scene.targets import make_target
from nlos_render.transport.analytic import AnalyticTransport
from nlos_render.transport.crosscheck import agreement

DISTANCES = (0.1, 0.2, 0.3, 0.5)
ORDERS = (1, 2, -1)
DEPTH = 7
# the models' pixel and spot rules: the closed form's converged ones (CLOSED_ORDERS), as the
# path tracer integrates a 16 px pixel's area; the package's unbinned rule (the pixel's centre)
# reads a 16 px stack up to 0.3% low (``centre_rule`` in each record), the offset the tables
# before this rule showed at 0.5 m. The cells keep the default 2 x 2 nodes (4e-5 of the light)
FINE = {"pixel_order": CLOSED_ORDERS[1], "spot_order": CLOSED_ORDERS[2]}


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


GLYPH = {"target.kind": "glyph", "target.glyph": "K", "scene.target.cells": [32, 32]}
GLYPH_THICKNESS = {"glyph K mesh, thin": 1e-5, "glyph K mesh, 5 mm": 0.005}


def _models(cfg):
    """(scene, spot, the three-bounce form, {orders: model}, seconds to build the radiosity
    system) of a config, at the FINE pixel and spot rules; one system serves every orders."""
    scene, spot = Scene.from_config(cfg), SpotProfile.from_config(cfg.scene.laser)
    three = AnalyticTransport(scene, spot, dtype="float64", **FINE)
    t0 = time.perf_counter()
    first = AnalyticTransport(scene, spot, dtype="float64", orders=ORDERS[0], **FINE)
    first.exchange()
    build = time.perf_counter() - t0
    return scene, spot, three, {k: first.with_orders(k) for k in ORDERS}, build


def _record(dist, name, render, f, three, models, seeds, cells=None) -> dict:
    """The row of one target: ``render(seed)`` the path tracer's stack, f its model target;
    ``cells(seed)`` (cell targets) the same light by cell_paths, whose totals are far tighter."""
    ref = three.render(f).numpy()
    t1 = time.perf_counter()
    mc = np.stack([render(1000 * s + 1) for s in range(seeds)])
    seconds = time.perf_counter() - t1
    ratio, se = total_ratio(mc, ref)
    rec = {
        "distance": dist,
        "target": name,
        "path_ratio": ratio,
        "path_se": se,
        "path_seconds": seconds,
        "agreement_three_bounce": _agreement(mc, ref),
        "centre_rule": centre_total(three, f) / float(ref.sum()),
    }
    for k in ORDERS:
        y = models[k].render(f).numpy()
        rec[f"orders_{k}"] = float(y.sum() / ref.sum())
        if k == 2:
            rec["agreement"] = _agreement(mc, y)
            if cells is not None:
                cp = np.stack([cells(1000 * s + 7) for s in range(seeds)])
                rec["cell_paths_ratio"], rec["cell_paths_se"] = total_ratio(cp, ref)
                rec["cell_paths_agreement"] = _agreement(cp, y)
    print(rec, flush=True)
    return rec


def centre_total(three: AnalyticTransport, f: np.ndarray) -> float:
    """The total three-bounce light of ``f`` at the unbinned default rule (each pixel's
    centre), ``three``'s spot rule: over ``three``'s (FINE) total, the pixel rule's own error."""
    kw = {"pixel_order": 1, "spot_order": three.spot_order}
    centre = AnalyticTransport(three.scene, three.spot, dtype="float64", **kw)
    return float(centre.render(f).numpy().sum())


def measure(args) -> list[dict]:
    """One record per (distance, target): the path tracer's totals and agreement with each
    model; and per distance the model's build time (cell targets) or per glyph row."""
    from nlos_render.mitsuba.transport import MitsubaTransport
    from nlos_render.scene.meshes import glyph_mesh

    data = []
    path_kw = dict(estimator="path", spp=args.spp, max_depth=DEPTH, background="subtract")
    cell_kw = dict(estimator="cell_paths", spp=args.cell_spp, max_depth=DEPTH)
    for dist in (0.1,) if args.quick else DISTANCES:
        base = {"scene.target.distance": dist, "scene.camera.resolution": [args.res] * 2}
        if args.only != "glyph":
            cfg = load(**base)
            scene, spot, three, models, build = _models(cfg)
            path = MitsubaTransport(scene, spot, **path_kw)
            cp = MitsubaTransport(scene, spot, **cell_kw)
            items = list(targets(cfg).items())
            for name, f in items[:2] if args.quick else items:
                render = lambda s, f=f, path=path: path.render(f, seed=s)  # noqa: E731
                cells = lambda s, f=f, cp=cp: cp.render(f, seed=s)  # noqa: E731
                data.append(_record(dist, name, render, f, three, models, args.seeds, cells))
            data.append({"distance": dist, "model_build_seconds": build})
        if args.only in ("glyph", None) and not args.quick:
            with tempfile.TemporaryDirectory() as tmp:
                for name, thickness in GLYPH_THICKNESS.items():
                    cfg = load(**base, **GLYPH, **{"target.thickness": thickness})
                    scene, spot, three, models, build = _models(cfg)
                    mesh = glyph_mesh(cfg, scene, Path(tmp))
                    path = MitsubaTransport(scene, spot, **path_kw)
                    f = np.asarray(make_target(cfg, None), np.float64).reshape(-1)
                    render = lambda s, m=mesh, p=path: p.render_mesh(m, seed=s)  # noqa: E731
                    rec = _record(dist, name, render, f, three, models, args.seeds)
                    data.append(rec | {"model_build_seconds": build})
    return data


def merged(new: list[dict], old: list[dict]) -> list[dict]:
    """``old``'s rows with those of the same (distance, target) replaced by ``new``'s, and
    ``new``'s other rows added, in distance order."""
    key = lambda r: (r["distance"], r.get("target"))  # noqa: E731
    fresh = {key(r) for r in new}
    rows = [r for r in old if key(r) not in fresh] + new
    return sorted(rows, key=lambda r: r["distance"])  # stable: each run's order kept


def total_ratio(mc: np.ndarray, ref: np.ndarray) -> tuple[float, float]:
    """(mean, standard error) over the K renders ``mc`` (K, L, H, W) of each one's total
    signal over ``ref``'s."""
    totals = mc.reshape(len(mc), -1).sum(1) / ref.sum()
    return float(totals.mean()), float(totals.std(ddof=1) / np.sqrt(len(mc)))


def _agreement(mc: np.ndarray, y: np.ndarray) -> dict:
    return vars(agreement(mc, y))


def _passed(ag: dict) -> bool:
    """crosscheck.Agreement.passed of its stored fields."""
    return bool(
        ag["max_abs_z"] < ag["z_bound"]
        and abs(ag["pooled_z"]) < ag["pooled_bound"]
        and ag["nmse"] < ag["nmse_factor"] * ag["nmse_expected"]
    )


CELL_COLUMNS = ("cell_paths", "cell_paths diff", "cell_paths per pixel")


def cell_columns(r: dict, model: float) -> dict:
    """The CELL_COLUMNS of record ``r`` (blank where it has none: a glyph mesh)."""
    if "cell_paths_ratio" not in r:
        return dict.fromkeys(CELL_COLUMNS, "")
    cp, se = r["cell_paths_ratio"], r["cell_paths_se"]
    return {
        "cell_paths": f"{cp:.5f} ± {se:.5f}",
        "cell_paths diff": f"{(model - cp) / cp:+.3%} ({(model - cp) / se:+.1f} se)",
        "cell_paths per pixel": "agrees" if _passed(r["cell_paths_agreement"]) else "differs",
    }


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
                "centre rule": f"{r['centre_rule'] - 1:+.2%}" if "centre_rule" in r else "",
                **cell_columns(r, model),
            }
        )
    cols = ["d (m)", "target", "path d7", *[f"orders {k}" for k in ORDERS]]
    cols += ["total diff", "per pixel", "NMSE / MC", "3-bounce per pixel", "centre rule"]
    cols += CELL_COLUMNS
    fmt = {"d (m)": "{:.1f}", "NMSE / MC": "{:.2f}", **{f"orders {k}": "{:.4f}" for k in ORDERS}}
    return (
        "# Interreflection: the radiosity model against Mitsuba's stock path tracer\n\n"
        f"`benchmarks/bench_interreflection.py` ({args.res} px, {args.seeds} x {args.spp} spp, "
        f"max_depth {DEPTH}, background subtracted). Every number is a total signal over the "
        "three-bounce closed form's (orders 0); `path d7` carries its standard error from the "
        "spread of the renders. `total diff`: the model at orders 2 (the same depth) against "
        "the path tracer; `per pixel`: crosscheck.agreement of the renders with the model "
        "(per-pixel z, pooled t, NMSE within 2x its Monte Carlo expectation); "
        "`3-bounce per pixel`: the same test against the three-bounce form (it can fail). "
        "The glyph rows path-trace the glyph's foam-board mesh (thin, and the default 5 mm "
        "with its edges); their models are the glyph corpus's, the glyph's area coverage on "
        "32 x 32 cells. The models integrate each pixel on 4 x 4 nodes (spot 12, cells 2 x 2: "
        "the closed form's converged rule); `centre rule`: the three-bounce light at the "
        "package's unbinned default (each pixel's centre) against it, the error that rule "
        "adds at 16 px. The rows of one distance share the path tracer's seeds, so their "
        "errors correlate. `cell_paths` (cell targets): the same light by our estimator "
        f"({args.seeds} x {args.cell_spp} spp, every path through a lit "
        "cell), its totals ~10x tighter; `cell_paths diff` the model at orders 2 against "
        "it.\n\n" + table(rows, cols, fmt)
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--spp", type=int, default=4096)
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--res", type=int, default=16)
    ap.add_argument("--cell-spp", type=int, default=512, help="cell_paths spp (cell targets)")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--report", action="store_true", help="re-write the tables from the json")
    ap.add_argument("--only", choices=["glyph"], help="these rows, merged into the json")
    args = ap.parse_args()
    quiet()
    stem = "interreflection_quick" if args.quick else "interreflection"
    old = json.loads((RESULTS / f"{stem}.json").read_text()) if args.report or args.only else {}
    runs = old.get("runs", [old["args"]] if "args" in old else [])
    if args.report:
        data = old["rows"]
    else:
        data = measure(args)
        runs = [*runs, vars(args)] if args.only else [vars(args)]
        data = merged(data, old["rows"]) if args.only else data
    write_results(stem, report(data, args), {"rows": data, "args": vars(args), "runs": runs})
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
