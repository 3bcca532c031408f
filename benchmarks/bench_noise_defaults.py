"""What the noise defaults change: the lattice decoder (it knows the scene) on the same test
targets under the reference noise the recorded decoder results were measured with
(``REFERENCE_SETTINGS``: the exact sampler, a background capture and a gain per sample, each stack
at SNR 15.76 dB) and under today's defaults (the vector sampler from 1 e-, one exposure and one
background capture per corpus, as the paper does: the gain calibrated so the first 256 stacks
average 15.76 dB, so a stack with fewer lit cells is dimmer), at the paper's protocol at CPU
size (32 px stacks from a 256 px sensor, binning 8), in both scenes.

    .venv/bin/python benchmarks/bench_noise_defaults.py            # ~7 min on 2 cores
    .venv/bin/python benchmarks/bench_noise_defaults.py --targets 60 --default-targets 20

Per row: exact recoveries, SSIM and PSNR (256 px), and each stack's own SNR (the mean over its
25 images of the expected SNR under its exposure, dB): mean, sd and range over the targets.
Writes benchmarks/results/noise_defaults.{md,json}.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from _common import CPU_STACKS, quiet, table, write_results
from _scoring import cell_scores

from nlos_learn.bayes.bound import test_indices
from nlos_learn.decoders.refine import LatticeDecoder, LikelihoodSearch
from nlos_render.camera.noise import NoiseModel, model_kwargs
from nlos_render.config.schema import REFERENCE_SETTINGS, THREE_BOUNCE
from nlos_render.corpus.config import compose
from nlos_render.corpus.sampler import Sampler

ROOT = Path(__file__).resolve().parents[1]
CACHE = ROOT / "outputs" / "bench" / "noise_defaults" / "basis"
SCENES = {"attainable (board 0.1 m)": ["scene=attainable"], "default (board 0.5 m)": []}
NOISE = {
    "reference: exact sampler, capture and gain per sample": list(REFERENCE_SETTINGS),
    "defaults: vector from 1 e-, one exposure and capture per corpus": [],
}
COLUMNS = ["noise", "exact", "ssim", "psnr", "snr_mean", "snr_sd", "snr_range", "seconds"]
FMT = {"exact": "{:.3f}", "ssim": "{:.4f}", "psnr": "{:.2f}", "snr_mean": "{:.2f}"}
FMT |= {"snr_sd": "{:.2f}", "seconds": "{:.0f}"}


def stack_snr(cfg, sampler: Sampler, sample) -> float:
    """The mean over a stack's images of their expected SNR (dB) under its exposure."""
    model = NoiseModel(k=float(sample.noise_k), **model_kwargs(cfg))
    return float(np.mean(model.snr_db(sample.y_clean, sampler.background)))


def rows_of(label: str, preset: list[str], n: int, max_nodes: int) -> list[dict]:
    rows = []
    for name, noise in NOISE.items():
        t0 = time.perf_counter()
        cache = f"corpus.basis_cache={CACHE}"
        cfg = compose(["corpus=units_paper", *CPU_STACKS, THREE_BOUNCE, *preset, *noise, cache])
        sampler = Sampler(cfg)
        like = LikelihoodSearch(cfg, "all", str(CACHE), sampler=sampler)
        decoder = LatticeDecoder(like, max_nodes=max_nodes)
        samples = [sampler.sample(int(i)) for i in test_indices(cfg, n)]
        F = np.stack([decoder(s.y.reshape(-1).astype(np.float64) / like.peak) for s in samples])
        T = np.stack([(s.f.reshape(-1) > 0.5).astype(np.float64) for s in samples])
        snr = np.array([stack_snr(cfg, sampler, s) for s in samples])
        scores = cell_scores(F, T, tuple(cfg.scene.target.cells))
        rows.append(
            {
                "scene": label,
                "noise": name,
                **scores,
                "snr_mean": float(snr.mean()),
                "snr_sd": float(snr.std()),
                "snr_range": f"{snr.min():.2f} .. {snr.max():.2f}",
                "seconds": time.perf_counter() - t0,
                "n": n,
            }
        )
        print(rows[-1], flush=True)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--targets", type=int, default=400, help="test targets, attainable scene")
    ap.add_argument("--default-targets", type=int, default=200, help="in the default scene")
    ap.add_argument(
        "--max-nodes", type=int, default=20_000_000, help="lattice search budget (its default)"
    )
    args = ap.parse_args()
    quiet()
    t0 = time.perf_counter()
    rows = []
    for label, preset in SCENES.items():
        n = args.default_targets if label.startswith("default") else args.targets
        rows += rows_of(label, preset, n, args.max_nodes)
    md = "# What the noise defaults change: the lattice decoder under both\n\n"
    md += (
        f"{args.targets} test targets ({args.default_targets} in the default scene), the same "
        "targets under each noise; the lattice decoder built from the scene the stacks were "
        f"made in (search budget {args.max_nodes:g} nodes). snr: each stack's mean expected "
        "SNR over its 25 images (dB). `benchmarks/bench_noise_defaults.py`.\n"
    )
    for label in SCENES:
        md += f"\n## {label}\n\n" + table([r for r in rows if r["scene"] == label], COLUMNS, FMT)
    md += f"\nBenchmark wall time {time.perf_counter() - t0:.0f} s (2 cores).\n"
    write_results("noise_defaults", md, {"rows": rows, "args": vars(args)})


if __name__ == "__main__":
    main()
