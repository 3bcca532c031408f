"""render_means against mi.render: the same samples, each pixel averaged in a fixed order, side
by side on one loaded scene.

One pass of the cell_paths estimator (second vertex on a cell) of the default scene's first
test target at the paper's protocol (32 px binned, 25 spots as AOVs), depth 5, for each spp:
the seconds per render (median of ``--repeats``, the two alternating), how many distinct byte
strings the repeats give (1: reproducible), and the largest difference between the two over the
brightest pixel (float32 rounding of a sum: ~1e-7).

    .venv/bin/python benchmarks/bench_render_means.py      # ~3 min (2 cores)

Writes benchmarks/results/render_means.{md,json}.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _common import quiet, table, write_results
from bench_path_traced import set_config, traced

from nlos_learn.bayes.bound import test_indices
from nlos_render.corpus.sampler import Sampler
from nlos_render.mitsuba.cell_paths import FIRST_CELLS
from nlos_render.mitsuba.render import render_means
from nlos_render.mitsuba.variant import mitsuba

COLUMNS = [
    "spp",
    "mi_render_s",
    "render_means_s",
    "ratio",
    "mi_render_distinct",
    "render_means_distinct",
    "max_diff",
]
FMT = {"mi_render_s": "{:.2f}", "render_means_s": "{:.2f}", "ratio": "{:.2f}", "max_diff": "{:.1e}"}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--spp", type=int, nargs="+", default=[256, 384, 768])
    ap.add_argument("--repeats", type=int, default=4)
    args = ap.parse_args()
    quiet()
    mi = mitsuba()
    import drjit as dr

    t0 = time.perf_counter()
    cfg = set_config("default")
    truth = Sampler(cfg)
    f = truth.target_of(int(test_indices(cfg, 1)[0]))[1].reshape(-1)
    pt = traced(cfg, 5, 4, "closed")
    pt.render(f, seed=1)
    scene = pt.loaded_scene(f)
    scene.integrator().first = dr.opaque(mi.UInt32, FIRST_CELLS)
    ways = {
        "mi_render": lambda spp: np.array(mi.render(scene, spp=spp, seed=mi.UInt32(5)))[..., 1:],
        "render_means": lambda spp: render_means(scene, spp, 5),
    }
    rows = []
    for spp in args.spp:
        for way in ways.values():
            way(spp)  # compile outside the timing
        seconds = {k: [] for k in ways}
        images = {k: [] for k in ways}
        for _ in range(args.repeats):
            for name, way in ways.items():
                t = time.perf_counter()
                images[name].append(way(spp))
                seconds[name].append(time.perf_counter() - t)
        a, b = images["mi_render"][0], images["render_means"][0]
        row = {"spp": spp}
        for name in ways:
            row[f"{name}_s"] = float(np.median(seconds[name]))
            row[f"{name}_distinct"] = len({x.tobytes() for x in images[name]})
        row["ratio"] = row["render_means_s"] / row["mi_render_s"]
        row["max_diff"] = float(np.abs(a - b).max() / np.abs(a).max())
        rows.append(row)
        print(row, flush=True)
    md = (
        "# render_means against mi.render\n\n"
        "One cell_paths pass (depth 5) of the default scene's first test target at the "
        "paper's protocol (32 px, 25 spot AOVs), one loaded scene, the same seed; "
        f"{args.repeats} renders each, alternating: `_s` the median seconds, `_distinct` the "
        "distinct byte strings among the repeats, `max_diff` the largest difference of the two "
        "over the brightest pixel; `benchmarks/bench_render_means.py`.\n\n"
        + table(rows, COLUMNS, FMT)
        + f"\nBenchmark wall time {time.perf_counter() - t0:.0f} s "
        f"({dr.thread_count()} Dr.Jit threads).\n"
    )
    write_results("render_means", md, {"rows": rows, "args": vars(args)})


if __name__ == "__main__":
    main()
