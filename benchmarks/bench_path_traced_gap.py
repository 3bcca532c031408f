"""What costs a decoder on path-traced stacks: the Monte Carlo noise or the model?

On the 0.3 m path-traced set (``bench_path_traced.py --scenes "0.3 m" --spp 768 --depth D``,
its stacks in outputs/bench/path_traced/0.3_m_depth<D>.npz; ``--scene default``: the default
scene's, 384 spp) the pair-term decoder recovers fewer targets than on the radiosity model's
stacks of the same targets. A second render
(another seed) of the first ``--targets`` of them gives each its own Monte Carlo residual
R = (Y - Y2) / sqrt 2, so four lights, each with the same camera-noise draw, separate the two
causes:

- the model's stack: neither;
- the model's stack + R: the Monte Carlo noise with its real structure (~0.9 correlated across
  the 25 spots' images), no model error;
- the path-traced stack Y: both;
- (Y + Y2) / 2: the same model error, half the Monte Carlo variance.

And controls on the model's side: its stacks truncated at the set's depth (the orders the set
leaves out), with their three-bounce part at the set's quadrature orders (``CLOSED_ORDERS``
against the corpus's), and with the interreflection (every order beyond three bounces) scaled by
1 + e for a few e: how far the pair-term decoder's model of it may be off.

    .venv/bin/python benchmarks/bench_path_traced_gap.py      # 60 targets, ~15 min (2 cores)
    .venv/bin/python benchmarks/bench_path_traced_gap.py --depth 9   # auto's depth, 73 min (busy)
    .venv/bin/python benchmarks/bench_path_traced_gap.py --scene default --depth 7

The second renders are kept beside the set (<scene>_depth<D>_second.npz). Writes
benchmarks/results/path_traced_gap.{md,json} (0.3 m, depth 5), path_traced_gap_depth<D> (0.3 m)
or path_traced_gap_<scene>_depth<D>.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _common import quiet, table, write_results
from _scoring import cell_scores, paired_exact
from bench_light import CACHE, PROTOCOL, model
from bench_path_traced import SCENES, camera, quadrature_offset, stacks_path, traced

from nlos_learn.bayes.bound import test_indices
from nlos_learn.decoders.interreflection import PairTermDecoder
from nlos_render.corpus.config import compose
from nlos_render.corpus.sampler import Sampler
from nlos_render.mitsuba.cell_paths import REVISION

SCENE = "0.3 m"  # the scene of the recorded study
SPP = {"0.3 m": 768, "default": 384}  # the sets' recorded spp (the 0.3 m set's Monte Carlo
# noise 0.31 of the camera's at depth 9, the default's 0.18 at depth 7)
DEPTH, SEED = 5, 2**30  # the recorded depth; the second renders' seed offset
COLUMNS = ["light", "monte_carlo", "model_error", "exact", "ssim", "psnr", "gained", "lost", "p"]
REFERENCE = "radiosity model + its own Monte Carlo residual"  # the paired tests' baseline
SCALES = (-0.01, -0.005, -0.002, 0.005)  # e: the model's interreflection times 1 + e
FMT = {"exact": "{:.3f}", "ssim": "{:.4f}", "psnr": "{:.2f}", "p": "{:.3f}"}


def results_stem(stem: str, depth: int, scene: str = SCENE) -> str:
    """A study's results name: ``stem`` at 0.3 m and the recorded depth 5, ``stem_depth<D>`` at
    0.3 m, ``stem_<scene>_depth<D>`` elsewhere."""
    if scene != SCENE:
        return f"{stem}_{scene.replace(' ', '').replace('.', '')}_depth{depth}"
    return stem if depth == DEPTH else f"{stem}_depth{depth}"


def second_renders(scene, pt, truth, idx, Y2_first):
    """(T, L, H, W) second renders by ``pt`` (the set's estimator, at its depth and spp) of the
    targets ``idx`` of ``scene``'s set: the set's own for its first noise stacks, the rest
    rendered here (cached beside the set's stacks)."""
    first = stacks_path(scene, pt.max_depth)
    path = first.with_name(first.stem + "_second.npz")
    if path.exists():
        stored = np.load(path)
        same = stored.get("revision", 1) == REVISION and stored.get("spp", SPP[SCENE]) == pt.spp
        if same and len(stored["Y2"]) >= len(idx):
            return stored["Y2"][: len(idx)].astype(np.float64)
    Y2 = [y.astype(np.float64) for y in Y2_first[: len(idx)]]
    for i in idx[len(Y2) :]:
        Y2.append(pt.render(truth.target_of(int(i))[1].reshape(-1), seed=int(i) + SEED))
    Y2 = np.stack(Y2).astype(np.float64)
    np.savez(path.with_suffix(".tmp.npz"), Y2=Y2, revision=REVISION, spp=pt.spp)
    path.with_suffix(".tmp.npz").replace(path)
    return Y2


def the_set(targets: int, depth: int = DEPTH, scene: str = SCENE):
    """The first ``targets`` of ``scene``'s path-traced set rendered to ``depth``
    (``bench_path_traced.py``'s stacks, at its recorded spp and this estimator's REVISION) with
    their second renders: (truth Sampler, indices, Y, Y2 (T, L, H, W) float64, the set's
    estimator, the model truncated at its depth, the model's three-bounce part)."""
    cfg = compose([*PROTOCOL, *SCENES[scene], "transport.orders=-1", f"corpus.basis_cache={CACHE}"])
    truth = Sampler(cfg)
    path = stacks_path(scene, depth)
    z = np.load(path) if path.exists() else None
    if z is None or not np.array_equal(z["key"][[1, 2, -1]], [SPP[scene], depth, REVISION]):
        raise SystemExit(
            f"run bench_path_traced.py --scenes '{scene}' --spp {SPP[scene]} --depth {depth} first"
        )
    idx = test_indices(cfg, int(z["key"][0]))[:targets]
    Y = z["Y"][:targets].astype(np.float64)
    pt = traced(cfg, depth, SPP[scene], "closed")  # its closed form serves the model's controls
    Y2 = second_renders(scene, pt, truth, idx, z["Y2"])
    full = truth.factors.transport
    return truth, idx, Y, Y2, pt, full.with_orders((depth - 3) // 2), full.with_orders(0)


def residual_stats(Y, Y2, E, H) -> dict:
    """The two renders Y, Y2 (T, L, H, W) against the model's expectation E (same shape) in
    units of the Monte Carlo sd per pixel (from R = (Y - Y2) / sqrt 2, pooled over targets);
    R's kurtosis; the traced interreflection over the model's H, by row of the spot grid."""
    R = (Y - Y2) / np.sqrt(2)
    sd = np.sqrt(np.mean(R**2, axis=0))
    ok = sd > 0
    rows = int(round(np.sqrt(Y.shape[1])))
    closed = E - H  # the three-bounce part, the same in the renders and in E
    traced = (Y + Y2) / 2 - closed
    by_row = traced.sum((0, 2, 3)).reshape(rows, -1).sum(1) / H.sum((0, 2, 3)).reshape(
        rows, -1
    ).sum(1)
    z = [((y - E) / np.where(ok, sd, 1.0))[:, ok] for y in (Y, Y2)]
    return {
        "bias_z": [float(np.mean(v)) for v in z],
        # mean (y - E)^2 over mean R^2: 1 where E is each render's expectation (both estimate
        # the MC variance), 1 + (model error)^2 / var_MC where the model misses the light
        # pixel by pixel (a pattern the mean above averages out)
        "mean_square_over_mc": [float(np.mean((y - E) ** 2) / np.mean(R**2)) for y in (Y, Y2)],
        "kurtosis": float(np.mean((R / np.where(ok, sd, 1.0))[:, ok] ** 4)),
        "interreflection_by_spot_row": by_row.tolist(),
        "interreflection_ratio": float(traced.sum() / H.sum()),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--targets", type=int, default=60)
    ap.add_argument("--max-nodes", type=int, default=2_000_000, help="lattice search budget")
    ap.add_argument("--depth", type=int, default=DEPTH, help="the set rendered to this depth")
    ap.add_argument("--scene", default=SCENE, choices=list(SPP), help="the set's scene")
    args = ap.parse_args()
    quiet()
    t0 = time.perf_counter()
    depth = args.depth
    truth, idx, Y, Y2, pt, truncated, three = the_set(args.targets, depth, args.scene)
    _, like, sampler = model(SCENES[args.scene], -1)
    dec = PairTermDecoder(like, sampler.factors, max_nodes=args.max_nodes)
    lights = {
        "radiosity model": ("none", "none"),
        f"radiosity model truncated at depth {depth}": (
            "none",
            f"orders > {(depth - 3) // 2} left out",
        ),
        "radiosity model, three-bounce part at the set's quadrature": ("none", "none"),
        **{
            f"radiosity model, interreflection x {1 + e:.3f}": ("none", f"{100 * e:+.1f}% of it")
            for e in SCALES
        },
        "radiosity model + its own Monte Carlo residual": ("full", "none"),
        "path traced": ("full", "full"),
        "mean of two path-traced renders": ("half", "full"),
    }
    F = {name: [] for name in lights}
    expected, interreflection = [], []  # the model at the set's depth and settings; its orders
    for j, i in enumerate(idx):
        M = np.asarray(truth.sample(int(i)).y_clean, np.float64)
        R = (Y[j] - Y2[j]) / np.sqrt(2)
        f = truth.target_of(int(i))[1]
        quad = quadrature_offset(pt, three, f)
        short = truncated.render(f).numpy()
        expected.append(short + quad)
        m3 = three.render(f).numpy()
        interreflection.append(short - m3)
        H = M - m3  # every order beyond three bounces
        scaled = [M + e * H for e in SCALES]
        clean = [M, short, M + quad, *scaled, M + R, Y[j], (Y[j] + Y2[j]) / 2]
        for name, y in zip(lights, clean, strict=True):  # the same camera draw for each
            noisy, _ = camera(truth, y, i)
            F[name].append(dec(np.asarray(noisy, np.float64).reshape(-1) / like.peak))
    T = np.stack([(truth.target_of(int(i))[1].reshape(-1) > 0.5) for i in idx]).astype(float)
    cells = tuple(truth.cfg.scene.target.cells)
    rows = []
    for name, (mc, err) in lights.items():
        rows.append(
            {"light": name, "monte_carlo": mc, "model_error": err}
            | cell_scores(np.stack(F[name]), T, cells)
            | paired_exact(np.stack(F[REFERENCE]), np.stack(F[name]), T)
        )
        print(rows[-1], flush=True)
    stats = residual_stats(Y, Y2, np.stack(expected), np.stack(interreflection))
    print(stats, flush=True)
    md = (
        "# Path-traced stacks: the Monte Carlo noise or the model?\n\n"
        f"The first {args.targets} targets of the {args.scene} path-traced set ({pt.spp} spp, "
        f"depth {depth}, `transport.three_bounce=closed`), each with its own Monte Carlo "
        "residual from a second render; the pair-term decoder (every order, the scene known "
        "exactly), the same camera-noise draw on every light; "
        "`benchmarks/bench_path_traced_gap.py`.\n\n"
        + table(rows, COLUMNS, FMT)
        + f"\n`gained` / `lost`: targets each light recovers and the {REFERENCE} does not, and "
        "the reverse (the same targets and camera draws); `p`: McNemar's exact two-sided test "
        "of that split (no light better).\n"
        + "\nThe path-traced light against the model at the set's depth and quadrature, E: per "
        "pixel, (Y - E) and (Y2 - E) in units of the Monte Carlo sd (from R, pooled over the "
        "targets): mean "
        f"{stats['bias_z'][0]:+.3f} and {stats['bias_z'][1]:+.3f}; the mean square of Y - E and "
        "of Y2 - E over R's: "
        + " and ".join(f"{v:.4f}" for v in stats["mean_square_over_mc"])
        + " (1 where E is each render's expectation, 1 + model error^2 / MC variance "
        "otherwise); R's kurtosis "
        f"{stats['kurtosis']:.1f} (3: Gaussian). The traced interreflection (Y - the closed "
        "three-bounce form) over the model's, by row of spots: "
        + ", ".join(f"{r:.4f}" for r in stats["interreflection_by_spot_row"])
        + f"; in all {stats['interreflection_ratio']:.4f}.\n"
        + f"\nBenchmark wall time {time.perf_counter() - t0:.0f} s (2 cores).\n"
    )
    write_results(
        results_stem("path_traced_gap", depth, args.scene),
        md,
        {"rows": rows, "stats": stats, "args": vars(args)},
    )


if __name__ == "__main__":
    main()
