"""Self-calibration on the path-traced test sets: does fitting the scene to the stacks absorb
what separates Mitsuba's light from the radiosity model's?

On the path-traced sets (``bench_path_traced.py``'s stored stacks) the pair-term decoder
recovers fewer targets than on the model's stacks of the same targets, and
``bench_path_traced_posterior.py`` finds why: states more probable than the truth under the
model's likelihood. If that light differs from the model by what a small change of the scene
would do, the self-calibrating pair-term decoder (``nlos-eval method=lattice`` under every
order: decoders/calibrate_pairs.py, nlos-eval's calibrate defaults, the board's distance,
yaw and pitch fitted jointly to the set's stacks, each stack's gain) recovers them. Per light
(path traced, the radiosity model's stacks of the same targets and camera noise): the
decoder as assumed and self-calibrated, its fitted offsets, and, target by target, the
calibrated decoder against the assumed one (McNemar).

    .venv/bin/python benchmarks/bench_path_traced_calibrated.py --scene "0.3 m"
    .venv/bin/python benchmarks/bench_path_traced_calibrated.py --targets 24 --set-depth 5

``--set-depth``, ``--shared``, ``--tail`` and ``--quadrature`` choose the stored set and the
models' quadrature as in ``bench_path_traced_posterior.py``.

Writes benchmarks/results/path_traced_calibrated_<scene>.{md,json} (or ``--stem``).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _common import quiet, table, write_results
from _scoring import cell_scores, paired_exact
from _stored_sets import add_set_arguments, set_of
from bench_light import CACHE, model
from bench_path_traced import SCENES, noisy_lights, preset_of
from omegaconf import OmegaConf

from nlos_learn.config import CalibrateConfig, SamplerConfig
from nlos_learn.decoders.calibrate import value_of
from nlos_learn.decoders.interreflection import PairTermDecoder
from nlos_learn.evaluate import calibrating_decoder
from nlos_render.corpus.sampler import Sampler
from nlos_render.progress import Progress

COLUMNS = ["light", "decoder", "exact", "ssim", "psnr", "gained", "lost", "p", "fitted"]
FMT = {"exact": "{:.3f}", "ssim": "{:.4f}", "psnr": "{:.2f}", "p": "{:.3f}"}


def decode(decoder, stacks, label) -> tuple[np.ndarray, float]:
    """(T, J) decodes of peak-normalised stacks (T, M), seconds per stack."""
    t0 = time.perf_counter()
    out = []
    with Progress(len(stacks), label) as bar:
        for y in stacks:
            out.append(decoder(y))
            bar.update(1)
    return np.stack(out), (time.perf_counter() - t0) / len(stacks)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scene", default="0.3 m", choices=list(SCENES))
    ap.add_argument("--targets", type=int, default=200)
    add_set_arguments(ap)
    ap.add_argument("--stem", default="", help="results/<stem>.{md,json}")
    args = ap.parse_args()
    quiet()
    t0 = time.perf_counter()
    cfg, idx, Y, key, _ = set_of(args.scene, args.targets, args)
    truth = Sampler(cfg)
    preset = preset_of(args.scene, args.quadrature)
    config, like, sampler = model(preset, -1)
    s = SamplerConfig()  # nlos-eval's search defaults
    lattice = {"lam": s.lam, "max_nodes": s.max_nodes, "counts": s.counts}
    T = np.stack([(truth.target_of(int(i))[1].reshape(-1) > 0.5) for i in idx]).astype(float)
    cells = tuple(cfg.scene.target.cells)
    lights = noisy_lights(preset, truth, idx, Y)
    del lights["three-bounce model"]
    rows = []
    for light, noisy in lights.items():
        stacks = np.stack([np.asarray(y, np.float64).reshape(-1) / like.peak for y in noisy])
        assumed = PairTermDecoder(like, sampler.factors, lam=s.lam, max_nodes=s.max_nodes)
        F0, sec0 = decode(assumed, stacks, f"{light}, as assumed")
        cal = OmegaConf.structured(CalibrateConfig())  # nlos-eval's calibrate defaults
        dec = calibrating_decoder(cal, config, "all", str(CACHE), lattice, lateral=False)
        t1 = time.perf_counter()
        fit = dec.calibrate(stacks.T)
        fit_seconds = time.perf_counter() - t1
        F1, sec1 = decode(dec, stacks, f"{light}, self-calibrated")
        offsets = {k: v - value_of(config, k) for k, v in fit.items()}
        shown = ", ".join(f"{k.split('.')[-1]} {v:+.3g}" for k, v in offsets.items())
        for name, F, sec, extra in (
            ("pair-term decoder, as assumed", F0, sec0, "-"),
            ("pair-term decoder, self-calibrated (stacks alone)", F1, sec1, shown),
        ):
            row = {"light": light, "decoder": name} | cell_scores(F, T, cells)
            row |= paired_exact(F0, F, T) | {"fitted": extra, "seconds_per_stack": sec}
            rows.append(row)
            print(row, flush=True)
        rows[-1]["calibration_seconds"] = fit_seconds
        rows[-1]["offsets"] = offsets
    md = (
        f"# Self-calibration on the path-traced set: {args.scene}\n\n"
        f"The first {len(idx)} targets of the {args.scene} path-traced set "
        f"(bench_path_traced.py: {int(key[1])} spp, depth {int(key[2])}) and the radiosity "
        "model's stacks of the same targets and camera-noise draws, the models at the "
        f"{args.quadrature} quadrature (`--quadrature`). The pair-term decoder "
        "(nlos-eval's search defaults) with the scene as assumed, and self-calibrated from "
        "the stacks alone (decoders/calibrate_pairs.py, nlos-eval's calibrate defaults: the "
        "board's distance, yaw and pitch fitted jointly, each stack's gain); `fitted`: the "
        "offsets it fitted (m, deg); `gained` / `lost` / `p`: against the same light as "
        "assumed, target by target (McNemar); "
        "`benchmarks/bench_path_traced_calibrated.py`.\n\n"
        + table(rows, COLUMNS, FMT)
        + f"\nBenchmark wall time {time.perf_counter() - t0:.0f} s (2 cores).\n"
    )
    stem = args.stem or "path_traced_calibrated_" + args.scene.replace(" ", "").replace(".", "")
    write_results(stem, md, {"rows": rows, "indices": idx.tolist(), "args": vars(args)})


if __name__ == "__main__":
    main()
