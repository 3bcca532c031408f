"""Does a relative model-error term in the likelihood rescue the lattice decoder under
calibration error? ``LikelihoodSearch(model_error=True)`` fits e^2 yhat^2 beside the noise's
s^2 p + t (nlos_learn/decoders/refine.py); against the decoder without it, as assumed (no
self-calibration), attainable scene, paper protocol at CPU size, one error a row.

    .venv/bin/python benchmarks/bench_model_error.py       # ~4 min on 2 cores

Writes benchmarks/results/model_error.{md,json}.
"""

from __future__ import annotations

import argparse

import numpy as np
from _common import quiet, table, write_results
from bench_mismatch import CACHE, PROTOCOL, values
from omegaconf import OmegaConf

from nlos_learn.bayes.bound import test_indices
from nlos_learn.decoders.refine import LatticeDecoder, LikelihoodSearch
from nlos_render.corpus.config import compose
from nlos_render.corpus.sampler import Sampler

ROWS = {
    "matched": [],
    "board +1 mm": ["scene.target.distance={d1}"],
    "board +2 mm": ["scene.target.distance={d2}"],
    "gain -1%": ["scene.laser.power={p99}"],
    "gain -2%": ["scene.laser.power={p98}"],
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--targets", type=int, default=20)
    args = ap.parse_args()
    quiet()
    preset = [*PROTOCOL, "scene=attainable", f"corpus.basis_cache={CACHE}"]
    assumed = compose(preset)
    config = OmegaConf.to_container(assumed, resolve=True)
    v = values(assumed) | {
        "d1": float(assumed.scene.target.distance) + 0.001,
        "p99": 0.99 * float(assumed.scene.laser.power),
    }
    likes = {m: LikelihoodSearch(config, "all", str(CACHE), model_error=m) for m in (False, True)}
    idx = test_indices(assumed, args.targets)
    rows = []
    for name, over in ROWS.items():
        truth = Sampler(compose([*preset, *(o.format(**v) for o in over)]))
        samples = [truth.sample(int(i)) for i in idx]
        for with_term, like in likes.items():
            dec = LatticeDecoder(like, max_nodes=2_000_000)
            hits, errors = 0, []
            for s in samples:
                f = dec(s.y.reshape(-1).astype(np.float64) / like.peak)
                hits += np.array_equal(f > 0.5, s.f.reshape(-1) > 0.5)
                errors.append(like.last_model_error)
            rows.append(
                {
                    "row": name,
                    "likelihood": "with the model-error term" if with_term else "noise only",
                    "exact": hits / len(samples),
                    "fitted e (median)": float(np.median(errors)),
                }
            )
            print(rows[-1], flush=True)
    md = (
        "# A relative model-error term in the likelihood\n\n"
        f"`benchmarks/bench_model_error.py`: {args.targets} targets a row, attainable scene, "
        "paper protocol at CPU size, the lattice decoder as assumed (no self-calibration).\n\n"
        + table(
            rows,
            ["row", "likelihood", "exact", "fitted e (median)"],
            {"exact": "{:.3f}", "fitted e (median)": "{:.4f}"},
        )
    )
    write_results("model_error", md, {"rows": rows, "args": vars(args)})


if __name__ == "__main__":
    main()
