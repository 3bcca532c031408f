"""The benchmarks' paired scores (benchmarks/_scoring.py) against closed forms: an estimate
whose error is the other's halved gains 10 log10(4) dB on every target, in both PSNRs."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from _scoring import paired_exact, paired_psnr  # noqa: E402

CELLS = (8, 8)


def _estimates(n: int = 12, seed: int = 0):
    """Truth 0.5 everywhere (no clipping at [0, 1]); F = T + e, G = T + e / 2, |e| < 0.25."""
    rng = np.random.default_rng(seed)
    T = np.full((n, 64), 0.5)
    e = rng.uniform(-0.25, 0.25, (n, 64)) * rng.uniform(0.2, 1.0, (n, 1))
    return T + e, T + e / 2, T


def test_halved_error_gains_six_db_per_target_and_over_the_set():
    F, G, T = _estimates()
    r = paired_psnr(F, G, T, CELLS, draws=500)
    gain = 10 * np.log10(4.0)
    assert r["psnr_diff"] == pytest.approx(gain, abs=1e-9)
    assert r["dataset_psnr_diff"] == pytest.approx(gain, abs=1e-9)
    # every target gains the same, so every bootstrap resample does
    assert r["psnr_ci"] == f"[{gain:+.2f}, {gain:+.2f}]"
    back = paired_psnr(G, F, T, CELLS, draws=500)
    assert back["psnr_diff"] == pytest.approx(-gain, abs=1e-9)


def test_interval_is_the_mean_difference_s_normal_interval_and_reproducible():
    F, _, T = _estimates(n=40, seed=1)
    u = np.exp(np.random.default_rng(2).normal(0.0, 0.5, (len(T), 1)))
    G = T + (F - T) * np.minimum(u, 1.9)  # each target's error scaled: gains of either sign
    d = -20 * np.log10(np.minimum(u[:, 0], 1.9))  # its PSNR difference, closed form
    r = paired_psnr(F, G, T, CELLS, draws=4000)
    assert r["psnr_diff"] == pytest.approx(d.mean(), abs=1e-9)
    lo, hi = (float(x) for x in r["psnr_ci"].strip("[]").split(","))
    half = 1.96 * d.std() / np.sqrt(len(d))  # the normal approximation's half width
    assert lo < d.mean() < hi
    assert (hi - lo) / 2 == pytest.approx(half, rel=0.15)
    assert paired_psnr(F, G, T, CELLS, draws=4000) == r


def test_paired_exact_counts_the_discordant_targets():
    T = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    F = np.array([[1.0, 0.0], [1.0, 1.0], [1.0, 1.0]])  # targets 0 and 2 exact
    G = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 1.0]])  # targets 0 and 1 exact
    r = paired_exact(F, G, T)
    assert (r["gained"], r["lost"]) == (1, 1) and r["p"] == pytest.approx(1.0)
