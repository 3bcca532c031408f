"""What a scene allows, against the board's distance from the wall: the linear MMSE and the
Bayes posterior (``nlos-bound``) side by side, at the paper's protocol (25 spots, 32 px stacks
binned from the 256 px sensor, SNR 15.76 dB, 5-20 of 8x8 units), scored at 256 px.

    .venv/bin/python benchmarks/bench_bound.py              # runs the nlos-bound sweep (~10 min)
    .venv/bin/python benchmarks/bench_bound.py --collect DIR  # tables from an existing sweep
    .venv/bin/python benchmarks/bench_bound.py --orders -1    # under interreflection (~30 min)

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
from nlos_render.config.schema import REFERENCE_SETTINGS, THREE_BOUNCE

SWEEP = [
    "scene.target.distance=0.1,0.15,0.2,0.25,0.3,0.4,0.5",
    "bound.targets=200",
    "bound.engine=lattice",
    *REFERENCE_SETTINGS,  # each stack at 15.76 dB, as the recorded numbers were measured
    THREE_BOUNCE,  # the certified bound's light (PAIR_SWEEP: every order)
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
# Under interreflection (--orders -1): every wall <-> board order, the pair-term search
# (nlos_learn/bayes/pair_bound.py), ~4 s a target; the three-bounce rows beside it from bound.json
PAIR_SWEEP = [
    "scene.target.distance=0.1,0.2,0.3,0.5",
    "transport.orders=-1",
    "bound.engine=lattice",
    *REFERENCE_SETTINGS,
]
PAIR_COLUMNS = ["distance", "lmmse_psnr", "posterior_ssim", "posterior_dataset_psnr"]
PAIR_COLUMNS += ["map_ssim", "map_psnr", "exact_rate", "better_than_truth_rate", "exact_upper"]
PAIR_COLUMNS += ["three-bounce exact_rate", "three-bounce posterior_ssim", "seconds_per_target"]


FMT = {c: "{:.3f}" for c in COLUMNS + PAIR_COLUMNS} | {
    "cond": "{:.1e}",
    "above_noise": "{}",
    "distance": "{:.2f}",
    "lmmse_psnr": "{:.2f}",
    "posterior_psnr": "{:.2f}",
    "posterior_dataset_psnr": "{:.2f}",
    "map_psnr": "{:.2f}",
    "seconds_per_target": "{:.2f}",
}


def swept(sweep: Path | None, default: Path, overrides: list[str]) -> Path:
    """``sweep``, or ``default`` after running the nlos-bound sweep of ``overrides`` there."""
    if sweep is not None:
        return sweep
    cmd = [sys.executable, "-m", "nlos_learn.cli.bound", "-m", *overrides]
    cmd.append(f"hydra.sweep.dir={default}")
    subprocess.run(cmd, check=True, env=dict(os.environ, OMP_NUM_THREADS="2"))
    return default


def write(stem: str, sweep: Path, rows: list[dict], md: str) -> None:
    """results/<stem>.json (the rows without per-target lists and configs, the versions and the
    git commit) and <stem>.md."""
    slim = [{k: v for k, v in r.items() if k not in ("per_target", "config")} for r in rows]
    meta = {"versions": io.versions(), "git": io.git_state()}
    io.write_json(RESULTS / f"{stem}.json", {"sweep_dir": str(sweep), "rows": slim} | meta)
    with io.atomic_path(RESULTS / f"{stem}.md") as tmp:
        tmp.write_text(md)


def collect(sweep: Path, engine: str = "lattice") -> list[dict]:
    rows = []
    for path in sorted(sweep.glob("*/bound.json")):
        r = json.loads(path.read_text())
        if r.get("engine", r["config"]["bound"].get("engine")) != engine:
            continue  # an older point of the same directory (another engine)
        rows.append({"distance": r["config"]["scene"]["target"]["distance"]} | r)
    if not rows:  # nothing to tabulate: keep the recorded results as they are
        raise SystemExit(f"bench_bound: no {engine} bound.json under {sweep}")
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
            cmd += [THREE_BOUNCE, f"bound.targets={targets}", f"bound.out_dir={out}"]
            cmd.append("progress=false")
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


def interreflection(sweep: Path | None, targets: int) -> str:
    """The bound under every wall <-> board order by distance, the three-bounce bound's rows
    (results/bound.json) beside it; writes results/bound_interreflection.{md,json}."""
    over = [*PAIR_SWEEP, f"bound.targets={targets}", "progress=false"]
    sweep = swept(sweep, Path("outputs/bound/bench_interreflection"), over)
    rows = collect(sweep, "pair_terms")
    three = {r["distance"]: r for r in json.loads((RESULTS / "bound.json").read_text())["rows"]}
    for r in rows:
        t = three.get(r["distance"], {})
        r["three-bounce exact_rate"] = t.get("exact_rate", "-")
        r["three-bounce posterior_ssim"] = t.get("posterior_ssim", "-")
    n = sorted({r["targets"] for r in rows})
    md = (
        "# What a scene allows under interreflection: nlos-bound transport.orders=-1\n\n"
        f"{'/'.join(map(str, n))} test targets a distance (the three-bounce columns: 200, "
        "results/bound.md), paper protocol, each stack at 15.76 dB. The stacks carry every "
        "wall <-> board order (the radiosity model, which agrees with Mitsuba's stock path "
        "tracer: results/interreflection.md). Not certified: `exact_rate` is the pair-term "
        "search's (the decoder, then descents on the exact energy), `better_than_truth_rate` "
        "the targets where a state more probable than the truth was found (the MAP is not the "
        "truth there), so the MAP is exact for at most `exact_upper` of them. The posterior "
        "mean is over the states the search met; `lmmse_psnr` the affine estimator of the "
        "nonlinear model (moments from 1000 prior draws).\n\n" + table(rows, PAIR_COLUMNS, FMT)
    )
    write("bound_interreflection", sweep, rows, md)
    return md


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--collect", type=Path, help="an existing nlos-bound -m sweep directory")
    ap.add_argument("--readings", type=int, default=0, help="only the SNR readings, n targets")
    ap.add_argument("--orders", type=int, choices=[0, -1], default=0, help="-1: interreflection")
    ap.add_argument("--targets", type=int, default=100, help="targets a point with --orders -1")
    args = ap.parse_args()
    if args.readings:
        print(readings(args.readings))
        return
    if args.orders:
        print(interreflection(args.collect, args.targets))
        return
    sweep = swept(args.collect, Path("outputs/bound/bench"), SWEEP)
    rows = collect(sweep)
    md = "# What a scene allows: nlos-bound against the board distance\n\n" + table(
        rows, COLUMNS, FMT
    )
    md += "\nPoints: " + "; ".join(" ".join(r["overrides"]) for r in rows) + "\n"
    write("bound", sweep, rows, md)
    plot(rows, RESULTS / "bound_sweep.png")
    print(md)


if __name__ == "__main__":
    main()
