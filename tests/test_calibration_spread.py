"""The calibration spread drawn per sample (config group ``calibration``): each sample's stack
against the closed form of its own offset scene, the offsets' law and storage, the bytes."""

from __future__ import annotations

import numpy as np
import pytest

from nlos_learn.data import BasisStream, CorpusDataset
from nlos_render.config import ConfigError
from nlos_render.corpus.calibration import OFFSETS, perturbed
from nlos_render.corpus.config import compose, config_hash, identity
from nlos_render.corpus.reader import Corpus
from nlos_render.corpus.sampler import Sampler
from nlos_render.corpus.writer import generate
from nlos_render.transport.analytic import AnalyticTransport

# the board 0.1 m from the wall: the spread's +-1 cm is 10% of its distance
SMALL = [
    "corpus=units_small",
    "transport.orders=0",  # a spread is composed from three-bounce bases
    "scene=attainable",
    "scene.camera.resolution=[16,16]",
    "corpus.n=16",
    "corpus.shard_size=4",
    "corpus.split.test=4",
]


def cfg_of(tmp, *extra):
    return compose([*SMALL, f"corpus.basis_cache={tmp / 'basis'}", *extra])


@pytest.fixture(scope="module")
def spread(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("spread")
    cfg = cfg_of(tmp, "calibration=user")
    return tmp, cfg, Sampler(cfg)


def test_each_stack_is_its_offset_scene(spread):
    """Second order in the offsets: within 2e-3 of the peak of the offset scene's closed form
    (measured at 32 px, 64 cells: 7.1e-4 at most over 12 samples; the board at 0.5 m: 8e-6)."""
    _, cfg, sampler = spread
    for i in range(6):
        seed, f, params = sampler.target_of(i)
        offsets = dict(zip(OFFSETS, params["calibration"], strict=True))
        y = sampler.stack(f, seed, params)
        exact = AnalyticTransport.from_config(perturbed(cfg, offsets)).render(f.reshape(-1))
        exact = exact.numpy() * (1 + offsets["gain"])
        err = float(np.abs(y - exact).max() / exact.max())
        # the offsets matter (the nominal stack is off by 1-20% of the peak), and the
        # expansion carries all but a few hundredths of their change
        off = float(np.abs(sampler.stack(f) - exact).max() / exact.max())
        assert err < 2e-3 and err < 0.05 * off, (i, err, off)


def test_offsets_uniform_within_the_spread_and_from_the_seed(spread):
    _, cfg, sampler = spread
    draws = np.array([sampler.target_of(i)[2]["calibration"] for i in range(400)])
    half = np.array([float(cfg.calibration[k]) for k in OFFSETS])
    assert np.all(np.abs(draws) <= half)
    # uniform on [-s, s]: mean 0 (se s / sqrt(3 n)), variance s^2 / 3 (within 15%)
    assert np.all(np.abs(draws.mean(0)) < 4 * half / np.sqrt(3 * len(draws)))
    assert np.allclose(draws.var(0), half**2 / 3, rtol=0.15)
    again = Sampler(cfg)
    assert again.target_of(7)[2]["calibration"] == sampler.target_of(7)[2]["calibration"]
    assert np.array_equal(again.sample(7).y, sampler.sample(7).y)


def test_corpus_stores_the_offsets_and_equals_the_stream(spread, tmp_path):
    _, cfg, sampler = spread
    out = tmp_path / "c"
    generate(cfg, out)
    corpus, stored, stream = Corpus(out), CorpusDataset(out, split=None), BasisStream(cfg)
    for i in (0, 5, 11):
        params = sampler.target_of(i)[2]["calibration"]
        assert np.allclose(corpus.read_array("params/calibration", i), params, rtol=1e-6)
        assert np.array_equal(stored[i][0].numpy(), stream[i][0].numpy())


def test_no_spread_keeps_the_bytes_and_the_hash(tmp_path):
    cfg = cfg_of(tmp_path)
    assert "calibration" not in identity(cfg)
    assert config_hash(cfg) != config_hash(cfg_of(tmp_path, "calibration=user"))
    assert "calibration" not in Sampler(cfg).target_of(0)[2]


@pytest.mark.parametrize(
    "override, key",
    [
        ("calibration.gain=-0.1", "calibration.gain"),
        ("calibration.distance=0.2", "calibration.distance"),
        ("calibration.spot_width=1.5", "calibration.spot_width"),
    ],
)
def test_bad_spreads_name_their_key(tmp_path, override, key):
    with pytest.raises(ConfigError, match=key):
        cfg_of(tmp_path, override)


def test_spread_needs_the_three_bounce_basis(tmp_path):
    with pytest.raises(ConfigError, match="calibration"):
        cfg_of(tmp_path, "calibration=user", "transport.orders=-1")
    with pytest.raises(ConfigError, match="corpus.factor_tol"):
        Sampler(cfg_of(tmp_path, "calibration=user", "corpus.factor_tol=1e-5"))
