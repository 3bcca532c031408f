"""Decoders on the light the scene sends: test stacks made with the three-bounce closed form
(``transport.orders=0``, what the decoders were built for) and with every wall <-> board order
(``orders=-1``, the radiosity model, which agrees with Mitsuba's stock path tracer within its
Monte Carlo noise: bench_interreflection.py), decoded by

- the lattice decoder of the three-bounce model, as assumed and self-calibrated (geometry and
  gain fitted: nlos_learn/decoders/calibrate.py);
- the lattice decoder of the radiosity model's basis (each cell alone: every order of a cell
  with itself, no pairs);
- the pair-term decoder (nlos_learn/decoders/interreflection.py): that decode, then the stack
  re-linearised about the estimate and decoded again until the estimate repeats.

    .venv/bin/python benchmarks/bench_light.py                 # both scenes, ~15 min
    .venv/bin/python benchmarks/bench_light.py --targets 20 --scenes attainable

Paper protocol at CPU size (as bench_mismatch.py). Every decoder is built from its model's
config and sees the stacks as radiance over its own model's reference peak. Writes
benchmarks/results/light.{md,json}.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from _common import PROTOCOL, quiet, table, write_results
from _scoring import cell_scores
from omegaconf import OmegaConf

from nlos_learn.bayes.bound import test_indices
from nlos_learn.decoders.calibrate import SelfCalibratingDecoder
from nlos_learn.decoders.interreflection import PairTermDecoder
from nlos_learn.decoders.refine import LatticeDecoder, LikelihoodSearch
from nlos_render.corpus.config import compose
from nlos_render.corpus.sampler import Sampler

ROOT = Path(__file__).resolve().parents[1]
CACHE = ROOT / "outputs" / "bench" / "light" / "basis"
SCENES = {"attainable": ["scene=attainable"], "default": []}
LIGHTS = {"three-bounce model (orders 0)": 0, "radiosity, every order (orders -1)": -1}
SPREAD = {"scene.target.distance": 0.01, "scene.target.yaw": 1.0, "scene.target.pitch": 1.0}
COLUMNS = ["light", "decoder", "exact", "ssim", "psnr", "seconds_per_stack", "note"]
FMT = {"exact": "{:.3f}", "ssim": "{:.4f}", "psnr": "{:.2f}", "seconds_per_stack": "{:.2f}"}


def corpus_config(preset: list[str], orders: int):
    over = [f"transport.orders={orders}", f"corpus.basis_cache={CACHE}"]
    return compose([*PROTOCOL, *preset, *over])


def model(preset: list[str], orders: int):
    """(config dict, its LikelihoodSearch, its Sampler)."""
    cfg = corpus_config(preset, orders)
    config = OmegaConf.to_container(cfg, resolve=True)
    sampler = Sampler(cfg)
    return config, LikelihoodSearch(config, "all", str(CACHE), sampler=sampler), sampler


def decoders(preset: list[str], max_nodes: int) -> dict:
    """name -> (decoder factory (Y) -> callable, the likelihood whose peak normalises y)."""
    c3, like3, _ = model(preset, 0)
    cir, like_ir, s_ir = model(preset, -1)

    def calibrated(Y):
        dec = SelfCalibratingDecoder(like3, c3, SPREAD, 0.05, basis_cache=str(CACHE))
        dec.calibrate(Y)
        return dec

    return {
        "three-bounce lattice, as assumed": (
            lambda Y: LatticeDecoder(like3, max_nodes=max_nodes),
            like3,
        ),
        "three-bounce lattice, self-calibrated": (calibrated, like3),
        "radiosity basis (cells alone) lattice": (
            lambda Y: LatticeDecoder(like_ir, max_nodes=max_nodes),
            like_ir,
        ),
        "pair-term decoder (re-linearised)": (
            lambda Y: PairTermDecoder(like_ir, s_ir.factors, max_nodes=max_nodes),
            like_ir,
        ),
    }


def scene_rows(label: str, preset: list[str], n: int, max_nodes: int) -> list[dict]:
    decs = decoders(preset, max_nodes)
    rows = []
    for light, orders in LIGHTS.items():
        truth = Sampler(corpus_config(preset, orders))
        idx = test_indices(truth.cfg, n)
        samples = [truth.sample(int(i)) for i in idx]
        T = np.stack([(s.f.reshape(-1) > 0.5).astype(np.float64) for s in samples])
        cells = tuple(truth.cfg.scene.target.cells)
        for name, (make, like) in decs.items():
            Y = np.stack([s.y.reshape(-1).astype(np.float64) / like.peak for s in samples], 1)
            t0 = time.perf_counter()
            dec = make(Y)
            F = np.stack([dec(y) for y in Y.T])
            sec = (time.perf_counter() - t0) / len(samples)
            scores = cell_scores(F, T, cells)
            note = "-"
            if isinstance(dec, SelfCalibratingDecoder):
                gains = [h["gain"] for h in dec.history]
                note = f"gain {np.mean(gains):.3f} +- {np.std(gains):.3f}"
            row = {
                "scene": label,
                "light": light,
                "decoder": name,
                **scores,
                "seconds_per_stack": sec,
                "note": note,
            }
            rows.append(row)
            print(row, flush=True)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--targets", type=int, default=60, help="test targets (attainable scene)")
    ap.add_argument("--default-targets", type=int, default=20, help="in the default scene")
    ap.add_argument("--scenes", nargs="+", default=list(SCENES), choices=list(SCENES))
    ap.add_argument("--max-nodes", type=int, default=2_000_000, help="lattice search budget")
    args = ap.parse_args()
    quiet()
    t0 = time.perf_counter()
    rows = []
    for label in args.scenes:
        n = args.default_targets if label == "default" else args.targets
        rows += scene_rows(label, SCENES[label], n, args.max_nodes)
    md = (
        "# Decoders on the light the scene sends\n\n"
        f"{args.targets} test targets ({args.default_targets} in the default scene), paper "
        "protocol at CPU size, noisy stacks; `benchmarks/bench_light.py`. The radiosity light "
        "agrees with Mitsuba's stock path tracer (results/interreflection.md); each decoder "
        "is built from its own model and knows the scene otherwise exactly. Lattice search "
        f"budget {args.max_nodes:g} nodes.\n"
    )
    for label in args.scenes:
        md += f"\n## {label}\n\n" + table([r for r in rows if r["scene"] == label], COLUMNS, FMT)
    md += f"\nBenchmark wall time {time.perf_counter() - t0:.0f} s (2 cores).\n"
    write_results("light", md, {"rows": rows, "args": vars(args)})


if __name__ == "__main__":
    main()
