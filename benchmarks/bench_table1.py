"""Table 1 of the paper (Sec. 3.1) under its protocol, on our own corpus, every method in one
harness; then the spot ablation and the generalisation experiments.

    .venv/bin/python benchmarks/bench_table1.py                       # all (~1.5 h on 2 cores)
    .venv/bin/python benchmarks/bench_table1.py --sections table      # table only
    .venv/bin/python benchmarks/bench_table1.py --quick               # smoke run (~15 min)
    .venv/bin/python benchmarks/bench_table1.py --sections physics    # + Bayes / decoder rows
    .venv/bin/python benchmarks/bench_table1.py --scene attainable --sections table,physics

Protocol (the paper's): 8x8 units, 5-20 lit per target, 25 spots, average SNR 15.76 dB on the
sensor's 256x256 pixels, 10^4 targets (7680 train / 1920 val / 400 test), plus hand-made
targets (F, T and others). CPU preset: the sensor is read out with 8x8 binning into 32x32
stacks (scene.camera.binning=8; the information of the 256 px capture, the network sees 32 px);
scores are scikit-image SSIM / PSNR at the paper's 256x256 image size (metric_size, both images
nearest-upsampled). Deep models train on the first ``--train-limit`` training samples for
``--epochs`` epochs (CPU budget, stated in the table); the SubspaceMLP on all of them. Solver
parameters are picked on the val split (best PSNR on ``--tune`` samples; ``--tune-by ssim``
picks saturated, mostly black outputs, see the all-zeros reference), then scored on test.
FPS: batch 1, 2 threads, after warm-up. Training time: wall clock of the epochs, 2 threads.

``--scene attainable`` runs the same harness with the board 0.1 m from the wall
(``scene=attainable``, everything else the protocol's). The ``physics`` section adds, on the
same 400 test targets (the corpus config's stream: the same samples, noise included), the Bayes
reference (lattice engine: posterior mean, MAP, sharp mean) and the lattice decoder
(``nlos-eval method=lattice``, MAP and ``estimate=sharp``; hand-made targets with
``posterior.counts=any``).

Writes benchmarks/results/table1.{md,json} and table1_figure.png (Fig. 5 style: hand-made
targets, spots 1 and 25, each method), ``--scene attainable``: table1_attainable.*; work
files under outputs/bench/table1/ (attainable: outputs/bench/table1/attainable/; reused: the
corpus and finished runs are not redone).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch
from _common import CPU_STACKS, PROTOCOL, RESULTS, quiet, table
from _scoring import PAPER, hand_made
from omegaconf import OmegaConf

from nlos_learn.config import compose
from nlos_learn.evaluate import evaluate, figure, image_metrics, prepare, upsample
from nlos_learn.metrics import floored_psnr
from nlos_learn.models.unet import target_images
from nlos_learn.train import train
from nlos_render import io
from nlos_render.corpus.config import compose as compose_corpus
from nlos_render.corpus.writer import generate

ROOT = Path(__file__).resolve().parents[1]
WORK = ROOT / "outputs" / "bench" / "table1"
METRIC = "metric_size=[256,256]"
# label, nlos-train overrides (experiment presets), uses the train limit
LEARNED = [
    ("Ours (paper UNet)", ["experiment=units_cpu"], True),
    ("Chen et al. 2019", ["experiment=unet_ss_cpu"], True),
    ("NLOS-OT", ["experiment=nlos_ot_cpu"], True),
    (
        "SubspaceMLP",
        ["model=subspace_mlp", "optim=cpu", "train.batch_size=64", "train.threads=2"],
        False,
    ),
]
# label, eval method, parameter grid {key: values} tried on val, fixed parameters
SOLVERS = [
    ("Tikhonov", "tikhonov", {"solver.rel_lambda": [1e-10, 1e-8, 1e-6, 1e-4, 1e-2]}, []),
    ("TSVD", "tsvd", {"solver.rtol": [3e-2, 1e-2, 3e-3, 1e-3, 1e-4]}, []),
    ("FISTA l1", "fista", {"solver.rel_mu": [1e-3, 1e-2, 1e-1, 3e-1]}, []),
    (  # fewer iterations: the FGP prox (warm-started per step) makes an iteration ~50x dearer
        "FISTA TV",
        "fista_tv",
        {"solver.rel_mu": [1e-3, 1e-2, 1e-1, 3e-1]},
        ["solver.iterations=300", "solver.tv_iterations=10"],
    ),
    ("JVC", "jvc", {"solver.iterations": [10, 100, 1000]}, []),
]
# --scene: overrides of the protocol's corpus config
SCENES = {"default": [], "attainable": ["scene=attainable"]}


def corpus(name: str, overrides: list[str]) -> Path:
    """Generate (or reuse) a corpus under WORK; returns its directory."""
    out = WORK / "corpora" / name / "corpus"
    cfg = compose_corpus([*overrides, f"corpus.basis_cache={WORK / 'basis'}"])
    t0 = time.perf_counter()
    generate(cfg, out)
    print(f"corpus {name}: {time.perf_counter() - t0:.0f} s", flush=True)
    return out


def train_run(label: str, overrides: list[str], data: list[str]) -> tuple[Path, dict]:
    run = WORK / "runs" / label.split()[0].lower().replace(".", "")
    cfg = compose([*overrides, *data, "train.tensorboard=true", "train.threads=2"])
    out = train(cfg, run)
    secs = sum(e["seconds"] for e in out["history"])
    print(
        f"{label}: {out['epochs']} epochs, {secs:.0f} s, best val SSIM {out['best_val_ssim']}",
        flush=True,
    )
    return run, {"epochs": out["epochs"], "train_s": secs, "best_val_ssim": out["best_val_ssim"]}


def run_eval(run: Path, out: Path, *extra: str) -> dict:
    cfg = compose(
        [f"run_dir={run}", METRIC, "threads=2", f"out_dir={out}", "figure=0", *extra],
        config_name="eval",
    )
    return evaluate(cfg)


def tune(
    run: Path, method: str, grid: dict, fixed: list, n: int, by: str
) -> tuple[list, list[dict]]:
    """The grid point with the best val ``by`` ("psnr" or "ssim", ``n`` samples) plus
    ``fixed``; every point's scores."""
    ((key, values),) = grid.items()
    scores = []
    for v in values:
        s = run_eval(
            run,
            WORK / "tune" / method / str(v),
            f"method={method}",
            f"{key}={v}",
            *fixed,
            "split=val",
            f"limit={n}",
            "fps_iters=1",
            "warmup=0",
        )
        scores.append({key: v, "ssim": s["ssim_mean"], "psnr": s["psnr_mean"]})
    best = max(scores, key=lambda r: r[by])
    return [f"{key}={best[key]}", *fixed], scores


