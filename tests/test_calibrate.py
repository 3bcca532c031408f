"""Self-calibration (decoders/calibrate.py) and the gain-marginal lattice decoder: the closed
form of the gain integrated out against a numerical minimisation, its known-gain limit, and a
small scene whose board is 5 mm further and whose laser is 5% weaker than assumed, decoded
wrong as assumed and right once calibrated from its stacks."""

from __future__ import annotations

import numpy as np
import pytest
from omegaconf import OmegaConf
from scipy.optimize import minimize_scalar

from nlos_learn.bayes.posterior import UnitsPrior
from nlos_learn.decoders.calibrate import SelfCalibratingDecoder, value_of, with_values
from nlos_learn.decoders.lattice import lattice_map
from nlos_learn.decoders.refine import LatticeDecoder, LikelihoodSearch, gain_marginal


def _problem(rng, J=10, gain=1.0, noise=1.0, cond=1e6):
    """G = A^T A, h = A^T y (nats, unit noise variance) and the binary truth f of y = gain A f
    + noise, A (4 J, J) with singular values spanning ``cond`` (as the transport's do)."""
    U, _ = np.linalg.qr(rng.normal(size=(4 * J, J)))
    V, _ = np.linalg.qr(rng.normal(size=(J, J)))
    A = U @ np.diag(100.0 * np.logspace(0, -np.log10(cond) / 2, J)) @ V.T / noise
    f = (rng.random(J) < 0.4).astype(np.float64)
    y = gain * A @ f + rng.normal(size=4 * J)
    return A.T @ A, A.T @ y, f


def test_gain_marginal_is_the_energy_minimised_over_the_gain():
    """For any f, 1/2 f^T G_s f - h_s^T f is min over u of 1/2 (f - u c)^T G (f - u c) +
    (u - 1)^2 / (2 sigma^2) (c = G^-1 h), up to one constant; sigma -> 0 gives G, h back."""
    rng = np.random.default_rng(3)
    G, h, _ = _problem(rng, cond=10.0)  # c = G^-1 h by a plain solve: well conditioned
    sigma = 0.05
    Gs, hs = gain_marginal(G, h, sigma)
    c = np.linalg.solve(G, h)
    diffs = []
    for _ in range(6):
        f = (rng.random(len(h)) < 0.5).astype(np.float64)

        def energy(u, f=f):
            d = f - u * c
            return 0.5 * d @ G @ d + 0.5 * (u - 1.0) ** 2 / sigma**2

        best = minimize_scalar(energy, method="brent", tol=1e-12)  # a quadratic in u
        diffs.append(best.fun - (0.5 * f @ Gs @ f - hs @ f))
    assert np.ptp(diffs) < 1e-6 * max(1.0, abs(diffs[0]))
    G0, h0 = gain_marginal(G, h, 1e-7)
    assert np.allclose(G0, G, rtol=1e-6, atol=1e-6 * np.abs(G).max())
    assert np.allclose(h0, h, rtol=1e-6)


def test_a_dimmer_stack_breaks_the_known_gain_map_not_the_marginal():
    """y = 0.93 A f + noise, A ill-conditioned, ten draws: the MAP with the gain taken as 1 is
    another state for some of them, the MAP with the gain integrated out (sigma 5%) is the
    truth for all, and its gain estimate is 0.93."""
    lp = UnitsPrior(3, 4, 0, 12).count_table()
    known_exact = 0
    for seed in range(10):
        G, h, truth = _problem(np.random.default_rng(seed), J=12, gain=0.93, noise=0.1)
        known_exact += np.array_equal(lattice_map(G, h, lp).map, truth)
        marginal = lattice_map(*gain_marginal(G, h, 0.05), lp)
        assert np.array_equal(marginal.map, truth) and marginal.complete
        assert h @ truth / (truth @ G @ truth) == pytest.approx(0.93, abs=0.01)
    assert known_exact <= 8


def test_values_of_listed_keys_are_read_and_set():
    cfg = {"scene": {"target": {"distance": 0.1, "center": [0.0, 0.02]}}}
    moved = with_values(cfg, {"scene.target.center.1": 0.03, "scene.target.distance": 0.2})
    assert value_of(moved, "scene.target.center.1") == 0.03
    assert (
        value_of(moved, "scene.target.distance") == 0.2
        and cfg["scene"]["target"]["distance"] == 0.1
    )


TINY = [
    "corpus=units_small",
    "scene.camera.resolution=[16,16]",
    "scene.target.cells=[4,4]",
    "target.max_units=8",
    "corpus.n=40",
    "corpus.split.test=8",
    "noise.snr_db=25",
    "scene.target.distance=0.1",
]


def test_self_calibration_survives_a_moved_board_and_a_weaker_laser(tmp_path):
    """Stacks of a board 5 mm further than assumed and a laser 5% weaker: the lattice decoder
    under the assumption recovers none of 8 test targets; calibrated jointly from the same 8
    stacks (distance, yaw, pitch; the gain per stack) it recovers every one, with the distance
    within 1 mm and the gain within 2% of the truth. The assumed scene's stacks stay exact."""
    from nlos_learn.datasets import split_indices
    from nlos_render.corpus.config import compose
    from nlos_render.corpus.sampler import Sampler

    cache = str(tmp_path / "basis")
    assumed = compose([*TINY, f"corpus.basis_cache={cache}"])
    truth = Sampler(
        compose(
            [
                *TINY,
                "scene.target.distance=0.105",
                "scene.laser.power=0.095",
                f"corpus.basis_cache={cache}",
            ]
        )
    )
    same = Sampler(assumed)
    config = OmegaConf.to_container(assumed, resolve=True)
    like = LikelihoodSearch(config, "all", cache)
    spread = {"scene.target.distance": 0.01, "scene.target.yaw": 1.0, "scene.target.pitch": 1.0}
    idx = split_indices(assumed, "test")
    for sampler, nominal_exact in ((truth, 0), (same, len(idx))):
        samples = [sampler.sample(int(i)) for i in idx]
        Y = np.stack([s.y.reshape(-1).astype(np.float64) / like.peak for s in samples], 1)
        T = [s.f.reshape(-1) > 0.5 for s in samples]
        nominal = LatticeDecoder(like)
        assert sum(np.array_equal(nominal(y) > 0.5, t) for y, t in zip(Y.T, T, strict=True)) == (
            nominal_exact
        )
        dec = SelfCalibratingDecoder(like, config, spread, 0.05, basis_cache=cache)
        joint = dec.calibrate(Y)
        got = [np.array_equal(dec(y) > 0.5, t) for y, t in zip(Y.T, T, strict=True)]
        assert all(got)
        if sampler is truth:
            assert joint["scene.target.distance"] == pytest.approx(0.105, abs=1e-3)
            assert np.mean([h["gain"] for h in dec.history]) == pytest.approx(0.95, abs=0.02)
