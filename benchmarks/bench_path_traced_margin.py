"""Why the exact energy prefers a wrong state on the 0.3 m path-traced stacks: its margin,
split term by term.

For each of the first ``--targets`` of the 0.3 m set (``bench_path_traced.py``; the ones with
a second render, ``bench_path_traced_gap.py``) where the search of ``method=posterior`` under
every order finds a state s below the truth t's energy on y = Y + c (Y the render, c its camera
draw), with d = M(t) - M(s) (the every-order model's stacks) and <a, b> the likelihood's
inner product (weights 1 / var):

    U(t) - U(s) = -<y - M(t), d> - |d|^2 / 2   (+ the prior's difference)
    y - M(t) = (Y - E) + (E_short - M(t)) + q + c

with E = E_short + q the set's expected light: the model truncated at the set's depth
(E_short) plus the three-bounce part at the set's quadrature (q). Each term's <., d> is
reported, and the margin on the second render (Y2 + the same c): a pattern the light carries
shows in both renders, a noise draw in one.

    .venv/bin/python benchmarks/bench_path_traced_margin.py     # ~10 min
    .venv/bin/python benchmarks/bench_path_traced_margin.py --scene default --depth 7

Writes benchmarks/results/path_traced_margin.{md,json} (0.3 m, depth 5; otherwise named as
bench_path_traced_gap.results_stem says).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _common import quiet, table, write_results
from bench_path_traced import camera, quadrature_offset
from bench_path_traced_gap import DEPTH, SCENE, SPP, results_stem, the_set
from bench_path_traced_posterior import the_set as posterior_set

from nlos_learn.bayes.pair_bound import ExactEnergy, model_stack

COLUMNS = [
    "target",
    "cells",
    "margin",
    "margin_second",
    "half_d2",
    "render_minus_E",
    "second_minus_E",
    "camera",
    "orders_beyond_depth",
    "quadrature",
]
FMT = {c: "{:+.1f}" for c in COLUMNS[2:]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--targets", type=int, default=60)
    ap.add_argument("--depth", type=int, default=DEPTH, help="the set rendered to this depth")
    ap.add_argument("--scene", default=SCENE, choices=list(SPP), help="the set's scene")
    args = ap.parse_args()
    quiet()
    t0 = time.perf_counter()
    truth, idx, Y, Y2, pt, truncated, three = the_set(args.targets, args.depth, args.scene)
    pb, same, _, key, _ = posterior_set(args.scene, args.targets, args.depth)
    assert list(idx) == list(same)
    full, v = truth.factors.transport, pb.prior.value
    rows = []
    for j, i in enumerate(idx):
        f = truth.target_of(int(i))[1]
        t = (f.reshape(-1) > 0.5).astype(np.float64)
        noisy, k = camera(truth, Y[j], i)
        c = noisy.reshape(-1).astype(np.float64) - Y[j].reshape(-1)
        var = pb.variance(k)
        r = pb.target(noisy.reshape(-1).astype(np.float64), var, t)
        if not r["better"]:
            continue
        s = r["map"]
        d = model_stack(pb.factors, v * t) - model_stack(pb.factors, v * s)

        def inner(a, d=d, var=var):
            return float(np.sum(np.reshape(a, -1) * d / var))

        short = truncated.render(f).numpy()
        quad = quadrature_offset(pt, three, f)
        E = short + quad
        second = ExactEnergy(Y2[j].reshape(-1) + c, var, pb.factors, pb.prior)
        row = {
            "target": int(i),
            "cells": int(np.sum(s != t)),
            "margin": r["u_truth"] - r["u_map"],
            "margin_second": second(t) - second(s),
            "half_d2": 0.5 * inner(d),
            "render_minus_E": inner(Y[j] - E),
            "second_minus_E": inner(Y2[j] - E),
            "camera": inner(c),
            "orders_beyond_depth": inner(short - full.render(f).numpy()),
            "quadrature": inner(quad),
        }
        rows.append(row)
        print(row, flush=True)
    cols = {c: np.array([r[c] for r in rows]) for c in COLUMNS[2:]}
    med = {c: float(np.median(x)) for c, x in cols.items()}
    md = (
        f"# The exact energy's margin for a wrong state on the {args.scene} path-traced set\n\n"
        f"Of the first {len(idx)} targets of the {args.scene} set ({int(key[1])} spp, depth "
        f"{int(key[2])}), the {len(rows)} where the search finds a state s below the truth's "
        "energy on the path-traced stack: `margin` U(t) - U(s) (nats; `margin_second` on the "
        "second render with the same camera draw), `cells` where s and t differ, and the "
        "inner products <., d>/var, d = M(t) - M(s), of each part of y - M(t): the render's "
        "deviation from the set's expected light E (`render_minus_E`, `second_minus_E`), the "
        "camera draw, the orders beyond the set's depth that the every-order model M has "
        "(`orders_beyond_depth`: E's truncated model minus M) and the three-bounce "
        "quadrature's difference (`quadrature`); margin = -(their sum) - `half_d2` + the "
        "prior's difference. `benchmarks/bench_path_traced_margin.py`.\n\n"
        + table(rows, COLUMNS, FMT)
        + "\nMedians: "
        + ", ".join(f"{c} {x:+.1f}" for c, x in med.items())
        + f".\n\nBenchmark wall time {time.perf_counter() - t0:.0f} s (2 cores).\n"
    )
    write_results(
        results_stem("path_traced_margin", args.depth, args.scene),
        md,
        {"rows": rows, "medians": med, "args": vars(args)},
    )


if __name__ == "__main__":
    main()
