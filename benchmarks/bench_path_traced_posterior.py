"""The Bayes reference on the path-traced test sets: is what a decoder loses there the search's
or the light's?

``nlos-bound transport.orders=-1``'s estimator (``method=posterior`` under every order,
:class:`nlos_learn.bayes.pair_bound.PairTermBound`: the pair-term decoder, then descents on the
exact energy U of the radiosity model, the posterior mean over the states met) on the stacks
``bench_path_traced.py`` made (outputs/bench/path_traced/<scene>_depth<N>.npz) and on the radiosity
model's stacks of the same targets with the same camera-noise draws. Both lights get the
likelihood of the model at each stack's own gain. Per light, three estimates:

- the pair-term decoder's answer alone (as in path_traced_*.md);
- the MAP found (its descents on U), with ``better_than_truth``: a state below the truth's U found,
  so that light's MAP is not the truth (not a search failure: the likelihood prefers it);
- the posterior mean over the states met (SSIM and PSNR; it is no binary state).

Then, of the targets the path-traced light loses against the model's (the MAP rows, McNemar),
how many it loses because a state more probable than the truth exists (``light``) and how many
because the search ended above the truth's energy (``search``).

And, target by target against the model's stacks, each estimate's PSNR difference with a
95% paired-bootstrap interval, per sample (the mean of per-target PSNRs, an exact one floored
at 60 dB, so a few exact targets move it by dB) and of the mean square error (which the
posterior mean minimises). ``--residual`` adds the light "radiosity model + its own Monte Carlo
residual" (R = (Y - Y2) / sqrt 2 from a second render, ``bench_path_traced_gap.py``'s): the
set's Monte Carlo noise, its structure kept, without the set's light.

    .venv/bin/python benchmarks/bench_path_traced_posterior.py --scene "0.3 m"   # ~1 h

The set is the one at the depth ``transport=auto`` picks; ``--set-depth`` another stored one
(the recorded path_traced_posterior_{03m,default}: ``--set-depth 5``), ``--shared`` the one
from a shared render (``bench_path_traced.py --shared B``: every stored batch; ``--residual``
then takes the batches' contrast, ``--tail model`` adds the model's orders past its depth).
``--quadrature`` builds the models as ``bench_path_traced.py``'s does (``default``: a binned
pixel's mean on 2 x 2 nodes; ``closed``'s pair terms make the descents ~3x slower).

Writes benchmarks/results/path_traced_posterior_<scene>.{md,json}.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _common import quiet, table, write_results
from _scoring import cell_scores, paired_exact, paired_psnr
from _stored_sets import add_set_arguments, set_options, stored_set
from bench_path_traced import SCENES, camera

from nlos_learn.bayes.pair_bound import PairTermBound
from nlos_learn.config import SamplerConfig
from nlos_render.progress import Progress
from nlos_render.transport.analytic import AnalyticTransport

COLUMNS = [
    "light",
    "estimate",
    "exact",
    "ssim",
    "psnr",
    "dataset_psnr",
    "better_than_truth",
    "seconds_per_stack",
]
PAIRED = [
    "light",
    "estimate",
    "gained",
    "lost",
    "p",
    "lost_to_light",
    "lost_to_search",
    "psnr_diff",
    "psnr_ci",
    "dataset_psnr_diff",
    "dataset_psnr_ci",
]
ESTIMATES = (  # (name, the record's field, scaled by the prior's value)
    ("pair-term decoder", "decoded", True),
    ("MAP found (descents on U)", "map", True),
    ("posterior mean (states met)", "mean", False),
)
FMT = {
    "exact": "{:.3f}",
    "ssim": "{:.4f}",
    "psnr": "{:.2f}",
    "dataset_psnr": "{:.2f}",
    "psnr_diff": "{:+.2f}",
    "dataset_psnr_diff": "{:+.2f}",
    "better_than_truth": "{:.3f}",
    "seconds_per_stack": "{:.2f}",
    "p": "{:.3f}",
}


def the_set(scene: str, targets: int, depth: int = 0, extra=(), shared=False, tail=False):
    """(PairTermBound of the scene's set config (with the overrides ``extra``), its indices,
    the path-traced clean stacks (T, L, H, W), the set's key, its Monte Carlo residual or
    None): the first ``targets`` of a stored set (:func:`_stored_sets.stored_set`)."""
    cfg, idx, Y, key, residual = stored_set(scene, targets, depth, extra, shared, tail)
    s = SamplerConfig()  # nlos-eval's defaults, as method=posterior runs
    pb = PairTermBound(cfg, {"lam": s.lam, "max_nodes": s.max_nodes, "spread": s.spread})
    return pb, idx, Y, key, residual


def estimate(pb, stacks, T, label):
    """Per stack [(y (M,), k)] the pair-term bound's record: decoded, MAP, mean (T, J), better
    (T,), energies, seconds per stack."""
    rows = []
    t0 = time.perf_counter()
    with Progress(len(stacks), f"{label}: targets") as bar:
        for (y, k), t in zip(stacks, T, strict=True):
            rows.append(pb.target(y, pb.variance(k), t))
            bar.update(1)
    out = {key: np.stack([r[key] for r in rows]) for key in ("decoded", "map", "mean")}
    out |= {key: np.array([r[key] for r in rows]) for key in ("better", "u_map", "u_truth")}
    return out | {"seconds": (time.perf_counter() - t0) / len(stacks)}


def report(scene: str, targets: int, key, rows: list, paired: list, seconds: float, args) -> str:
    """The results markdown of a run (``key``: the set's stored key; ``args``: the run's
    options: the set's, and ``--assume``, the model's overrides)."""
    model = f" The model: `{' '.join(args.assume)}`." if args.assume else ""
    model += f" The models at the {args.quadrature} quadrature (`--quadrature`)."
    shared = ", one render shared by its targets" if args.shared else ""
    shared += ", the model's orders past its depth added" if args.tail == "model" else ""
    return (
        f"# The Bayes reference on the path-traced set: {scene}\n\n"
        f"The first {targets} targets of the {scene} path-traced set "
        f"(bench_path_traced.py: {int(key[1])} spp, depth {int(key[2])}{shared}) and the radiosity "
        "model's stacks of the same targets and camera-noise draws (`to depth D`: only the "
        "orders a set rendered to that depth carries, no Monte Carlo); the likelihood the "
        "model's at each stack's gain. `method=posterior` under every order: the pair-term "
        "decoder, descents on the exact energy U, the posterior mean over the states met "
        "(`nlos_learn/bayes/pair_bound.py`); `better_than_truth`: a state below the truth's "
        "U found (that light's MAP is not the truth); "
        f"`benchmarks/bench_path_traced_posterior.py`.{model}\n\n"
        + table(rows, COLUMNS, FMT)
        + "\n`psnr`: the mean of the per-target PSNRs (an exact estimate's floored at 60 dB); "
        "`dataset_psnr`: the PSNR of the mean square error over the targets.\n\n"
        "Target by target, each light against the radiosity model's stacks: `gained` / "
        "`lost` the targets only it / only the model's stacks give exactly, `p` McNemar's exact "
        "two-sided test; of the lost, `lost_to_light` where a state more probable than the "
        "truth was found on that light's stack, `lost_to_search` where none was (the "
        "search ended above the truth's energy); `psnr_diff` and `dataset_psnr_diff` that "
        "light's PSNRs minus the model stacks' (dB), with their 95% paired-bootstrap "
        "intervals.\n\n"
        + table(paired, PAIRED, FMT)
        + f"\nBenchmark wall time {seconds:.0f} s (2 cores).\n"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scene", default="0.3 m", choices=list(SCENES))
    ap.add_argument("--targets", type=int, default=200)
    ap.add_argument(
        "--depths",
        type=int,
        nargs="*",
        default=[],
        help="also the radiosity model truncated at these path depths (no Monte Carlo)",
    )
    ap.add_argument(
        "--pixel-orders",
        type=int,
        nargs="*",
        default=[],
        help="also the radiosity model's stacks at these pixel quadratures (no Monte Carlo)",
    )
    ap.add_argument("--no-set", action="store_true", help="the model's lights only")
    ap.add_argument(
        "--residual",
        action="store_true",
        help="also the model's stacks + the set's own Monte Carlo residual (a second render, "
        "or with --shared the batches' contrast)",
    )
    add_set_arguments(ap)
    ap.add_argument(
        "--assume",
        nargs="*",
        default=[],
        help="config overrides of the model (the decoder's and the model's stacks), e.g. "
        "transport.pixel_order=2",
    )
    ap.add_argument("--stem", default="", help="results/<stem>.{md,json}")
    args = ap.parse_args()
    quiet()
    t0 = time.perf_counter()
    pb, idx, Y, key, contrast = the_set(args.scene, args.targets, **set_options(args, args.assume))
    truth = pb.sampler
    v = pb.prior.value
    T = np.stack([(truth.target_of(int(i))[1].reshape(-1) > 0.5) for i in idx]).astype(float)
    traced = [camera(truth, y, i) for i, y in zip(idx, Y, strict=True)]
    model = [truth.sample(int(i)) for i in idx]
    lights = {
        "path traced (cell_paths)": [(y.reshape(-1).astype(np.float64), k) for y, k in traced],
        "radiosity model": [(s.y.reshape(-1).astype(np.float64), s.noise_k) for s in model],
    }
    if args.no_set:
        del lights["path traced (cell_paths)"]
    if args.residual:  # M + R, R the set's Monte Carlo noise alone
        if args.shared:  # the batches' contrast
            if contrast is None:
                raise SystemExit("--residual --shared: the stored render has an odd batch count")
            R = contrast
        else:  # R = (Y - Y2) / sqrt 2 from a second render
            from bench_path_traced_gap import the_set as with_second

            _, same, _, Y2, *_ = with_second(len(idx), int(key[2]), args.scene)
            assert list(same) == list(idx)
            R = (Y - Y2) / np.sqrt(2)
        mr = [s.y_clean + r for s, r in zip(model, R, strict=True)]
        noisy = [camera(truth, y, i) for i, y in zip(idx, mr, strict=True)]
        lights["radiosity model + its own Monte Carlo residual"] = [
            (y.reshape(-1).astype(np.float64), k) for y, k in noisy
        ]
    full = truth.factors.transport

    def captured(transport):
        """[(y (M,), k)]: ``transport``'s stacks of the targets with their camera draws."""
        clean = [transport.render(truth.target_of(int(i))[1]).numpy() for i in idx]
        noisy = [camera(truth, y, i) for i, y in zip(idx, clean, strict=True)]
        return [(y.reshape(-1).astype(np.float64), k) for y, k in noisy]

    for depth in args.depths:  # the orders a set rendered to that depth carries
        lights[f"radiosity model to depth {depth}"] = captured(full.with_orders((depth - 3) // 2))
    for order in args.pixel_orders:  # each stack value the mean over its pixel, not its centre
        fine = AnalyticTransport.from_config(
            truth.cfg, truth.scene, dtype="float64", orders=-1, pixel_order=order
        )
        lights[f"radiosity model at pixel_order {order}"] = captured(fine)
    cells = tuple(truth.cfg.scene.target.cells)
    rows, got = [], {}
    for light, stacks in lights.items():
        r = got[light] = estimate(pb, stacks, T, light)
        for name, field, scaled in ESTIMATES:
            F = v * r[field] if scaled else r[field]
            row = {"light": light, "estimate": name} | cell_scores(F, v * T, cells)
            row["better_than_truth"] = float(np.mean(r["better"])) if "MAP" in name else "-"
            row["seconds_per_stack"] = r["seconds"]
            rows.append(row)
            print(row, flush=True)
    m = got["radiosity model"]
    paired = []
    for light, pt in got.items():
        if light == "radiosity model":
            continue
        for name, field, scaled in ESTIMATES:
            a, b = (v * x[field] if scaled else x[field] for x in (m, pt))
            row = {"light": light, "estimate": name} | paired_exact(a / v, b / v, T)
            lost = np.all((a > 0.5 * v) == T, axis=1) & ~np.all((b > 0.5 * v) == T, axis=1)
            row["lost_to_light"] = int(np.sum(lost & pt["better"]))
            row["lost_to_search"] = int(np.sum(lost & ~pt["better"]))
            paired.append(row | paired_psnr(a, b, v * T, cells))
    md = report(args.scene, len(idx), key, rows, paired, time.perf_counter() - t0, args)
    per_target = {
        light: {
            "decoded_exact": np.all(r["decoded"] == T, axis=1).tolist(),
            "map_exact": np.all(r["map"] == T, axis=1).tolist(),
            "better_than_truth": r["better"].tolist(),
            "u_map": r["u_map"].tolist(),
            "u_truth": r["u_truth"].tolist(),
        }
        for light, r in got.items()
    }
    data = {"rows": rows, "paired": paired, "indices": idx.tolist(), "per_target": per_target}
    stem = args.stem or "path_traced_posterior_" + args.scene.replace(" ", "").replace(".", "")
    write_results(stem, md, data | {"args": vars(args)})


if __name__ == "__main__":
    main()
