"""Decoders against the Bayes reference in both scenes, at the paper's protocol (25 spots, 32 px
stacks binned from the 256 px sensor, SNR 15.76 dB, 5-20 of 8x8 units; 400 test targets of
the ``experiment=best_cpu`` / ``best_cpu_paper`` streams), scored at 256 px like nlos-eval.

    .venv/bin/python benchmarks/bench_decoders.py            # both scenes (~10 min, 2 cores)
    .venv/bin/python benchmarks/bench_decoders.py --limit 50  # smoke run
    .venv/bin/python benchmarks/bench_decoders.py --side-only # only the ablation / mismatch
    .venv/bin/python benchmarks/bench_decoders.py --main-only # only the two main tables

Rows per scene:
- the Bayes reference (nlos_learn/bayes/bound.py, lattice engine): the posterior mean over every
  state within 12 nats of the MAP, and the MAP itself, with the noise model's variance at the
  sample's recorded gain (what the simulator knows);
- the lattice decoder (``nlos-eval method=lattice``): each stack alone, its noise scale
  estimated from the stack, no truth, batch 1; ``fps`` is decodes per second over all 400
  stacks (the search's time varies per stack), 2 threads;
- the learned models: the run of ``nlos-train experiment=best_cpu`` / ``best_cpu_paper``
  (outputs/train/<experiment>/default) and bench_rivals.py's UNet with the lmmse front on the
  same stream, each labelled with its model and left out when its run is missing;
- Tikhonov on the same stacks (rel_lambda 1e-6, Table 1's tuned value).
Hand-made targets (the paper's F and T and four more, 16-32 lit cells: beyond the training
prior's 20 except the ring) with the decoder's prior over counts widened to 0..64
(``posterior.counts=any``) and kept at the training prior (``counts=prior``).

Also the lattice decoder's own posterior mean (``estimate=mean``: its states within 12 nats,
weighted), the MSE-optimal image beside its SSIM-sharp MAP, and for it and the Bayes
reference the sharp mean (``estimate=sharp``: the mean with the cells lit with posterior
probability below 0.5 dark). Under each table: which rows meet the default scene's goal
(dataset PSNR within 0.5 dB of the Bayes mean's, SSIM at least the Bayes MAP's - 0.05) and
the attainable scene's (SSIM > 0.9193, PSNR > 18.77 dB, >= 14 FPS).

Then, for the lattice decoder on the first ``--side-limit`` test targets of each scene: the
spot ablation (1, 3x3, 5x5 spots) and stacks unlike the decoder's model (SNR 10, 25 and
31.52 dB, the board 1 cm further than the decoder assumes); in the attainable scene also the
decoder choosing the board distance per stack (``geometry.candidates``) and stacks whose gain
is 2% and 5% off.

Writes benchmarks/results/decoders.{md,json}, decoders_side.md (ablation, mismatch) and
decoders_figure.png.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch
from _common import RESULTS, quiet, table
from _scoring import PAPER, bayes_rows, hand_made, method_row
from bench_rivals import SCENES as RIVAL_SCENES
from omegaconf import OmegaConf

from nlos_learn.bayes.bound import score
from nlos_learn.bayes.posterior import sharp_mean
from nlos_learn.config import compose
from nlos_learn.datasets import split_datasets
from nlos_learn.decoders.refine import GeometrySearch, LatticeDecoder, LikelihoodSearch
from nlos_learn.decoders.solvers import Tikhonov
from nlos_learn.evaluate import figure, prepare
from nlos_learn.methods import DecoderMethod, SolverMethod
from nlos_render import io
from nlos_render.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]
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


def learned_runs(experiment: str) -> list[tuple[Path, str]]:
    """The learned rows' runs: the experiment's own (``nlos-train experiment=...``) and the
    lmmse-front UNet of benchmarks/bench_rivals.py on the same stream."""
    scene = {v: k for k, v in RIVAL_SCENES.items()}[experiment]
    out = ROOT / "outputs"
    return [
        (out / "train" / experiment / "default", f"nlos-train experiment={experiment}"),
        (out / "bench" / "rivals" / scene / "paper_unet___lmmse_front", "bench_rivals"),
    ]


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
    mean = DecoderMethod(LatticeDecoder(likelihood, estimate="mean"), info.size, info.cells)
    row, P = method_row("lattice decoder, its posterior mean (estimate=mean)", mean, items, cells)
    rows.append(row | {"certified": f"{mean.diagnostics['certified_rate']:.3f}"})
    # estimate=sharp thresholds that very mean (the same search; its time is the mean's)
    T = np.stack([f.numpy().reshape(-1) for _, f in items])
    S = sharp_mean(np.stack(P), likelihood.prior.value)
    sc = score(S, T, cells, (256, 256))
    rows.append(
        row
        | {
            "method": "lattice decoder, sharp mean (estimate=sharp)",
            "ssim": sc["ssim"],
            "psnr": sc["psnr"],
            "dataset_psnr": sc["dataset_psnr"],
            "exact": float(np.mean(np.all((S > 0.5) == (T > 0.5), axis=1))),
            "certified": f"{mean.diagnostics['certified_rate']:.3f}",
        }
    )
    for run, where in learned_runs(experiment):
        if not (run / "checkpoints" / "best.pt").is_file():
            print(f"bench_decoders: no trained run at {run}: its learned row is left out")
            continue
        model = prepare(compose([f"run_dir={run}"], config_name="eval"))[2]
        name = json.loads((run / "provenance.json").read_text())["config"]["model"]
        label = name["name"] + (
            f" + {name['front']} front" if name.get("front", "none") != "none" else ""
        )
        rows.append(method_row(f"{label} ({where})", model, items, cells)[0])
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


# stacks of another config than the decoder's (what a deployed decoder meets): label ->
# overrides of the stacks' corpus config; the decoder keeps the scene's own
MISMATCH = {
    "matched (reference)": [],
    "SNR 10 dB": ["noise.snr_db=10"],
    "SNR 25 dB": ["noise.snr_db=25"],
    "SNR 31.52 dB (15.76 dB read as an amplitude ratio)": ["noise.snr_db=31.52"],
    "board 1 cm further (decoder not told)": ["scene.target.distance={d}"],
}


def stream_of(experiment: str, spots="all", extra=()):
    """(test items' stream, test indices, info) of an experiment's stream, its corpus config
    changed by ``extra`` (formatted with the scene's board distance + 0.01 m)."""
    from nlos_learn.data import BasisStream
    from nlos_learn.datasets import generate_config, split_indices

    cfg = compose([f"experiment={experiment}"])
    parts, info = split_datasets(cfg.data)
    gcfg = generate_config(cfg.data)
    fmt = {"d": float(gcfg.scene.target.distance) + 0.01}
    if extra:
        over = OmegaConf.from_dotlist([e.format(**fmt) for e in extra])
        gcfg = OmegaConf.merge(gcfg, over)
    stream = BasisStream(gcfg, spots=spots, basis_cache=cfg.data.basis_cache)
    return stream, split_indices(gcfg, "test"), info, cfg


# the attainable scene only: the board 1 cm further again, the decoder choosing the distance
# per stack among candidates (GeometrySearch, told the gain: the stack in its own scene's
# units), and stacks whose gain is off by a few percent (the decoder not told)
ROBUSTNESS = {
    "board 1 cm further, decoder picks among 0.08-0.12 m": (
        ["scene.target.distance={d}"],
        {"candidates": [0.08, 0.085, 0.09, 0.095, 0.1, 0.105, 0.11, 0.115, 0.12]},
    ),
    "stack gain 2% low (decoder not told)": ([], {"gain": 0.98}),
    "stack gain 5% low (decoder not told)": ([], {"gain": 0.95}),
}


def decoder_row(name, experiment, spots, limit, extra=(), gain=1.0, candidates=None) -> dict:
    """The lattice decoder built for ``experiment`` (spots subset) on stacks of its stream
    (changed by ``extra``; images times ``gain``); with ``candidates`` a GeometrySearch over
    the board distance instead."""
    try:
        stream, idx, info, cfg = stream_of(experiment, spots, extra)
        items = [stream[int(i)] for i in idx[:limit]]
    except ConfigError as err:  # a protocol the physics refuses (e.g. an SNR beyond saturation)
        return {"method": name} | {c: "-" for c in COLUMNS[1:]} | {"ssim": err.reason}
    if gain != 1.0:
        for x, _ in items:
            x[0::3] *= gain
    if candidates:
        nominal = compose([f"experiment={experiment}"])
        ccfg = split_datasets(nominal.data)[1].corpus_config
        search = GeometrySearch(
            ccfg, "scene.target.distance", candidates, spots, cfg.data.basis_cache
        )
        dec = DecoderMethod(search, info.size, info.cells)
        row, _ = method_row(name, dec, items, tuple(info.cells))
        chosen = dec.diagnostics["geometry_chosen"]
        print(f"{name}: chosen {chosen}", flush=True)
        return row | {"certified": f"{dec.diagnostics['certified_rate']:.3f}"}
    likelihood = LikelihoodSearch(info.corpus_config, spots, cfg.data.basis_cache)
    dec = DecoderMethod(LatticeDecoder(likelihood), info.size, info.cells)
    row, _ = method_row(name, dec, items, tuple(info.cells))
    return row | {"certified": f"{dec.diagnostics['certified_rate']:.3f}"}


def goals(rows: list[dict], experiment: str) -> str:
    """A line naming the test-target rows (not hand-made) that meet the scene's goal."""
    rows = [r for r in rows if "hand-made" not in r["method"]]
    if experiment == "best_cpu":
        want = "SSIM > 0.9193, PSNR > 18.77 dB, >= 14 FPS"

        def fps(r):  # the Bayes rows' rate is a batch's, not batch 1: they do not count
            return float(r["fps"]) if r["fps"].replace(".", "", 1).isdigit() else 0.0

        met = [r for r in rows if r["ssim"] > 0.9193 and r["psnr"] > 18.77 and fps(r) >= 14]
    else:
        ref = {r["method"]: r for r in rows}
        floor_psnr = ref["Bayes posterior mean"]["dataset_psnr"] - 0.5
        floor_ssim = ref["Bayes MAP"]["ssim"] - 0.05
        want = f"dataset PSNR >= {floor_psnr:.2f} dB and SSIM >= {floor_ssim:.4f}"
        met = [r for r in rows if r["dataset_psnr"] >= floor_psnr and r["ssim"] >= floor_ssim]
        met = [r for r in met if not r["method"].startswith("Bayes")]
    names = "; ".join(r["method"] for r in met) or "none"
    return f"Goal ({want}) met by: {names}\n"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--limit", type=int, default=0, help="first n test targets (0: all 400)")
    ap.add_argument("--side-limit", type=int, default=100, help="targets per ablation row")
    ap.add_argument("--side-only", action="store_true", help="only decoders_side.md")
    ap.add_argument("--main-only", action="store_true", help="only decoders.md")
    args = ap.parse_args()
    quiet()
    torch.set_num_threads(2)
    md = "# Decoders against the Bayes reference (paper protocol, 400 test targets)\n\n"
    out, figs = {}, {}
    for label, experiment in {} if args.side_only else SCENES.items():
        rows, shown = scene_rows(experiment, args.limit)
        out[label] = rows
        figs[label] = shown
        md += f"## {label} (`experiment={experiment}` stream)\n\n" + table(rows, COLUMNS, FMT)
        md += "\n" + goals(rows, experiment) + "\n"
    paper = "; ".join(f"{k} {s} / {p} dB / {f} FPS" for k, (s, p, f) in PAPER.items())
    md += f"Paper (Table 1, simulated): {paper}\n"
    n = args.side_limit
    side = f"# The lattice decoder: spot ablation and mismatched stacks ({n} test targets)\n\n"
    for label, experiment in {} if args.main_only else SCENES.items():
        rows = [decoder_row(f"spots {s}", experiment, s, n) for s in ("1", "3x3", "all")]
        out[f"ablation, {label}"] = rows
        side += f"## Spot ablation, {label}\n\n" + table(rows, COLUMNS, FMT) + "\n"
        rows = [decoder_row(k, experiment, "all", n, v) for k, v in MISMATCH.items()]
        if experiment == "best_cpu":
            rows += [
                decoder_row(k, experiment, "all", n, v, **kw) for k, (v, kw) in ROBUSTNESS.items()
            ]
        out[f"mismatch, {label}"] = rows
        side += f"## Stacks unlike the decoder's model, {label}\n\n"
        side += table(rows, COLUMNS, FMT) + "\n"
    if args.side_only or args.main_only:  # keep the other part's tables
        old = json.loads((RESULTS / "decoders.json").read_text())["scenes"]
        kept = [k for k in old if k.startswith(("ablation", "mismatch")) == args.main_only]
        out = {k: old[k] for k in kept} | out
    io.write_json(RESULTS / "decoders.json", {"scenes": out, "versions": io.versions()})
    texts = ([] if args.main_only else [("decoders_side.md", side)]) + (
        [] if args.side_only else [("decoders.md", md)]
    )
    for name, text in texts:
        with io.atomic_path(RESULTS / name) as tmp:
            tmp.write_text(text)
    if args.side_only:
        print(side)
        return
    label = next(iter(SCENES))
    s = figs[label]
    fig = figure(
        s["xs"],
        s["targets"],
        {k: v for k, v in s.items() if k.startswith("counts=")},
        f"lattice decoder on hand-made targets, {label}",
    )
    io.write_png(RESULTS / "decoders_figure.png", fig)
    print(md + "\n" + side)


if __name__ == "__main__":
    main()
