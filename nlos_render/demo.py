"""``make demo``: render the paper's default scene with both transports, a glyph as cells and
as a path-traced foam-board mesh, and ``transport=auto``; print the agreement and the paths.
Then, in the scene where the paper's Table 1 is attainable (``scene=attainable``), train a
reconstructor briefly (``nlos-train experiment=demo``) and score it on held-out targets
beside Tikhonov and the lattice decoder (``nlos-eval``), and decode the paper's hand-made
letters (conf/handmade_targets.json) with the lattice decoder."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

RUNS = {
    "outputs/demo/units": ["transport.report_conditioning=true"],
    # every path through a lit cell up to 9 bounces, the three-bounce ones from the closed form
    # (their Monte Carlo noise removed): the light the default closed form (every order) models
    "outputs/demo/units_mitsuba": [
        "transport=mitsuba",
        "transport.estimator=cell_paths",
        "transport.max_depth=9",
        "transport.three_bounce=closed",
        "render.spp=16",
    ],
    "outputs/demo/glyph_K": ["target=glyph", "target.glyph=K", "scene.target.cells=[32,32]"],
    "outputs/demo/glyph_K_mitsuba": [  # the foam-board mesh, path traced
        "target=glyph",
        "target.glyph=K",
        "transport=mitsuba",
        "render.spp=32",
    ],
    "outputs/demo/auto": ["transport=auto"],  # logs which transport it picks and why
}


def main() -> int:
    for outdir, overrides in RUNS.items():
        cmd = [
            sys.executable,
            "-m",
            "nlos_render.cli.render",
            f"hydra.run.dir={outdir}",
            *overrides,
        ]
        print("$ nlos-render", " ".join(overrides), flush=True)
        rc = subprocess.call(cmd)
        if rc:
            return rc
        print(f"  look at {Path(outdir) / 'stack.png'} and {Path(outdir) / 'target.png'}\n")
    _agreement("outputs/demo/units", "outputs/demo/units_mitsuba")
    return _train_and_evaluate(TRAIN_DIR)


TRAIN_DIR = "outputs/demo/train"
HANDMADE = str(Path(__file__).resolve().parents[1] / "conf" / "handmade_targets.json")
EVALS = {  # label -> nlos-eval overrides
    "SubspaceMLP (trained)": ["checkpoint=last"],
    "Tikhonov (analytic A)": ["method=tikhonov", "solver.rel_lambda=1e-6"],
    # under every wall <-> board order: the pair-term decoder, self-calibrated from the stacks
    # (~3 s a stack; 4 timed decodes for its FPS, not 25)
    "lattice decoder (the MAP of each stack)": ["method=lattice", "warmup=1", "fps_iters=3"],
    "lattice decoder on the hand-made letters (16-32 lit cells)": [
        "method=lattice",
        "warmup=1",
        "fps_iters=3",
        "posterior.counts=any",
        f"targets={HANDMADE}",
        f"out_dir={TRAIN_DIR}/eval/handmade-lattice",
    ],
}


def _train_and_evaluate(run_dir: str, train_extra=(), eval_extra=()) -> int:
    """nlos-train experiment=demo, then nlos-eval of it and of Tikhonov on the test split."""
    py = [sys.executable, "-m"]
    overrides = ["experiment=demo", *train_extra]
    print("$ nlos-train", " ".join(overrides), flush=True)
    rc = subprocess.call([*py, "nlos_learn.cli.train", f"hydra.run.dir={run_dir}", *overrides])
    if rc:
        return rc
    for label, extra in EVALS.items():
        args = [f"run_dir={run_dir}", "metric_size=[256,256]", "threads=2", *extra, *eval_extra]
        print(f"$ nlos-eval {' '.join(args)}   # {label}", flush=True)
        rc = subprocess.call([*py, "nlos_learn.cli.eval", *args])
        if rc:
            return rc
    print(
        f"  look at {run_dir}/eval/*/figure.png and metrics.csv; the full comparison under the "
        "paper's protocol: benchmarks/bench_table1.py, bench_decoders.py "
        "(docs/reconstruction.md)\n"
    )
    return 0


def _agreement(analytic: str, rendered: str) -> None:
    """Print how the path-traced stack agrees with the closed form (same config and seed)."""
    import numpy as np

    from nlos_render.io import read_stack_exr

    _, ya = read_stack_exr(Path(analytic) / "stack.exr")
    _, ym = read_stack_exr(Path(rendered) / "stack.exr")
    ya, ym = ya.astype(np.float64), ym.astype(np.float64)
    ratio = ym.mean(axis=(1, 2)) / ya.mean(axis=(1, 2))
    nmse = np.sum((ym - ya) ** 2) / np.sum(ya**2)
    print(
        f"mitsuba (cell_paths, depth 9, 16 spp) vs analytic (radiometric, every wall <-> board "
        f"order), same scene and target: "
        f"per-spot mean ratio {ratio.mean():.5f} +- {ratio.std():.5f}, NMSE {nmse:.2e}, "
        f"per-pixel relative rms {np.sqrt(np.mean(((ym - ya) / ya) ** 2)):.2%}"
    )


if __name__ == "__main__":
    raise SystemExit(main())
