"""Value checks of a composed render config; each failure a one-line :class:`ConfigError`
naming the key and value."""

from __future__ import annotations

import math
from typing import Any

from omegaconf import DictConfig, OmegaConf

from nlos_render.config.schema import GLYPHS, KERNEL_SAMPLERS
from nlos_render.errors import ConfigError, plain


def _finite(key: str, value: Any) -> None:
    if isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(key, value, "must be finite")


def _walk_finite(node: Any, prefix: str) -> None:
    if isinstance(node, dict):
        for k, v in node.items():
            _walk_finite(v, f"{prefix}.{k}" if prefix else str(k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            _walk_finite(v, f"{prefix}[{i}]")
    else:
        _finite(prefix, node)


def _positive(cfg: DictConfig, key: str) -> None:
    value = OmegaConf.select(cfg, key)
    values = list(value) if not isinstance(value, int | float) else [value]
    if any(v <= 0 for v in values):
        raise ConfigError(key, plain(value), "must be > 0")


def _in_range(cfg: DictConfig, key: str, lo: float, hi: float) -> None:
    value = OmegaConf.select(cfg, key)
    values = list(value) if not isinstance(value, int | float) else [value]
    if any(not lo <= v <= hi for v in values):
        raise ConfigError(key, plain(value), f"must lie in [{lo}, {hi}]")


def _length(cfg: DictConfig, key: str, n: int) -> None:
    value = OmegaConf.select(cfg, key)
    if len(value) != n:
        raise ConfigError(key, plain(value), f"needs {n} entries")


def _choice(cfg: DictConfig, key: str, choices: tuple[str, ...]) -> None:
    value = OmegaConf.select(cfg, key)
    if value not in choices:
        raise ConfigError(key, value, f"choose one of {list(choices)}")


def validate(cfg: DictConfig) -> None:
    """Check every value of a composed render config; raise :class:`ConfigError` on the first."""
    _walk_finite(OmegaConf.to_container(cfg, resolve=True), "")
    for key, n in (
        ("scene.camera.position", 3),
        ("scene.camera.fov_center", 2),
        ("scene.camera.fov_size", 2),
        ("scene.camera.resolution", 2),
        ("scene.laser.position", 3),
        ("scene.scan.grid", 2),
        ("scene.scan.spacing", 2),
        ("scene.scan.center", 2),
        ("scene.target.center", 2),
        ("scene.target.size", 2),
        ("scene.target.cells", 2),
        ("scene.occluder.center", 3),
        ("scene.occluder.size", 2),
    ):
        _length(cfg, key, n)
    for key in (
        "scene.wall.width",
        "scene.wall.height",
        "scene.camera.fov_size",
        "scene.camera.resolution",
        "scene.camera.binning",
        "scene.camera.aperture_diameter",
        "scene.camera.exposure",
        "scene.camera.quantum_efficiency",
        "scene.camera.transmission",
        "scene.laser.power",
        "scene.laser.wavelength",
        "scene.laser.waist_radius",
        "scene.laser.aperture_diameter",
        "scene.laser.spot_window",
        "scene.scan.grid",
        "scene.scan.spacing",
        "scene.target.size",
        "scene.target.cells",
        "scene.target.albedo",
        "scene.occluder.size",
    ):
        _positive(cfg, key)
    for key in ("scene.wall.albedo", "scene.target.albedo", "scene.occluder.albedo"):
        _in_range(cfg, key, 0.0, 1.0)
    for key in ("scene.camera.quantum_efficiency", "scene.camera.transmission"):
        _in_range(cfg, key, 0.0, 1.0)
    _in_range(cfg, "scene.target.specular", 0.0, 1.0)
    _in_range(cfg, "scene.target.shininess", 0.0, 1e4)
    b = cfg.scene.target
    if b.albedo + b.specular > 1.0:
        raise ConfigError(
            "scene.target.specular",
            b.specular,
            f"albedo + specular must be <= 1 (albedo {b.albedo})",
        )
    _in_range(cfg, "scene.target.yaw", -80.0, 80.0)
    _in_range(cfg, "scene.target.pitch", -80.0, 80.0)
    _choice(cfg, "scene.laser.profile", ("diffraction", "point"))
    _choice(cfg, "scene.scan.order", ("paper", "raster"))
    if cfg.scene.camera.position[2] <= 0:
        raise ConfigError(
            "scene.camera.position", plain(cfg.scene.camera.position), "z must be > 0"
        )
    if cfg.scene.laser.position[2] <= 0:
        raise ConfigError("scene.laser.position", plain(cfg.scene.laser.position), "z must be > 0")
    if cfg.scene.target.distance <= 0:
        raise ConfigError(
            "scene.target.distance", cfg.scene.target.distance, "the target is behind the wall"
        )
    _validate_target(cfg)
    _validate_noise(cfg)
    _validate_transport(cfg)
    # geometric relations need the derived scene
    from nlos_render.scene.geometry import Scene

    Scene.from_config(cfg, log_warnings=False)  # the render logs them once


def _validate_target(cfg: DictConfig) -> None:
    t = cfg.target
    if t.kind == "units":
        n_cells = cfg.scene.target.cells[0] * cfg.scene.target.cells[1]
        if not 1 <= t.min_units <= t.max_units:
            raise ConfigError("target.min_units", t.min_units, "need 1 <= min_units <= max_units")
        if t.max_units > n_cells:
            raise ConfigError("target.max_units", t.max_units, f"the board has {n_cells} cells")
        _in_range(cfg, "target.value", 0.0, 1.0)
    elif t.kind == "glyph":
        if t.glyph not in GLYPHS:
            raise ConfigError(
                "target.glyph", t.glyph, f"unknown glyph; choose from {''.join(GLYPHS)}"
            )
        _positive(cfg, "target.height")
        _length(cfg, "target.shift", 2)
        _positive(cfg, "target.thickness")
        _positive(cfg, "target.standoff")
        _in_range(cfg, "target.value", 0.0, 1.0)
    elif t.kind == "pattern":
        rows, cols = cfg.scene.target.cells
        values = OmegaConf.to_container(t.rows)
        if len(values) != rows or any(len(r) != cols for r in values):
            raise ConfigError(
                "target.rows",
                f"{len(values)} rows",
                f"needs {rows} rows of {cols} values (scene.target.cells)",
            )
        if any(isinstance(v, bool) or not isinstance(v, int | float) for r in values for v in r):
            raise ConfigError("target.rows", values, "every value must be a number")
        if any(not 0.0 <= v <= 1.0 for r in values for v in r):
            raise ConfigError("target.rows", values, "every value must lie in [0, 1]")


def _validate_noise(cfg: DictConfig) -> None:
    n = cfg.noise
    if n.snr_db is not None:
        _in_range(cfg, "noise.snr_db", -30.0, 120.0)
    for key in ("noise.read_noise", "noise.dark_current", "noise.ambient_radiance"):
        if OmegaConf.select(cfg, key) < 0:
            raise ConfigError(key, OmegaConf.select(cfg, key), "must be >= 0")
    _positive(cfg, "noise.full_well")
    _in_range(cfg, "noise.bits", 0, 24)
    _choice(cfg, "noise.background_subtraction", ("captured", "ideal", "none"))
    _choice(cfg, "noise.snr_image", ("subtracted", "raw"))
    _choice(cfg, "noise.sampler", ("exact", *KERNEL_SAMPLERS))
    if n.sampler in KERNEL_SAMPLERS and n.read_noise < 1.0:
        raise ConfigError(
            "noise.read_noise",
            n.read_noise,
            f"noise.sampler={n.sampler} needs >= 1 e- (it hides the Poisson lattice the "
            "Cornish-Fisher branch does not draw); use noise.sampler=exact",
        )
    _in_range(cfg, "noise.exact_below", 1.0, 200.0)
    _choice(cfg, "noise.background_capture", ("per_sample", "once"))
    _in_range(cfg, "noise.calibration_stacks", 1, 100_000)
    if "export" in cfg:
        _choice(cfg, "export", ("none", "xml"))


def check_sample_count(spp: int, sampler: str) -> None:
    """Mitsuba silently rounds sample counts these samplers cannot use; refuse them instead, so
    that meta.json's spp is the one rendered."""
    root = math.isqrt(spp)
    square = root * root == spp
    if sampler == "ldsampler" and not (square and root & (root - 1) == 0):
        raise ConfigError("render.spp", spp, "ldsampler needs 4^k samples (1, 4, 16, 64, ...)")
    if sampler in ("stratified", "multijitter") and not square:
        raise ConfigError("render.spp", spp, f"{sampler} needs a square sample count")
    if sampler == "orthogonal" and not (
        square and root > 1 and all(root % d for d in range(2, math.isqrt(root) + 1))
    ):
        raise ConfigError("render.spp", spp, "orthogonal needs a prime squared (4, 9, 25, ...)")


def _validate_transport(cfg: DictConfig) -> None:
    t = cfg.transport
    _positive(cfg, "render.spp")
    _choice(
        cfg,
        "render.sampler",
        ("independent", "stratified", "multijitter", "ldsampler", "orthogonal"),
    )
    if cfg.render.threads < 0:
        raise ConfigError("render.threads", cfg.render.threads, "must be >= 0")
    check_sample_count(cfg.render.spp, cfg.render.sampler)
    if t.kind == "mitsuba":
        _choice(cfg, "transport.estimator", ("targeted", "cell_paths", "path"))
        _in_range(cfg, "transport.max_depth", 3, 64)
        _choice(cfg, "transport.background", ("none", "subtract"))
        _choice(cfg, "transport.three_bounce", ("traced", "closed"))
        if t.three_bounce == "closed" and t.estimator != "cell_paths":
            raise ConfigError(
                "transport.three_bounce",
                t.three_bounce,
                f"needs transport.estimator=cell_paths (not {t.estimator})",
            )
        if t.estimator == "cell_paths" and cfg.render.sampler != "independent":
            raise ConfigError(
                "render.sampler",
                cfg.render.sampler,
                "transport.estimator=cell_paths needs independent (measured: ldsampler reads "
                "1.1% high)",
            )
        if t.background == "subtract" and t.estimator != "path":
            raise ConfigError(
                "transport.background",
                t.background,
                f"needs transport.estimator=path ({t.estimator} samples only paths through the "
                "target: nothing to subtract)",
            )
        return
    if t.kind == "auto":
        _choice(cfg, "transport.estimator", ("targeted", "path"))
        _in_range(cfg, "transport.max_depth", 3, 64)
        if not 0.0 < t.tolerance < 1.0:
            raise ConfigError("transport.tolerance", t.tolerance, "must lie in (0, 1)")
        _positive(cfg, "transport.noise_tolerance")
        return
    _choice(cfg, "transport.form", ("radiometric", "paper"))
    _choice(cfg, "transport.dtype", ("float32", "float64"))
    for key in ("transport.cell_order", "transport.spot_order"):
        _in_range(cfg, key, 1, 64)
    _in_range(cfg, "transport.pixel_order", 0, 64)  # 0: by the binning
    _positive(cfg, "transport.chunk_elements")
    if t.threads < 0:
        raise ConfigError("transport.threads", t.threads, "must be >= 0")
    _positive(cfg, "transport.K")
    if t.orders < -1:
        raise ConfigError("transport.orders", t.orders, "use 0, k >= 1 or -1 (every order)")
    if t.orders and t.form != "radiometric":
        raise ConfigError("transport.orders", t.orders, "the paper form has no interreflection")
    for key in ("transport.target_phong", "transport.wall_phong"):
        _length(cfg, key, 4)
        value = OmegaConf.select(cfg, key)
        if min(value) < 0:
            raise ConfigError(key, plain(value), "Ka, Kd, Ks, gamma must be >= 0")
        if value[3] > 1e4:
            raise ConfigError(key, plain(value), "gamma must be <= 1e4")
