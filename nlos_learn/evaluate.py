"""Evaluation: SSIM and PSNR (scikit-image, data_range 1) of reconstructions on the image grid,
FPS at batch 1, a per-sample CSV and a Fig.-5-like picture.

Each reconstruction is compared with the target f nearest-upsampled to the (H, W) image grid
(:func:`nlos_learn.models.unet.target_images`); the model's is its finest head, a solver's is its
f (rows, cols) upsampled the same way. Predictions are clipped to [0, 1] before scoring (the
sigmoid head never leaves it; least-squares solvers do). SSIM: Gaussian window sigma 1.5
(``use_sample_covariance=False``), shrunk for images smaller than 11 px as in the loss.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import hashlib
import time
from pathlib import Path

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from nlos_learn.assumption import (
    InAssumedUnits,
    assumed_config,
    mismatch,
    reference_peak,
    run_corpus_config,
)
from nlos_learn.methods import (
    DecoderMethod,
    ModelMethod,
    PosteriorMethod,
    RefinedMethod,
    SolverMethod,
    stack_of,
)
from nlos_learn.metrics import cell_values, image_metrics, summary_scores, upsample
from nlos_learn.models.unet import target_images
from nlos_render import io
from nlos_render.config import ConfigError, plain
from nlos_render.progress import Progress


def frames_per_second(method, x: torch.Tensor, warmup: int, iters: int) -> float:
    """Reconstructions per second at batch 1 (``x`` (1, C, H, W)), after ``warmup`` untimed
    calls; the model's forward (or the solver) only, no data loading."""
    for _ in range(warmup):
        method(x)
    t0 = time.perf_counter()
    for _ in range(iters):
        method(x)
    return iters / (time.perf_counter() - t0)


def figure(xs, targets, preds, title: str):
    """Columns = samples; rows: target, stack spot 1, stack spot L (last), then one row per
    method (``preds`` a list: one "reconstruction" row; a dict: label -> list), as Fig. 5."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(xs)
    L = xs[0].shape[0] // 3
    methods = preds if isinstance(preds, dict) else {"reconstruction": preds}
    rows = [("target", targets, "gray"), ("spot 1", [x[0] for x in xs], "inferno")]
    rows.append((f"spot {L}", [x[3 * (L - 1)] for x in xs], "inferno"))
    rows += [(label, images, "gray") for label, images in methods.items()]
    fig, axes = plt.subplots(
        len(rows),
        n,
        figsize=(1.6 * n + 0.6, 1.7 * len(rows)),
        dpi=100,
        squeeze=False,
        constrained_layout=True,
    )
    for r, (label, images, cmap) in enumerate(rows):
        for c in range(n):
            ax = axes[r, c]
            kw = {"vmin": 0.0, "vmax": 1.0} if cmap == "gray" else {}
            ax.imshow(np.asarray(images[c]), cmap=cmap, interpolation="nearest", **kw)
            ax.set_xticks([])
            ax.set_yticks([])
            if c == 0:
                ax.set_ylabel(label, fontsize=8)
    fig.suptitle(title, fontsize=9)
    return fig


def sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def evaluate(cfg: DictConfig) -> dict:
    """Run ``cfg`` (:class:`nlos_learn.config.EvalConfig`); write metrics.csv, summary.json and
    figure.png to the output directory; return the summary."""
    from nlos_learn.train import torch_settings

    with torch_settings(int(cfg.threads), deterministic=False):
        return _evaluate(cfg)


class TargetItems(torch.utils.data.Dataset):
    """(x, f) of given targets under a stream's protocol, each with its own noise draw."""

    def __init__(self, stream, targets: dict, seed: int):
        self.names = list(targets)
        self.items = [
            stream.item(np.asarray(targets[n], dtype=np.float64), seed=seed * 100_003 + k)
            for k, n in enumerate(self.names)
        ]

    def __len__(self) -> int:
        return len(self.items)

    def __getitem__(self, k: int):
        return self.items[k]


