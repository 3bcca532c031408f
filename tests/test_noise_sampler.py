"""noise.sampler=hybrid against the exact sampler (nlos_render/camera/noise.py): per-pixel mean,
variance and skewness, and a two-sample KS test on pooled standardised values, at mean
electron counts below, at and far above the switch to the normal limit, binned and not; then
determinism and the config errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from nlos_render.camera.noise import NoiseModel
from nlos_render.config import ConfigError

N = 40_000  # draws per pixel value and sampler


def draws(sampler: str, lam_e: np.ndarray, pixels: int, seed: int) -> np.ndarray:
    """(N, P) captures of P pixel values whose summed mean electrons are ``lam_e``, in e- of
    the sum (radiance with k = 1 and no dark current), by ``sampler``."""
    model = NoiseModel(k=1.0, dark_current=0.0, pixels=pixels, sampler=sampler)
    radiance = np.broadcast_to(lam_e / pixels, (N, len(lam_e)))
    return model.capture(radiance, np.random.default_rng(seed)) * pixels


LAMBDAS = np.array([3.0, 40.0, 400.0, 999.0, 1001.0, 2000.0, 8000.0])  # < the full well


@pytest.mark.parametrize("pixels", [1, 64], ids=["unbinned", "binning 8"])
def test_hybrid_matches_exact_in_distribution(pixels):
    exact = draws("exact", LAMBDAS, pixels, 1)
    hybrid = draws("hybrid", LAMBDAS, pixels, 2)
    model = NoiseModel(k=1.0, dark_current=0.0, pixels=pixels)
    floor = pixels * model.read_noise**2 + pixels * model.step**2 / 12.0  # rounding as noise
    var = LAMBDAS + floor
    for a in (exact, hybrid):  # each against the closed-form mean and variance
        z_mean = (a.mean(0) - LAMBDAS) / np.sqrt(var / N)
        assert np.all(np.abs(z_mean) < 4.5), z_mean
        # sd of a sample variance: var sqrt(2 / (N - 1)) (near-normal; excess kurtosis tiny)
        z_var = (a.var(0, ddof=1) - var) / (var * math.sqrt(2.0 / (N - 1)))
        assert np.all(np.abs(z_var) < 5.0), z_var
    # skewness: equal below the switch (both exact), the hybrid's ~0 above it; the dropped
    # Poisson skewness lam / (lam + f)^1.5 is what separates them there (sd of a sample
    # skewness: sqrt(6 / N) = 0.012)
    sk_e, sk_h = stats.skew(exact, axis=0), stats.skew(hybrid, axis=0)
    gamma = LAMBDAS / var**1.5
    below = LAMBDAS < 1000
    assert np.all(np.abs(sk_e - gamma) < 5 * math.sqrt(6 / N))
    assert np.all(np.abs(sk_h[below] - gamma[below]) < 5 * math.sqrt(6 / N))
    assert np.all(np.abs(sk_h[~below]) < 5 * math.sqrt(6 / N))
    assert np.all(gamma[~below] < 0.032)  # the bias the approximation accepts
    # pooled standardised values: one KS test over every pixel value above the switch
    za = ((exact - LAMBDAS) / np.sqrt(var))[:, ~below].ravel()
    zb = ((hybrid - LAMBDAS) / np.sqrt(var))[:, ~below].ravel()
    assert stats.ks_2samp(za, zb).pvalue > 1e-4
    # and the test can tell distributions apart: the hybrid's normal at a 5% wider sd
    assert stats.ks_2samp(za, 1.05 * zb).pvalue < 1e-6


def test_the_switch_uses_the_normal_only_above_it():
    """A value far below the threshold keeps its Poisson lattice: integer electrons (plus the
    Gaussian floor, zero here); above it the normal's values are not integers."""
    model = NoiseModel(k=1.0, dark_current=0.0, read_noise=0.0, bits=0, pixels=4, sampler="hybrid")
    e = model.capture(np.array([5.0 / 4, 5000.0 / 4]).repeat(1000), np.random.default_rng(0)) * 4
    low, high = e[:1000], e[1000:]
    assert np.allclose(low, np.round(low)) and not np.allclose(high, np.round(high))


def test_hybrid_is_deterministic_and_differs_from_exact():
    lam = np.full(256, 1500.0)
    a, b = draws("hybrid", lam, 64, 7), draws("hybrid", lam, 64, 7)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, draws("exact", lam, 64, 7))


@pytest.mark.parametrize(
    "override, message",
    [
        (
            "noise.sampler=normal",
            "noise.sampler='normal': choose one of ['exact', 'hybrid', 'fast', 'vector']",
        ),
        ("noise.normal_above=10", "noise.normal_above=10.0: must be >= 100 e-"),
    ],
)
def test_sampler_config_errors(override, message):
    from nlos_render.corpus.config import compose

    with pytest.raises(ConfigError) as err:
        compose(["corpus=units_small", override])
    assert str(err.value).startswith(message) and "\n" not in str(err.value)
