"""Image scores shared by nlos-eval and nlos-bound: scikit-image SSIM and PSNR (data range 1),
the per-sample PSNR with a floored MSE, the dataset PSNR, exact recovery."""

from __future__ import annotations

import numpy as np
from skimage.metrics import peak_signal_noise_ratio, structural_similarity

from nlos_learn.losses import fitting_sigma

MSE_FLOOR = 1e-6  # per-sample PSNR: an exact reconstruction counts 60 dB, not inf


def floored_psnr(mse: float) -> float:
    """PSNR (dB, data range 1) of an MSE floored at MSE_FLOOR: at most 60 dB."""
    return float(-10.0 * np.log10(max(float(mse), MSE_FLOOR)))


def cell_values(image: np.ndarray, cells) -> np.ndarray:
    """(H, W) image -> (rows, cols) means over each cell's pixels."""
    rows, cols = (int(v) for v in cells)
    H, W = image.shape
    return image.reshape(rows, H // rows, cols, W // cols).mean(axis=(1, 3))


def summary_scores(rows: list[dict]) -> dict:
    """Means over per-sample rows (ssim, mse, exact): SSIM, the mean per-sample PSNR (MSE
    floored at 1e-6), the PSNR of the mean MSE, the exact-recovery rate."""
    ssims = np.array([r["ssim"] for r in rows])
    psnrs = np.array([floored_psnr(r["mse"]) for r in rows])
    return {
        "ssim_mean": float(ssims.mean()),
        "ssim_std": float(ssims.std()),
        "psnr_mean": float(psnrs.mean()),
        "psnr_std": float(psnrs.std()),
        "dataset_psnr": floored_psnr(np.mean([r["mse"] for r in rows])),
        "exact_rate": float(np.mean([bool(r["exact"]) for r in rows])),
    }


def image_metrics(pred: np.ndarray, target: np.ndarray) -> dict:
    """SSIM and PSNR (dB) of two (H, W) images in [0, 1], data_range 1, and their MSE."""
    sigma = fitting_sigma(1.5, min(target.shape))
    s = structural_similarity(
        pred,
        target,
        gaussian_weights=True,
        sigma=sigma,
        use_sample_covariance=False,
        data_range=1.0,
    )
    mse = float(np.mean((pred - target) ** 2))
    psnr = float(peak_signal_noise_ratio(target, pred, data_range=1.0)) if mse > 0 else float("inf")
    return {"ssim": float(s), "psnr": psnr, "mse": mse}


def upsample(image: np.ndarray, size) -> np.ndarray:
    """(h, w) -> ``size`` (H, W) by pixel repetition; H, W multiples of h, w."""
    (h, w), (H, W) = image.shape, tuple(int(v) for v in size)
    if H % h or W % w:
        raise ValueError(f"metric_size {H}x{W} is not a multiple of the {h}x{w} image grid")
    return image.repeat(H // h, axis=0).repeat(W // w, axis=1)
