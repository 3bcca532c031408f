"""Config composition and validation: every bad value -> one line naming the key and value."""

from __future__ import annotations

from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

from nlos_render.config import ConfigError, load, register_configs, validate, without_hydra

CONF = str(Path(__file__).resolve().parents[1] / "conf")


def test_defaults_are_the_paper_scene():
    cfg = load()
    assert cfg.scene.camera.position[2] == pytest.approx(53.9)
    assert list(cfg.scene.camera.resolution) == [256, 256]
    assert list(cfg.scene.scan.grid) == [5, 5]
    assert cfg.noise.snr_db == pytest.approx(15.76)


@pytest.mark.parametrize(
    "group, option",
    [
        ("scene", "paper"),
        ("scene", "close_range"),
        ("target", "units"),
        ("target", "glyph"),
        ("target", "pattern"),
        ("noise", "paper"),
        ("noise", "camera"),
        ("noise", "none"),
        ("transport", "analytic"),
        ("transport", "analytic_paper"),
    ],
)
def test_every_config_option_composes_and_validates(group, option):
    register_configs()
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        cfg = compose(config_name="render", overrides=[f"{group}={option}"])
    validate(without_hydra(cfg))


BAD = [
    ("scene.wall.width", -1.0, "must be > 0"),
    ("scene.camera.fov_size", [0.0, 0.6], "must be > 0"),
    ("scene.camera.position", [0.7, 0.0, -5.0], "z must be > 0"),
    ("scene.laser.power", float("nan"), "must be finite"),
    ("scene.laser.wavelength", float("inf"), "must be finite"),
    ("scene.laser.profile", "gaussian", "choose one of"),
    ("scene.target.distance", -0.1, "behind the wall"),
    ("scene.target.distance", 0.05, "part of the board is behind the wall"),  # with yaw below
    ("scene.scan.center", [-5.0, 0.0], "off the wall"),
    ("scene.camera.fov_center", [1.4, 0.0], "off the wall"),
    ("scene.target.yaw", 95.0, "must lie in"),
    ("scene.target.cells", [8], "needs 2 entries"),
    ("scene.occluder.center", [0.7, 0.0, 2.0], "blocks the camera's view"),
    ("scene.target.center", [-0.6, 0.0], "blocks the laser's line of sight"),
    ("target.max_units", 99, "the board has 64 cells"),
    ("noise.snr_db", 500.0, "must lie in"),
    ("noise.read_noise", -1.0, "must be >= 0"),
    ("noise.background_subtraction", "median", "choose one of"),
    ("transport.form", "phong", "choose one of"),
    ("transport.cell_order", 0, "must lie in"),
    ("transport.target_phong", [0.0, 1.0, -0.5, 10.0], "must be >= 0"),
    ("render.spp", 0, "must be > 0"),
    ("render.sampler", "sobol", "choose one of"),
]


@pytest.mark.parametrize("key, value, reason", BAD, ids=[f"{k}={v}" for k, v, _ in BAD])
def test_bad_values_name_the_key(key, value, reason):
    extra = {"scene.target.yaw": 45.0} if "part of the board" in reason else {}
    with pytest.raises(ConfigError) as err:
        load(**{key: value, **extra})
    message = str(err.value)
    assert message.startswith(f"{key}=") and reason in message
    assert "\n" not in message


def test_unknown_glyph_and_pattern_shape():
    with pytest.raises(ConfigError, match=r"^target\.glyph='Q': unknown glyph"):
        load(**{"target.kind": "glyph", "target.glyph": "Q"})
    with pytest.raises(ConfigError, match=r"^target\.rows=.*needs 8 rows of 8"):
        load(**{"target.kind": "pattern", "target.rows": [[0.0, 1.0]]})


def test_type_errors_fail_at_load():
    with pytest.raises(Exception, match="could not be converted"):
        load(**{"scene.wall.width": "wide"})


def test_mitsuba_transport_values():
    with pytest.raises(ConfigError, match=r"^transport\.estimator='bdpt': choose one of"):
        load(**{"transport.kind": "mitsuba", "transport.estimator": "bdpt"})
    with pytest.raises(ConfigError, match=r"^transport\.max_depth=2: must lie in"):
        load(**{"transport.kind": "mitsuba", "transport.max_depth": 2})


@pytest.mark.parametrize(
    "sampler, spp", [("ldsampler", 8), ("stratified", 10), ("orthogonal", 16), ("multijitter", 2)]
)
def test_sample_counts_mitsuba_would_round_are_refused(sampler, spp):
    with pytest.raises(ConfigError, match=rf"^render\.spp={spp}: {sampler} needs"):
        load(**{"render.sampler": sampler, "render.spp": spp})
