"""The lattice basis reduction, side by side: the hand-written LLL of the lattice decoder
(nlos_learn/decoders/lattice.py) against fplll's LLL and BKZ 2.0 (fpylll;
nlos_learn/decoders/reduction.py), on the same posteriors, where the search does not always
finish: the default scene (board 0.5 m) and 0.3 m, paper protocol at CPU size, three-bounce
stacks, one node budget.

    .venv/bin/pip install fpylll cysignals    # optional dependency
    .venv/bin/python benchmarks/bench_reduction.py      # ~10 min on 2 cores

Per reduction: the share of searches that finish within the budget (a certified MAP), the
exact rate, the median nodes, the reduction's own time and the seconds a stack. Writes
benchmarks/results/reduction.{md,json}.
"""

from __future__ import annotations

import argparse
import functools
import statistics
import time
from pathlib import Path

import numpy as np
from _common import PROTOCOL, quiet, table, write_results
from omegaconf import OmegaConf

from nlos_learn.bayes.bound import test_indices
from nlos_learn.decoders.lattice import lll_reduce
from nlos_learn.decoders.reduction import fplll_reduce
from nlos_learn.decoders.refine import LatticeDecoder, LikelihoodSearch
from nlos_render.corpus.config import compose
from nlos_render.corpus.sampler import Sampler

ROOT = Path(__file__).resolve().parents[1]
CACHE = ROOT / "outputs" / "bench" / "reduction" / "basis"
SCENES = {"default (board 0.5 m)": [], "board 0.3 m": ["scene.target.distance=0.3"]}
REDUCTIONS = {
    "hand-written LLL (delta 0.99)": lll_reduce,
    "fplll LLL (delta 0.99)": fplll_reduce,
    "fplll BKZ 2.0, block 10": functools.partial(fplll_reduce, block_size=10),
    "fplll BKZ 2.0, block 20": functools.partial(fplll_reduce, block_size=20),
    "fplll BKZ 2.0, block 30": functools.partial(fplll_reduce, block_size=30),
}
COLUMNS = ["scene", "reduction", "complete", "exact", "median_nodes", "reduce_ms", "s_per_stack"]
FMT = {"complete": "{:.3f}", "exact": "{:.3f}", "reduce_ms": "{:.1f}", "s_per_stack": "{:.2f}"}


class Timed:
    """A reduction that adds up its own time."""

    def __init__(self, fn):
        self.fn, self.seconds, self.calls = fn, 0.0, 0

    def __call__(self, B):
        t0 = time.perf_counter()
        out = self.fn(B)
        self.seconds += time.perf_counter() - t0
        self.calls += 1
        return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--targets", type=int, default=40)
    ap.add_argument("--max-nodes", type=int, default=2_000_000)
    args = ap.parse_args()
    quiet()
    lll_reduce(np.eye(2))  # compiled before any timing
    rows = []
    for label, preset in SCENES.items():
        cfg = compose([*PROTOCOL, *preset, f"corpus.basis_cache={CACHE}"])
        like = LikelihoodSearch(OmegaConf.to_container(cfg, resolve=True), "all", str(CACHE))
        sampler = Sampler(cfg)
        samples = [sampler.sample(int(i)) for i in test_indices(cfg, args.targets)]
        for name, fn in REDUCTIONS.items():
            timed = Timed(fn)
            dec = LatticeDecoder(like, max_nodes=args.max_nodes, reduction=timed)
            done, hits, nodes = [], [], []
            t0 = time.perf_counter()
            for s in samples:
                f = dec(s.y.reshape(-1).astype(np.float64) / like.peak)
                done.append(dec.last.complete)
                hits.append(np.array_equal(f > 0.5, s.f.reshape(-1) > 0.5))
                nodes.append(dec.last.nodes)
            row = {
                "scene": label,
                "reduction": name,
                "complete": float(np.mean(done)),
                "exact": float(np.mean(hits)),
                "median_nodes": int(statistics.median(nodes)),
                "reduce_ms": 1e3 * timed.seconds / max(timed.calls, 1),
                "s_per_stack": (time.perf_counter() - t0) / len(samples),
            }
            rows.append(row)
            print(row, flush=True)
    md = (
        "# Lattice basis reduction: the hand-written LLL against fplll\n\n"
        f"`benchmarks/bench_reduction.py`: {args.targets} test targets a scene, paper protocol "
        f"at CPU size, three-bounce stacks, node budget {args.max_nodes:g}; the same posteriors "
        "for every reduction. `complete`: the search finished (the MAP certified).\n\n"
        + table(rows, COLUMNS, FMT)
    )
    write_results("reduction", md, {"rows": rows, "args": vars(args)})


if __name__ == "__main__":
    main()
