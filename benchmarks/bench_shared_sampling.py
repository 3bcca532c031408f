"""Where a shared render's Monte Carlo noise comes from, and what the cells' part's probabilities
buy: one shared render (:mod:`nlos_render.mitsuba.shared_paths`) of a set's targets per setting
of ``fractions`` (the probability of going to a cell after the path has met one, and before),
and of choosing a cell by its form factor from the vertex (``cell_choice``), side by side in
one run.

    .venv/bin/python benchmarks/bench_shared_sampling.py        # 3 scenes, 3 settings, ~21 min

Per scene (at bench_shared_paths.py's DEPTHS: 7 in the attainable and default scenes, 9 at
0.3 m; ``three_bounce=closed``, the set's first ``--targets`` test
targets), per setting: ``--batches`` batches of ``--spp`` samples a pixel, each pass's
(FIRST_CELLS: the second vertex on a cell; FIRST_REST: elsewhere) light split by the number of
cell visits k; per part its share of the set's light and the Monte Carlo variance of one batch,
per pixel, in camera variances (the camera's per pixel, on the set's first 8 targets). The
variance of a set's stacks after B batches is ``var_total`` / B; their noise against the
camera's sqrt(var_total / B). ``kernel_s`` and ``tally_s``: seconds a batch of tracing (with the
samples' transfer to numpy) and of :class:`PathTally`. Writes
benchmarks/results/shared_sampling.{md,json}.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _common import quiet, table, write_results
from bench_path_traced import camera_variance, set_config, traced
from bench_shared_paths import DEPTHS

from nlos_learn.bayes.bound import test_indices
from nlos_render.corpus.sampler import Sampler
from nlos_render.mitsuba.cell_paths import FIRST_CELLS, FRACTIONS
from nlos_render.mitsuba.shared_paths import (
    SHARED_CHOICE,
    SHARED_FRACTIONS,
    PathTally,
    batch_seed,
    closed_light,
    tally_passes,
    tally_scene,
)

# (fractions, cell_choice): a target's own render's; the shared render's fractions alone; the
# shared render's (SHARED_FRACTIONS, SHARED_CHOICE)
SETTINGS = {
    "one target's": (FRACTIONS, "area"),
    "shared fractions, by area": (SHARED_FRACTIONS, "area"),
    "shared": (SHARED_FRACTIONS, SHARED_CHOICE),
}
COLUMNS = ["scene", "fractions", "pass", "k", "light", "var"]
TOTALS = ["scene", "fractions", "var_total", "kernel_s", "tally_s", "noise_at_60_min"]
FMT = {
    "light": "{:.4f}",
    "var": "{:.3g}",
    "var_total": "{:.3g}",
    "kernel_s": "{:.1f}",
    "tally_s": "{:.1f}",
    "noise_at_60_min": "{:.2f}",
}


def split(values: np.ndarray, K: int, L: int, k: int) -> np.ndarray:
    """``values`` (K + K L, n) with the light of every number of visits but k zeroed."""
    out = values.copy()
    for other in range(K):
        if other != k:
            out[K + other * L : K + (other + 1) * L] = 0.0
    return out


def measure(label: str, name: str, n: int, spp: int, batches: int):
    """(per-part rows, the totals' row) of the setting ``name`` (SETTINGS) in one scene."""
    fractions, choice = SETTINGS[name]
    cfg = set_config(label)
    truth = Sampler(cfg)
    idx = test_indices(cfg, n)
    F = np.stack([truth.target_of(int(i))[1].reshape(-1) for i in idx])
    pt = traced(cfg, DEPTHS[label], spp, "closed")
    sc = pt.scene
    L, P = sc.n_spots, sc.shape[0] * sc.shape[1]
    mi_scene, seed, K = tally_scene(pt, 7, fractions, choice)
    parts = np.zeros((batches, 2, K, n, L * P))
    kernel = tally = 0.0
    for b in range(-1, batches):  # batch -1 compiles the kernel
        split_tallies = [[PathTally(F, P, L, K) for _ in range(K)] for _ in range(2)]
        whole = PathTally(F, P, L, K)
        t0 = time.perf_counter()
        for first, pixel, values in tally_passes(mi_scene, spp, batch_seed(seed, max(b, 0))):
            t1 = time.perf_counter()
            whole.add(pixel, values)
            t2 = time.perf_counter()
            if b >= 0:
                kernel, tally = kernel + t1 - t0, tally + t2 - t1
            if b >= 0:
                for k, part in enumerate(split_tallies[0 if first == FIRST_CELLS else 1]):
                    part.add(pixel, split(values, K, L, k))
            t0 = time.perf_counter()
        if b >= 0:
            for p, tallies in enumerate(split_tallies):
                for k, part in enumerate(tallies):
                    parts[b, p, k] = part.compose(spp).reshape(n, L * P)
    Y = parts.sum(axis=(1, 2)).mean(axis=0) + closed_light(pt, F).reshape(n, L * P)
    cam = camera_variance(truth, idx[:8], Y.reshape(n, L, *sc.shape))
    light = parts.mean(axis=0).sum(axis=(2, 3)) / Y.sum()  # (2, K)
    var = parts.var(axis=0, ddof=1).mean(axis=(2, 3)) / cam
    rows = [
        {"scene": label, "fractions": name, "pass": p, "k": k + 1}
        | {"light": float(light[i, k]), "var": float(var[i, k])}
        for i, p in enumerate(("cells", "rest"))
        for k in range(K)
    ]
    var_total = float(parts.sum(axis=(1, 2)).var(axis=0, ddof=1).mean() / cam)
    batch_s = (kernel + tally) / batches * 8192 / spp  # a batch of 8192 spp, as the sets'
    total = {
        "scene": label,
        "fractions": name,
        "var_total": var_total * spp / 8192,  # per batch of 8192 spp
        "kernel_s": kernel / batches * 8192 / spp,
        "tally_s": tally / batches * 8192 / spp,
        "noise_at_60_min": float(np.sqrt(var_total * spp / 8192 / (3600 / batch_s))),
        "fraction_values": list(fractions),
        "cell_choice": choice,
    }
    print(total, flush=True)
    return rows, total


def report(rows, totals, args, seconds: float) -> str:
    """The results' markdown: the parts' table and the totals' (``args``: the run's options)."""
    return (
        "# A shared render's Monte Carlo noise, by pass and cell visits\n\n"
        f"`benchmarks/bench_shared_sampling.py`: {args.targets} test targets a scene, "
        f"{args.batches} batches of {args.spp} spp, `three_bounce=closed` (the paths wall -> "
        "cell -> spot from the closed form). `fractions`: the probabilities of a cell's part "
        f"after the path has met a cell and before, and the choice of the cell: {FRACTIONS} "
        f"by area x albedo (a target's own render), {SHARED_FRACTIONS} by area, and "
        f"{SHARED_FRACTIONS} `{SHARED_CHOICE}` (a shared render: also by the cell's form "
        "factor from the vertex). Per pass (`cells`: the second vertex on a cell, `rest`: "
        "elsewhere) and number of cell visits `k`: `light`, its share of the "
        "set's light, and `var`, one batch's Monte Carlo variance per pixel in camera "
        "variances.\n\n"
        + table(rows, COLUMNS, FMT)
        + "\nPer batch of 8192 spp (the sets' batch): `var_total` in camera variances, "
        "`kernel_s` and `tally_s` its seconds (2 cores), and `noise_at_60_min` the set's "
        "Monte Carlo noise against the camera's after an hour of such batches (the issue's "
        "bound: 1/3).\n\n"
        + table(totals, TOTALS, FMT)
        + f"\nBenchmark wall time {seconds:.0f} s (2 cores).\n"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenes", nargs="+", default=list(DEPTHS), choices=list(DEPTHS))
    ap.add_argument("--targets", type=int, default=200)
    ap.add_argument("--spp", type=int, default=512)
    ap.add_argument("--batches", type=int, default=8)
    args = ap.parse_args()
    quiet()
    t0 = time.perf_counter()
    rows, totals = [], []
    for label in args.scenes:
        for name in SETTINGS:
            part, total = measure(label, name, args.targets, args.spp, args.batches)
            rows += part
            totals.append(total)
    md = report(rows, totals, args, time.perf_counter() - t0)
    write_results("shared_sampling", md, {"parts": rows, "totals": totals, "args": vars(args)})


if __name__ == "__main__":
    main()
