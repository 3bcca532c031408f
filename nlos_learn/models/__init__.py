"""Reconstruction networks: the paper's UNet and the Chen et al. 2019 variant, NLOS-OT, the
SubspaceMLP; :func:`build_model` (``registry``) builds the one a config names."""

from nlos_learn.models.registry import build_model
from nlos_learn.models.unet import UNet

__all__ = ["UNet", "build_model"]