def hand_made_scores(methods: dict, stream) -> tuple[dict, dict]:
    """{label: (ssim, psnr)} on the hand-made targets (each with its own noise seed) and the
    reconstructions for the figure."""
    items = [stream.item(f, seed=10_000 + k) for k, f in enumerate(hand_made().values())]
    # each target on the stacks' image grid, as nlos-eval compares it (once, for every method)
    tg = [target_images(f[None], [tuple(x.shape[1:])])[0][0, 0].numpy() for x, f in items]
    scores, recon = {}, {}
    for label, method in methods.items():
        preds, ss, ps = [], [], []
        for (x, _), tgt in zip(items, tg, strict=True):
            pred = np.clip(method(x[None]), 0, 1).astype(np.float64)
            scored = (upsample(v, (256, 256)) for v in (pred, tgt.astype(np.float64)))
            m = image_metrics(*scored)
            ss.append(m["ssim"])
            ps.append(floored_psnr(m["mse"]))  # as nlos-eval: an exact one counts 60 dB
            preds.append(pred)
        scores[label] = (float(np.mean(ss)), float(np.mean(ps)))
        recon[label] = preds
    xs = [x.numpy() for x, _ in items]
    return scores, {"xs": xs, "targets": tg, "recon": recon}


def method_for(run: Path, *params: str):
    """The reconstruction callable nlos-eval builds for a run (method=model) or a solver."""
    return prepare(compose([f"run_dir={run}", *params], config_name="eval"))[2]


def table_corpus(args) -> list[str]:
    """The Table 1 corpus's overrides: the protocol at ``args``' size, in ``args.scene``."""
    n = 2000 if args.quick else 10_000
    test = 40 if args.quick else 400
    return [*PROTOCOL, f"corpus.n={n}", f"corpus.split.test={test}", *SCENES[args.scene]]


