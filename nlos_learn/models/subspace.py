"""A physics-aware reconstructor: the stack projected onto the analytic basis's singular
vectors, Wiener-filtered, then refined by an MLP trained on the corpus.

y = A f + n with A (M, J) = U diag(s) V^T (the analytic basis scaled like the network input,
:func:`nlos_learn.datasets.analytic_matrix`). Under white noise c = U^T y (J,) is a sufficient
statistic for f, so nothing is lost by dropping the other M - J directions; the residual
|y - U c|^2 estimates the noise variance sigma^2 (M - J) of this very stack. The Wiener
filter with a prior variance p per component gives w_i = s_i c_i / (s_i^2 + sigma^2 / p), in f
units (0 where the noise buries the component), and its reliability t_i = s_i^2 / (s_i^2 +
sigma^2 / p) in [0, 1]. The MLP maps (w, t) (2 J,) to the J cell logits; the heads are the cells
nearest-upsampled (and area-averaged) to the three output sizes, the UNet's contract. Cost per
stack: one (M, J) product and the MLP, so it runs at thousands of stacks per second on a CPU.
"""

from __future__ import annotations

import torch
from torch import nn

from nlos_learn.models.unet import HEADS, activate, output_sizes, target_images

FLOOR = 1e-6  # relative noise floor of sigma: clean stacks stay stable

# The projection runs in float64. In float32 the weak components c_i = U_i^T y (s_i / s_1 down
# to ~1e-6 at cond(A) ~ 1e5) are of the order of y's rounding error, so which BLAS kernel
# summed them (it differs with the batch size and between CPUs: AVX2 vs AVX-512) changed the
# outputs by ~4e-4 (measured on a clean 4x4-cell stack); in float64 the same rounding is
# ~1e-16 relative and the outputs agree to float32 rounding.


class SubspaceMLP(nn.Module):
    """(B, C, H, W) paper-layout stacks -> [(B, 1, H/4, W/4), (B, 1, H/2, W/2), (B, 1, H, W)].

    ``basis``: A (M, J), M = L' H W with L' = C // 3 images x[:, 0:3L':3]; None builds zero
    buffers of that shape (load_state_dict fills them)."""

    def __init__(
        self,
        in_channels: int,
        size: tuple[int, int],
        cells: tuple[int, int],
        basis=None,
        hidden: int = 512,
        layers: int = 3,
        prior_var: float = 0.2,
        head: str = "sigmoid",
    ):
        super().__init__()
        H, W = (int(v) for v in size)
        rows, cols = (int(v) for v in cells)
        if H % rows or W % cols:
            raise ValueError(f"size={H}x{W}: not a multiple of the {rows}x{cols} cells")
        if head not in HEADS:
            raise ValueError(f"head={head!r}: choose one of {list(HEADS)}")
        self.in_channels, self.size, self.cells, self.head = in_channels, (H, W), (rows, cols), head
        self.images = in_channels // 3
        M, J = self.images * H * W, rows * cols
        U, s = torch.zeros(M, J, dtype=torch.float64), torch.ones(J, dtype=torch.float64)
        if basis is not None:
            A = torch.as_tensor(basis, dtype=torch.float64)
            if A.shape != (M, J):
                raise ValueError(f"basis {tuple(A.shape)}: expected (M, J) = ({M}, {J})")
            U64, s64, Vt64 = torch.linalg.svd(A, full_matrices=False)
            # row-major like the zero buffers a state dict is loaded into: the same BLAS path
            U, s = U64.contiguous(), s64
            self.register_buffer("Vt", Vt64.contiguous())
        else:
            self.register_buffer("Vt", torch.eye(J, dtype=torch.float64))
        self.register_buffer("U", U)
        self.register_buffer("s", s)
        self.prior_var = float(prior_var)
        widths = [2 * J] + [int(hidden)] * int(layers)
        mlp: list[nn.Module] = []
        for a, b in zip(widths[:-1], widths[1:], strict=True):
            mlp += [nn.Linear(a, b), nn.ReLU()]
        mlp.append(nn.Linear(widths[-1], J))
        self.mlp = nn.Sequential(*mlp)

    def features(self, x: torch.Tensor) -> torch.Tensor:
        """(B, 2 J): Wiener coefficients w (rotated back to cells by V) and reliabilities t."""
        if x.shape[1:] != (self.in_channels, *self.size):
            raise ValueError(
                f"input {tuple(x.shape[1:])} does not match the model's "
                f"({self.in_channels}, {self.size[0]}, {self.size[1]})"
            )
        y = x[:, 0 : 3 * self.images : 3].reshape(len(x), -1).double()
        c = y @ self.U
        M, J = self.U.shape
        r = y - c @ self.U.T  # the part of y outside range(A): noise only (no cancellation
        var = (r * r).sum(1) / (M - J)  # as in |y|^2 - |c|^2): sigma^2
        var = torch.maximum(var, (FLOOR**2) * (y * y).mean(1)).clamp_min(1e-30)
        s2 = self.s * self.s
        denom = s2 + var[:, None] / self.prior_var
        w = (self.s * c / denom) @ self.Vt  # the Wiener estimate of f (B, J), cell order
        return torch.cat([w, s2 / denom], dim=1).to(x.dtype)

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        z = activate(self.head, self.mlp(self.features(x)))
        f = z.view(len(x), 1, *self.cells)
        return target_images(f, output_sizes(self.size))

    def reconstruct(self, x: torch.Tensor) -> torch.Tensor:
        return self.forward(x)[-1]
