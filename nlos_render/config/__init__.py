"""Typed configuration: Hydra structured configs, registered in the ConfigStore, and validation.

Every length is in metres, powers in watts, times in seconds, angles in degrees. Defaults are
the paper's long-range scene (Chen et al. 2023, Sec. 2.1 and 3.1); the geometry the paper leaves
open is chosen here and documented in docs/physics.md ("Default geometry").

Structural errors (a string where a float belongs, an unknown key) fail when Hydra composes the
config. Value errors (a negative size, NaN, a target behind the wall, an unknown glyph) are raised
by :func:`validate` as :class:`ConfigError`, whose message is one line naming the key and value.
"""

from __future__ import annotations

import copy
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig, OmegaConf, open_dict

from nlos_render.config.schema import (
    CONF_DIR,
    GLYPHS,
    KERNEL_SAMPLERS,
    AnalyticTransportConfig,
    AutoTransportConfig,
    BoardConfig,
    CameraConfig,
    GlyphTargetConfig,
    LaserConfig,
    MitsubaTransportConfig,
    MonteCarloConfig,
    NoiseConfig,
    OccluderConfig,
    PatternTargetConfig,
    RenderConfig,
    ScanConfig,
    SceneConfig,
    UnitsTargetConfig,
    WallConfig,
)
from nlos_render.config.validate import check_sample_count, validate
from nlos_render.errors import ConfigError, plain

__all__ = [
    "AnalyticTransportConfig",
    "AutoTransportConfig",
    "BoardConfig",
    "CONF_DIR",
    "CameraConfig",
    "ConfigError",
    "GLYPHS",
    "GlyphTargetConfig",
    "KERNEL_SAMPLERS",
    "LaserConfig",
    "MitsubaTransportConfig",
    "MonteCarloConfig",
    "NoiseConfig",
    "OccluderConfig",
    "PatternTargetConfig",
    "RenderConfig",
    "ScanConfig",
    "SceneConfig",
    "UnitsTargetConfig",
    "WallConfig",
    "check_sample_count",
    "load",
    "plain",
    "register_configs",
    "validate",
    "without_hydra",
]


def register_configs() -> None:
    """Register the schemas; the YAML files in ``conf/`` extend them."""
    cs = ConfigStore.instance()
    cs.store(name="render_schema", node=RenderConfig)
    cs.store(group="scene", name="schema", node=SceneConfig)
    cs.store(group="target", name="units_schema", node=UnitsTargetConfig)
    cs.store(group="target", name="glyph_schema", node=GlyphTargetConfig)
    cs.store(group="target", name="pattern_schema", node=PatternTargetConfig)
    cs.store(group="noise", name="schema", node=NoiseConfig)
    cs.store(group="transport", name="analytic_schema", node=AnalyticTransportConfig)
    cs.store(group="transport", name="mitsuba_schema", node=MitsubaTransportConfig)
    cs.store(group="transport", name="auto_schema", node=AutoTransportConfig)


_TARGET_SCHEMAS = {
    "units": UnitsTargetConfig,
    "glyph": GlyphTargetConfig,
    "pattern": PatternTargetConfig,
}
_TRANSPORT_SCHEMAS = {
    "analytic": AnalyticTransportConfig,
    "mitsuba": MitsubaTransportConfig,
    "auto": AutoTransportConfig,
}


def load(cfg: DictConfig | dict | RenderConfig | None = None, **overrides: Any) -> DictConfig:
    """A validated render config from a (partial) DictConfig/dict, without Hydra's CLI.

    ``overrides`` are dotted keys, e.g. ``load(**{"scene.target.distance": 1.0})``.
    Group nodes are typed by their ``kind``. Raises :class:`ConfigError`.
    """
    base = OmegaConf.structured(RenderConfig)
    base.scene = OmegaConf.structured(SceneConfig)
    base.noise = OmegaConf.structured(NoiseConfig)
    given = OmegaConf.create({} if cfg is None else OmegaConf.to_container(_as_dict(cfg)))
    for key, value in overrides.items():
        OmegaConf.update(given, key, value, force_add=True)
    given.pop("defaults", None)
    for group, schemas, default in (
        ("target", _TARGET_SCHEMAS, "units"),
        ("transport", _TRANSPORT_SCHEMAS, "analytic"),
    ):
        kind = OmegaConf.select(given, f"{group}.kind", default=default)
        if kind not in schemas:
            raise ConfigError(f"{group}.kind", kind, f"unknown; choose one of {sorted(schemas)}")
        base[group] = OmegaConf.structured(schemas[kind])
    merged = OmegaConf.merge(base, given)
    validate(merged)
    return merged


def without_hydra(config: DictConfig) -> DictConfig:
    """A copy of a Hydra-composed config without its ``hydra`` node (the task's config)."""
    task = copy.deepcopy(config)
    with open_dict(task):
        task.pop("hydra", None)
    return task


def _as_dict(cfg: Any) -> DictConfig:
    if isinstance(cfg, DictConfig):
        return cfg
    return OmegaConf.create(cfg) if isinstance(cfg, dict) else OmegaConf.structured(cfg)
