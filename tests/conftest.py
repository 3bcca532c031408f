"""Shared fixtures: small scenes that keep the suite fast."""

from __future__ import annotations

import numpy as np
import pytest

from nlos_render.config import load
from nlos_render.transport.analytic import AnalyticTransport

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
    """A validated render config: 3x3 spots, 4x4 cells, 16x16 pixels, point spot; the
    three-bounce closed form (``transport.orders=0``, linear in f: the operator most tests
    check) unless ``overrides`` choose another transport or order."""
    three_bounce = {"transport.orders": 0} if "transport.kind" not in overrides else {}
    return load(**{**SMALL, **three_bounce, **overrides})


def bound_config(*overrides: str):
    """nlos-bound's composed config (conf/bound.yaml) with Hydra ``overrides``, not validated."""
    from hydra import compose, initialize_config_dir

    from nlos_learn.config import register_bound_configs
    from nlos_render.config import CONF_DIR

    register_bound_configs()
    with initialize_config_dir(config_dir=CONF_DIR, version_base="1.3"):
        return compose(config_name="bound", overrides=list(overrides))


def transport_for(cfg, **overrides) -> AnalyticTransport:
    """The config's transport with some ``transport.*`` values replaced."""
    return AnalyticTransport.from_config(cfg, **overrides)


@pytest.fixture
def rng():
    return np.random.default_rng(1234)
