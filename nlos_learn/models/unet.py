"""The paper's UNet (Chen et al. 2023, Sec. 2.2.2) and the Chen et al. 2019 steady-state variant.

Input ``x`` (B, C, H, W): the dataset's paper layout, C = 3 L (each spot's image and its wall
x, y coordinates as constant planes). H and W must be multiples of 2^depth.

Encoder layer i = 1..depth: 4x4 conv, stride 2 -> (c_i, H / 2^i, W / 2^i), c_i = min(base 2^(i-1),
cap); InstanceNorm (affine) except on layer 1 and on any 1x1 map (InstanceNorm of one value is
undefined: the pix2pix reference drops it at the innermost layer); LeakyReLU(0.2).
Decoder layer i = depth..1: 4x4 transposed conv, stride 2 -> (c_{i-1}, H / 2^(i-1), ...), c_0 =
base; InstanceNorm; ReLU; optional dropout on the innermost ``dropout_layers``; its output is
concatenated with encoder layer i-1's (the skip) before decoder layer i-1.

``front`` (optional, ``model.front: standardize | lmmse``): :class:`nlos_learn.models.front.
StackFront` maps x to the standardised stack (plus the linear-MMSE estimate of f) before the
first layer.

Heads: a 1x1 conv on each of the last three decoder layers' outputs, at H/4, H/2 and H, then
``sigmoid`` (paper; f in [0, 1]), ``tanh`` (Chen et al. 2019's tanh heads, rescaled to [0, 1] as
(1 + tanh z) / 2, which is sigmoid(2z): the same function family, kept for fidelity) or
``identity``. ``forward`` returns the three predictions coarse to fine, each (B, 1, h, w).

The target at scale (h, w) is :func:`target_images`: f (rows, cols) nearest-upsampled to the
output grid (H, W) (each cell a block of H/rows x W/cols pixels; H must be a multiple of rows)
and area-averaged down to (h, w), which equals nearest upsampling of f when h is a multiple of
rows. The reconstruction is the finest prediction, (B, 1, H, W).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

HEADS = ("sigmoid", "tanh", "identity")
N_SCALES = 3  # prediction heads on the last three decoder layers: H/4, H/2, H
NLOS_OT = "nlos_ot"  # the model.name that builds NLOS-OT instead of a UNet
SUBSPACE = "subspace_mlp"  # the model.name that builds the physics-aware SubspaceMLP


def check_shape(size, depth: int) -> tuple[int, int]:
    """(H, W) of ``size``; ValueError unless depth >= 3 (the heads) and 2^depth divides both."""
    H, W = (int(v) for v in size)
    if depth < N_SCALES:
        raise ValueError(f"depth={depth}: needs >= {N_SCALES} (three prediction heads)")
    if H % 2**depth or W % 2**depth:
        raise ValueError(f"size={H}x{W}: must be a multiple of 2^depth = {2**depth}")
    return H, W


def channels(depth: int, base: int, cap: int) -> list[int]:
    """[c_0, ..., c_depth]: c_0 = base (the last decoder layer), c_i = min(base 2^(i-1), cap)."""
    return [base] + [min(base * 2 ** (i - 1), cap) for i in range(1, depth + 1)]


def down_block(c_in: int, c_out: int, norm: bool) -> nn.Sequential:
    """4x4 conv, stride 2 (halves H and W), InstanceNorm (affine) when ``norm``, LeakyReLU 0.2."""
    layers = [nn.Conv2d(c_in, c_out, 4, 2, 1)]
    if norm:
        layers.append(nn.InstanceNorm2d(c_out, affine=True))
    return nn.Sequential(*layers, nn.LeakyReLU(0.2))


def up_block(c_in: int, c_out: int, dropout: float = 0.0) -> nn.Sequential:
    """4x4 transposed conv, stride 2 (doubles H and W), InstanceNorm (affine), ReLU, dropout."""
    layers = [nn.ConvTranspose2d(c_in, c_out, 4, 2, 1), nn.InstanceNorm2d(c_out, affine=True)]
    layers.append(nn.ReLU())
    if dropout > 0:
        layers.append(nn.Dropout(dropout))
    return nn.Sequential(*layers)


def activate(head: str, z: torch.Tensor) -> torch.Tensor:
    """A head's output nonlinearity (one of :data:`HEADS`)."""
    if head == "sigmoid":
        return torch.sigmoid(z)
    if head == "tanh":
        return 0.5 * (1.0 + torch.tanh(z))
    return z


