"""The learned rivals of Table 1 on the unlimited stream, in both scenes, with and without the
lmmse physics front (nlos_learn/models/front.py): is the paper UNet's plateau at the mean image
the physics or the learner?

    .venv/bin/python benchmarks/bench_rivals.py               # both scenes (~70 min, 2 cores)
    .venv/bin/python benchmarks/bench_rivals.py --epochs 1 --scenes attainable   # shorter

Every run trains on the ``experiment=best_cpu`` (attainable: board 0.1 m) or ``best_cpu_paper``
(default: board 0.5 m) stream (fresh targets and noise every sample, 22 800 per epoch, 2 loader
workers, batch 32, Adam lr 1e-3, 2 threads) for the same number of stack-seeing epochs
(NLOS-OT: one autoencoder epoch before them), then ``nlos-eval`` scores the 400 test targets at
256 px (SSIM, mean per-sample PSNR with the MSE floored at 1e-6, PSNR of the mean MSE, exact
recoveries, FPS at batch 1). Rows:
- the paper UNet at CPU size, the paper's input (radiance over the reference peak);
- the same UNet on the stack standardised per pixel (``model.front=standardize``: input
  scaling alone), and with ``model.front=lmmse`` (plus the linear-MMSE channel);
- Chen et al. 2019 (unet_ss_cpu, its loss) and NLOS-OT with the lmmse front;
- the UNet with the front as a learned proposal refined against its stack's likelihood
  (``nlos-eval refine=search``: iterated local search from the output's ranked cells,
  nlos_learn/decoders/refine.py).

Writes benchmarks/results/rivals.{md,json}; runs under outputs/bench/rivals/ (finished runs are
reused).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from _common import RESULTS, quiet, table

from nlos_learn.config import compose
from nlos_learn.evaluate import evaluate
from nlos_learn.train import train
from nlos_render import io

ROOT = Path(__file__).resolve().parents[1]
WORK = ROOT / "outputs" / "bench" / "rivals"
SCENES = {"attainable": "best_cpu", "default": "best_cpu_paper"}
LABELS = {"attainable": "attainable (board 0.1 m)", "default": "default (board 0.5 m)"}
# label, nlos-train overrides, extra (autoencoder) epochs
RIVALS = [
    ("paper UNet, paper input", ["model=unet_cpu", "model.front=none"], 0),
    ("paper UNet, standardised input", ["model=unet_cpu", "model.front=standardize"], 0),
    ("paper UNet + lmmse front", ["model=unet_cpu", "model.front=lmmse"], 0),
    (
        "Chen et al. 2019 + lmmse front",
        ["model=unet_ss_cpu", "loss=chen2019", "model.front=lmmse"],
        0,
    ),
    ("NLOS-OT + lmmse front", ["model=nlos_ot_cpu", "model.ae_epochs=1", "model.front=lmmse"], 1),
]
COLUMNS = ["method", "ssim", "psnr", "dataset_psnr", "exact", "fps", "train_min"]
FMT = {
    "ssim": "{:.4f}",
    "psnr": "{:.2f}",
    "dataset_psnr": "{:.2f}",
    "exact": "{:.3f}",
    "fps": "{:.1f}",
    "train_min": "{:.1f}",
}


def slug(label: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in label.lower()).strip("_")


def run_row(scene: str, label: str, overrides: list[str], epochs: int) -> list[dict]:
    """The run's row, and with the lmmse front also its refine=search row."""
    run = WORK / scene / slug(label)
    cfg = compose(
        [
            f"experiment={SCENES[scene]}",
            *overrides,
            f"train.epochs={epochs}",
            "train.batch_size=32",
            "train.tensorboard=false",
            "progress=false",
        ]
    )
    out = train(cfg, run)
    secs = sum(e["seconds"] for e in out["history"])
    rows = []
    refines = ["none", "search"] if label == RIVALS[2][0] else ["none"]
    for refine in refines:
        s = evaluate(
            compose(
                [
                    f"run_dir={run}",
                    "metric_size=[256,256]",
                    "threads=2",
                    f"out_dir={run / ('eval-' + refine)}",
                    f"refine={refine}",
                    "figure=0",
                    "progress=false",
                ],
                config_name="eval",
            )
        )
        row = {
            "method": label + ("" if refine == "none" else f", refine={refine}"),
            "ssim": s["ssim_mean"],
            "psnr": s["psnr_mean"],
            "dataset_psnr": s["dataset_psnr"],
            "exact": s["exact_rate"],
            "fps": s["fps"],
            "train_min": secs / 60,
            "epochs": out["epochs"],
            "best_val_ssim": out["best_val_ssim"],
        }
        print(json.dumps({"scene": scene, **row}), flush=True)
        rows.append(row)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--epochs", type=int, default=2, help="stack-seeing epochs of 22 800")
    ap.add_argument("--scenes", nargs="+", default=list(SCENES), choices=list(SCENES))
    args = ap.parse_args()
    quiet()
    t0 = time.perf_counter()
    result = {"epochs": args.epochs, "scenes": {}}
    for scene in args.scenes:
        rows = [r for lab, ov, ex in RIVALS for r in run_row(scene, lab, ov, args.epochs + ex)]
        result["scenes"][scene] = rows
    lines = [
        "# Learned rivals on the stream, paper input and lmmse front (400 test targets)",
        "",
        f"Each trained for {args.epochs} epoch(s) of 22 800 fresh stream samples (NLOS-OT: one "
        "autoencoder epoch first), batch 32, 2 threads; scored at 256 px by nlos-eval. "
        "`benchmarks/bench_rivals.py`; the Bayes reference and the lattice decoder of the same "
        "test targets are in decoders.md.",
    ]
    for scene, rows in result["scenes"].items():
        lines += ["", f"## {LABELS[scene]} (`experiment={SCENES[scene]}` stream)", ""]
        lines.append(table(rows, COLUMNS, FMT))
    result["seconds"] = time.perf_counter() - t0
    with io.atomic_path(RESULTS / "rivals.md") as tmp:
        tmp.write_text("\n".join(lines) + "\n")
    io.write_json(RESULTS / "rivals.json", result)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
