"""NoiseModel: unbiased, the right variance, SNR calibration, extremes."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import small_cfg

from nlos_render.camera.noise import NoiseModel, electrons_per_radiance
from nlos_render.config import ConfigError

N = 200_000


def _z(sample_mean, expected, var, n):
    return abs(sample_mean - expected) / np.sqrt(var / n)


@pytest.mark.parametrize("sub", ["captured", "ideal", "none"])
@pytest.mark.parametrize("bits", [0, 12])
def test_mean_and_variance(sub, bits, rng):
    model = NoiseModel(
        k=40.0,
        read_noise=1.5,
        dark_current=0.7,
        full_well=10500.0,
        bits=bits,
        background_subtraction=sub,
    )
    y = np.full(N, 2.0)
    b = np.full(N, 0.5)
    out = model.apply(y, b, rng)
    expected_mean = 2.5 if sub == "none" else 2.0
    var = float(model.variance(y[:1], b[:1])[0])
    if sub == "none":
        var = (model.k * 2.5 + model._floor_var()) / model.k**2
    assert _z(out.mean(), expected_mean, var, N) < 5.0
    # the sample variance of a near-Gaussian has sd ~ var sqrt(2/N): 5 sd
    assert out.var() == pytest.approx(var, rel=5 * np.sqrt(2 / N) + 1e-3)


def test_calibration_hits_the_requested_snr(rng):
    y = np.abs(rng.normal(1.0, 0.5, size=(9, 96, 96))) * 1e-5  # SNR estimate sd ~0.02 dB
    b = np.full_like(y, 2e-6)
    model = NoiseModel.calibrated(15.76, y, b, read_noise=2.0, dark_current=0.5)
    assert model.snr_db(y, b).mean() == pytest.approx(15.76, abs=1e-6)
    noisy = model.apply(y, b, rng)
    measured = 10 * np.log10((y**2).sum((1, 2)) / ((noisy - y) ** 2).sum((1, 2)))
    assert measured.mean() == pytest.approx(15.76, abs=0.1)


def test_raw_snr_reading_is_the_single_capture_snr(rng):
    """snr_image=raw: calibrated so one capture before subtraction has the requested SNR
    (signal y + b, noise of that capture, measured from draws); with a background that
    lowers the gain, so the subtracted stack's SNR falls below the requested value."""
    y = np.abs(rng.normal(1.0, 0.5, size=(9, 96, 96))) * 1e-5
    b = np.full_like(y, 2e-5)
    kw = dict(read_noise=2.0, dark_current=0.5, bits=0)
    raw = NoiseModel.calibrated(15.76, y, b, snr_image="raw", **kw)
    sub = NoiseModel.calibrated(15.76, y, b, **kw)
    assert raw.k < sub.k
    total = y + b
    measured = raw.capture(total, rng)
    snr = 10 * np.log10((total**2).sum((1, 2)) / ((measured - total) ** 2).sum((1, 2)))
    assert snr.mean() == pytest.approx(15.76, abs=0.1)
    plain = NoiseModel(k=raw.k, **kw)  # the same gain read the default way
    assert plain.snr_db(y, b).mean() < 15.76 - 3.0


def test_unreachable_snr_is_an_error():
    y = np.ones((2, 8, 8))
    with pytest.raises(ConfigError, match=r"noise\.snr_db=80\.0: unreachable"):
        NoiseModel.calibrated(80.0, y, 0.0 * y, full_well=1000.0)


def test_far_below_one_photon_per_pixel(rng):
    model = NoiseModel(
        k=0.01, read_noise=0.0, dark_current=0.0, bits=0, background_subtraction="ideal"
    )
    y = np.full(N, 1.0)  # 0.01 expected electrons per pixel
    out = model.apply(y, 0.0 * y, rng)
    assert np.isfinite(out).all()
    assert _z(out.mean(), 1.0, 1.0 / model.k, N) < 5.0
    assert (out == 0).mean() == pytest.approx(np.exp(-0.01), abs=5e-3)


def test_quantisation_grid_and_saturation(rng):
    model = NoiseModel(
        k=1.0,
        read_noise=0.0,
        dark_current=0.0,
        full_well=4095.0,
        bits=12,
        background_subtraction="none",
    )
    out = model.apply(np.array([10.3, 1e6]), np.zeros(2), rng)
    assert np.allclose(out, np.round(out))  # one electron per DN here
    assert out[1] == 4095.0


def test_same_seed_same_bytes():
    model = NoiseModel(k=100.0)
    y = np.linspace(0, 1, 1000)
    a = model.apply(y, 0.1 + 0 * y, np.random.default_rng(7))
    b = model.apply(y, 0.1 + 0 * y, np.random.default_rng(7))
    assert a.tobytes() == b.tobytes()


def test_camera_gain_inverse_square_in_range():
    ks = []
    for r in (50.0, 100.0):
        cfg = small_cfg(**{"scene.camera.position": [0.7, 0.0, r]})
        ks.append(electrons_per_radiance(cfg, 1e-6, np.array([0.7, 0.0, 0.0])))
    assert ks[0] / ks[1] == pytest.approx(4.0, rel=1e-12)