class UNet(nn.Module):
    """(B, in_channels, H, W) -> [(B, 1, H/4, W/4), (B, 1, H/2, W/2), (B, 1, H, W)]."""

    def __init__(
        self,
        in_channels: int,
        size: tuple[int, int],
        depth: int = 8,
        base: int = 64,
        cap: int = 512,
        head: str = "sigmoid",
        dropout: float = 0.0,
        dropout_layers: int = 3,
        front: nn.Module | None = None,
    ):
        super().__init__()
        H, W = check_shape(size, depth)
        if head not in HEADS:
            raise ValueError(f"head={head!r}: choose one of {list(HEADS)}")
        self.in_channels, self.size, self.depth, self.head = in_channels, (H, W), depth, head
        self.front = front  # x -> the first layer's input (models/front.py), or None: x itself
        first = in_channels if front is None else int(front.out_channels)
        c = channels(depth, base, cap)
        self.down = nn.ModuleList()
        for i in range(1, depth + 1):
            norm = i > 1 and not (H // 2**i == 1 and W // 2**i == 1)
            self.down.append(down_block(first if i == 1 else c[i - 1], c[i], norm))
        self.up = nn.ModuleList()  # up[i - 1] is decoder layer i
        for i in range(1, depth + 1):
            drop = dropout if i > depth - dropout_layers else 0.0
            self.up.append(up_block(c[i] if i == depth else 2 * c[i], c[i - 1], drop))
        self.heads = nn.ModuleList(nn.Conv2d(c[i - 1], 1, 1) for i in range(N_SCALES, 0, -1))

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        if x.shape[1:] != (self.in_channels, *self.size):
            raise ValueError(
                f"input {tuple(x.shape[1:])} does not match the model's "
                f"({self.in_channels}, {self.size[0]}, {self.size[1]})"
            )
        if self.front is not None:
            x = self.front(x)
        skips = []
        for layer in self.down:
            x = layer(x)
            skips.append(x)
        outs = []
        for i in range(self.depth, 0, -1):
            z = x if i == self.depth else torch.cat([x, skips[i - 1]], dim=1)
            x = self.up[i - 1](z)
            if i <= N_SCALES:
                outs.append(activate(self.head, self.heads[N_SCALES - i](x)))
        return outs  # coarse to fine

    def reconstruct(self, x: torch.Tensor) -> torch.Tensor:
        """The finest prediction (B, 1, H, W)."""
        return self.forward(x)[-1]


def target_images(f: torch.Tensor, sizes) -> list[torch.Tensor]:
    """f (B, 1, rows, cols) -> one image (B, 1, h, w) per (h, w) in ``sizes`` (the last is the
    full output grid): nearest upsampling to the finest size, then area averaging."""
    H, W = sizes[-1]
    rows, cols = f.shape[-2:]
    if H % rows or W % cols:
        raise ValueError(f"output {H}x{W} is not a multiple of the target's {rows}x{cols} cells")
    full = f.repeat_interleave(H // rows, dim=-2).repeat_interleave(W // cols, dim=-1)
    return [full if (h, w) == (H, W) else F.adaptive_avg_pool2d(full, (h, w)) for h, w in sizes]


def output_sizes(size: tuple[int, int]) -> list[tuple[int, int]]:
    """The three head sizes, coarse to fine, for an output grid ``size``."""
    H, W = size
    return [(H // 2**k, W // 2**k) for k in range(N_SCALES - 1, -1, -1)]
