"""What a scene allows, against the board's distance from the wall: the linear MMSE and the
Bayes posterior (``nlos-bound``) side by side, at the paper's protocol (25 spots, 32 px stacks
binned from the 256 px sensor, SNR 15.76 dB, 5-20 of 8x8 units), scored at 256 px.

    .venv/bin/python benchmarks/bench_bound.py              # runs the nlos-bound sweep (~10 min)
    .venv/bin/python benchmarks/bench_bound.py --collect DIR  # tables from an existing sweep

Writes benchmarks/results/bound.{md,json} and bound_sweep.png (SSIM and PSNR of the linear
MMSE, the posterior mean and the MAP, against the distance). The lattice engine
(nlos_learn/decoders/lattice.py) proves the MAP where its search finishes (``certified_rate``);
elsewhere the MAP column is the best state found, and ``better_than_truth_rate`` counts
states found more probable than the truth (a fact, certified or not). The posterior mean sums
the states within ``bound.spread`` nats of the MAP.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

from _common import RESULTS, table

from nlos_learn.cli.bound import SHOWN
from nlos_render import io
from nlos_render.config.schema import REFERENCE_SETTINGS

SWEEP = [
    "scene.target.distance=0.1,0.15,0.2,0.25,0.3,0.4,0.5",
    "bound.targets=200",
    "bound.engine=lattice",
    *REFERENCE_SETTINGS,  # each stack at 15.76 dB, as the recorded numbers were measured
]
COLUMNS = [
    "distance",
    *[k for k in SHOWN if k not in ("rhat_max", "converged_rate")][:7],
    "map_psnr",
    "exact_rate",
    "better_than_truth_rate",
    "certified_rate",
    "seconds_per_target",
]
FMT = {c: "{:.3f}" for c in COLUMNS} | {
    "cond": "{:.1e}",
    "above_noise": "{}",
    "distance": "{:.2f}",
    "lmmse_psnr": "{:.2f}",
    "posterior_psnr": "{:.2f}",
    "posterior_dataset_psnr": "{:.2f}",
    "map_psnr": "{:.2f}",
    "seconds_per_target": "{:.2f}",
}


def collect(sweep: Path) -> list[dict]:
    rows = []
    for path in sorted(sweep.glob("*/bound.json")):
        r = json.loads(path.read_text())
        if r["config"]["bound"].get("engine") != "lattice":
            continue  # an older point of the same directory (the tempering engine)
        rows.append({"distance": r["config"]["scene"]["target"]["distance"]} | r)
    return sorted(rows, key=lambda r: r["distance"])


def plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    d = [r["distance"] for r in rows]
    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.4), constrained_layout=True)
    a.plot(d, [r["posterior_ssim"] for r in rows], "o-", label="posterior mean")
    a.plot(d, [r["map_ssim"] for r in rows], "x-", label="MAP")
    a.plot(d, [r["exact_rate"] for r in rows], "s:", label="MAP = truth (rate)")
    a.plot(d, [r["better_than_truth_rate"] for r in rows], "v:", label="state > truth (rate)")
    a.axhline(0.9193, color="k", ls="--", lw=0.8, label="paper 0.9193")
    a.set_xlabel("board distance from the wall (m)")
    a.set_ylabel("SSIM at 256 px / rate")
    a.legend(fontsize=7)
    b.plot(d, [r["lmmse_psnr"] for r in rows], "s-", label="linear MMSE (exact)")
    b.plot(
        d,
        [r["posterior_dataset_psnr"] for r in rows],
        "o-",
        label="posterior mean (PSNR of the mean MSE)",
    )
    b.plot(d, [r["map_psnr"] for r in rows], "x-", label="MAP (per sample)")
    b.axhline(18.77, color="k", ls="--", lw=0.8, label="paper 18.77 dB")
    b.set_xlabel("board distance from the wall (m)")
    b.set_ylabel("PSNR (dB)")
    b.legend(fontsize=7)
    fig.suptitle(
        "What the stacks allow: paper protocol, 5-20 of 8x8 units, SNR 15.76 dB", fontsize=9
    )
    io.write_png(path, fig)


# What "SNR 15.76 dB" could mean (the paper does not define it): noise.py's power ratio of
# the background-subtracted image (the default), the same number read as an amplitude ratio
# (20 log10: a power ratio of 31.52 dB), and the power ratio of one raw capture before the
# background is subtracted
READINGS = {
    "power, subtracted image (default)": [],
    "amplitude, subtracted image (31.52 dB power)": ["noise.snr_db=31.52"],
    "power, raw image before subtraction": ["noise.snr_image=raw"],
}
READING_SCENES = {
    "default (board 0.5 m)": "scene=paper",
    "attainable (board 0.1 m)": "scene=attainable",
}
READING_COLUMNS = ["scene", "reading", "map_ssim", "map_psnr", "posterior_dataset_psnr"]
READING_COLUMNS += ["exact_rate", "better_than_truth_rate", "certified_rate", "above_noise"]


def readings(targets: int) -> str:
    """nlos-bound under each SNR reading in both scenes; an unreachable reading is a row."""
    rows = []
    for scene_label, scene in READING_SCENES.items():
        for label, over in READINGS.items():
            out = Path("outputs/bound/readings") / f"{scene.split('=')[1]}-{len(rows)}"
            cmd = [sys.executable, "-m", "nlos_learn.cli.bound", scene, *over, *REFERENCE_SETTINGS]
            cmd += [f"bound.targets={targets}", f"bound.out_dir={out}", "progress=false"]
            cmd.append(f"hydra.run.dir={out}/hydra")
            env = dict(os.environ, OMP_NUM_THREADS="2")
            proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
            row = {"scene": scene_label, "reading": label}
            if proc.returncode == 0:
                r = json.loads((out / "bound.json").read_text())
                row |= {k: r[k] for k in READING_COLUMNS[2:]}
            elif proc.returncode == 2:  # a config the physics refuses (one line on stderr)
                why = proc.stderr.strip().splitlines()[-1].split(": ", 2)[-1]
                row |= {k: "-" for k in READING_COLUMNS[2:]} | {"map_ssim": why}
            else:
                raise RuntimeError(proc.stderr[-2000:])
            rows.append(row)

    fmt = {k: "{:.3f}" if k.endswith(("ssim", "rate")) else "{:.2f}" for k in READING_COLUMNS}
    fmt["above_noise"] = "{}"
    md = f"# The paper's SNR under three readings ({targets} test targets, lattice engine)\n\n"
    md += table(rows, READING_COLUMNS, fmt)
    io.write_json(RESULTS / "snr_readings.json", {"rows": rows, "versions": io.versions()})
    with io.atomic_path(RESULTS / "snr_readings.md") as tmp:
        tmp.write_text(md)
    return md


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--collect", type=Path, help="an existing nlos-bound -m sweep directory")
    ap.add_argument("--readings", type=int, default=0, help="only the SNR readings, n targets")
    args = ap.parse_args()
    if args.readings:
        print(readings(args.readings))
        return
    sweep = args.collect
    if sweep is None:
        sweep = Path("outputs/bound/bench")
        cmd = [sys.executable, "-m", "nlos_learn.cli.bound", "-m", *SWEEP]
        cmd.append(f"hydra.sweep.dir={sweep}")
        subprocess.run(cmd, check=True, env=dict(os.environ, OMP_NUM_THREADS="2"))
    rows = collect(sweep)
    md = "# What a scene allows: nlos-bound against the board distance\n\n" + table(
        rows, COLUMNS, FMT
    )
    md += "\nPoints: " + "; ".join(" ".join(r["overrides"]) for r in rows) + "\n"
    slim = [{k: v for k, v in r.items() if k not in ("per_target", "config")} for r in rows]
    io.write_json(
        RESULTS / "bound.json",
        {"sweep_dir": str(sweep), "rows": slim, "versions": io.versions()},
    )
    with io.atomic_path(RESULTS / "bound.md") as tmp:
        tmp.write_text(md)
    plot(rows, RESULTS / "bound_sweep.png")
    print(md)


if __name__ == "__main__":
    main()
