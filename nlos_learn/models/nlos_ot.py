"""NLOS-OT (Geng et al., "Passive non-line-of-sight imaging using optimal transport", IEEE TIP
2022) in the UNet's harness: an autoencoder of target images whose latent space a second encoder
learns to reach from the stack.

- ``target_encoder``: target image (B, 1, H, W) -> latent z (B, latent, H / 2^depth, W / 2^depth)
  (a vector of ``latent`` values when H = W = 2^depth, as at the presets' sizes).
- ``decoder``: z -> the three predictions coarse to fine, (B, 1, H/4, W/4), (B, 1, H/2, W/2),
  (B, 1, H, W), sigmoid heads: the contract of :meth:`UNet.forward`.
- ``stack_encoder``: stack input x (B, C, H, W) (the dataset's paper layout) -> z.

Encoders are ``depth`` 4x4 stride-2 convs (the UNet's :func:`down_block`: channels doubling from
``base`` to ``cap``, InstanceNorm except on the first layer and on 1x1 maps, LeakyReLU 0.2) and a
1x1 conv to ``latent`` channels (linear: z is unbounded). The decoder is ``depth`` 4x4 stride-2
transposed convs (:func:`up_block`, no skips: everything passes through z) with a 1x1-conv head on
each of the last three. ``forward(x) = decoder(stack_encoder(x))``, so evaluation, FPS and
``load_model`` treat it as any model. Training in two stages is in :mod:`nlos_learn.train`.
This is a plain autoencoder, not the paper's IntroVAE blocks.
"""

from __future__ import annotations

import torch
from torch import nn

from nlos_learn.models.unet import N_SCALES, activate, channels, check_shape, down_block, up_block


class ConvEncoder(nn.Module):
    """(B, c_in, H, W) -> (B, latent, H / 2^depth, W / 2^depth)."""

    def __init__(
        self, c_in: int, size: tuple[int, int], depth: int, base: int, cap: int, latent: int
    ):
        super().__init__()
        H, W = size
        c = channels(depth, base, cap)
        self.blocks = nn.Sequential(
            *(
                down_block(c_in if i == 1 else c[i - 1], c[i], i > 1 and (H >> i, W >> i) != (1, 1))
                for i in range(1, depth + 1)
            )
        )
        self.to_latent = nn.Conv2d(c[depth], latent, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.to_latent(self.blocks(x))


class Decoder(nn.Module):
    """(B, latent, H / 2^depth, W / 2^depth) -> the three predictions, coarse to fine."""

    def __init__(self, depth: int, base: int, cap: int, latent: int):
        super().__init__()
        c = channels(depth, base, cap)
        # up[k] is decoder layer i = depth - k: c_i (latent for the first) -> c_{i-1}, doubling H, W
        self.up = nn.ModuleList(
            up_block(latent if i == depth else c[i], c[i - 1]) for i in range(depth, 0, -1)
        )
        self.heads = nn.ModuleList(nn.Conv2d(c[i - 1], 1, 1) for i in range(N_SCALES, 0, -1))

    def forward(self, z: torch.Tensor) -> list[torch.Tensor]:
        outs = []
        for k, layer in enumerate(self.up):
            z = layer(z)
            head = k - (len(self.up) - N_SCALES)  # the last three layers carry a head
            if head >= 0:
                outs.append(activate("sigmoid", self.heads[head](z)))
        return outs  # coarse to fine


class NLOSOT(nn.Module):
    """(B, in_channels, H, W) -> [(B, 1, H/4, W/4), (B, 1, H/2, W/2), (B, 1, H, W)] through the
    target autoencoder's latent space."""

    def __init__(
        self,
        in_channels: int,
        size: tuple[int, int],
        depth: int = 8,
        base: int = 64,
        cap: int = 512,
        latent: int = 256,
        front: nn.Module | None = None,
    ):
        super().__init__()
        H, W = check_shape(size, depth)
        if latent < 1:
            raise ValueError(f"latent={latent}: must be >= 1")
        self.in_channels, self.size, self.depth = in_channels, (H, W), depth
        self.target_encoder = ConvEncoder(1, (H, W), depth, base, cap, latent)
        self.decoder = Decoder(depth, base, cap, latent)
        if front is None:
            self.stack_encoder = ConvEncoder(in_channels, (H, W), depth, base, cap, latent)
        else:  # the physics front (models/front.py) ahead of the stack encoder
            encoder = ConvEncoder(int(front.out_channels), (H, W), depth, base, cap, latent)
            self.stack_encoder = nn.Sequential(front, encoder)

    def _check(self, x: torch.Tensor, c: int) -> None:
        if x.shape[1:] != (c, *self.size):
            raise ValueError(
                f"input {tuple(x.shape[1:])} does not match the model's "
                f"({c}, {self.size[0]}, {self.size[1]})"
            )

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        self._check(x, self.in_channels)
        return self.decoder(self.stack_encoder(x))

    def autoencode(self, f_img: torch.Tensor) -> list[torch.Tensor]:
        """Target image (B, 1, H, W) -> its three reconstructions through z, coarse to fine."""
        self._check(f_img, 1)
        return self.decoder(self.target_encoder(f_img))

    def autoencoder_parameters(self):
        """The parameters stage 1 trains and stage 2 freezes (target encoder and decoder)."""
        return [*self.target_encoder.parameters(), *self.decoder.parameters()]

    def freeze_autoencoder(self, frozen: bool = True) -> None:
        """requires_grad = not frozen on :meth:`autoencoder_parameters`."""
        for p in self.autoencoder_parameters():
            p.requires_grad_(not frozen)

    def reconstruct(self, x: torch.Tensor) -> torch.Tensor:
        """The finest prediction (B, 1, H, W)."""
        return self.forward(x)[-1]