@pytest.mark.parametrize("sub", ["captured", "ideal"])
def test_binned_value_is_the_mean_of_its_sensor_pixels(sub, rng):
    """pixels=n: the same mean and the variance of the mean of n independent sensor pixels,
    which is also what variance() says (z-test on the mean, 5 sd on the variance)."""
    kw = dict(read_noise=1.5, dark_current=0.7, bits=12, background_subtraction=sub)
    n, m = 16, 100_000
    y, b = np.full(m, 2.0), np.full(m, 0.5)
    binned = NoiseModel(k=40.0, pixels=n, **kw)
    single = NoiseModel(k=40.0, **kw)
    out = binned.apply(y, b, rng)
    means = np.mean([single.apply(y, b, rng) for _ in range(n)], axis=0)
    var = float(binned.variance(y[:1], b[:1])[0])
    assert var == pytest.approx(float(single.variance(y[:1], b[:1])[0]) / n, rel=1e-12)
    assert _z(out.mean(), 2.0, var, m) < 5.0
    for sample in (out, means):
        assert sample.var() == pytest.approx(var, rel=5 * np.sqrt(2 / m) + 2e-3)


def test_binning_keeps_the_sensor_snr_and_gain():
    """Calibration and the physical gain refer to sensor pixels: binning b at resolution r
    has the k of resolution r b unbinned, and the same calibrated k."""
    from nlos_render.camera.noise import noise_from_config

    y = np.abs(np.random.default_rng(1).normal(1.0, 0.5, size=(2, 8, 8))) * 1e-5
    b = np.full_like(y, 2e-6)
    centre = np.array([0.7, 0.0, 0.0])
    ks = []
    for res, binning in ((8, 4), (32, 1)):
        cfg = small_cfg(**{"scene.camera.resolution": [res, res], "scene.camera.binning": binning})
        area = (0.6 / res) ** 2
        ks.append(noise_from_config(cfg, y, b, area, centre))
        cfg.noise.snr_db = 15.76
        cal = noise_from_config(cfg, y, b, area, centre)
        assert cal.pixels == binning**2
        assert cal.snr_db(y, b).mean() == pytest.approx(15.76, abs=1e-6)
    assert ks[0].k == pytest.approx(ks[1].k, rel=1e-12)
    assert (ks[0].pixels, ks[1].pixels) == (16, 1)


def test_bad_binning_is_a_config_error():
    from nlos_render.config import validate

    cfg = small_cfg()
    cfg.scene.camera.binning = 0
    with pytest.raises(ConfigError, match=r"scene\.camera\.binning=0"):
        validate(cfg)


@pytest.mark.parametrize("snr_image", ["subtracted", "raw"])
@pytest.mark.parametrize(
    "shape", [(3, 16, 16), (25, 64, 48), (2, 7, 5, 3), (2, 131, 9), (3, 1, 5), (1, 256, 256)]
)
def test_stack_terms_image_by_image_are_the_whole_stacks(snr_image, shape):
    """The calibration's per-image sums and saturation (one compiled pass, numpy's pairwise
    summation: images under 8, under 128 and above, not multiples of 8) are bitwise the
    whole-stack numpy reductions', so k, and every corpus byte that depends on it, is
    unchanged."""
    rng = np.random.default_rng(shape[1])
    y = (rng.lognormal(0, 2, shape) * 1e-3).astype(np.float32)
    for b in (rng.uniform(0, 1e-3, shape), rng.uniform(0, 1e-3, shape[1:]), 0.0):
        model = NoiseModel(k=1.0, snr_image=snr_image)
        extra = model._background_sums(b, shape)
        y64 = y.astype(np.float64)
        yb = y64 + b
        s2, s1, n = model._sums(y64, b, yb, extra)
        for stack in (y, y64):  # the basis's float32 stacks, the closed form's float64
            got = model._stack_terms(stack, b, extra)
            np.testing.assert_array_equal(got[0], s2)
            np.testing.assert_array_equal(got[1], s1)
            assert got[2] == n and got[3] == model.saturation_k(y64, b, yb)


@pytest.mark.parametrize(
    "override, message",
    [
        (
            "noise.sampler=normal",
            "noise.sampler='normal': choose one of ['exact', 'fast', 'vector']",
        ),
        ("noise.read_noise=0.5", "noise.read_noise=0.5: noise.sampler=vector needs >= 1 e-"),
        ("noise.exact_below=0.5", "noise.exact_below=0.5: must lie in [1.0, 200.0]"),
    ],
)
def test_sampler_config_errors(override, message):
    """The sampler's keys are checked at load time, one line naming the key (the default
    sampler, vector, needs a read noise that hides the Poisson lattice)."""
    from nlos_render.corpus.config import compose

    with pytest.raises(ConfigError) as err:
        compose(["corpus=units_small", override])
    assert str(err.value).startswith(message) and "\n" not in str(err.value)
