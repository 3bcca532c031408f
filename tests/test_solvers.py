"""Numerical baselines on a tiny analytic problem (9 spots, 4x4 cells, 16x16 px, float64)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import small_cfg, transport_for
from scipy.optimize import minimize

from nlos_learn.decoders.solvers import (
    FISTA,
    JanssonVanCittert,
    Tikhonov,
    TruncatedSVD,
    _grad,
    as_matrix,
    total_variation,
    tv_prox,
)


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


def test_jansson_van_cittert_converges_in_the_box(A, rng):
    # the same problem made well-conditioned: singular values floored at 0.1 s_max
    U, s, Vt = np.linalg.svd(A, full_matrices=False)
    Aw = U @ np.diag(np.maximum(s, 0.1 * s[0])) @ Vt
    f = rng.uniform(0.1, 0.9, A.shape[1])
    errs = []
    for iterations in (100, 2000):
        solver = JanssonVanCittert(Aw, iterations=iterations)
        f_jvc = solver(Aw @ f)
        assert f_jvc.min() >= 0 and f_jvc.max() <= 1
        errs.append(np.abs(f_jvc - f).max())
    assert errs[1] < 1e-3 < 0.1 * errs[0]
    assert np.all(np.diff(solver.history) <= 1e-15)  # the residual falls monotonically
    with pytest.raises(ValueError, match="relaxation=3"):
        JanssonVanCittert(A, relaxation=3)


def test_tv_prox_matches_brute_force():
    """FGP against Powell on the same objective with TV smoothed by eps = 1e-7, 3x3 grid, with
    an entry above the box and a flat region."""
    v = np.array([[0.9, 1.3, 0.2], [0.1, 0.8, 0.5], [-0.2, 0.6, 0.7]])
    lam, eps = 0.15, 1e-7
    x, _ = tv_prox(v, lam, iterations=3000)

    def objective(z):
        dr, dc = _grad(z.reshape(3, 3))
        return (
            0.5 * np.sum((z.reshape(3, 3) - v) ** 2) + lam * np.sqrt(dr**2 + dc**2 + eps**2).sum()
        )

    ref = minimize(
        objective,
        np.clip(v, 0, 1).ravel(),
        method="Powell",
        bounds=[(0, 1)] * 9,
        options={"xtol": 1e-12, "ftol": 1e-15, "maxiter": 20000},
    )
    np.testing.assert_allclose(x.ravel(), ref.x, atol=1e-4)
    assert x.max() == 1  # the upper bound is active (v has 1.3)
    assert total_variation(x) < total_variation(np.clip(v, 0, 1))


def test_fista_tv_beats_l1_on_a_blocky_target(A, rng):
    f = np.zeros((4, 4))
    f[:, :2], f[2:, 2:] = 0.8, 0.3
    f = f.ravel()
    y_clean = A @ f
    y = y_clean + 1e-3 * np.abs(y_clean).max() * rng.standard_normal(y_clean.shape)
    err = {}
    for prior in ("l1", "tv"):
        errs = []
        for rel_mu in (1e-6, 1e-5, 1e-4):
            solver = FISTA(A, rel_mu, iterations=500, prior=prior, cells=(4, 4), tv_iterations=10)
            errs.append(np.linalg.norm(solver(y) - f))
            assert np.all(np.diff(solver.history) <= 0)  # monotone (MFISTA)
        err[prior] = min(errs)  # each prior at its best mu on the grid
    assert err["tv"] < 0.9 * err["l1"]  # measured 0.49 vs 0.61
    with pytest.raises(ValueError, match="cells=None"):
        FISTA(A, prior="tv")