def other_targets(cfg: DictConfig, data_cfg: DictConfig, info):
    """The data of ``targets=`` (a JSON file of hand-made targets) or ``seed=`` (a fresh test
    set of the run's corpus config with another seed), under the run's protocol."""
    import json

    from torch.utils.data import Subset

    from nlos_learn.data import BasisStream
    from nlos_learn.datasets import split_indices

    if data_cfg.physics:
        raise ConfigError("targets", cfg.targets or cfg.seed, "not with data.physics=true")
    ccfg = OmegaConf.create(info.corpus_config)
    if cfg.seed is not None:
        ccfg.seed = int(cfg.seed)
    stream = BasisStream(
        ccfg, spots=data_cfg.spots, clean=bool(data_cfg.clean), basis_cache=data_cfg.basis_cache
    )
    if not cfg.targets:
        return Subset(stream, split_indices(ccfg, "test").tolist())
    try:
        targets = json.loads(Path(cfg.targets).read_text())
    except json.JSONDecodeError as err:
        raise ConfigError("targets", cfg.targets, f"is not JSON ({err.msg})") from None
    cells = tuple(info.cells)
    bad = (
        [n for n, v in targets.items() if np.shape(v) != cells or not np.isin(v, (0, 1)).all()]
        if isinstance(targets, dict)
        else ["(not an object)"]
    )
    if bad or not targets:
        raise ConfigError(
            "targets", cfg.targets, f"needs {{name: {cells[0]}x{cells[1]} 0/1 rows}}: {bad[:3]}"
        )
    value = float(ccfg.target.value) if "value" in ccfg.target else 1.0
    scaled = {n: value * np.asarray(v, dtype=np.float64) for n, v in targets.items()}
    return TargetItems(stream, scaled, 0 if cfg.seed is None else int(cfg.seed))


