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
from nlos_learn.decoders.calibrate import (
    SelfCalibratingDecoder,
    fit_known,
    linear_terms,
    value_of,
    with_values,
)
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
    "transport.orders=0",  # three-bounce self-calibration (every order: test_calibrate_pairs)
]


@pytest.fixture(scope="module")
def tiny_cache(tmp_path_factory):
    """One basis cache for this module's tiny scenes (the assumed one is shared)."""
    return str(tmp_path_factory.mktemp("basis"))


def test_self_calibration_survives_a_moved_board_and_a_weaker_laser(tiny_cache):
    """Stacks of a board 5 mm further than assumed and a laser 5% weaker: the lattice decoder
    under the assumption recovers none of 8 test targets; calibrated jointly from the same 8
    stacks (distance, yaw, pitch; the gain per stack) it recovers every one, with the distance
    within 1 mm and the gain within 2% of the truth. The assumed scene's stacks stay exact."""
    from nlos_learn.datasets import split_indices
    from nlos_render.corpus.config import compose
    from nlos_render.corpus.sampler import Sampler

    cache = tiny_cache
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


@pytest.fixture(scope="module")
def sideways(tiny_cache):
    """(config, likelihood, stacks Y (M, 7) of test targets 1..7 and truths T (7, J) of a board
    1 cm sideways of where it is assumed (a tenth of a cell), the known capture of target 0)."""
    from nlos_learn.datasets import split_indices
    from nlos_render.corpus.config import compose
    from nlos_render.corpus.sampler import Sampler

    cache = tiny_cache
    assumed = compose([*TINY, f"corpus.basis_cache={cache}"])
    moved = [*TINY, "scene.target.center=[0.01,0.0]", f"corpus.basis_cache={cache}"]
    config = OmegaConf.to_container(assumed, resolve=True)
    like = LikelihoodSearch(config, "all", cache)
    truth = Sampler(compose(moved))
    samples = [truth.sample(int(i)) for i in split_indices(assumed, "test")]
    Y = np.stack([s.y.reshape(-1).astype(np.float64) / like.peak for s in samples], 1)
    T = np.stack([s.f.reshape(-1) > 0.5 for s in samples])
    return config, like, Y[:, 1:], T[1:], (Y[:, :1], T[:1] * like.prior.value)


LATERAL_SPREAD = {
    "scene.target.distance": 0.01,
    "scene.target.yaw": 1.0,
    "scene.target.pitch": 1.0,
    "scene.target.center.0": 0.01,
    "scene.target.center.1": 0.01,
}


def _calibrated_exact(sideways, cache, known):
    """(the joint fit, exact decodes of the 7 stacks, the decoder) calibrated on the 7 stacks
    after the ``known`` capture (or none)."""
    config, like, Y, T, _ = sideways
    dec = SelfCalibratingDecoder(like, config, LATERAL_SPREAD, 0.05, basis_cache=cache)
    joint = dec.calibrate(Y, known=known)
    exact = sum(np.array_equal(dec(y) > 0.5, t) for y, t in zip(Y.T, T, strict=True))
    return joint, exact, dec


def test_one_known_target_pins_the_lateral_offset(sideways, tiny_cache):
    """A board 1 cm sideways: the lattice decoder as assumed recovers at most 2 of the 7
    targets; one capture of a known target first pins the offset to 1 mm (distance, yaw,
    pitch and both lateral offsets fitted), and the 7 stacks decode exactly."""
    _, like, Y, T, known = sideways
    nominal = LatticeDecoder(like)
    assert sum(np.array_equal(nominal(y) > 0.5, t) for y, t in zip(Y.T, T, strict=True)) <= 2
    joint, exact, dec = _calibrated_exact(sideways, tiny_cache, known)
    assert joint["scene.target.center.0"] == pytest.approx(0.01, abs=1e-3)
    assert joint["scene.target.center.1"] == pytest.approx(0.0, abs=1e-3)
    assert exact == len(T) and len(dec.known_gains) == 1


