"""Decoders against the Bayes reference in both scenes, at the paper's protocol (25 spots, 32 px
stacks binned from the 256 px sensor, SNR 15.76 dB, 5-20 of 8x8 units; 400 test targets of
the ``experiment=best_cpu`` / ``best_cpu_paper`` streams), scored at 256 px like nlos-eval.

    .venv/bin/python benchmarks/bench_decoders.py            # both scenes (~10 min, 2 cores)
    .venv/bin/python benchmarks/bench_decoders.py --limit 50  # smoke run

Rows per scene:
- the Bayes reference (nlos_learn/bound.py, lattice engine): the posterior mean over every
  state within 12 nats of the MAP, and the MAP itself, with the noise model's variance at the
  sample's recorded gain (what the simulator knows);
- the lattice decoder (``nlos-eval method=lattice``): each stack alone, its noise scale
  estimated from the stack, no truth, batch 1; ``fps`` is decodes per second over all 400
  stacks (the search's time varies per stack), 2 threads;
- Tikhonov on the same stacks (rel_lambda 1e-6, Table 1's tuned value).
Hand-made targets (the paper's F and T and four more, 16-32 lit cells: beyond the training
prior's 20 except the ring) with the decoder's prior over counts widened to 0..64
(``posterior.counts=any``) and kept at the training prior (``counts=prior``).

Writes benchmarks/results/decoders.{md,json} and decoders_figure.png.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch
from _common import RESULTS, quiet, table
from bench_table1 import PAPER, hand_made
from omegaconf import OmegaConf

from nlos_learn.bound import problem, sampler_from, score
from nlos_learn.config import SamplerConfig, compose
from nlos_learn.datasets import split_datasets
from nlos_learn.evaluate import DecoderMethod, SolverMethod, figure
from nlos_learn.metrics import cell_values
from nlos_learn.posterior import GaussianPosterior
from nlos_learn.refine import LatticeDecoder, LikelihoodSearch
from nlos_learn.solvers import Tikhonov
from nlos_render import io
from nlos_render.progress import Progress

SCENES = {"attainable (board 0.1 m)": "best_cpu", "default (board 0.5 m)": "best_cpu_paper"}
COLUMNS = ["method", "ssim", "psnr", "dataset_psnr", "exact", "certified", "fps"]
FMT = {
    "ssim": "{:.4f}",
    "psnr": "{:.2f}",
    "dataset_psnr": "{:.2f}",
    "exact": "{:.3f}",
    "certified": "{}",
    "fps": "{}",
}


def bayes_rows(stream, idx, cells) -> list[dict]:
    """The Bayes reference on the test targets ``idx`` of ``stream`` (its own corpus config)."""
    b = OmegaConf.structured(SamplerConfig())  # the defaults: lattice engine, 12 nats
    p = problem(stream.cfg, idx, basis_cache=stream.basis_cache)
    post = GaussianPosterior.from_stacks(p["A"], p["y"], p["var"], p["prior"])
    t0 = time.perf_counter()
    with Progress(len(idx), "bayes reference: targets") as bar:
        res = sampler_from(b).run(post, p["truth"], progress=lambda *_: bar.update(1))
    dt = (time.perf_counter() - t0) / len(idx)
    v = p["prior"].value
    rows = []
    for name, est in (("Bayes posterior mean", res.mean), ("Bayes MAP", res.map)):
        sc = score(est, v * p["truth"], cells, (256, 256))
        exact = np.all((est > 0.5 * v) == (p["truth"] > 0.5), axis=1)
        rows.append(
            {
                "method": name,
                "ssim": sc["ssim"],
                "psnr": sc["psnr"],
                "dataset_psnr": sc["dataset_psnr"],
                "exact": float(np.mean(exact)),
                "certified": f"{np.mean(res.certified):.3f}",
                "fps": f"({1 / dt:.1f}/s, 2 threads)",
                "better_than_truth": float(np.mean(res.better_than_truth)),
            }
        )
    return rows


def method_row(name: str, method, items, cells, extra=None) -> tuple[dict, list]:
    """Score ``method`` (x (1, C, H, W) -> image) on ``items`` [(x, f)], timing every call."""
    preds, truth = [], []
    t0 = time.perf_counter()
    with Progress(len(items), f"{name}: stacks") as bar:
        for x, f in items:
            preds.append(cell_values(np.clip(method(x[None]), 0, 1), cells).reshape(-1))
            truth.append(f.numpy().reshape(-1))
            bar.update(1)
    fps = len(items) / (time.perf_counter() - t0)
    P, T = np.stack(preds), np.stack(truth)
    sc = score(P, T, cells, (256, 256))
    row = {
        "method": name,
        "ssim": sc["ssim"],
        "psnr": sc["psnr"],
        "dataset_psnr": sc["dataset_psnr"],
        "exact": float(np.mean(np.all((P > 0.5) == (T > 0.5), axis=1))),
        "certified": "-",
        "fps": f"{fps:.1f}",
    }
    return row | (extra or {}), list(P)


def scene_rows(experiment: str, limit: int) -> tuple[list[dict], dict]:
    cfg = compose([f"experiment={experiment}"])
    parts, info = split_datasets(cfg.data)
    test = parts["test"]
    n = min(limit or len(test), len(test))
    items = [test[i] for i in range(n)]
    stream = test.dataset
    idx = np.asarray(test.indices[:n])
    cells = tuple(info.cells)
    rows = bayes_rows(stream, idx, cells)
    ccfg, spots, cache = info.corpus_config, cfg.data.spots, cfg.data.basis_cache
    likelihood = LikelihoodSearch(ccfg, spots, cache)
    decoder = DecoderMethod(LatticeDecoder(likelihood), info.size, info.cells)
    row, _ = method_row("lattice decoder (stack only)", decoder, items, cells)
    rows.append(row | {"certified": f"{decoder.diagnostics['certified_rate']:.3f}"})
    tik = SolverMethod(Tikhonov, ccfg, spots, info.size, info.cells, cache, rel_lambda=1e-6)
    rows.append(method_row("Tikhonov", tik, items, cells)[0])
    # hand-made targets: each with its own noise draw, as bench_table1 renders them
    hm = [stream.item(f, seed=10_000 + k) for k, f in enumerate(hand_made().values())]
    shown = {"targets": [f.numpy()[0] for _, f in hm], "xs": [x.numpy() for x, _ in hm]}
    for counts in ("any", "prior"):
        dec = DecoderMethod(LatticeDecoder(likelihood, counts=counts), info.size, info.cells)
        r, preds = method_row(f"lattice decoder, hand-made, counts={counts}", dec, hm, cells)
        rows.append(r | {"certified": f"{dec.diagnostics['certified_rate']:.3f}"})
        shown[f"counts={counts}"] = [p.reshape(cells) for p in preds]
    return rows, shown


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--limit", type=int, default=0, help="first n test targets (0: all 400)")
    args = ap.parse_args()
    quiet()
    torch.set_num_threads(2)
    md = "# Decoders against the Bayes reference (paper protocol, 400 test targets)\n\n"
    out, figs = {}, {}
    for label, experiment in SCENES.items():
        rows, shown = scene_rows(experiment, args.limit)
        out[label] = rows
        figs[label] = shown
        md += f"## {label} (`experiment={experiment}` stream)\n\n" + table(rows, COLUMNS, FMT)
        md += "\n"
    paper = "; ".join(f"{k} {s} / {p} dB / {f} FPS" for k, (s, p, f) in PAPER.items())
    md += f"Paper (Table 1, simulated): {paper}\n"
    io.write_json(RESULTS / "decoders.json", {"scenes": out, "versions": io.versions()})
    with io.atomic_path(RESULTS / "decoders.md") as tmp:
        tmp.write_text(md)
    label = next(iter(SCENES))
    s = figs[label]
    fig = figure(
        s["xs"],
        s["targets"],
        {k: v for k, v in s.items() if k.startswith("counts=")},
        f"lattice decoder on hand-made targets, {label}",
    )
    io.write_png(RESULTS / "decoders_figure.png", fig)
    print(md)


if __name__ == "__main__":
    main()