def section_table(args) -> dict:
    limit = [
        f"data.limit_train={args.train_limit}",
        f"train.epochs={args.epochs}",
        "train.patience=3",
    ]
    cdir = corpus("units_paper", table_corpus(args))
    data = ["data.source=corpus", f"data.corpus_dir={cdir}"]
    rows, methods, runs = [], {}, {}
    for label, overrides, limited in LEARNED:
        extra = limit if limited else [f"train.epochs={args.mlp_epochs}", "train.patience=5"]
        run, info = train_run(label, [*overrides, *extra], data)
        runs[label] = run
        s = run_eval(run, WORK / "eval" / run.name)
        rows.append(
            {
                "method": label,
                "ssim": s["ssim_mean"],
                "psnr": s["psnr_mean"],
                "fps": s["fps"],
                "train": f"{info['train_s'] / 60:.1f} min ({info['epochs']} ep.)",
                "params": " ".join(extra),
            }
        )
        methods[label] = method_for(run)
    base = runs["SubspaceMLP"]
    tuning = {}
    for label, method, grid, fixed in SOLVERS:
        params, tuning[label] = tune(base, method, grid, fixed, args.tune, args.tune_by)
        s = run_eval(base, WORK / "eval" / method, f"method={method}", *params)
        rows.append(
            {
                "method": label,
                "ssim": s["ssim_mean"],
                "psnr": s["psnr_mean"],
                "fps": s["fps"],
                "train": "-",
                "params": " ".join(params),
            }
        )
        methods[label] = method_for(base, f"method={method}", *params)
    from nlos_learn.data import BasisStream

    stream = BasisStream.from_corpus(cdir, basis_cache=str(WORK / "basis"))
    hm, shown = hand_made_scores(methods, stream)
    for r in rows:
        r["hm_ssim"], r["hm_psnr"] = hm[r["method"]]
    fig = figure(
        shown["xs"],
        shown["targets"],
        shown["recon"],
        "hand-made targets, SNR 15.76 dB, 32 px stacks (8x8-binned 256 px sensor)",
    )
    stem = "table1" if args.scene == "default" else f"table1_{args.scene}"
    io.write_png(args.out / f"{stem}_figure.png", fig)
    return {
        "rows": rows,
        "tuning": tuning,
        "corpus": str(cdir),
        "runs": {k: str(v) for k, v in runs.items()},
    }


PHYSICS_COLUMNS = ["method", "ssim", "psnr", "dataset_psnr", "exact", "hm_ssim", "hm_psnr", "fps"]


def section_physics(args) -> list[dict]:
    """The Bayes reference and the lattice decoder on the table's test targets."""
    from _scoring import bayes_rows, method_row

    from nlos_learn.bayes.bound import test_indices
    from nlos_learn.data import BasisStream
    from nlos_learn.decoders.refine import LatticeDecoder, LikelihoodSearch
    from nlos_learn.methods import DecoderMethod

    cache = str(WORK / "basis")
    cfg = compose_corpus([*table_corpus(args), f"corpus.basis_cache={cache}"])
    stream = BasisStream(cfg, basis_cache=cache)
    idx = test_indices(cfg, int(cfg.corpus.split.test))
    cells = tuple(int(v) for v in cfg.scene.target.cells)
    size = tuple(int(v) for v in cfg.scene.camera.resolution)
    rows = [r | {"hm_ssim": "-", "hm_psnr": "-"} for r in bayes_rows(stream, idx, cells)]
    items = [stream[int(i)] for i in idx]
    like = LikelihoodSearch(OmegaConf.to_container(cfg, resolve=True), "all", cache)
    for estimate in ("map", "sharp"):
        label = f"lattice decoder (nlos-eval method=lattice estimate={estimate})"
        method = DecoderMethod(LatticeDecoder(like, estimate=estimate), size, cells)
        row, _ = method_row(label, method, items, cells)
        wide = DecoderMethod(LatticeDecoder(like, estimate=estimate, counts="any"), size, cells)
        hm = hand_made_scores({label: wide}, stream)[0][label]
        rows.append(row | {"hm_ssim": hm[0], "hm_psnr": hm[1]})
        print(rows[-1], flush=True)
    return rows


def trivial_rows(corpus_dir: Path) -> list[dict]:
    """Two references no method should lose to: all zeros, and the training targets' mean
    image, scored like the methods (test split, 256 px); FPS and training time do not apply."""
    from nlos_render.corpus.reader import Corpus

    c = Corpus(corpus_dir)
    F = c.read_array("f").astype(np.float64)
    mean = F[c.indices("train")].mean(axis=0)
    rows = []
    for label, guess in (("all zeros", np.zeros_like(mean)), ("training mean image", mean)):
        ss, ps = [], []
        for f in F[c.indices("test")]:
            m = image_metrics(*(upsample(v, (256, 256)) for v in (guess, f)))
            ss.append(m["ssim"])
            ps.append(m["psnr"])
        rows.append({"method": label, "ssim": float(np.mean(ss)), "psnr": float(np.mean(ps))})
    return rows