@pytest.mark.slow
def test_unknown_targets_leave_the_lateral_offset_free(sideways, tiny_cache):
    """The same 7 stacks without the known capture: the offset stays > 5 mm off and at most 2
    decode exactly (a shifted board is another f)."""
    joint, exact, _ = _calibrated_exact(sideways, tiny_cache, None)
    assert abs(joint["scene.target.center.0"] - 0.01) > 5e-3 and exact <= 2


class _Linear:
    """A(theta) = A + sum_k theta_k D_k exactly: what fit_known sees of a LinearScene."""

    def __init__(self, A, D):
        self.A, self.D = A, D

    def matrix(self, theta):
        return self.A + np.tensordot(theta, self.D, 1)

    def terms(self, f):
        return linear_terms(self.A, self.D, f)


def test_fit_known_is_unbiased_and_its_precision_is_the_spread_it_leaves():
    """y_s = g_s A(theta) f_s + unit noise, A(theta) linear in theta, f_s known, three stacks:
    over 800 noise draws the estimates of theta and of the gains centre on the truth (within 4
    standard errors) and (theta_hat - theta) has the covariance the returned precision says,
    within 20% on its diagonal (a variance over 800 draws: sd 5%; the prior negligible: sigma
    1e3 times the data's spread)."""
    rng = np.random.default_rng(11)
    M, J, K, S = 60, 6, 2, 3
    lin = _Linear(rng.normal(size=(M, J)), 0.3 * rng.normal(size=(K, M, J)))
    theta, gains = np.array([0.2, -0.1]), np.array([0.97, 1.02, 1.0])
    F = (rng.random((S, J)) < 0.5).astype(np.float64)
    F[:, 0] = 1.0
    clean = np.stack([g * lin.matrix(theta) @ f for g, f in zip(gains, F, strict=True)], 1)
    W2 = np.ones((M, S))
    est, gest, covs = [], [], []
    for _ in range(800):
        Y = clean + rng.normal(size=(M, S))
        t, g, H = fit_known(lin, Y, F, W2, np.zeros(K), np.ones(S), [1e3] * K, 1e3)
        est.append(t)
        gest.append(g)
        covs.append(np.linalg.inv(H))
    est, gest = np.array(est), np.array(gest)
    se = est.std(0) / np.sqrt(len(est))
    assert np.all(np.abs(est.mean(0) - theta) < 4 * se)
    assert np.all(np.abs(gest.mean(0) - gains) < 4 * gest.std(0) / np.sqrt(len(gest)))
    predicted = np.mean(covs, 0)
    assert np.allclose(np.diag(np.cov(est.T)), np.diag(predicted), rtol=0.2)


def test_the_key_prior_follows_each_relinearisation_and_a_known_fit():
    """Both self-calibrating decoders keep their prior in one KeyPrior: centred on the
    assumption until known captures are fitted, then on their fit; every re-linearisation at
    theta moves the assumption and the centre by -theta, never the precision."""
    from nlos_learn.decoders.calibrate import KeyPrior

    kp = KeyPrior([0.002, 1.0])
    assert not kp.known and kp()[1] is None
    kp.shift(np.array([0.001, -0.5]))
    np.testing.assert_allclose(kp.assumption, [-0.001, 0.5])
    np.testing.assert_allclose(kp.centre, [-0.001, 0.5])
    precision = np.array([[4e6, 1.0], [1.0, 2.0]])
    kp.after_known(precision)
    assert kp.known
    np.testing.assert_allclose(kp.centre, 0.0)
    np.testing.assert_allclose(kp.assumption, [-0.001, 0.5])
    kp.shift(np.array([0.0005, 0.25]))
    centre, prec = kp()
    np.testing.assert_allclose(centre, [-0.0005, -0.25])
    np.testing.assert_allclose(kp.assumption, [-0.0015, 0.25])
    np.testing.assert_array_equal(prec, precision)
