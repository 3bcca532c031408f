"""Typed config of ``nlos-generate``: the render config plus a ``corpus`` node, and its checks.

The ``corpus`` group (``conf/corpus/*.yaml``) holds presets in Hydra's experiment style
(``# @package _global_``): a preset may also choose the target and the board's cell grid.
Value errors raise :class:`nlos_render.config.ConfigError` (one line naming key and value).
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig, OmegaConf

from nlos_render.config import (
    CONF_DIR,
    ConfigError,
    MonteCarloConfig,
    NoiseConfig,
    SceneConfig,
    plain,
    register_configs,
    validate,
)
from nlos_render.corpus.checksums import ALGORITHMS

START_METHODS = ("auto", "fork", "spawn")  # corpus.start_method: how shard workers start

# Keys that say how a corpus is produced, not what it holds: excluded from the config hash
# and from the run directory name, so every shard job of one corpus agrees on both.
EXECUTION_KEYS = (
    "corpus.job",
    "corpus.workers",
    "corpus.start_method",
    "corpus.shards_per_job",
    "corpus.verify",
    "corpus.repair",
    "corpus.checksum",
    "corpus.basis_cache",
    "transport.threads",
    "render.threads",
    "progress",
)


@dataclass
class SplitConfig:
    """train/val/test split: ``test`` samples, the rest split ``train_val`` (ratio)."""

    test: int = 400
    train_val: list[float] = field(default_factory=lambda: [4.0, 1.0])  # paper: 4:1


@dataclass
class AugmentConfig:
    """Glyph corpora: per-sample pose drawn uniformly from these [lo, hi] ranges."""

    rotation: list[float] = field(default_factory=lambda: [-15.0, 15.0])  # degrees, CCW
    shift: list[float] = field(default_factory=lambda: [-0.1, 0.1])  # fraction of the board
    height: list[float] = field(default_factory=lambda: [0.6, 0.85])  # fraction of board height


@dataclass
class CorpusConfig:
    """A synthetic corpus: ``n`` samples in shards of ``shard_size`` (zarr v3, one chunk per
    sample). Stacks are stored as ``dtype``; float16 values are radiance x a power-of-two
    ``scale`` (in the array's attrs) that keeps them clear of the subnormal range."""

    name: str = "units_paper"
    n: int = 10_000
    shard_size: int = 64  # samples per shard file (one chunk per sample)
    dtype: str = "float16"  # stored dtype of y (and y_clean): float16 or float32
    store_clean: bool = False  # also store y_clean (the stack before noise)
    compression: str = "none"  # y, y_clean: "none" or "zstd" (f is always zstd)
    # How y_clean = A f is made: "basis" (analytic only: the basis once, then a fixed-order sum
    # over lit cells per sample), "render" (the transport per sample), "auto" (basis when it is
    # analytic and the basis fits in basis_max_bytes).
    compose: str = "auto"
    # Basis-composed corpora: compose from the basis's rank-r factors U V instead of summing it
    # (nlos_render/transport/basis_factors.py: r the least rank that keeps every cell's stack
    # within factor_tol x the basis peak; at 256 px 3x faster, the 420 MB basis as 8.6 MB);
    # null: sum the basis itself; "auto" (the default): 1e-6 where the three-bounce basis has
    # such factors and no calibration spread is drawn, else the basis (the manifest's
    # composition says which and why). Left out of the config hash while null.
    factor_tol: Any = "auto"
    basis_max_bytes: int = 4_000_000_000
    basis_cache: str = "~/.cache/nlos/basis"  # bases keyed by the transport-relevant config
    split: SplitConfig = field(default_factory=SplitConfig)
    augment: AugmentConfig = field(default_factory=AugmentConfig)
    # Execution (not part of the corpus identity):
    job: int | None = None  # noqa: UP007  this process's job; None: every pending shard
    shards_per_job: int = 1  # shards per job when ``job`` is set
    # processes writing shards at once (each one torch thread), 0: one per usable CPU core;
    # the bytes are the same for any count
    workers: int = 0
    # how the workers start: "fork" (copies of this process, its sampler and calibrated
    # exposure inherited: ~2.5 s sooner at 256 px), "spawn" (fresh interpreters that build
    # their own) or "auto" (fork on Linux for a basis-composed corpus, else spawn)
    start_method: str = "auto"
    verify: bool = True  # on resume, check done shards' checksums before skipping them
    repair: bool = False  # regenerate shards whose checksum fails instead of stopping
    # the files' checksums in the done-markers and the manifest: "blake3" (the default; b3sum
    # checks them; ~4x faster, ~1.8 ms less a 256 px sample here) or "sha256" (sha256sum):
    # nlos_render/corpus/checksums.py
    checksum: str = "blake3"


# the offsets of a calibration spread, in the order params/calibration stores them
CALIBRATION_OFFSETS = ("distance", "yaw", "pitch", "gain", "spot_width")


@dataclass
class CalibrationConfig:
    """Half-widths of the uniform calibration spread drawn per sample (all 0: none)."""

    distance: float = 0.0  # m, added to scene.target.distance
    yaw: float = 0.0  # degrees, added to scene.target.yaw
    pitch: float = 0.0  # degrees, added to scene.target.pitch
    gain: float = 0.0  # fraction: the stack x (1 + offset), as a laser that much stronger
    spot_width: float = 0.0  # fraction: scene.laser.wavelength x (1 + offset)


def spread_of(cfg: DictConfig) -> dict[str, float]:
    """The config's nonzero spreads, by offset name (empty: no calibration spread)."""
    c = cfg.get("calibration")
    if c is None:
        return {}
    return {k: float(c[k]) for k in CALIBRATION_OFFSETS if float(c[k]) != 0.0}


def validate_spread(cfg: DictConfig) -> None:
    """Spreads >= 0, smaller than what they perturb; the three-bounce closed form only."""
    spread = spread_of(cfg)
    for key, s in spread.items():
        if not math.isfinite(s) or s < 0:
            raise ConfigError(f"calibration.{key}", s, "must be a finite half-width >= 0")
    if not spread:
        return
    d = float(cfg.scene.target.distance)
    if spread.get("distance", 0.0) >= d:
        raise ConfigError(
            "calibration.distance", spread["distance"], f"must be below the board's distance {d}"
        )
    for key in ("gain", "spot_width"):
        if spread.get(key, 0.0) >= 1.0:
            raise ConfigError(f"calibration.{key}", spread[key], "must be below 1 (a fraction)")
    if cfg.transport.kind != "analytic" or int(cfg.transport.get("orders", 0)) != 0:
        raise ConfigError(
            "calibration",
            spread,
            "a calibration spread needs transport=analytic with transport.orders=0 "
            "(its stacks are composed from three-bounce bases): add transport.orders=0",
        )


@dataclass
class GenerateConfig:
    """Top-level config of ``nlos-generate``."""

    scene: SceneConfig = MISSING
    target: Any = MISSING
    noise: NoiseConfig = MISSING
    transport: Any = MISSING
    render: MonteCarloConfig = field(default_factory=MonteCarloConfig)
    corpus: CorpusConfig = field(default_factory=CorpusConfig)
    # the calibration spread drawn per sample (conf/calibration: none, user)
    calibration: CalibrationConfig = field(default_factory=CalibrationConfig)
    seed: int = 0
    progress: bool = True  # a bar on a terminal, a line per 10% otherwise (not in the hash)


def register_generate_configs() -> None:
    """The render schemas plus the generate schema."""
    register_configs()
    ConfigStore.instance().store(name="generate_schema", node=GenerateConfig)


def compose(overrides: list[str] | tuple[str, ...] = ()) -> DictConfig:
    """The validated task config ``nlos-generate <overrides>`` would run (no Hydra node)."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    register_generate_configs()
    GlobalHydra.instance().clear()
    with initialize_config_dir(version_base="1.3", config_dir=CONF_DIR):
        cfg = hydra_compose(config_name="generate", overrides=list(overrides))
    validate_generate(cfg)
    return cfg


def identity(cfg: DictConfig) -> dict:
    """The resolved config without its execution keys: what the corpus's bytes depend on."""
    task = OmegaConf.to_container(cfg, resolve=True)
    task.pop("hydra", None)
    for key in EXECUTION_KEYS:
        node = task
        *parents, leaf = key.split(".")
        for p in parents:
            node = node.get(p, {})
        node.pop(leaf, None)
    if task.get("corpus", {}).get("factor_tol", 0) is None:  # corpora from before the key
        task["corpus"].pop("factor_tol")
    if not any(task.get("calibration", {}).values()):  # no spread: as before the group
        task.pop("calibration", None)
    return task


def config_hash(cfg: DictConfig) -> str:
    """sha256 of the canonical JSON of :func:`identity`."""
    return hashlib.sha256(_canonical(identity(cfg))).hexdigest()


def transport_key(cfg: DictConfig) -> str:
    """sha256 of what the basis depends on: the scene (less camera noise settings, and for the
    closed form the occluder, which it ignores) and the transport (less threads); a path-traced
    basis also on its Monte Carlo settings and seed, a radiosity one (orders != 0) on its
    quadrature."""
    scene = OmegaConf.to_container(cfg.scene, resolve=True)
    for k in ("aperture_diameter", "exposure", "quantum_efficiency", "transmission"):
        scene["camera"].pop(k, None)
    transport = OmegaConf.to_container(cfg.transport, resolve=True)
    for k in ("threads", "report_conditioning"):
        transport.pop(k, None)
    payload = {"scene": scene, "transport": transport}
    if cfg.transport.kind == "mitsuba":
        render = OmegaConf.to_container(cfg.render, resolve=True)
        render.pop("threads", None)
        payload.update(render=render, seed=int(cfg.seed))
    elif not cfg.transport.get("orders", 0):  # the three-bounce form ignores the occluder
        scene.pop("occluder", None)
    else:  # the radiosity system's quadrature shapes the basis too
        from nlos_render.transport.interreflection import quadrature_meta

        payload["radiosity_quadrature"] = quadrature_meta()
    return hashlib.sha256(_canonical(payload)).hexdigest()


def _canonical(obj) -> bytes:
    return json.dumps(obj, sort_keys=True, separators=(",", ":")).encode()


# --------------------------------------------------------------------------------------------
def validate_generate(cfg: DictConfig) -> None:
    """Check a composed generate config; raise :class:`ConfigError` on the first bad value."""
    validate(cfg)
    validate_spread(cfg)
    c = cfg.corpus
    if not c.name or any(ch in c.name for ch in "/\\"):
        raise ConfigError("corpus.name", c.name, "needs a non-empty name without slashes")
    for key in (
        "corpus.n",
        "corpus.shard_size",
        "corpus.shards_per_job",
        "corpus.basis_max_bytes",
    ):
        if OmegaConf.select(cfg, key) <= 0:
            raise ConfigError(key, OmegaConf.select(cfg, key), "must be > 0")
    if c.workers < 0:
        raise ConfigError("corpus.workers", c.workers, "must be >= 0 (0: one per CPU core)")
    if c.dtype not in ("float16", "float32"):
        raise ConfigError("corpus.dtype", c.dtype, "choose one of ['float16', 'float32']")
    if c.compression not in ("none", "zstd"):
        raise ConfigError("corpus.compression", c.compression, "choose one of ['none', 'zstd']")
    if c.start_method not in START_METHODS:
        raise ConfigError(
            "corpus.start_method", c.start_method, f"choose one of {list(START_METHODS)}"
        )
    if c.checksum not in ALGORITHMS:
        raise ConfigError("corpus.checksum", c.checksum, f"choose one of {list(ALGORITHMS)}")
    if c.compose not in ("auto", "basis", "render"):
        raise ConfigError("corpus.compose", c.compose, "choose one of ['auto', 'basis', 'render']")
    tol = c.get("factor_tol")
    if tol == "auto":
        tol = None  # applied where it can be (Sampler)
    elif tol is not None and (
        isinstance(tol, (bool, str)) or not isinstance(tol, (int, float)) or not 0 < tol <= 1e-2
    ):
        raise ConfigError("corpus.factor_tol", tol, "must be auto, lie in (0, 1e-2], or null")
    if tol is not None and c.compose == "render":
        raise ConfigError("corpus.factor_tol", tol, "needs corpus.compose=basis or auto")
    if c.compose == "basis" and cfg.transport.kind != "analytic":
        raise ConfigError(
            "corpus.compose", c.compose, f"needs transport.kind=analytic, not {cfg.transport.kind}"
        )
    if cfg.target.kind not in ("units", "glyph"):
        raise ConfigError(
            "target.kind", cfg.target.kind, "a corpus draws units or glyph targets per sample"
        )
    if not 0 <= c.split.test <= c.n:
        raise ConfigError("corpus.split.test", c.split.test, f"must lie in [0, corpus.n={c.n}]")
    tv = plain(c.split.train_val)
    if len(tv) != 2 or min(tv) < 0 or sum(tv) <= 0:
        raise ConfigError("corpus.split.train_val", tv, "needs two ratios >= 0, not both 0")
    for key in ("rotation", "shift", "height"):
        lo_hi = plain(c.augment[key])
        if len(lo_hi) != 2 or lo_hi[0] > lo_hi[1] or not all(map(math.isfinite, lo_hi)):
            raise ConfigError(f"corpus.augment.{key}", lo_hi, "needs [lo, hi] with lo <= hi")
    if c.augment.height[0] <= 0:
        raise ConfigError("corpus.augment.height", plain(c.augment.height), "must be > 0")
    n_shards = math.ceil(c.n / c.shard_size)
    if c.job is not None and not 0 <= c.job * c.shards_per_job < n_shards:
        raise ConfigError(
            "corpus.job",
            c.job,
            f"the corpus has {n_shards} shards, {c.shards_per_job} per job: "
            f"jobs 0..{math.ceil(n_shards / c.shards_per_job) - 1}",
        )
