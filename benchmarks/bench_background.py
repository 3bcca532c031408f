"""What ``noise.background_capture=once`` changes against ``per_sample`` at the paper's protocol
(25 spots, 32 px stacks 8x8-binned from the 256 px sensor, SNR 15.76 dB, 5-20 of 8x8 units),
in both scenes: the gain, the per-stack SNR, how much of the noise the shared capture holds,
and a stream sample's cost, side by side in one run.

    .venv/bin/python benchmarks/bench_background.py            # ~2 min on 2 cores

Rows per scene (the ``experiment=best_cpu`` / ``best_cpu_paper`` corpus configs, their first
``--n`` test samples):
- gain k: per_sample calibrates each stack to 15.76 dB (median and 5-95% range of its k);
  once has one k, calibrated over the first ``noise.calibration_stacks`` (256) stacks;
- the per-stack average SNR (closed form, noise.py) under the one k: mean and 5-95% range
  (per_sample: 15.76 dB for every stack by construction);
- shared fraction: of a pixel's noise variance (the closed form, both captures), the part the
  background capture holds (k b + floor) / (k (y + 2 b) + 2 floor), mean over pixels and
  stacks: under once it is one fixed pattern for the whole corpus, under per_sample fresh;
- stream samples/s (one process, median of 3 rounds over the same samples).

Writes benchmarks/results/background.{md,json}.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _common import quiet, table, write_results
from omegaconf import OmegaConf

from nlos_learn.config import compose
from nlos_learn.datasets import generate_config, split_indices
from nlos_render.camera.noise import NoiseModel, model_kwargs
from nlos_render.corpus.sampler import Sampler

SCENES = {"attainable (board 0.1 m)": "best_cpu", "default (board 0.5 m)": "best_cpu_paper"}


def rate(sampler: Sampler, idx, rounds: int = 3) -> float:
    """Samples per second over ``idx`` (median of ``rounds``)."""
    times = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        for i in idx:
            sampler.sample(int(i))
        times.append(time.perf_counter() - t0)
    return len(idx) / float(np.median(times))


def scene_rows(experiment: str, n: int) -> list[dict]:
    cfg = compose([f"experiment={experiment}"])
    base = generate_config(cfg.data)
    base.corpus.basis_cache = cfg.data.basis_cache
    idx = split_indices(base, "test")[:n]
    rows = []
    for mode in ("per_sample", "once"):
        gcfg = OmegaConf.merge(base, {"noise": {"background_capture": mode}})
        sampler = Sampler(gcfg, gcfg.corpus.basis_cache)
        kw, b = model_kwargs(gcfg), sampler.background
        ks, snrs, shared = [], [], []
        for i in idx:
            s = sampler.sample(int(i))
            y = s.y_clean.astype(np.float64)
            model = NoiseModel(k=s.noise_k, **kw)
            ks.append(s.noise_k)
            snrs.append(float(np.mean(model.snr_db(y, b))))
            one = model.k * b + model._floor_var()
            shared.append(float(np.mean(one / (model.k * (y + b) + one))))
        ks, snrs = np.array(ks), np.array(snrs)
        rows.append(
            {
                "mode": mode,
                "k_median": float(np.median(ks)),
                "k_5_95": f"{np.percentile(ks, 5):.4g} - {np.percentile(ks, 95):.4g}",
                "snr_mean": float(np.mean(snrs)),
                "snr_5_95": f"{np.percentile(snrs, 5):.2f} - {np.percentile(snrs, 95):.2f}",
                "shared_fraction": float(np.mean(shared)),
                "samples_per_s": rate(sampler, idx[: min(n, 100)]),
            }
        )
    return rows


COLUMNS = ["mode", "k_median", "k_5_95", "snr_mean", "snr_5_95", "shared_fraction"]
FMT = {"k_median": "{:.4g}", "snr_mean": "{:.2f}", "shared_fraction": "{:.3f}"}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=400, help="test samples per scene")
    args = ap.parse_args()
    quiet()
    t0 = time.perf_counter()
    md = "# One background capture per corpus against one per sample (protocol, 32 px)\n\n"
    out = {}
    for label, experiment in SCENES.items():
        rows = scene_rows(experiment, args.n)
        out[label] = rows
        md += f"## {label} (`experiment={experiment}` corpus config, {args.n} test samples)\n\n"
        md += table(rows, [*COLUMNS, "samples_per_s"], FMT | {"samples_per_s": "{:.0f}"})
        md += "\n"
    md += f"Benchmark wall time {time.perf_counter() - t0:.0f} s (2 cores).\n"
    write_results("background", md, {"scenes": out})


if __name__ == "__main__":
    main()
