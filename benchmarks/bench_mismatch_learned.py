"""A learned reconstructor against calibration error: ``experiment=demo`` (the SubspaceMLP, 8
epochs of 1024 attainable-scene targets at the 32 px protocol) trained in the nominal scene and
with the ``calibration=user`` spread drawn per sample (board +-1 cm, yaw and pitch +-1 deg,
gain +-5%, spot width +-20%: nlos_render/corpus/calibration.py), each scored on 64 test
targets of every mismatched scene of bench_mismatch.py, as ``nlos-eval corpus_dir=`` scores
them (the model's own assumed scene; the summary's mismatch names what differs).

    .venv/bin/python benchmarks/bench_mismatch_learned.py      # ~10 min on 2 cores
    .venv/bin/python benchmarks/bench_mismatch_learned.py --scene default \
        --stem mismatch_learned_default                        # the board 0.5 m away

Writes benchmarks/results/mismatch_learned.{md,json}.
"""

from __future__ import annotations

import argparse
import shutil
import time
from pathlib import Path

from _common import quiet, table, write_results
from bench_light_learned import DEMO, score_on, train_demo
from bench_mismatch import ROWS, values

from nlos_render.config.schema import THREE_BOUNCE
from nlos_render.corpus.config import compose as compose_corpus
from nlos_render.corpus.writer import generate

ROOT = Path(__file__).resolve().parents[1]
WORK = ROOT / "outputs" / "bench" / "mismatch_learned"
TRAININGS = {"nominal": [], "calibration=user spread": ["calibration=user"]}
SCENES = {"attainable": [], "default": ["scene=paper"]}  # after the demo's scene=attainable
FMT = {"ssim": "{:.4f}", "psnr": "{:.2f}", "minutes": "{:.1f}"}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scene", choices=list(SCENES), default="attainable")
    ap.add_argument("--stem", default="mismatch_learned", help="results/<stem>.{md,json}")
    args = ap.parse_args()
    quiet()
    t0 = time.perf_counter()
    shutil.rmtree(WORK, ignore_errors=True)
    cache = WORK / "basis"
    scene = [*SCENES[args.scene], THREE_BOUNCE]  # the recorded light; the spread needs it
    v = values(compose_corpus([*DEMO, *scene]))
    corpora = {}
    for row, over in ROWS.items():
        corpora[row] = WORK / "test" / "".join(c if c.isalnum() else "_" for c in row)
        over = [*scene, *(o.format(**v) for o in over), f"corpus.basis_cache={cache}"]
        generate(compose_corpus([*DEMO, *over]), corpora[row])
    rows = []
    for trained, extra in TRAININGS.items():
        run = WORK / ("run-" + ("spread" if extra else "nominal"))
        minutes = train_demo(run, [*scene, *extra], cache)
        for tested, corpus in corpora.items():
            s = score_on(run, corpus, run / "eval" / corpus.name)
            rows.append(
                {
                    "trained": trained,
                    "row": tested,
                    "ssim": s["ssim_mean"],
                    "psnr": s["psnr_mean"],
                    "minutes": minutes,
                }
            )
            print(rows[-1], flush=True)
    md = (
        "# A learned reconstructor against calibration error\n\n"
        "`benchmarks/bench_mismatch_learned.py`: `experiment=demo` (SubspaceMLP, 8 epochs, 1024 "
        f"{args.scene}-scene targets, 32 px protocol) trained in the nominal scene and with the "
        "`calibration=user` spread drawn per sample, scored on 64 test targets of each "
        "mismatched scene (`minutes`: the training's).\n\n"
        + table(rows, ["trained", "row", "ssim", "psnr", "minutes"], FMT)
        + f"\nBenchmark wall time {time.perf_counter() - t0:.0f} s (2 cores).\n"
    )
    write_results(args.stem, md, {"rows": rows, "scene": args.scene})


if __name__ == "__main__":
    main()
