"""Training: Adam, lr(epoch) = lr / (1 + decay epoch), the multi-scale loss, validation SSIM,
early stopping, checkpoints with exact resume.

A run directory holds ``provenance.json`` (resolved config, seed, versions, git commit, the
data's source and corpus config), ``history.json`` (one entry per epoch), ``checkpoints/last.pt``
(model, optimiser, epoch, early-stopping state, history: resuming from it gives the weights an
uninterrupted run would have, tested) and ``checkpoints/best.pt`` (the weights of the best
validation SSIM), all written atomically, and ``tb/`` (TensorBoard scalars) when enabled.

NLOS-OT (``model.name=nlos_ot``) trains in two stages within the same loop: epochs
0 .. ``ae_epochs`` - 1 (stage 1) train the target autoencoder on the target images alone; then
its parameters are frozen (requires_grad False: they get no gradient, so the one Adam, whose
state lives in the checkpoint, skips them) and the remaining epochs (stage 2) train the stack
encoder (:func:`batch_loss` has the weighting). The lr schedule restarts at stage 2 (epoch counted
from ``ae_epochs``). Validation measures forward(x) in both stages; early stopping and best.pt's
selection count stage-2 epochs only (best.pt holds the latest stage-1 weights until then).

Determinism: the model is initialised from ``seed``; epoch e shuffles with a generator and
reseeds torch's global RNG (dropout) from ``SeedSequence([seed, 7, e])``, so an epoch depends on
the weights, the optimiser state and e alone. On CPU with a fixed thread count the same config
gives the same weights (tested).
"""

from __future__ import annotations

import contextlib
import json
import logging
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from omegaconf import DictConfig, OmegaConf

from nlos_learn.data import PaperLoader
from nlos_learn.datasets import DataInfo, analytic_matrix, check_fits, split_datasets
from nlos_learn.losses import MultiScaleLoss, fitting_sigma, ssim
from nlos_learn.models.front import fit_items
from nlos_learn.models.registry import build_model, fit_fronts
from nlos_learn.models.unet import NLOS_OT, SUBSPACE, output_sizes, target_images
from nlos_render import io
from nlos_render.progress import Progress

log = logging.getLogger(__name__)

CHECKPOINTS = "checkpoints"
STREAM_EPOCH = 7


def epoch_seed(seed: int, epoch: int) -> int:
    return int(np.random.SeedSequence([int(seed), STREAM_EPOCH, int(epoch)]).generate_state(1)[0])


def learning_rate(optim: DictConfig, epoch: int) -> float:
    """lr(epoch) = lr / (1 + decay epoch), epoch counted from 0."""
    return float(optim.lr) / (1.0 + float(optim.decay) * epoch)


def stage(model_cfg: DictConfig, epoch: int) -> int:
    """0 for one-stage models; NLOS-OT: 1 (autoencoder) for epoch < ae_epochs, else 2."""
    if model_cfg.name != NLOS_OT:
        return 0
    return 1 if epoch < int(model_cfg.ae_epochs) else 2


def stage_start(model_cfg: DictConfig, epoch: int) -> int:
    """The first epoch of ``epoch``'s stage (the lr schedule counts from it)."""
    return int(model_cfg.ae_epochs) if stage(model_cfg, epoch) == 2 else 0


def batch_loss(model, loss_fn, x, f, sizes, stage_: int, latent_weight: float = 1.0):
    """One batch's training loss, targets = ``target_images(f, sizes)``. Stage 0 (UNet):
    loss_fn(model(x), targets). NLOS-OT stage 1: loss_fn(model.autoencode(f_img), targets), f_img
    the finest target; stage 2: latent_weight MSE(z, z_f) + loss_fn(decoder(z), targets) with
    z = stack_encoder(x) and z_f = target_encoder(f_img) (no gradient): the latent match (mean
    over the latent's values) and the multi-scale image loss, weight 1 each by default."""
    targets = target_images(f, sizes)
    if stage_ == 0:
        return loss_fn(model(x), targets)
    f_img = targets[-1]
    if stage_ == 1:
        return loss_fn(model.autoencode(f_img), targets)
    z = model.stack_encoder(x)
    with torch.no_grad():
        z_f = model.target_encoder(f_img)
    return float(latent_weight) * F.mse_loss(z, z_f) + loss_fn(model.decoder(z), targets)


