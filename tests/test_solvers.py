"""Numerical baselines on a tiny analytic problem (9 spots, 4x4 cells, 16x16 px, float64)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import small_cfg, transport_for

from nlos_learn.solvers import FISTA, Tikhonov, TruncatedSVD, as_matrix


@pytest.fixture(scope="module")
def A():
    basis = transport_for(small_cfg(), dtype="float64").basis()  # (9, 16, 16, 16)
    a = as_matrix(basis)
    return a / np.abs(a).max()  # peak 1: y in units of the brightest pixel of one cell


def test_tikhonov_and_tsvd_recover_noiseless(A, rng):
    f = rng.random(A.shape[1])
    y = A @ f
    # cond(A) ~ 3e5: float64 leaves ~1e-10; lambda / s_min^2 ~ 1e-11 adds a bias below that
    for solver in (Tikhonov(A, rel_lambda=1e-22), TruncatedSVD(A, rtol=1e-12)):
        np.testing.assert_allclose(solver(y), f, atol=1e-8)
    # dropping the smallest singular value loses a direction: no longer recovered
    assert np.abs(TruncatedSVD(A, k=A.shape[1] - 1)(y) - f).max() > 1e-2
    # strong regularisation biases the solution
    assert np.abs(Tikhonov(A, rel_lambda=1e-2)(y) - f).max() > 1e-2


def test_fista_monotone_and_beats_least_squares_on_sparse_noisy(A, rng):
    f = np.zeros(A.shape[1])
    f[[1, 6, 11]] = 1.0
    y_clean = A @ f
    y = y_clean + 1e-3 * np.abs(y_clean).max() * rng.standard_normal(y_clean.shape)
    solver = FISTA(A, rel_mu=1e-4, iterations=5000)
    f_fista = solver(y)
    h = np.array(solver.history)
    assert np.all(np.diff(h) <= 0) and h[-1] < 0.01 * h[0]  # monotone (MFISTA), converging
    assert f_fista.min() >= 0 and f_fista.max() <= 1  # the box prior
    assert set(np.argsort(f_fista)[-3:]) == {1, 6, 11}  # the support is found
    err = np.linalg.norm(f_fista - f)
    err_ls = np.linalg.norm(np.linalg.lstsq(A, y, rcond=None)[0] - f)
    err_tik = min(np.linalg.norm(Tikhonov(A, lam)(y) - f) for lam in (1e-8, 1e-6, 1e-4, 1e-2))
    assert err < 0.05 * err_ls and err < 0.5 * err_tik
    plain = FISTA(A, rel_mu=1e-4, iterations=5000, monotone=False)
    h_plain = np.array((plain(y), plain.history)[1])
    assert h_plain[-1] <= h[-1] * (1 + 1e-4)  # plain FISTA reaches the same objective
    assert np.max(np.diff(h_plain)) > 0  # ... without the monotone safeguard it oscillates
