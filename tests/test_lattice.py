"""Lattice decoding (decoders/lattice.py) against exhaustive enumeration: the LLL basis is
a reduced basis of the same lattice, the closest point is the closest, and the MAP, the
states within ``spread`` nats and their posterior mean are those of all 2^J binary states."""

import itertools
import math

import numpy as np
import pytest

from nlos_learn.bayes.posterior import UnitsPrior
from nlos_learn.decoders.lattice import _search, lattice_map, lll_reduce


def ill_conditioned(J, rng, cond=1e6, scale=1e4):
    """G (J, J) = A^T A of a random A whose singular values span ``cond``; h of a binary
    truth under unit noise (nats)."""
    U, _ = np.linalg.qr(rng.normal(size=(3 * J, J)))
    V, _ = np.linalg.qr(rng.normal(size=(J, J)))
    s = np.sqrt(scale) * np.logspace(0, -np.log10(cond) / 2, J)
    A = U @ np.diag(s) @ V.T
    truth = (rng.random(J) < 0.4).astype(np.float64)
    y = A @ truth + rng.normal(size=3 * J)
    return A.T @ A, A.T @ y, truth


def log_prior_table(prior: UnitsPrior) -> np.ndarray:
    return prior.count_table()


def exhaustive(G, h, lp):
    """U of all 2^J binary states (rows of F) by direct evaluation."""
    J = len(h)
    F = np.array(list(itertools.product([0.0, 1.0], repeat=J)))
    U = 0.5 * np.einsum("si,ij,sj->s", F, G, F) - F @ h - lp[F.sum(1).astype(int)]
    return F, U


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_lll_gives_a_reduced_basis_of_the_same_lattice(seed):
    rng = np.random.default_rng(seed)
    n = 12
    B = np.linalg.cholesky(ill_conditioned(n, rng)[0] + np.eye(n)).T
    Bred, T = lll_reduce(B)
    assert np.allclose(B @ T, Bred, atol=1e-9 * np.abs(B).max())
    assert round(abs(np.linalg.det(T.astype(np.float64)))) == 1  # unimodular: same lattice
    Q, R = np.linalg.qr(Bred)
    r = np.abs(np.diag(R))
    mu = R / np.diag(R)[:, None]
    iu = np.triu_indices(n, 1)
    assert np.all(np.abs(mu[iu]) <= 0.5 + 1e-9)  # size-reduced
    sub = mu[np.arange(n - 1), np.arange(1, n)]  # mu_{k, k-1}
    assert np.all(r[1:] ** 2 >= (0.99 - sub**2) * r[:-1] ** 2 - 1e-9)  # Lovasz condition
    # reduction shortens: the first vector is no longer than the shortest input column
    assert np.linalg.norm(Bred[:, 0]) <= np.linalg.norm(B, axis=0).min() + 1e-9


def test_closest_point_is_the_closest_of_a_box():
    rng = np.random.default_rng(3)
    n = 4
    B = rng.normal(size=(n, n)) + 2 * np.eye(n)
    t = rng.normal(size=n) * 3
    Q, R = np.linalg.qr(B)
    s = np.sign(np.diag(R))
    Q, R = Q * s, R * s[:, None]
    z, _, kept, _, complete = _search(
        R,
        Q.T @ t,
        np.eye(n, dtype=np.int64),
        np.zeros(n + 1),
        0.0,
        math.inf,
        0.0,
        1,
        10**6,
        True,
    )
    assert complete and kept == 1
    box = np.array(list(itertools.product(range(-6, 7), repeat=n)), dtype=np.float64)
    d = np.sum((box @ B.T - t) ** 2, axis=1)
    assert np.sum((B @ z[0] - t) ** 2) == pytest.approx(d.min(), rel=1e-12)


