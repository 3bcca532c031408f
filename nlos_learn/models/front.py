"""A physics front end for image-input networks: the stack standardised pixel by pixel
(``model.front: standardize``), plus the linear-MMSE estimate of f as one more channel
(``model.front: lmmse``).

The paper's network sees radiance over the reference peak: in the attainable scene the stack's
values are ~0.01 with a per-pixel spread across targets of ~0.005, and what tells targets apart
is a ~10% modulation of each spot's smooth image, spread over the whole wall (the transport is
not local, so a convolution's receptive field does not line up with the cells it informs). The
front gives the network what a linear estimator already knows:

- ``x[3k]`` -> (x[3k] - m) / s, m and s (L', H, W) the per-pixel mean and standard deviation of
  the training stacks (the coordinate planes x[3k + 1], x[3k + 2] pass unchanged);
- one channel more: f_lmmse = mu + C A^T (A C A^T + sigma^2 I)^-1 (y - A mu) per cell,
  nearest-upsampled to (H, W); mu (J,) and C (J, J) the training targets' mean and covariance,
  A (M, J) the analytic basis scaled like x (:func:`nlos_learn.datasets.analytic_matrix`),
  sigma^2 this stack's own noise variance, from its residual outside range(A) (as the
  SubspaceMLP estimates it: no recorded gain, no truth).

With C = L L^T and L^T A^T A L = Q diag(lam) Q^T, f_lmmse = mu + L Q diag(1 / (lam + sigma^2))
Q^T L^T A^T (y - A mu): two (M, J) products per stack, in float64 (see models/subspace.py on
float32 rounding of weak components).

x (B, 3 L', H, W) -> (B, 3 L' + 1, H, W) (lmmse), (B, 3 L', H, W) (standardize).
"""

from __future__ import annotations

import torch
from torch import nn

from nlos_learn.models.unet import target_images

FRONTS = ("none", "standardize", "lmmse")
STD_FLOOR = 1e-6  # relative to the mean per-pixel std: pixels that never change stay finite


class StackFront(nn.Module):
    """Standardised stack plus (``lmmse``) the linear-MMSE channel; ``basis`` A (M, J) with
    M = L' H W, or None for zero buffers that a state dict fills (:meth:`fit` sets the
    statistics)."""

    def __init__(
        self,
        in_channels: int,
        size: tuple[int, int],
        cells: tuple[int, int],
        basis=None,
        lmmse: bool = True,
    ):
        super().__init__()
        H, W = (int(v) for v in size)
        rows, cols = (int(v) for v in cells)
        self.in_channels, self.size, self.cells = int(in_channels), (H, W), (rows, cols)
        self.lmmse_channel = bool(lmmse)
        self.out_channels = self.in_channels + int(self.lmmse_channel)
        self.images = self.in_channels // 3
        M, J = (self.images * H * W, rows * cols) if self.lmmse_channel else (0, 0)
        f64 = torch.float64
        if basis is None or not self.lmmse_channel:
            A = torch.zeros(M, J, dtype=f64)
        else:
            A = torch.as_tensor(basis, dtype=f64)
        if A.shape != (M, J):
            raise ValueError(f"basis {tuple(A.shape)}: expected (M, J) = ({M}, {J})")
        self.register_buffer("A", A.contiguous())
        self.register_buffer("U", torch.zeros(M, J, dtype=f64))  # orthonormal basis of range(A)
        self.register_buffer("mu", torch.zeros(J, dtype=f64))
        self.register_buffer("LQ", torch.zeros(J, J, dtype=f64))  # L Q
        self.register_buffer("AL_Q", torch.zeros(M, J, dtype=f64))  # A L Q
        self.register_buffer("lam", torch.ones(J, dtype=f64))
        self.register_buffer("y_mean", torch.zeros(self.images, H, W))
        self.register_buffer("y_std", torch.ones(self.images, H, W))

    @torch.no_grad()
    def fit(self, x: torch.Tensor, f: torch.Tensor) -> StackFront:
        """Set the statistics from training items: x (N, 3 L', H, W), f (N, 1, rows, cols)."""
        if len(x) < 2:
            raise ValueError(f"fit needs >= 2 training items, got {len(x)}")
        y = x[:, 0 : 3 * self.images : 3]
        self.y_mean.copy_(y.mean(0))
        sd = y.double().std(0)
        self.y_std.copy_(torch.clamp(sd, min=STD_FLOOR * float(sd.mean())).float())
        if not self.lmmse_channel:
            return self
        F = f.reshape(len(f), -1).double()
        J = F.shape[1]
        self.mu.copy_(F.mean(0))
        C = torch.cov(F.T).reshape(J, J) + 1e-6 * torch.eye(J, dtype=F.dtype)
        L = torch.linalg.cholesky(C)
        AL = self.A @ L
        lam, Q = torch.linalg.eigh(AL.T @ AL)
        self.lam.copy_(lam.clamp_min(0))
        self.LQ.copy_(L @ Q)
        self.AL_Q.copy_(AL @ Q)
        U, _, _ = torch.linalg.svd(self.A, full_matrices=False)
        self.U.copy_(U)
        return self

    def lmmse(self, x: torch.Tensor) -> torch.Tensor:
        """(B, J) float64: the linear-MMSE estimate of f from each stack, its own noise level."""
        y = x[:, 0 : 3 * self.images : 3].reshape(len(x), -1).double()
        M, J = self.A.shape
        r = y - (y @ self.U) @ self.U.T  # outside range(A): noise only
        var = ((r * r).sum(1) / (M - J)).clamp_min(1e-30)
        z = (y - self.mu @ self.A.T) @ self.AL_Q  # Q^T L^T A^T (y - A mu)
        return self.mu + (z / (self.lam + var[:, None])) @ self.LQ.T

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.shape[1:] != (self.in_channels, *self.size):
            raise ValueError(
                f"input {tuple(x.shape[1:])} does not match the front's "
                f"({self.in_channels}, {self.size[0]}, {self.size[1]})"
            )
        out = x.clone()
        out[:, 0 : 3 * self.images : 3] = (x[:, 0 : 3 * self.images : 3] - self.y_mean) / self.y_std
        if not self.lmmse_channel:
            return out
        f = self.lmmse(x).to(x.dtype).view(len(x), 1, *self.cells)
        return torch.cat([out, target_images(f, [self.size])[0]], dim=1)


def fit_items(dataset, n: int) -> tuple[torch.Tensor, torch.Tensor]:
    """The first ``n`` (x, f) items of a dataset, stacked (the front's training statistics)."""
    n = min(int(n), len(dataset))
    items = [dataset[k] for k in range(n)]
    return torch.stack([x for x, _ in items]), torch.stack([f for _, f in items])