def prepare(cfg: DictConfig):
    """(data, info, method, provenance) of an eval config: the split's dataset, what it holds
    (:class:`nlos_learn.datasets.DataInfo`), the reconstruction callable (x (1, C, H, W) ->
    image (H, W)) and what identifies it (checkpoint sha256 or solver parameters)."""
    import json

    from torch.utils.data import Subset

    from nlos_learn.datasets import Backprojection, analytic_matrix, check_fits, split_datasets
    from nlos_learn.decoders.solvers import FISTA, JanssonVanCittert, Tikhonov, TruncatedSVD
    from nlos_learn.train import load_model

    run_dir = Path(cfg.run_dir)
    prov = json.loads((run_dir / "provenance.json").read_text())
    train_cfg = OmegaConf.create(prov["config"])
    data_cfg = train_cfg.data
    # what the user assumes: the run's own corpus config and the explicit assume.* overrides
    assumed = assumed_config(run_corpus_config(train_cfg), cfg.assume)
    if cfg.corpus_dir:  # another materialised corpus, read like the run's data
        data_cfg = OmegaConf.merge(
            data_cfg, {"source": "corpus", "corpus_dir": cfg.corpus_dir, "limit_train": 0}
        )
    # the data: stacks and truths only (data.physics' channel is added below, from the assumption)
    parts, info = split_datasets(OmegaConf.merge(data_cfg, {"physics": False}))
    data = parts[cfg.split]
    if cfg.targets or cfg.seed is not None:
        data = other_targets(cfg, data_cfg, info)
    known = None  # calibrate.known: the first samples, known targets, not scored
    if cfg.method == "lattice" and cfg.calibrate.enabled and cfg.calibrate.known:
        n_known = int(cfg.calibrate.known)
        if n_known >= len(data):
            raise ConfigError(
                "calibrate.known", n_known, f"leaves none of the split's {len(data)} samples"
            )
        known, data = Subset(data, range(n_known)), Subset(data, range(n_known, len(data)))
    if cfg.limit and cfg.limit < len(data):
        data = Subset(data, range(int(cfg.limit)))
    differs = mismatch(assumed, info.corpus_config)
    peak = reference_peak(assumed, data_cfg.basis_cache) if differs else info.reference_peak
    data = InAssumedUnits(data, info.reference_peak / peak)
    if known is not None:
        known = InAssumedUnits(known, info.reference_peak / peak)
    if data_cfg.physics:
        A = analytic_matrix(assumed, data_cfg.spots, data_cfg.basis_cache)
        data = Backprojection(data, A, info.cells)
        info = dataclasses.replace(info, channels=info.channels + 1)
    assumption = {"mismatch": differs, "assume": plain(cfg.assume) or {}, "peak_ratio": data.factor}
    if known is not None:  # the split's samples 0 .. known - 1 calibrated, the rest scored
        assumption["calibration_targets"] = len(known)
    device = torch.device(cfg.device)
    if cfg.method == "model":
        ckpt = run_dir / "checkpoints" / f"{cfg.checkpoint}.pt"
        model, state = load_model(ckpt, device)
        ident = state["identity"]
        built_for = OmegaConf.merge(
            ident["model"], {"resolution": ident["size"], "spots": ident["in_channels"] // 3}
        )
        check_fits(built_for, info)  # ConfigError naming the model's size or spot count
        method = ModelMethod(model, device)
        provenance = {
            "checkpoint": str(ckpt),
            "checkpoint_sha256": sha256(ckpt),
            "epoch": state["epoch"],
        }
    elif cfg.method == "posterior":
        size = tuple(plain(cfg.metric_size)) or info.size
        estimate = "mean" if cfg.estimate == "auto" else str(cfg.estimate)
        method = PosteriorMethod(
            cfg.posterior,
            estimate,
            info.size,
            info.cells,
            size,
            bool(cfg.progress),
            cfg.sharp_threshold,
            assumed,
        )
        provenance = {"posterior": OmegaConf.to_container(cfg.posterior), "estimate": estimate}
    elif cfg.method == "lattice":
        from nlos_learn.decoders.refine import GeometrySearch, LatticeDecoder, LikelihoodSearch

        p = cfg.posterior
        estimate = "map" if cfg.estimate == "auto" else str(cfg.estimate)
        kw = dict(
            lam=p.lam,
            max_nodes=p.max_nodes,
            counts=p.counts,
            estimate=estimate,
            spread=p.spread,
            max_states=p.max_states,
            threshold=cfg.sharp_threshold,
        )
        geo = cfg.geometry
        pair_terms = bool(int(assumed["transport"].get("orders", 0)))  # every-order light
        if geo.candidates:
            key_value = OmegaConf.select(OmegaConf.create(assumed), geo.key)
            if not isinstance(key_value, (int, float)):
                raise ConfigError(
                    "geometry.key", geo.key, "is no number of the run's corpus config"
                )
            decoder = GeometrySearch(
                assumed,
                geo.key,
                plain(geo.candidates),
                data_cfg.spots,
                data_cfg.basis_cache,
                **kw,
            )
        elif pair_terms:  # the stacks are not A f
            from nlos_learn.decoders.interreflection import pair_term_decoder

            if estimate != "map":
                raise ConfigError("estimate", estimate, "the pair-term decoder gives the MAP")
            search = {k: kw[k] for k in ("lam", "max_nodes", "counts")}
            if cfg.calibrate.enabled:  # under the radiosity model (calibrate_pairs.py)
                decoder = self_calibrating(cfg.calibrate, assumed, data, data_cfg, search, known)
            else:
                decoder = pair_term_decoder(assumed, data_cfg.spots, data_cfg.basis_cache, **search)
        elif cfg.calibrate.enabled:
            decoder = self_calibrating(cfg.calibrate, assumed, data, data_cfg, kw, known)
        else:
            likelihood = LikelihoodSearch(assumed, data_cfg.spots, data_cfg.basis_cache)
            decoder = LatticeDecoder(likelihood, **kw)
        method = DecoderMethod(decoder, info.size, info.cells)
        keys = ("lam", "max_nodes", "counts") + (("spread", "max_states") * (estimate != "map"))
        provenance = {"lattice": {k: p[k] for k in keys}, "estimate": estimate}
        if geo.candidates:
            provenance["geometry"] = {"key": geo.key, "values": plain(geo.candidates)}
        if pair_terms and not geo.candidates:
            provenance["pair_terms"] = "re-linearised (nlos_learn/decoders/interreflection.py)"
        if cfg.calibrate.enabled and not geo.candidates:
            provenance["calibrate"] = OmegaConf.to_container(cfg.calibrate)
    else:
        s = cfg.solver
        cls, kw = {
            "tikhonov": (Tikhonov, {"rel_lambda": s.rel_lambda}),
            "tsvd": (TruncatedSVD, {"rtol": s.rtol}),
            "fista": (FISTA, {"rel_mu": s.rel_mu, "iterations": s.iterations}),
            "fista_tv": (
                functools.partial(FISTA, prior="tv", cells=tuple(info.cells)),
                {"rel_mu": s.rel_mu, "iterations": s.iterations, "tv_iterations": s.tv_iterations},
            ),
            "jvc": (JanssonVanCittert, {"iterations": s.iterations, "relaxation": s.relaxation}),
        }[cfg.method]
        method = SolverMethod(
            cls,
            assumed,
            data_cfg.spots,
            info.size,
            info.cells,
            data_cfg.basis_cache,
            **kw,
        )
        provenance = {"solver": OmegaConf.to_container(s)}
    if provenance.get("estimate") == "sharp":  # method=posterior or lattice
        provenance["sharp_threshold"] = float(cfg.sharp_threshold)
    if cfg.refine == "search":
        from nlos_learn.decoders.refine import LikelihoodSearch

        search = LikelihoodSearch(assumed, data_cfg.spots, data_cfg.basis_cache)
        method = RefinedMethod(method, search, info.size, info.cells)
        provenance["refine"] = "search: local search on the stack's posterior (refine.py)"
    return data, info, method, provenance | assumption


def calibrating_decoder(cal, assumed: dict, spots, basis_cache, lattice: dict, lateral: bool):
    """The self-calibrating lattice decoder of ``calibrate`` node ``cal`` for the assumed
    corpus config (not yet calibrated), its keys ``cal.fit`` plus the lateral offset
    (``LATERAL``, where ``cal.spread`` has it) when ``lateral``: under
    ``transport.orders=-1`` the pair-term decoder under the radiosity model's fit
    (decoders/calibrate_pairs.py), else the three-bounce one (decoders/calibrate.py)."""
    from nlos_learn.decoders.calibrate import LATERAL, SelfCalibratingDecoder
    from nlos_learn.decoders.refine import LikelihoodSearch

    keys = list(cal.fit)
    radiosity = bool(int(assumed["transport"].get("orders", 0)))
    if lateral:
        keys += [k for k in LATERAL if k in cal.spread and k not in keys]
    likelihood = LikelihoodSearch(assumed, spots, basis_cache)
    spread = {key: float(cal.spread[key]) for key in keys}
    cls, extra = SelfCalibratingDecoder, {}
    if radiosity:
        from nlos_learn.decoders.calibrate_pairs import SelfCalibratingPairDecoder as cls

        extra = {"profile": int(cal.profile)}
    return cls(
        likelihood,
        assumed,
        spread,
        cal.gain_sigma,
        spots,
        basis_cache,
        rounds=int(cal.rounds),
        per_stack=bool(cal.per_stack),
        **extra,
        **lattice,
    )


def self_calibrating(cal, assumed: dict, data, data_cfg, lattice: dict, known=None):
    """The lattice decoder under a scene fitted to the stacks (``calibrate``): to the samples
    ``known`` (stacks and truths: known calibration targets) first when given, then jointly
    over every stack of ``data`` when ``cal.joint`` (one setup), the gain per stack. Known
    targets fit the lateral offset too (``LATERAL``, where ``calibrate.spread`` has it). Under
    ``transport.orders=-1`` the pair-term decoder under the radiosity model's fit
    (decoders/calibrate_pairs.py; from unknown stacks after a coarse search decoding
    ``calibrate.profile`` of them), else the three-bounce one (decoders/calibrate.py)."""
    decoder = calibrating_decoder(
        cal, assumed, data_cfg.spots, data_cfg.basis_cache, lattice, known is not None
    )
    likelihood = decoder.likelihood
    n = likelihood.A.shape[0] // (data[0][0].shape[1] * data[0][0].shape[2])

    def stacks(d):
        return np.stack([stack_of(d[k][0][None], n) for k in range(len(d))], 1)

    targets = None
    if known is not None:
        F = np.stack([known[k][1][0].double().numpy().reshape(-1) for k in range(len(known))])
        targets = (stacks(known), F)
    if cal.joint or targets is not None:
        decoder.calibrate(stacks(data) if cal.joint else None, known=targets)
    return decoder


def _evaluate(cfg: DictConfig) -> dict:
    run_dir = Path(cfg.run_dir)
    data, info, method, provenance = prepare(cfg)
    device = torch.device(cfg.device)
    suffix = "" if cfg.refine == "none" else f"-{cfg.refine}"
    out_dir = Path(cfg.out_dir or run_dir / "eval" / f"{cfg.split}-{cfg.method}{suffix}")
    metric_size = tuple(plain(cfg.metric_size)) or info.size
    if any(m % s for m, s in zip(metric_size, info.size, strict=True)):
        raise ConfigError(
            "metric_size", list(metric_size), f"is not a multiple of the {info.size} image grid"
        )
    rows, shown = [], ([], [], [])
    batched, fps = None, None
    if hasattr(method, "batch"):  # the posterior: every sample at once; FPS of the whole run
        t0 = time.perf_counter()
        batched = method.batch(data)
        fps = len(data) / (time.perf_counter() - t0)
    names = getattr(data, "names", None)  # targets=: the hand-made targets' names
    bar = Progress(len(data), f"nlos-eval: {cfg.method}", bool(cfg.progress), "sample")
    for k in range(len(data)):
        x, f = data[k]
        pred = np.clip(method(x[None]) if batched is None else batched[k], 0.0, 1.0)
        target = target_images(f[None], [info.size])[0][0, 0].numpy()
        scored = (upsample(v.astype(np.float64), metric_size) for v in (pred, target))
        exact = np.array_equal(cell_values(pred, info.cells) > 0.5, f[0].numpy() > 0.5)
        name = names[k] if names else k + provenance.get("calibration_targets", 0)
        rows.append({"index": name, **image_metrics(*scored), "exact": int(exact)})
        bar.update(1)
        if k < cfg.figure:
            for store, v in zip(shown, (x.numpy(), target, pred), strict=True):
                store.append(v)
    bar.close()
    if batched is None:
        fps = frames_per_second(method, data[0][0][None], int(cfg.warmup), int(cfg.fps_iters))
    summary = {
        "method": cfg.method,
        "split": cfg.split,
        "n": len(rows),
        **summary_scores(rows),
        "fps": fps,
        "fps_setup": {
            "batch": 1 if batched is None else len(data),
            "warmup": int(cfg.warmup),
            "iters": int(cfg.fps_iters),
            "device": str(device),
            "threads": torch.get_num_threads(),
        },
        "data": info.source,
        "metrics": "scikit-image SSIM (gaussian, sigma 1.5, population covariance) and PSNR, "
        f"data_range 1, at {metric_size[0]}x{metric_size[1]} px (the {info.size[0]}x"
        f"{info.size[1]} image grid nearest-upsampled), predictions clipped to [0, 1]; "
        "psnr_mean: the mean per-sample PSNR with the MSE floored at 1e-6 (an exact "
        "reconstruction counts 60 dB); dataset_psnr: the PSNR of the mean MSE; exact_rate: "
        "every cell's mean on the right side of 0.5",
        "metric_size": list(metric_size),
        "config": OmegaConf.to_container(cfg, resolve=True),
        "versions": io.versions() | {"scikit-image": _version("scikit-image")},
        "git": io.git_state(),
    } | provenance
    summary |= getattr(method, "diagnostics", {}) or {}
    with io.atomic_path(out_dir / "metrics.csv") as tmp:
        with open(tmp, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=["index", "ssim", "psnr", "mse", "exact"])
            w.writeheader()
            w.writerows(rows)
    io.write_json(out_dir / "summary.json", summary)
    if cfg.figure:
        where = "hand-made targets" if cfg.targets else cfg.split
        title = f"{cfg.method} on {where}: SSIM {summary['ssim_mean']:.3f}, {info.source}"
        io.write_png(out_dir / "figure.png", figure(*shown, title=title))
    summary["out_dir"] = str(out_dir)
    return summary


def _version(name: str) -> str | None:
    from importlib import metadata

    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None