def section_ablation(args, runs: dict) -> list[dict]:
    """The paper's spot ablation (1 / 3x3 / 5x5 spots) with the SubspaceMLP, each retrained on
    the first ``--ablation-limit`` training samples for ``--ablation-epochs`` epochs."""
    cdir = WORK / "corpora" / "units_paper" / "corpus"
    out = []
    for spots in ("1", "3x3", "all"):
        data = ["data.source=corpus", f"data.corpus_dir={cdir}", f"data.spots={spots}"]
        label = f"SubspaceMLP spots {spots}"
        overrides = [
            *LEARNED[3][1],
            f"train.epochs={args.ablation_epochs}",
            "train.patience=5",
            f"data.limit_train={args.ablation_limit}",
        ]
        run = WORK / "runs" / f"subspace_spots_{spots}"
        cfg = compose([*overrides, *data, "train.tensorboard=false"])
        info = train(cfg, run)
        s = run_eval(run, WORK / "eval" / run.name)
        out.append(
            {
                "spots": spots,
                "ssim": s["ssim_mean"],
                "psnr": s["psnr_mean"],
                "fps": s["fps"],
                "epochs": info["epochs"],
            }
        )
        print(label, out[-1], flush=True)
    return out


def section_generalisation(args, runs: dict) -> list[dict]:
    """Train once (protocol corpus), test on shifted corpora: glyphs, path-traced stacks,
    other SNRs and board distances; and train on path-traced, test on analytic."""
    test = 40 if args.quick else 400
    shifts = {
        "units, protocol (reference)": [],
        "glyphs (units -> glyphs)": [
            "target=glyph",
            "scene.target.cells=[8,8]",
            "corpus.augment.rotation=[-15,15]",
        ],
        "path-traced units (analytic -> Mitsuba)": ["transport=mitsuba", "render.spp=64"],
        "SNR 10 dB": ["noise.snr_db=10"],
        "SNR 25 dB": ["noise.snr_db=25"],
        "board 0.4 m from the wall": ["scene.target.distance=0.4"],
        "board 0.6 m from the wall": ["scene.target.distance=0.6"],
    }
    out = []
    for name, extra in shifts.items():
        # the test split; split_datasets wants a train sample, so 2 more (train, val)
        base = [
            *PROTOCOL,
            f"corpus.n={test + 2}",
            f"corpus.split.test={test}",
            "corpus.split.train_val=[1,1]",
        ]
        if extra and extra[0] == "target=glyph":
            base = [
                *CPU_STACKS,
                "corpus=glyphs",
                "corpus.n=182",
                "corpus.split.test=180",
                "corpus.split.train_val=[1,1]",
            ]
        slug = "".join(c if c.isalnum() else "_" for c in name)[:40]
        cdir = corpus(f"shift_{slug}", [*base, *extra])
        row = {"test data": name}
        for label in ("Ours (paper UNet)", "SubspaceMLP"):
            s = run_eval(
                Path(runs[label]),
                WORK / "eval" / f"shift_{slug}_{Path(runs[label]).name}",
                f"corpus_dir={cdir}",
            )
            row[f"{label} SSIM"], row[f"{label} PSNR"] = s["ssim_mean"], s["psnr_mean"]
        out.append(row)
        print(row, flush=True)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sections", default="table,ablation,generalisation")
    ap.add_argument("--train-limit", type=int, default=2000)
    ap.add_argument("--epochs", type=int, default=6)
    ap.add_argument("--mlp-epochs", type=int, default=30)
    ap.add_argument("--ablation-epochs", type=int, default=10)
    ap.add_argument("--ablation-limit", type=int, default=3000)
    ap.add_argument("--tune", type=int, default=100, help="val samples for solver tuning")
    ap.add_argument(
        "--tune-by",
        default="psnr",
        choices=["psnr", "ssim"],
        help="solver parameters by val PSNR (default) or SSIM (SSIM at 256 px rewards "
        "saturated, mostly black outputs: all zeros scores 0.72)",
    )
    ap.add_argument("--quick", action="store_true", help="2000-sample corpus, 1 epoch, smoke run")
    ap.add_argument("--scene", default="default", choices=list(SCENES))
    args = ap.parse_args()
    global WORK
    if args.scene != "default":  # its own corpora, runs and results
        WORK = WORK / args.scene
    if args.quick:
        args.train_limit, args.epochs, args.mlp_epochs, args.tune = 200, 1, 3, 10
        args.ablation_limit, args.ablation_epochs = 200, 3
    args.out = WORK / "quick" if args.quick else RESULTS  # a smoke run keeps out of results/
    args.out.mkdir(parents=True, exist_ok=True)
    quiet()
    torch.set_num_threads(2)
    sections = args.sections.split(",")
    stem = "table1" if args.scene == "default" else f"table1_{args.scene}"
    path = args.out / f"{stem}.json"
    results = json.loads(path.read_text()) if path.is_file() else {}
    results["setup"] = {k: str(v) for k, v in vars(args).items()} | {
        "versions": io.versions(),
        "git": io.git_state(),
    }
    if "table" in sections:
        results["table"] = section_table(args)
        io.write_json(path, results)  # kept should a later section fail
    if "physics" in sections:
        results["physics"] = section_physics(args)
        io.write_json(path, results)
    runs = results.get("table", {}).get("runs", {})
    if "trivial" in sections or "table" in sections:
        results["trivial"] = trivial_rows(Path(results["table"]["corpus"]))
        io.write_json(path, results)
    if "ablation" in sections:
        results["ablation"] = section_ablation(args, runs)
        io.write_json(path, results)
    if "generalisation" in sections:
        results["generalisation"] = section_generalisation(args, runs)
        io.write_json(path, results)
    scene = "" if args.scene == "default" else f", {args.scene} scene ({SCENES[args.scene][0]})"
    md = [f"# Table 1 under the paper's protocol (CPU preset{scene})\n"]
    rows = results.get("table", {}).get("rows", [])
    if rows:
        md.append(
            table(
                rows,
                ["method", "ssim", "psnr", "hm_ssim", "hm_psnr", "fps", "train", "params"],
                {
                    "ssim": "{:.4f}",
                    "psnr": "{:.2f}",
                    "hm_ssim": "{:.4f}",
                    "hm_psnr": "{:.2f}",
                    "fps": "{:.0f}",
                },
            )
        )
    else:  # a physics-only run (the attainable scene): the learned rows are elsewhere
        md.append(
            "The learned methods were not trained on this corpus: in this scene they are "
            "measured on the unlimited stream (rivals.md, budget.md).\n"
        )
    md.append(
        "\nPaper (Table 1, simulated): "
        + "; ".join(f"{k} {v[0]} / {v[1]} dB / {v[2]} FPS" for k, v in PAPER.items())
        + "\n"
    )
    if "trivial" in results:
        md.append(
            "\nReferences (no reconstruction): "
            + "; ".join(
                f"{r['method']} SSIM {r['ssim']:.4f}, PSNR {r['psnr']:.2f} dB"
                for r in results["trivial"]
            )
            + "\n"
        )
    if "physics" in results:
        md.append(
            "\n## The Bayes reference and the lattice decoder on the same test targets\n\n"
            + table(
                results["physics"],
                PHYSICS_COLUMNS,
                {
                    "ssim": "{:.4f}",
                    "psnr": "{:.2f}",
                    "dataset_psnr": "{:.2f}",
                    "exact": "{:.3f}",
                    "hm_ssim": "{:.4f}",
                    "hm_psnr": "{:.2f}",
                },
            )
        )
    if "ablation" in results:
        md.append(
            "\n## Spot ablation (SubspaceMLP)\n\n"
            + table(
                results["ablation"],
                ["spots", "ssim", "psnr", "fps", "epochs"],
                {"ssim": "{:.4f}", "psnr": "{:.2f}", "fps": "{:.0f}"},
            )
        )
    if "generalisation" in results:
        g = results["generalisation"]
        cols = list(g[0].keys())
        md.append(
            "\n## Generalisation (trained on the protocol corpus)\n\n"
            + table(g, cols, {c: "{:.4f}" if "SSIM" in c else "{:.2f}" for c in cols[1:]})
        )
    with io.atomic_path(args.out / f"{stem}.md") as tmp:
        Path(tmp).write_text("\n".join(md))
    print("\n".join(md))


if __name__ == "__main__":
    main()
