"""What one shared render buys: a test set's stacks from ``cell_paths``'s paths traced once with
every cell lit and reweighted per target (:mod:`nlos_render.mitsuba.shared_paths`), against
rendering each target (``MitsubaTransport.render``), side by side in one run.

    .venv/bin/python benchmarks/bench_shared_paths.py          # 3 scenes, ~8 min

Per scene (its set's depth, ``three_bounce=closed``, the set's first ``--targets`` test
targets, ``--spp`` samples a pixel): the seconds a stack and the Monte Carlo variance per
pixel of the per-target renders (``--probe`` targets, two seeds each), and of one shared
render of all the targets (two batches, the variance of one, on the same probe targets);
``efficiency``: per-target seconds x variance over shared's, for the whole set (> 1: the
shared render reaches a noise level sooner); ``hours_at_third``: each method's time for the
whole set with its Monte Carlo noise a third of the camera's (2 cores, extrapolated by 1/spp).
Writes benchmarks/results/shared_paths.{md,json}.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _common import quiet, table, write_results
from bench_path_traced import SCENES, camera_variance, set_config, traced

from nlos_learn.bayes.bound import test_indices
from nlos_render.corpus.sampler import Sampler
from nlos_render.mitsuba.shared_paths import tally_batches

DEPTHS = {"attainable": 7, "0.3 m": 9, "default": 7}  # the stored sets' depths
COLUMNS = [
    "scene",
    "max_depth",
    "targets",
    "lit_fraction",
    "per_target_s",
    "shared_s",
    "closed_s",
    "variance_ratio",
    "efficiency",
    "per_target_hours_at_third",
    "shared_hours_at_third",
]
FMT = {
    "lit_fraction": "{:.3f}",
    "per_target_s": "{:.2f}",
    "shared_s": "{:.1f}",
    "closed_s": "{:.3f}",
    "variance_ratio": "{:.1f}",
    "efficiency": "{:.2f}",
    "per_target_hours_at_third": "{:.3g}",
    "shared_hours_at_third": "{:.3g}",
}


def measure(label: str, n: int, spp: int, probe: int) -> dict:
    cfg = set_config(label)
    truth = Sampler(cfg)
    idx = test_indices(cfg, n)
    F = np.stack([truth.target_of(int(i))[1].reshape(-1) for i in idx])
    pt = traced(cfg, DEPTHS[label], spp, "closed")
    pt.render(F[0], seed=1)  # compile outside the timing
    t0 = time.perf_counter()
    pairs = [(pt.render(F[k], seed=10 + k), pt.render(F[k], seed=2**20 + k)) for k in range(probe)]
    per_s = (time.perf_counter() - t0) / (2 * probe)
    t0 = time.perf_counter()
    for f in F[:probe]:
        pt.closed_form().render(f)
    closed_s = (time.perf_counter() - t0) / probe  # a stack's closed three-bounce part
    v_per = np.mean([np.mean((a - b) ** 2) / 2 for a, b in pairs])
    tally_batches(pt, F[:2], seed=1, batches=1)  # compile the tally's kernel
    t0 = time.perf_counter()
    runs = tally_batches(pt, F, seed=2, batches=2)
    shared_s = (time.perf_counter() - t0) / 2
    v_shared = float(np.mean((runs[0, :probe] - runs[1, :probe]) ** 2) / 2)  # one batch's
    # the variance a third of the camera's noise allows
    third = camera_variance(truth, idx[:probe], [y for y, _ in pairs]) / 9
    traced_s = per_s - closed_s  # the part whose cost goes with spp

    def hours(seconds, variance, fixed):  # to that variance by 1/spp, plus the fixed part
        return (seconds * variance / third + fixed) / 3600

    row = {
        "scene": label,
        "max_depth": DEPTHS[label],
        "targets": n,
        "lit_fraction": float(F.mean()),
        "per_target_s": per_s,
        "shared_s": shared_s,
        "closed_s": closed_s,
        "variance_ratio": v_shared / v_per,
        "efficiency": n * traced_s * v_per / (shared_s * v_shared),
        "per_target_hours_at_third": hours(n * traced_s, v_per, n * closed_s),
        "shared_hours_at_third": hours(shared_s, v_shared, n * closed_s),
    }
    print(row, flush=True)
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenes", nargs="+", default=list(DEPTHS), choices=list(SCENES))
    ap.add_argument("--targets", type=int, default=200)
    ap.add_argument("--spp", type=int, default=512)
    ap.add_argument("--probe", type=int, default=8, help="targets rendered one by one")
    args = ap.parse_args()
    quiet()
    t0 = time.perf_counter()
    rows = [measure(label, args.targets, args.spp, args.probe) for label in args.scenes]
    md = (
        "# One shared render for a set against one render per target\n\n"
        f"`benchmarks/bench_shared_paths.py`: {args.targets} test targets a scene, "
        f"`cell_paths` with `three_bounce=closed` at {args.spp} spp, the per-target renders "
        f"on {args.probe} of them (two seeds each), the shared render of all of them in two "
        "batches. `per_target_s`: seconds a stack; `shared_s`: seconds a batch of the traced "
        "paths for the whole set; `closed_s`: seconds of a stack's closed three-bounce part "
        "(once per target, either way); `variance_ratio`: shared over per-target Monte Carlo "
        "variance per pixel on the same targets at the same spp; `efficiency`: (targets x "
        "traced seconds a stack x its variance) / (shared_s x its variance); "
        "`*_hours_at_third`: the time to the whole set with the Monte Carlo noise a third of "
        "the camera's (the issue's bound), on 2 cores: the traced part extrapolated by 1/spp, "
        "plus the closed part.\n\n"
        + table(rows, COLUMNS, FMT)
        + f"\nBenchmark wall time {time.perf_counter() - t0:.0f} s (2 cores).\n"
    )
    write_results("shared_paths", md, {"rows": rows, "args": vars(args)})


if __name__ == "__main__":
    main()
