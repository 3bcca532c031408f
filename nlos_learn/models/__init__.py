"""Reconstruction networks: the paper's UNet and the Chen et al. 2019 variant."""

from nlos_learn.models.unet import UNet, build_model

__all__ = ["UNet", "build_model"]
