"""What several benchmarks share to score decoders: the paper's Table 1, the hand-made targets,
the Bayes reference's rows and one method's row on a set of stacks."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from nlos_learn.bayes.bound import problem, sampler_from, score
from nlos_learn.bayes.posterior import GaussianPosterior, sharp_mean
from nlos_learn.config import SamplerConfig
from nlos_learn.metrics import cell_values
from nlos_render.progress import Progress

ROOT = Path(__file__).resolve().parents[1]
PAPER = {  # Table 1 of the paper (simulated data): SSIM, PSNR dB, FPS
    "Ours (paper UNet)": (0.9193, 18.77, 14.16),
    "Chen et al. 2019": (0.8802, 17.89, 14.18),
    "NLOS-OT": (0.725, 17.29, 8.14),
}
# the paper's F and T and four more, 8x8, row 0 at the top (nlos-eval targets=<json> format)
HAND_MADE = ROOT / "conf" / "handmade_targets.json"


def hand_made() -> dict[str, np.ndarray]:
    return {k: np.array(v, dtype=np.float64) for k, v in json.loads(HAND_MADE.read_text()).items()}


def bayes_rows(stream, idx, cells) -> list[dict]:
    """The Bayes reference on the test targets ``idx`` of ``stream`` (its own corpus config)."""
    b = OmegaConf.structured(SamplerConfig())  # the defaults: lattice engine, 12 nats
    p = problem(stream.cfg, idx, basis_cache=stream.basis_cache)
    post = GaussianPosterior.from_stacks(p["A"], p["y"], p["var"], p["prior"])
    t0 = time.perf_counter()
    with Progress(len(idx), "bayes reference: targets") as bar:
        res = sampler_from(b).run(post, p["truth"], progress=lambda *_: bar.update(1))
    dt = (time.perf_counter() - t0) / len(idx)
    v = p["prior"].value
    rows = []
    named = (
        ("Bayes posterior mean", res.mean),
        ("Bayes MAP", res.map),
        ("Bayes sharp mean (cells of P(lit) < 0.5 dark)", sharp_mean(res.mean, v)),
    )
    for name, est in named:
        sc = score(est, v * p["truth"], cells, (256, 256))
        exact = np.all((est > 0.5 * v) == (p["truth"] > 0.5), axis=1)
        rows.append(
            {
                "method": name,
                "ssim": sc["ssim"],
                "psnr": sc["psnr"],
                "dataset_psnr": sc["dataset_psnr"],
                "exact": float(np.mean(exact)),
                "certified": f"{np.mean(res.certified):.3f}",
                "fps": f"({1 / dt:.1f}/s, 2 threads)",
                "better_than_truth": float(np.mean(res.better_than_truth)),
            }
        )
    return rows


def cell_scores(F: np.ndarray, T: np.ndarray, cells) -> dict:
    """{"exact", "ssim", "psnr", "dataset_psnr"} of (S, J) cell estimates against (S, J) binary
    truths: the fraction recovered exactly, and SSIM / PSNR at 256 px as nlos-eval scores them
    (``psnr`` the mean of the per-sample PSNRs, each exact estimate's floored at 60 dB;
    ``dataset_psnr`` the PSNR of the mean square error, which the posterior mean minimises)."""
    sc = score(F, T, cells, (256, 256))
    exact = float(np.mean(np.all((F > 0.5) == (T > 0.5), axis=1)))
    return {
        "exact": exact,
        "ssim": sc["ssim"],
        "psnr": sc["psnr"],
        "dataset_psnr": sc["dataset_psnr"],
    }


def paired_psnr(F: np.ndarray, G: np.ndarray, T: np.ndarray, cells, draws: int = 10_000) -> dict:
    """Two estimates (S, J) of the same targets T (S, J), G against F target by target:
    {"psnr_diff": the mean per-sample PSNR difference (dB), "psnr_ci": its 95% interval by the
    paired bootstrap (``draws`` resamples of the targets, seed 0), "dataset_psnr_diff" and
    "dataset_psnr_ci": the same for the PSNR of the mean square error}."""
    a, b = (score(X, T, cells, (256, 256))["per_sample_psnr"] for X in (F, G))
    a, b = np.asarray(a), np.asarray(b)
    mse_a, mse_b = 10.0 ** (-a / 10), 10.0 ** (-b / 10)  # data range 1
    pick = np.random.default_rng(0).integers(0, len(a), (draws, len(a)))
    per = (b - a)[pick].mean(1)
    ds = 10 * np.log10(mse_a[pick].mean(1) / mse_b[pick].mean(1))
    return {
        "psnr_diff": float(np.mean(b - a)),
        "psnr_ci": "[{:+.2f}, {:+.2f}]".format(*np.percentile(per, [2.5, 97.5])),
        "dataset_psnr_diff": float(10 * np.log10(mse_a.mean() / mse_b.mean())),
        "dataset_psnr_ci": "[{:+.2f}, {:+.2f}]".format(*np.percentile(ds, [2.5, 97.5])),
    }


def paired_exact(F: np.ndarray, G: np.ndarray, T: np.ndarray) -> dict:
    """Two decodes (S, J) of the same targets T (S, J) compared target by target (McNemar's
    exact test): {"gained": recovered by G only, "lost": by F only, "p": the two-sided
    binomial probability of so uneven a split of the discordant targets if neither light
    decoded better}."""
    from scipy.stats import binomtest

    a = np.all((F > 0.5) == (T > 0.5), axis=1)
    b = np.all((G > 0.5) == (T > 0.5), axis=1)
    gained, lost = int(np.sum(b & ~a)), int(np.sum(a & ~b))
    p = binomtest(gained, gained + lost).pvalue if gained + lost else 1.0
    return {"gained": gained, "lost": lost, "p": float(p)}


def method_row(name: str, method, items, cells, extra=None) -> tuple[dict, list]:
    """Score ``method`` (x (1, C, H, W) -> image) on ``items`` [(x, f)], timing every call."""
    preds, truth = [], []
    t0 = time.perf_counter()
    with Progress(len(items), f"{name}: stacks") as bar:
        for x, f in items:
            preds.append(cell_values(np.clip(method(x[None]), 0, 1), cells).reshape(-1))
            truth.append(f.numpy().reshape(-1))
            bar.update(1)
    fps = len(items) / (time.perf_counter() - t0)
    P, T = np.stack(preds), np.stack(truth)
    sc = score(P, T, cells, (256, 256))
    row = {
        "method": name,
        "ssim": sc["ssim"],
        "psnr": sc["psnr"],
        "dataset_psnr": sc["dataset_psnr"],
        "exact": float(np.mean(np.all((P > 0.5) == (T > 0.5), axis=1))),
        "certified": "-",
        "fps": f"{fps:.1f}",
    }
    return row | (extra or {}), list(P)