def model_identity(cfg: DictConfig, info: DataInfo) -> dict:
    """What a checkpoint's weights mean: the model config and the input it was built for."""
    return {
        "model": OmegaConf.to_container(cfg.model, resolve=True),
        "in_channels": info.channels,
        "size": list(info.size),
        "cells": list(info.cells),
    }


def save_checkpoint(path: Path, state: dict) -> None:
    with io.atomic_path(path) as tmp:
        torch.save(state, tmp)


def load_model(checkpoint: Path | str, device: str = "cpu"):
    """(model in eval mode, its checkpoint dict) from best.pt or last.pt."""
    state = torch.load(checkpoint, map_location=device, weights_only=False)
    ident = state["identity"]
    model = build_model(
        OmegaConf.create(ident["model"]),
        ident["in_channels"],
        tuple(ident["size"]),
        cells=ident.get("cells"),
    )
    model.load_state_dict(state["model"])
    return model.to(device).eval(), state


@torch.no_grad()
def validate(model, loader, loss_fn, cfg: DictConfig, device) -> dict:
    """Mean loss and mean SSIM (finest head vs the target image) over a loader. The SSIM is
    nlos-eval's: predictions clipped to [0, 1], computed in float64 (in float32 the variances
    E[x^2] - mu^2 cancel to ~1e-7, which differs between CPUs' conv kernels)."""
    model.eval()
    losses, scores = [], []
    for x, f in loader:
        x, f = x.to(device), f.to(device)
        preds = model(x)
        targets = target_images(f, [p.shape[-2:] for p in preds])
        losses.append(float(loss_fn(preds, targets)) * len(x))
        sig = fitting_sigma(float(cfg.loss.sigma), min(preds[-1].shape[-2:]))
        p, t = preds[-1].double().clamp(0, 1), targets[-1].double()
        scores.append(ssim(p, t, float(cfg.loss.data_range), sig).sum().item())
    n = len(loader.dataset)
    return {"val_loss": sum(losses) / n, "val_ssim": sum(scores) / n}


def _tensorboard(run_dir: Path, enabled: bool):
    if not enabled:
        return None
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:  # optional dependency
        log.warning("tensorboard is not installed: no TensorBoard logs")
        return None
    return SummaryWriter(str(run_dir / "tb"))


@contextlib.contextmanager
def torch_settings(threads: int = 0, deterministic: bool = True):
    """Thread count and deterministic algorithms for a block; the previous values after it."""
    old = torch.get_num_threads(), torch.are_deterministic_algorithms_enabled()
    if threads:
        torch.set_num_threads(int(threads))
    torch.use_deterministic_algorithms(deterministic, warn_only=True)
    try:
        yield
    finally:
        torch.set_num_threads(old[0])
        torch.use_deterministic_algorithms(old[1])


def train(cfg: DictConfig, run_dir: Path | str) -> dict:
    """Train (or resume) the run in ``run_dir``; returns the final summary (also in
    ``history.json``)."""
    with torch_settings(int(cfg.train.threads)):
        return _train(cfg, Path(run_dir))


