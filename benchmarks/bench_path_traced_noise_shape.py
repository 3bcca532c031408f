"""The 0.3 m path-traced set's remaining gap: the Monte Carlo noise's shape, or the light?

bench_path_traced_gap.py finds the pair-term decoder worse on a path-traced stack Y than on the
model's stack plus the same targets' Monte Carlo residual R = (Y - Y2) / sqrt 2 (the same
variance and covariance, no model error). R is symmetric by construction, a render's own noise
need not be. Here, on the same first ``--targets`` targets and camera draws:

- the skewness and kurtosis (per pixel, in units of the MC sd) of Y - E, Y2 - E, R and the
  mean of the two renders, E the model at the set's depth and quadrature;
- the decoder on the second render Y2 (a replicate of the path-traced score);
- the decoder on the model + R mapped per value to a right skew (u + a (u^2 - 1), its variance
  kept): whether a skew like the renders' costs what the renders lose;
- the decoder on the model + the next target's noise, its residual R or its own Y - E: a
  render's noise with its joint structure, but no error tied to this target.

Each row is compared target by target with the model + R (McNemar's exact test).

    .venv/bin/python benchmarks/bench_path_traced_noise_shape.py   # ~6 min (one thread)

Needs bench_path_traced.py's 0.3 m stacks (and the gap bench's second renders, else it
renders them). Writes benchmarks/results/path_traced_noise_shape.{md,json}.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _common import quiet, table, write_results
from _scoring import cell_scores, paired_exact
from bench_light import model
from bench_path_traced import SCENES, camera, quadrature_offset
from bench_path_traced_gap import DEPTH, SCENE, results_stem, the_set

from nlos_learn.decoders.interreflection import PairTermDecoder

SKEW = 0.05  # a: u -> u + a (u^2 - 1), skewness ~6a for a Gaussian u
FMT = {"exact": "{:.3f}", "ssim": "{:.4f}", "psnr": "{:.2f}", "p": "{:.3f}"}
FMT_SHAPE = {"skewness": "{:+.3f}", "kurtosis": "{:.2f}"}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--targets", type=int, default=60)
    ap.add_argument("--depth", type=int, default=DEPTH, help="the set rendered to this depth")
    args = ap.parse_args()
    quiet()
    t0 = time.perf_counter()
    truth, idx, Y, Y2, pt, short, three = the_set(args.targets, args.depth)
    fs = [truth.target_of(int(i))[1] for i in idx]
    E = np.stack([short.render(f).numpy() + quadrature_offset(pt, three, f) for f in fs])
    R = (Y - Y2) / np.sqrt(2)
    sd = np.sqrt(np.mean(R**2, axis=0))
    ok = sd > 0
    scale = np.where(ok, sd, 1.0)
    shapes = []
    for name, x in (
        ("Y - E (a render's own noise)", Y - E),
        ("Y2 - E", Y2 - E),
        ("R = (Y - Y2) / sqrt 2", R),
        ("sqrt 2 ((Y + Y2) / 2 - E)", np.sqrt(2) * ((Y + Y2) / 2 - E)),
    ):
        u = (x / scale)[:, ok]
        shapes.append(
            {"noise": name, "skewness": float(np.mean(u**3)), "kurtosis": float(np.mean(u**4))}
        )
    u = R / scale
    v = u + SKEW * (u * u - 1.0)
    v *= np.sqrt(np.mean(u[:, ok] ** 2) / np.mean(v[:, ok] ** 2))
    skew = {"skewness": float(np.mean(v[:, ok] ** 3)), "kurtosis": float(np.mean(v[:, ok] ** 4))}
    M = [np.asarray(truth.sample(int(i)).y_clean, np.float64) for i in idx]
    lights = {
        "radiosity model + its own Monte Carlo residual R": [
            m + r for m, r in zip(M, R, strict=True)
        ],
        "path traced, first render Y": list(Y),
        "path traced, second render Y2": list(Y2),
        f"radiosity model + R skewed (skewness {skew['skewness']:+.2f}, kurtosis "
        f"{skew['kurtosis']:.1f})": [m + x * sd for m, x in zip(M, v, strict=True)],
        "radiosity model + the next target's R": [
            m + r for m, r in zip(M, np.roll(R, -1, axis=0), strict=True)
        ],
        "radiosity model + the next target's Y - E": [
            m + r for m, r in zip(M, np.roll(Y - E, -1, axis=0), strict=True)
        ],
    }
    _, like, sampler = model(SCENES[SCENE], -1)
    dec = PairTermDecoder(like, sampler.factors, max_nodes=2_000_000)
    T = np.stack([(f.reshape(-1) > 0.5) for f in fs]).astype(float)
    cells = tuple(truth.cfg.scene.target.cells)
    F = {}
    for name, ys in lights.items():
        F[name] = np.stack(
            [
                dec(np.asarray(camera(truth, y, i)[0], np.float64).reshape(-1) / like.peak)
                for i, y in zip(idx, ys, strict=True)
            ]
        )
    ref = next(iter(F.values()))
    rows = [
        {"light": name} | cell_scores(G, T, cells) | paired_exact(ref, G, T)
        for name, G in F.items()
    ]
    for r in [*shapes, *rows]:
        print(r, flush=True)
    md = (
        "# The 0.3 m path-traced set: the Monte Carlo noise's shape, or the light?\n\n"
        f"The first {args.targets} targets of the 0.3 m set ({pt.spp} spp, depth {args.depth}), "
        "their second renders, E the model at the set's depth and quadrature; moments per pixel in "
        "units of the MC sd (from R, pooled over the targets); "
        "`benchmarks/bench_path_traced_noise_shape.py`.\n\n"
        + table(shapes, ["noise", "skewness", "kurtosis"], FMT_SHAPE)
        + "\nThe pair-term decoder (every order, the scene known exactly), the same camera draw "
        "on every light; `gained` / `lost` against the first row, `p` McNemar's exact test.\n\n"
        + table(rows, ["light", "exact", "ssim", "psnr", "gained", "lost", "p"], FMT)
        + f"\nBenchmark wall time {time.perf_counter() - t0:.0f} s (2-core machine).\n"
    )
    write_results(
        results_stem("path_traced_noise_shape", args.depth),
        md,
        {"shapes": shapes, "rows": rows, "args": vars(args)},
    )


if __name__ == "__main__":
    main()
