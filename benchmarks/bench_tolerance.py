"""What omitted light the decoders tolerate, in chi2 against the camera noise: the measurement
behind ``transport=auto``'s ``transport.noise_tolerance``.

Per scene, the radiosity model's stacks of the first ``--targets`` test targets (every order)
lose a dose of the orders a depth-5 render leaves out: y = y_all - s (y_all - y_5), s per
target such that sum((s (y_all - y_5))^2 / var) = chi2 exactly (var the noise model's at
y_all and the target's gain), for each chi2 of ``--levels``; then the camera noise, the same
draw at every level (the sample's own seed, as the corpus draws it). The pair-term decoder
(every order, the scene known) decodes each, and
each level is compared with the undosed stacks target by target (McNemar). The row ``depth 5
as rendered`` is s = 1 (the chi2 a depth-5 set carries: ~100-200 at 0.3 m, ~3-6 at 0.5 m).

    .venv/bin/python benchmarks/bench_tolerance.py                 # ~25 min
    .venv/bin/python benchmarks/bench_tolerance.py --scenes "0.3 m"   # one scene, ~12 min

Writes benchmarks/results/tolerance.{md,json}; a run of some scenes keeps the stored rows of the
others (made with the same targets, levels and budget).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from _common import RESULTS, quiet, table, write_results
from _scoring import cell_scores, paired_exact
from bench_light import model
from bench_path_traced import camera

from nlos_learn.bayes.bound import test_indices
from nlos_learn.decoders.interreflection import PairTermDecoder
from nlos_render.camera.noise import NoiseModel, model_kwargs

SCENES = {"0.3 m": ["scene.target.distance=0.3"], "default (0.5 m)": []}
COLUMNS = ["scene", "chi2", "median_relative", "exact", "ssim", "gained", "lost", "p"]
FMT = {
    "median_relative": "{:.2g}",
    "exact": "{:.3f}",
    "ssim": "{:.4f}",
    "p": "{:.3f}",
}


def doses(sampler, idx):
    """Per target (index, f, y_all, d = y_all - y_5, chi2 of d): the clean stacks and the
    omission of a depth-5 render, chi2 at the camera noise of the target's own draw."""
    full = sampler.factors.transport
    short = full.with_orders(1)
    kw = model_kwargs(sampler.cfg)
    out = []
    for i in idx:
        f = sampler.target_of(int(i))[1]
        y = full.render(f).numpy()
        d = y - short.render(f).numpy()
        k = camera(sampler, y, i)[1]
        var = NoiseModel(k=k, **kw).variance(y, sampler.background)
        out.append((int(i), f, y, d, float(np.sum(d * d / var))))
    return out


def decode(dec, peak, sampler, stacks, scale):
    """(S, J) decodes by ``dec`` of the :func:`doses` stacks y_all - scale_t d_t (scale (S,)),
    with each target's camera draw (``sampler``), normalised by the likelihood's ``peak``."""
    F = []
    for (i, _, y, d, _), s in zip(stacks, scale, strict=True):
        noisy = camera(sampler, y - s * d, i)[0]
        F.append(dec(np.asarray(noisy, np.float64).reshape(-1) / peak))
    return np.stack(F)


def kept_rows(args, scenes) -> tuple[list[dict], dict[str, float]]:
    """The stored results' rows and seconds of the scenes not in ``scenes``, where they were
    made with this run's targets, levels and search budget (else none)."""
    path = RESULTS / "tolerance.json"
    if not path.exists():
        return [], {}
    stored = json.loads(path.read_text())
    same = ("targets", "levels", "max_nodes")
    if any(stored["args"].get(k) != getattr(args, k) for k in same):
        return [], {}
    rows = [r for r in stored["rows"] if r["scene"] not in scenes]
    seconds = {k: v for k, v in stored.get("seconds", {}).items() if k not in scenes}
    return rows, seconds


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenes", nargs="+", default=list(SCENES), choices=list(SCENES))
    ap.add_argument("--targets", type=int, default=60)
    ap.add_argument("--levels", type=float, nargs="+", default=[1e-3, 1e-2, 0.1, 1.0, 10.0, 100.0])
    ap.add_argument("--max-nodes", type=int, default=2_000_000, help="lattice search budget")
    args = ap.parse_args()
    quiet()
    rows, seconds = kept_rows(args, args.scenes)
    for label in args.scenes:
        t0 = time.perf_counter()
        _, like, sampler = model(SCENES[label], -1)
        dec = PairTermDecoder(like, sampler.factors, max_nodes=args.max_nodes)
        idx = test_indices(sampler.cfg, args.targets)
        stacks = doses(sampler, idx)
        T = np.stack([(f.reshape(-1) > 0.5) for _, f, *_ in stacks]).astype(float)
        cells = tuple(sampler.cfg.scene.target.cells)
        chi2 = np.array([c for *_, c in stacks])

        base = decode(dec, like.peak, sampler, stacks, np.zeros(len(stacks)))
        levels = [("0 (every order)", np.zeros(len(stacks)))]
        levels += [(f"{c:g}", np.sqrt(c / chi2)) for c in args.levels]
        levels.append((f"depth 5 as rendered (median {np.median(chi2):.3g})", np.ones(len(stacks))))
        for name, scale in levels:
            F = base if not scale.any() else decode(dec, like.peak, sampler, stacks, scale)
            rel = [s * d.sum() / y.sum() for (_, _, y, d, _), s in zip(stacks, scale, strict=True)]
            row = {"scene": label, "chi2": name, "median_relative": float(np.median(rel))}
            row |= cell_scores(F, T, cells) | paired_exact(base, F, T)
            rows.append(row)
            print(row, flush=True)
        seconds[label] = time.perf_counter() - t0
    order = list(SCENES)
    rows.sort(key=lambda r: order.index(r["scene"]))  # stable: each scene's levels in order
    scenes = [k for k in order if any(r["scene"] == k for r in rows)]
    md = (
        "# The omitted light the decoders tolerate\n\n"
        f"The first {args.targets} test targets per scene at the paper's protocol, the radiosity "
        "model's stacks (every order) with a dose of the orders a depth-5 render leaves out, "
        "scaled per target to the `chi2` against the camera noise (`median_relative`: that "
        "dose over the light), the same camera draw at every level; the pair-term decoder "
        f"(every order, the scene known, {args.max_nodes:g} nodes). `gained` / `lost` / `p`: "
        "against the undosed stacks, target by target (McNemar); "
        "`benchmarks/bench_tolerance.py`.\n\n"
        + table(rows, COLUMNS, FMT)
        + "\nBenchmark wall time per scene (2 cores): "
        + ", ".join(
            f"{k} {seconds[k]:.0f} s" if k in seconds else f"{k} not recorded" for k in scenes
        )
        + ".\n"
    )
    data = {"rows": rows, "seconds": seconds, "args": vars(args) | {"scenes": scenes}}
    write_results("tolerance", md, data)


if __name__ == "__main__":
    main()
