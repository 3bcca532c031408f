"""noise.background_capture=once (paper, Sec. 3.2.2): one exposure per corpus and one
background capture subtracted from every stack, against per_sample. Checked: the one gain k
gives the calibration stacks their average SNR (recomputed here from the closed-form SNR);
every sample's noise is the shared capture's error plus an independent single capture of the
closed-form variance (z-tests); the corpus records the capture; same bytes as the stream and
on a rerun; one-line config errors."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from pathlib import Path

import numpy as np
import pytest

from nlos_learn.data import BasisStream, CorpusDataset
from nlos_render.camera.noise import NoiseModel, model_kwargs
from nlos_render.config import ConfigError
from nlos_render.corpus.checksums import algorithm_of
from nlos_render.corpus.config import compose
from nlos_render.corpus.layout import check_capture
from nlos_render.corpus.manifest import CorpusError
from nlos_render.corpus.reader import Corpus
from nlos_render.corpus.sampler import Sampler
from nlos_render.corpus.writer import generate

SMALL = [
    "corpus=units_small",
    "scene.camera.resolution=[16,16]",
    "scene.scan.grid=[3,3]",
    "corpus.n=12",
    "corpus.shard_size=4",
    "corpus.split.test=4",
    "noise.snr_db=20",
    "transport.orders=0",  # the camera's captures; the light does not matter, its cost does
]
ONCE = ["noise.background_capture=once", "noise.calibration_stacks=16"]


def cfg_of(tmp: Path, *extra: str):
    return compose([*SMALL, f"corpus.basis_cache={tmp / 'basis'}", *extra])


@pytest.fixture(scope="module")
def once(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("once")
    cfg = cfg_of(tmp, *ONCE)
    return tmp, cfg, Sampler(cfg, cfg.corpus.basis_cache)


def test_one_gain_calibrated_over_the_first_stacks(once):
    _, cfg, sampler = once
    model, captured = sampler.once
    # calibration_stacks=16, but the corpus has 12 samples: it calibrates on all 12
    count = min(cfg.noise.calibration_stacks, cfg.corpus.n)
    assert count == 12
    stacks = [sampler.stack(sampler.target(s)[0]) for s in seeds(cfg, count)]
    b = sampler.background
    # the mean over stacks of each stack's average SNR, by the closed form, is the request
    snr = np.mean([NoiseModel(k=model.k, **model_kwargs(cfg)).snr_db(y, b) for y in stacks])
    assert abs(snr - 20.0) < 1e-6
    # per_sample calibrates each stack alone: its gains spread around the one gain
    ks = [NoiseModel.calibrated(20.0, y, b, **model_kwargs(cfg)).k for y in stacks]
    assert min(ks) < model.k < max(ks) and max(ks) / min(ks) > 1.05
    for i in range(3):  # every sample has the corpus's gain
        assert sampler.sample(i).noise_k == model.k
    assert captured.shape == b.shape and not np.array_equal(captured, b)


def test_calibration_in_threads_is_the_same_gain(once):
    """The corpus calibrates in threads, from functions that make the stacks: the same k,
    to the bit, as one thread summing the stacks themselves."""
    _, cfg, sampler = once
    # calibration_stacks=16, but the corpus has 12 samples: it calibrates on all 12
    count = min(cfg.noise.calibration_stacks, cfg.corpus.n)
    assert count == 12
    stacks = [sampler.stack(sampler.target(s)[0]) for s in seeds(cfg, count)]
    b, kw = sampler.background, model_kwargs(cfg)
    serial = NoiseModel.calibrated_over(20.0, stacks, b, **kw).k
    makers = [lambda y=y: y for y in stacks]
    threaded = NoiseModel.calibrated_over(20.0, makers, b, threads=3, **kw).k
    assert threaded == serial == sampler.once[0].k


def seeds(cfg, n: int) -> list[int]:
    from nlos_render.corpus.seeds import sample_seed

    return [sample_seed(cfg.seed, i) for i in range(n)]


def test_noise_is_the_shared_capture_plus_one_fresh_capture(once):
    """e_i = y_i - y_clean_i = n_i - (B - b): B - b the one capture's error (the same for
    every sample), n_i a fresh capture's error of variance (k (y + b) + floor) / (k^2 n). The
    mean of e_i + (B - b) over samples has mean 0 and that variance over N; per_sample's
    residuals hold no common term (their mean tends to 0, not to -(B - b))."""
    _, cfg, sampler = once
    model, captured = sampler.once
    b = sampler.background
    f = sampler.target(seeds(cfg, 1)[0])[0]
    y_clean = sampler.stack(f).astype(np.float64)
    N = 400
    e = np.stack([sampler.capture(y_clean, s)[0] - y_clean for s in range(N)])
    one = NoiseModel(k=model.k, **(model_kwargs(cfg) | {"background_subtraction": "ideal"}))
    var_one = one.variance(y_clean, b)  # one capture's variance, radiance^2
    fixed = captured - b
    z = (e.mean(0) + fixed) / np.sqrt(var_one / N)
    assert abs(z.mean()) < 5 / math.sqrt(z.size) and 0.85 < np.mean(z * z) < 1.15
    # the per-sample variance about the common term is one capture's, not two
    zv = e.var(0, ddof=1) / var_one
    assert 0.9 < zv.mean() < 1.1
    # the common term is the capture's error: |B - b|^2 is ~ one capture's variance
    assert 0.8 < np.mean(fixed * fixed / one.variance(0 * y_clean, b)) < 1.2
    # per_sample (same gain, the background drawn afresh): no common term, twice the noise
    per = NoiseModel(k=model.k, **model_kwargs(cfg))
    e2 = np.stack(
        [per.apply(y_clean, b, np.random.default_rng([s, 1])) - y_clean for s in range(N)]
    )
    z2 = e2.mean(0) / np.sqrt(per.variance(y_clean, b) / N)
    assert 0.85 < np.mean(z2 * z2) < 1.15
    assert np.mean(((e2.mean(0) + fixed) / np.sqrt(var_one / N)) ** 2) > 1.5


def test_corpus_records_the_capture_and_matches_the_stream(once, tmp_path):
    tmp, cfg, sampler = once
    out = tmp_path / "c" / "corpus"
    generate(cfg, out)
    m = json.loads((out / "manifest.json").read_text())
    rec = m["background_capture"]
    model, captured = sampler.once
    assert rec["mode"] == "once" and rec["noise_k"] == model.k
    assert rec["sha256"] == hashlib.sha256(captured.tobytes()).hexdigest()
    corpus, stream = CorpusDataset(out, split=None), BasisStream(cfg)
    for i in (0, 5, 11):
        assert np.array_equal(corpus[i][0].numpy(), stream[i][0].numpy())
    # a worker gets the exposure alone and draws the capture again: the manifest's
    worker = Sampler(cfg, cfg.corpus.basis_cache, once=model)
    assert np.array_equal(worker.once[1], captured) and worker.once[0] == model
    check_capture(worker, out)
    other_k = Sampler(cfg, cfg.corpus.basis_cache, once=dataclasses.replace(model, k=model.k * 2))
    with pytest.raises(CorpusError, match="background capture is not the manifest's"):
        check_capture(other_k, out)
    again = tmp_path / "d" / "corpus"
    generate(cfg, again)
    assert digests(again) == digests(out) and len(digests(out)) > 0  # same bytes
    assert m["config"]["noise"]["background_capture"] == "once"
    # per_sample: another corpus (other noise), the same targets
    other = tmp_path / "e" / "corpus"
    generate(cfg_of(tmp, "noise.background_capture=per_sample"), other)
    m2 = json.loads((other / "manifest.json").read_text())
    assert "background_capture" not in m2 and digests(other) != digests(out)


def digests(corpus_dir: Path) -> dict:
    """{shard file: checksum} from a corpus's manifest (each entry's own algorithm)."""
    m = json.loads((corpus_dir / "manifest.json").read_text())
    return {rel: f[algorithm_of(f)] for sh in m["shards"] for rel, f in sh["files"].items()}


@pytest.mark.parametrize(
    "extra, key",
    [
        (["noise.background_capture=twice"], "noise.background_capture"),
        (["noise.calibration_stacks=0"], "noise.calibration_stacks"),
    ],
)
def test_bad_values_name_their_key(tmp_path, extra, key):
    with pytest.raises(ConfigError) as err:
        cfg_of(tmp_path, *extra)
    assert str(err.value).startswith(key) and "\n" not in str(err.value)


def test_once_without_a_captured_background_is_one_exposure(tmp_path):
    """background_capture=once with ideal subtraction: one gain for the corpus (no capture to
    draw), recorded in the manifest without a capture's checksum, the corpus equal to the
    stream; each stack's noise is one capture's (ideal subtracts the expectation)."""
    cfg = cfg_of(tmp_path, *ONCE, "noise.background_subtraction=ideal")
    sampler = Sampler(cfg)
    model, captured = sampler.once
    assert captured is None and model.background_subtraction == "ideal"
    out = tmp_path / "c" / "corpus"
    generate(cfg, out)
    rec = json.loads((out / "manifest.json").read_text())["background_capture"]
    assert rec["mode"] == "once" and rec["noise_k"] == model.k and "sha256" not in rec
    check_capture(Sampler(cfg, cfg.corpus.basis_cache, once=model), out)  # nothing to check
    corpus, stream = CorpusDataset(out, split=None), BasisStream(cfg)
    assert all(np.array_equal(corpus[i][0].numpy(), stream[i][0].numpy()) for i in (0, 5, 11))
    stored = Corpus(out)
    assert {float(stored.read_array("noise_k", i)) for i in range(12)} == {model.k}
    y_clean = sampler.sample(0).y_clean
    e = np.stack([sampler.capture(y_clean, s)[0] - y_clean for s in range(200)])
    z = e.mean(0) / np.sqrt(model.variance(y_clean, sampler.background) / len(e))
    assert abs(z.mean()) < 5 / math.sqrt(z.size) and 0.85 < np.mean(z * z) < 1.15