def _train(cfg: DictConfig, run_dir: Path) -> dict:
    t = cfg.train
    device = torch.device(t.device)
    parts, info = split_datasets(cfg.data)
    check_fits(cfg.model, info)
    ident = model_identity(cfg, info)

    torch.manual_seed(int(cfg.seed))
    basis = None
    front = str(cfg.model.front)
    if cfg.model.name == SUBSPACE or front == "lmmse":  # these models hold the analytic basis
        basis = analytic_matrix(info.corpus_config, cfg.data.spots, cfg.data.basis_cache)
    model = build_model(cfg.model, info.channels, info.size, info.cells, basis).to(device)
    ckpt_dir = run_dir / CHECKPOINTS
    last = ckpt_dir / "last.pt"
    resuming = bool(t.resume) and last.is_file()
    if front != "none" and not resuming:  # the front's statistics: the first training items
        fit_fronts(model, *fit_items(parts["train"], int(cfg.model.front_fit)))
    g = cfg.optim
    opt = torch.optim.Adam(
        model.parameters(), lr=float(g.lr), betas=tuple(g.betas), weight_decay=float(g.weight_decay)
    )
    loss_fn = MultiScaleLoss(
        cfg.loss.gamma, cfg.loss.beta, cfg.loss.alpha, cfg.loss.data_range, cfg.loss.sigma
    )
    sizes = output_sizes(info.size)

    start, history, best, bad = 0, [], -np.inf, 0
    if resuming:
        state = torch.load(last, map_location=device, weights_only=False)
        if state["identity"] != ident:
            raise ValueError(
                f"{last}: a checkpoint of another model or data shape; nothing was overwritten"
            )
        model.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        start, history, best, bad = state["epoch"], state["history"], state["best"], state["bad"]
        log.info("resuming %s at epoch %d", last, start)
    io.write_json(
        run_dir / "provenance.json",
        {
            "config": OmegaConf.to_container(cfg, resolve=True),
            "seed": int(cfg.seed),
            "data": asdict(info) | {"n": {k: len(v) for k, v in parts.items()}},
            "identity": ident,
            "versions": io.versions(),
            "git": io.git_state(),
            "resumed_at_epoch": start or None,
            "device": str(device),
            "threads": torch.get_num_threads(),
        },
    )
    val_loader = PaperLoader(
        parts["val"], batch_size=int(t.batch_size), num_workers=int(cfg.data.workers)
    )
    writer = _tensorboard(run_dir, bool(t.tensorboard))
    stopped = False
    for epoch in range(start, int(t.epochs)):
        if t.patience and bad >= int(t.patience):
            stopped = True
            break
        t0 = time.perf_counter()
        es = epoch_seed(cfg.seed, epoch)
        torch.manual_seed(es)
        gen = torch.Generator().manual_seed(es)
        loader = PaperLoader(
            parts["train"],
            batch_size=int(t.batch_size),
            shuffle=True,
            generator=gen,
            num_workers=int(cfg.data.workers),
        )
        st = stage(cfg.model, epoch)
        if st:
            model.freeze_autoencoder(st == 2)
        lr = learning_rate(g, epoch - stage_start(cfg.model, epoch))
        for group in opt.param_groups:
            group["lr"] = lr
        model.train()
        total, n = 0.0, 0
        desc = f"nlos-train: epoch {epoch + 1}/{int(t.epochs)}"
        with Progress(len(loader), desc, bool(cfg.get("progress", True)), "batch") as bar:
            for x, f in loader:
                x, f = x.to(device), f.to(device)
                loss = batch_loss(model, loss_fn, x, f, sizes, st, cfg.model.latent_weight)
                opt.zero_grad(set_to_none=True)
                loss.backward()
                opt.step()
                total, n = total + loss.item() * len(x), n + len(x)
                bar.update(1, loss=total / n)
        entry = {"epoch": epoch, "lr": lr, "train_loss": total / n} | ({"stage": st} if st else {})
        entry |= validate(model, val_loader, loss_fn, cfg, device) if len(parts["val"]) else {}
        entry["seconds"] = time.perf_counter() - t0
        history.append(entry)
        score = entry.get("val_ssim", -entry["train_loss"])
        if st == 1 or score > best + float(t.min_delta):  # stage 1: kept, not scored
            if st != 1:
                best, bad = score, 0
            save_checkpoint(
                ckpt_dir / "best.pt",
                {
                    "model": model.state_dict(),
                    "identity": ident,
                    "epoch": epoch + 1,
                    "val_ssim": entry.get("val_ssim"),
                },
            )
        else:
            bad += 1
        save_checkpoint(
            last,
            {
                "model": model.state_dict(),
                "optimizer": opt.state_dict(),
                "identity": ident,
                "epoch": epoch + 1,
                "history": history,
                "best": best,
                "bad": bad,
            },
        )
        io.write_json(run_dir / "history.json", history)
        if writer is not None:
            for k, v in entry.items():
                if k != "epoch":
                    writer.add_scalar(k, v, epoch)
            writer.flush()
        log.info(json.dumps(entry))
    if writer is not None:
        writer.close()
    return {
        "epochs": len(history),
        "stopped_early": stopped,
        "best_val_ssim": best if np.isfinite(best) and "val_ssim" in history[-1] else None,
        "history": history,
        "run_dir": str(run_dir),
        "data": info,
    }