@pytest.mark.parametrize("seed", range(6))
def test_map_and_spread_equal_exhaustive_enumeration(seed):
    rng = np.random.default_rng(10 + seed)
    J = 12
    prior = UnitsPrior(3, 4, 2, 8)
    G, h, _ = ill_conditioned(J, rng, cond=1e8)
    lp = log_prior_table(prior)
    F, U = exhaustive(G, h, lp)
    spread = 12.0
    res = lattice_map(G, h, lp, spread=spread, max_states=4096)
    assert res.complete
    best = np.argmin(U)
    assert np.array_equal(res.map, F[best])
    # the list: exactly the admissible states within spread nats of the MAP, in order of U
    near = np.flatnonzero(U <= U[best] + spread)
    assert len(res.states) == len(near)
    got = {tuple(s) for s in res.states.astype(int)}
    assert got == {tuple(F[i].astype(int)) for i in near}
    assert np.allclose(res.Us - res.Us[0], np.sort(U[near]) - U[best], atol=1e-6)
    w = np.exp(-(U[near] - U[best]))
    assert np.allclose(res.mean, (w[:, None] * F[near]).sum(0) / w.sum(), atol=1e-9)


def test_the_off_binary_penalty_changes_nothing_but_the_work():
    rng = np.random.default_rng(7)
    G, h, _ = ill_conditioned(12, rng, cond=1e8)
    lp = log_prior_table(UnitsPrior(3, 4, 0, 12))
    maps = [lattice_map(G, h, lp, lam=lam).map for lam in (0.5, 15.0, 400.0)]
    assert all(np.array_equal(m, maps[0]) for m in maps)


def test_node_budget_reports_incomplete_and_stays_admissible():
    rng = np.random.default_rng(8)
    J = 40
    G, h, _ = ill_conditioned(J, rng, cond=1e9, scale=1e6)
    prior = UnitsPrior(5, 8, 5, 20)
    res = lattice_map(G, h, log_prior_table(prior), max_nodes=50)
    assert not res.complete
    assert prior.n_min <= res.map.sum() <= prior.n_max
    assert set(np.unique(res.map)) <= {0.0, 1.0}


def test_bad_arguments_raise():
    G = np.eye(4)
    with pytest.raises(ValueError, match="log_prior"):
        lattice_map(G, np.zeros(4), np.zeros(4))
    with pytest.raises(ValueError, match="lam"):
        lattice_map(G, np.zeros(4), np.zeros(5), lam=0.0)


@pytest.mark.parametrize("block_size", [0, 6])
def test_fplll_reduction_is_the_same_lattice_and_the_same_map(block_size):
    """fplll's LLL and BKZ (decoders/reduction.py): a unimodular transform of the exact basis,
    no longer than the hand-written LLL's first vector allows, and the decoder's MAP and list
    are those of exhaustive enumeration whichever reduction it runs on."""
    from nlos_learn.decoders.reduction import fplll_reduce

    rng = np.random.default_rng(21 + block_size)
    J = 12
    G, h, _ = ill_conditioned(J, rng, cond=1e8)
    B = np.linalg.cholesky(G + np.eye(J)).T
    Bred, T = fplll_reduce(B, block_size=block_size)
    assert np.allclose(B @ T, Bred, atol=1e-9 * np.abs(B).max())
    assert round(abs(np.linalg.det(T.astype(np.float64)))) == 1
    ours, _ = lll_reduce(B)
    assert np.linalg.norm(Bred[:, 0]) <= 1.01 * np.linalg.norm(ours[:, 0])
    lp = log_prior_table(UnitsPrior(3, 4, 2, 8))
    F, U = exhaustive(G, h, lp)
    reduce = lambda M: fplll_reduce(M, block_size=block_size)  # noqa: E731
    res = lattice_map(G, h, lp, spread=6.0, max_states=4096, reduce=reduce)
    assert res.complete and np.array_equal(res.map, F[np.argmin(U)])
    assert len(res.states) == int(np.sum(U <= U.min() + 6.0))
