"""Shared fixtures: small scenes that keep the suite fast."""

from __future__ import annotations

import numpy as np
import pytest

from nlos_render.config import load
from nlos_render.scene import Scene
from nlos_render.spot import SpotProfile
from nlos_render.transport import AnalyticTransport

SMALL = {
    "scene.camera.resolution": [16, 16],
    "scene.target.cells": [4, 4],
    "scene.scan.grid": [3, 3],
    "scene.laser.profile": "point",
    "noise.enabled": False,
    "target.min_units": 1,
    "target.max_units": 1,
}


def small_cfg(**overrides):
    """A validated render config: 3x3 spots, 4x4 cells, 16x16 pixels, point spot."""
    return load(**{**SMALL, **overrides})


def transport_for(cfg, **kw) -> AnalyticTransport:
    t = cfg.transport
    args = dict(
        form=t.form,
        dtype=t.dtype,
        cell_order=t.cell_order,
        pixel_order=t.pixel_order,
        spot_order=t.spot_order,
        K=t.K,
        target_phong=tuple(t.target_phong),
        wall_phong=tuple(t.wall_phong),
    )
    args.update(kw)
    return AnalyticTransport(
        Scene.from_config(cfg), SpotProfile.from_config(cfg.scene.laser), **args
    )


@pytest.fixture
def rng():
    return np.random.default_rng(1234)
