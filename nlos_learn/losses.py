"""SSIM in torch and the multi-scale reconstruction loss (Chen et al. 2023, Sec. 2.2.2).

:func:`ssim` equals scikit-image's ``structural_similarity(gaussian_weights=True, sigma=sigma,
use_sample_covariance=False, data_range=data_range)`` (tested to 1e-5): a normalised Gaussian
window of radius r = int(3.5 sigma + 0.5) (11 taps for sigma = 1.5), Wang et al.'s constants
C1 = (0.01 R)^2, C2 = (0.03 R)^2, the SSIM map over the positions where the window fits (what
scikit-image averages after cropping r pixels from each border), its mean per image.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

TRUNCATE = 3.5  # scikit-image's Gaussian truncation, in sigmas
K1, K2 = 0.01, 0.03


def window_radius(sigma: float) -> int:
    return int(TRUNCATE * sigma + 0.5)


def fitting_sigma(sigma: float, size: int) -> float:
    """``sigma`` if its window fits an image side of ``size`` px, else the largest sigma whose
    window does (radius (size - 1) // 2, sigma = radius / 3.5); raises for size < 3."""
    if 2 * window_radius(sigma) + 1 <= size:
        return sigma
    r = (size - 1) // 2
    if r < 1:
        raise ValueError(f"an image of side {size} px is too small for SSIM (needs >= 3)")
    return r / TRUNCATE


def _gauss(sigma: float, dtype, device) -> torch.Tensor:
    r = window_radius(sigma)
    t = torch.arange(-r, r + 1, dtype=torch.float64)
    g = torch.exp(-0.5 * (t / sigma) ** 2)
    return (g / g.sum()).to(dtype=dtype, device=device)


def ssim(x: torch.Tensor, y: torch.Tensor, data_range: float, sigma: float = 1.5) -> torch.Tensor:
    """Mean SSIM per image: x, y (B, C, H, W) -> (B,) (the mean over channels too).

    Raises ValueError when the window (2 int(3.5 sigma + 0.5) + 1 px) exceeds H or W, as
    scikit-image does; use :func:`fitting_sigma` to shrink it for small images."""
    if x.shape != y.shape or x.dim() != 4:
        raise ValueError(
            f"ssim needs two (B, C, H, W) tensors of one shape, got {x.shape}, {y.shape}"
        )
    if not data_range > 0:
        raise ValueError(f"data_range={data_range}: must be > 0")
    B, C, H, W = x.shape
    win = 2 * window_radius(sigma) + 1
    if win > min(H, W):
        raise ValueError(
            f"SSIM window {win} px (sigma {sigma}) exceeds the {H}x{W} image; "
            f"use sigma <= fitting_sigma(sigma, {min(H, W)})"
        )
    g = _gauss(sigma, x.dtype, x.device)
    kh, kw = g.view(1, 1, -1, 1), g.view(1, 1, 1, -1)

    def blur(t):  # separable 'valid' Gaussian filter over every channel
        t = t.reshape(-1, 1, *t.shape[-2:])
        return F.conv2d(F.conv2d(t, kh), kw)

    stacked = torch.cat([x, y, x * x, y * y, x * y], dim=1)  # (B, 5C, H, W)
    m = blur(stacked)
    mu_x, mu_y, xx, yy, xy = m.view(B, 5, C, *m.shape[-2:]).unbind(1)
    vx, vy, cxy = xx - mu_x * mu_x, yy - mu_y * mu_y, xy - mu_x * mu_y
    c1, c2 = (K1 * data_range) ** 2, (K2 * data_range) ** 2
    s = ((2 * mu_x * mu_y + c1) * (2 * cxy + c2)) / ((mu_x**2 + mu_y**2 + c1) * (vx + vy + c2))
    return s.mean(dim=(1, 2, 3))


class MultiScaleLoss(torch.nn.Module):
    """sum_k gamma_k MSE_k + alpha sum_k beta_k (1 - SSIM_k) over the scales k, coarse to fine
    (paper: gamma = beta = (0.6, 0.8, 1.0), alpha = 0.05; Chen et al. 2019: alpha = 0).

    SSIM_k uses sigma 1.5 (window 11) where it fits the scale's image, else the largest sigma
    that fits (:func:`fitting_sigma`; at the paper's 64/128/256 px every scale fits)."""

    def __init__(self, gamma, beta, alpha: float, data_range: float = 1.0, sigma: float = 1.5):
        super().__init__()
        if len(gamma) != len(beta):
            raise ValueError(f"gamma {list(gamma)} and beta {list(beta)} differ in length")
        self.gamma, self.beta = [float(v) for v in gamma], [float(v) for v in beta]
        self.alpha, self.data_range, self.sigma = float(alpha), float(data_range), float(sigma)

    def forward(self, preds: list[torch.Tensor], targets: list[torch.Tensor]) -> torch.Tensor:
        """preds, targets: lists of (B, 1, h_k, w_k), coarse to fine; a scalar (batch mean)."""
        if len(preds) != len(self.gamma) or len(targets) != len(preds):
            raise ValueError(f"{len(preds)} predictions, {len(self.gamma)} loss weights")
        total = preds[0].new_zeros(())
        for p, t, g, b in zip(preds, targets, self.gamma, self.beta, strict=True):
            total = total + g * F.mse_loss(p, t)
            if self.alpha and b:
                sig = fitting_sigma(self.sigma, min(p.shape[-2:]))
                total = total + self.alpha * b * (1 - ssim(p, t, self.data_range, sig).mean())
        return total
