"""A learned reconstructor on the path-traced test sets: does it score on the light Mitsuba
sends as on the model's stacks?

``experiment=demo``'s model (the SubspaceMLP, 8 epochs) trained on ``--train`` streamed targets
of a set's scene at its protocol (32 px stacks of 8 x 8 binned sensor pixels, the test split
excluded: ``data.limit_train``), once on three-bounce stacks and once on every wall <-> board
order, each scored on the set's targets (``bench_path_traced.py``'s stored stacks) rendered
three ways with the same camera-noise draws: path traced, by the radiosity model, by the
three-bounce form. Each model reads every light in its own training stream's units (radiance
over its reference peak), as ``nlos-eval`` would. Scored as bench_decoders.py scores a model
(``_scoring.method_row``: its cell means at 256 px); ``exact``: every cell on the right side
of 0.5.

    .venv/bin/python benchmarks/bench_path_traced_learned.py       # both sets, ~15 min
    .venv/bin/python benchmarks/bench_path_traced_learned.py --set-depth 5   # the recorded run

The sets are those at the depth ``transport=auto`` picks (``--set-depth`` another stored one,
``--shared`` a shared render's; ``--quadrature`` the training and model stacks' quadrature, as
in ``bench_path_traced.py``).

Runs go to outputs/bench/path_traced_learned/; writes
benchmarks/results/path_traced_learned.{md,json}.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch
from _common import PROTOCOL, quiet, table, write_results
from _scoring import method_row, paired_exact
from _stored_sets import add_set_arguments, set_of
from bench_light import CACHE
from bench_path_traced import SCENES, noisy_lights, preset_of

from nlos_learn.config import compose
from nlos_learn.datasets import split_datasets
from nlos_learn.methods import ModelMethod, stream_indices
from nlos_learn.train import load_model, train
from nlos_render.corpus.sampler import Sampler

ROOT = Path(__file__).resolve().parents[1]
WORK = ROOT / "outputs" / "bench" / "path_traced_learned"
LIGHTS = {"three-bounce": 0, "every order": -1}
COLUMNS = ["scene", "trained on", "tested on", "ssim", "psnr", "exact", "gained", "lost", "p"]
FMT = {"ssim": "{:.4f}", "psnr": "{:.2f}", "exact": "{:.3f}", "p": "{:.3f}"}


def train_on(preset: list[str], orders: int, n_train: int, run: Path):
    """``experiment=demo`` trained on the set's protocol and ``preset`` (its scene and
    quadrature: ``preset_of``) under ``transport.orders`` (its first ``n_train`` training
    samples) into ``run``: (its config, its last model)."""
    gen = [*PROTOCOL, *preset, f"transport.orders={orders}"]
    cfg = compose(
        [
            "experiment=demo",
            "data.generate=[" + ",".join(f'"{o}"' for o in gen) + "]",
            f"data.basis_cache={CACHE}",
            f"data.limit_train={n_train}",
            "data.limit_val=64",  # the demo's validation size
            "train.tensorboard=false",
        ]
    )
    if not (run / "checkpoints" / "last.pt").exists():
        train(cfg, run)
    model, _ = load_model(run / "checkpoints" / "last.pt", torch.device("cpu"))
    return cfg, model.eval()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenes", nargs="+", default=["default", "0.3 m"], choices=list(SCENES))
    ap.add_argument("--targets", type=int, default=200)
    ap.add_argument("--train", type=int, default=1024, help="training samples (data.limit_train)")
    add_set_arguments(ap)
    ap.add_argument("--stem", default="path_traced_learned", help="results/<stem>.{md,json}")
    args = ap.parse_args()
    quiet()
    torch.manual_seed(0)
    t0 = time.perf_counter()
    rows = []
    for label in args.scenes:
        cfg, idx, Y, *_ = set_of(label, args.targets, args)
        truth = Sampler(cfg)
        F = np.stack([truth.target_of(int(i))[1] for i in idx]).astype(np.float64)
        preset = preset_of(label, args.quadrature)
        lights = noisy_lights(preset, truth, idx, Y)
        suffix = "" if args.quadrature == "reference" else f"-{args.quadrature}"
        for trained, orders in LIGHTS.items():
            run = WORK / f"{label.replace(' ', '_')}-{orders}-{args.train}{suffix}"
            train_cfg, model = train_on(preset, orders, args.train, run)
            parts, _ = split_datasets(train_cfg.data)
            stream, test = stream_indices(parts["test"])
            assert set(idx) <= set(test.tolist()), "the set's targets are test targets"
            method = ModelMethod(model, torch.device("cpu"))
            got = {}  # each light read through the model's own stream (layout and units)
            for light, stacks in lights.items():
                items = [
                    stream._item(np.asarray(y, np.float32), f)
                    for y, f in zip(stacks, F, strict=True)
                ]
                got[light] = method_row(light, method, items, F.shape[1:])
            T = F.reshape(len(F), -1)
            base = np.stack(got["radiosity model"][1])
            for light, (scored, cells) in got.items():
                row = {"scene": label, "trained on": trained, "tested on": light}
                row |= {key: scored[key] for key in ("ssim", "psnr", "exact")}
                row |= paired_exact(base, np.stack(cells), T)
                rows.append(row)
                print(row, flush=True)
    md = (
        "# A learned reconstructor on the path-traced test sets\n\n"
        f"`experiment=demo` (SubspaceMLP, 8 epochs of {args.train} streamed targets of the "
        "set's scene at its 32 px protocol, the test split excluded) trained on each light, "
        f"scored on the first {args.targets} targets of each path-traced set "
        "(bench_path_traced.py) rendered three ways, the same camera-noise draws, the models "
        f"at the {args.quadrature} quadrature (`--quadrature`); "
        "`benchmarks/bench_path_traced_learned.py`. `gained` / `lost` / `p`: against the same "
        "model on the radiosity model's stacks, target by target (McNemar).\n\n"
        + table(rows, COLUMNS, FMT)
        + f"\nBenchmark wall time {time.perf_counter() - t0:.0f} s (2 cores).\n"
    )
    write_results(args.stem, md, {"rows": rows, "args": vars(args)})


if __name__ == "__main__":
    main()
