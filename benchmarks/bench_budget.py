"""Is the learned model's gap to the bound its data budget? The best learned model (the paper
UNet at CPU size with the lmmse front, ``experiment=best_cpu``'s model) trained on ever more of
the attainable scene's stream, scored on the 400 test targets after every epoch.

    .venv/bin/python benchmarks/bench_budget.py                 # to 8 epochs (~35 min, 2 cores)
    .venv/bin/python benchmarks/bench_budget.py --epochs 12

Each epoch is 22 800 fresh stream samples (batch 32, Adam, lr 1e-3 / (1 + epoch / 3), 2
threads), the same run as bench_rivals.py's "paper UNet + lmmse front" row: the run starts
from a copy of that 2-epoch run when it exists (the lr schedule does not depend on the total
epochs and resuming is exact, so this is the same run continued), and is resumed one epoch at
a time. After each epoch ``nlos-eval`` scores the test set at 256 px (SSIM, mean per-sample
PSNR, PSNR of the mean MSE, exact recoveries). The Bayes reference there is exact (SSIM 1,
decoders.md).

Writes benchmarks/results/budget.{md,json}; the run is outputs/bench/budget/attainable_unet_lmmse.
"""

from __future__ import annotations

import argparse
import json
import shutil
import time
from pathlib import Path

from _common import quiet, table, write_results
from bench_rivals import RIVALS, SCENES, slug
from bench_rivals import WORK as RIVALS_WORK

from nlos_learn.config import compose
from nlos_learn.evaluate import evaluate
from nlos_learn.train import train

ROOT = Path(__file__).resolve().parents[1]
RUN = ROOT / "outputs" / "bench" / "budget" / "attainable_unet_lmmse"
LABEL, OVERRIDES, _ = RIVALS[2]  # "paper UNet + lmmse front"
SAMPLES_PER_EPOCH = 22_800
COLUMNS = ["epochs", "samples", "train_min", "val_ssim", "ssim", "psnr", "dataset_psnr", "exact"]
FMT = {
    "train_min": "{:.1f}",
    "val_ssim": "{:.4f}",
    "ssim": "{:.4f}",
    "psnr": "{:.2f}",
    "dataset_psnr": "{:.2f}",
    "exact": "{:.3f}",
}


def config(epochs: int):
    return compose(
        [
            f"experiment={SCENES['attainable']}",
            *OVERRIDES,
            f"train.epochs={epochs}",
            "train.batch_size=32",
            "train.tensorboard=false",
            "progress=false",
        ]
    )


def test_scores(epochs: int) -> dict:
    out = RUN / "eval" / f"test-{epochs}ep"
    cmd = [
        f"run_dir={RUN}",
        "checkpoint=last",
        "metric_size=[256,256]",
        "threads=2",
        f"out_dir={out}",
        "figure=6",
        "progress=false",
    ]
    if (out / "summary.json").is_file():  # reused
        return json.loads((out / "summary.json").read_text())
    return evaluate(compose(cmd, config_name="eval"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--epochs", type=int, default=8)
    args = ap.parse_args()
    quiet()
    t0 = time.perf_counter()
    start = RIVALS_WORK / "attainable" / slug(LABEL)
    if not RUN.exists() and (start / "checkpoints" / "last.pt").is_file():
        shutil.copytree(start, RUN, ignore=shutil.ignore_patterns("eval*"))
    rows = []
    for epochs in range(1, args.epochs + 1):
        done = RUN / "history.json"
        history = json.loads(done.read_text()) if done.is_file() else []
        if len(history) < epochs:
            out = train(config(epochs), RUN)
            history = out["history"]
        if epochs < 2 and len(history) > 1:  # the copied run: its first epoch's test is gone
            continue
        s = test_scores(epochs)
        rows.append(
            {
                "epochs": epochs,
                "samples": epochs * SAMPLES_PER_EPOCH,
                "train_min": sum(h["seconds"] for h in history[:epochs]) / 60,
                "val_ssim": history[epochs - 1]["val_ssim"],
                "ssim": s["ssim_mean"],
                "psnr": s["psnr_mean"],
                "dataset_psnr": s["dataset_psnr"],
                "exact": s["exact_rate"],
            }
        )
        print(json.dumps(rows[-1]), flush=True)
    md = (
        "# The best learned model against its data budget (attainable scene, 400 test targets)"
        "\n\n"
        f"{LABEL} (`experiment=best_cpu`'s model) on the stream, resumed one epoch of "
        f"{SAMPLES_PER_EPOCH} fresh samples at a time; val_ssim on 400 val samples at 32 px, the "
        "rest on the test set at 256 px (`benchmarks/bench_budget.py`). The Bayes reference is "
        "exact there (SSIM 1.0).\n\n" + table(rows, COLUMNS, FMT)
    )
    md += f"\nBenchmark wall time {time.perf_counter() - t0:.0f} s (2 cores).\n"
    write_results("budget", md, {"rows": rows})


if __name__ == "__main__":
    main()
