"""Self-calibration under interreflection (decoders/calibrate_pairs.py): a tiny scene 0.1 m
from the wall, where the pair terms carry a third of the light, its board 1 cm further, 1 cm
sideways and its laser 8% weaker than assumed."""

from __future__ import annotations

import numpy as np
import pytest
from omegaconf import OmegaConf
from test_calibrate import TINY as CALIBRATE_TINY

TINY = [*CALIBRATE_TINY, "transport.orders=-1"]  # 0.1 m, 25 dB, 4x4 cells
MOVED = ["scene.target.center=[0.01,0.0]", "scene.target.distance=0.11", "scene.laser.power=0.092"]
SPREAD = {"scene.target.distance": 0.01, "scene.target.yaw": 1.0, "scene.target.pitch": 1.0}
LATERAL = {"scene.target.center.0": 0.01, "scene.target.center.1": 0.01}


@pytest.fixture(scope="module")
def moved(tmp_path_factory):
    """(cache, assumed config, its likelihood and sampler, the spots, the stacks Y (M, 7) of
    test targets 1..7 of the moved scene, their truths T (7, J), the known capture (target 0's
    stack, its cell values))."""
    from nlos_learn.datasets import split_indices
    from nlos_learn.decoders.refine import LikelihoodSearch
    from nlos_render.corpus.config import compose
    from nlos_render.corpus.sampler import Sampler

    cache = str(tmp_path_factory.mktemp("basis"))
    assumed = compose([*TINY, f"corpus.basis_cache={cache}"])
    config = OmegaConf.to_container(assumed, resolve=True)
    sampler = Sampler(assumed)
    like = LikelihoodSearch(config, "all", cache, sampler=sampler)
    truth = Sampler(compose([*TINY, *MOVED, f"corpus.basis_cache={cache}"]))
    samples = [truth.sample(int(i)) for i in split_indices(assumed, "test")]
    Y = np.stack([s.y.reshape(-1).astype(np.float64) / like.peak for s in samples], 1)
    T = np.stack([s.f.reshape(-1) > 0.5 for s in samples])
    spots = "all"
    return (
        cache,
        config,
        like,
        sampler,
        spots,
        Y[:, 1:],
        T[1:],
        (Y[:, :1], T[:1] * like.prior.value),
    )


def exact(decoder, Y, T) -> int:
    return sum(np.array_equal(decoder(y) > 0.5, t) for y, t in zip(Y.T, T, strict=True))


def test_one_known_target_calibrates_the_radiosity_model(moved):
    """The pair-term decoder as assumed recovers none of the 7 targets; under the radiosity
    model one known capture first pins the offset to 1 mm and the distance to 2 mm (here the
    stack grows 2.8% per mm of distance, so gain and distance trade: 1 mm is worth 0.028 of
    gain, and the laser is 1.6 of the gain's spreads weaker than assumed; fitted 108.8 mm),
    and every one of the 7 decodes exactly, their gain within 0.01 of what the fitted distance
    calls for (the true 0.92, plus 0.028 per mm short). The fit to the unknown stacks takes
    as its prior what the known capture left, centred on that fit, not on the assumption
    (centred there, the prior pulled a 1 deg tilt in the attainable scene back to 0 of 10;
    benchmarks/results/mismatch_interreflection_known.md)."""
    from nlos_learn.decoders.calibrate_pairs import SelfCalibratingPairDecoder
    from nlos_learn.decoders.interreflection import PairTermDecoder

    cache, config, like, sampler, spots, Y, T, known = moved
    every = np.arange(sampler.scene.n_spots)
    assert exact(PairTermDecoder(like, sampler.factors, spots=every), Y, T) == 0
    dec = SelfCalibratingPairDecoder(like, config, SPREAD | LATERAL, 0.05, spots, cache)
    dec.calibrate(None, known=known)  # the known capture first, as calibrate(Y, known) does
    assert dec.key_prior.known and np.allclose(dec.key_prior.centre, 0.0)
    assert not np.allclose(dec.key_prior.assumption, 0.0)
    joint = dec.calibrate(Y)
    assert joint["scene.target.center.0"] == pytest.approx(0.01, abs=1e-3)
    assert joint["scene.target.center.1"] == pytest.approx(0.0, abs=1e-3)
    assert joint["scene.target.distance"] == pytest.approx(0.11, abs=2e-3)
    assert exact(dec, Y, T) == len(T)
    gain = np.mean([h["gain"] for h in dec.history])
    # the gain that the fitted distance calls for: 0.028 of it per mm short (fitted: 108.8 mm,
    # gain 0.952 against 0.950)
    short_mm = (0.11 - joint["scene.target.distance"]) * 1e3
    assert gain == pytest.approx(0.92 * (1 + 0.028 * short_mm), abs=0.01)
    assert len(dec.known_gains) == 1


def test_the_stacks_alone_calibrate_the_radiosity_model(moved):
    """From the 7 stacks alone, no known capture: the coarse search of the decodes' energy
    finds the scene where the decodes are right, and the alternation from there pins the
    lateral offset to 1 mm (f binary: a board shifted by a tenth of a cell is no other f) and
    the distance to 2 mm (gain and distance trade, 2.8% per mm); every one decodes exactly.
    The search's first scene is the assumption, and it is not the lowest."""
    from nlos_learn.decoders.calibrate_pairs import SelfCalibratingPairDecoder

    cache, config, like, _, spots, Y, T, _ = moved
    dec = SelfCalibratingPairDecoder(like, config, SPREAD | LATERAL, 0.05, spots, cache)
    joint = dec.calibrate(Y)
    assert joint["scene.target.center.0"] == pytest.approx(0.01, abs=1e-3)
    assert joint["scene.target.center.1"] == pytest.approx(0.0, abs=1e-3)
    assert joint["scene.target.distance"] == pytest.approx(0.11, abs=2e-3)
    energies = [s["energy"] for s in dec.searched]
    assert dec.searched[0]["scene.target.distance"] == pytest.approx(0.1)
    assert min(energies) < energies[0]
    assert exact(dec, Y, T) == len(T)


@pytest.mark.slow
def test_without_the_search_the_alternation_stalls(moved):
    """The same stacks and keys, the coarse search off (``profile=0``): the alternation starts
    from decodes under the assumed scene, all wrong, and stays there (the offset > 5 mm off, no
    decode exact)."""
    from nlos_learn.decoders.calibrate_pairs import SelfCalibratingPairDecoder

    cache, config, like, _, spots, Y, T, _ = moved
    dec = SelfCalibratingPairDecoder(like, config, SPREAD | LATERAL, 0.05, spots, cache, profile=0)
    joint = dec.calibrate(Y)
    assert not dec.searched
    assert abs(joint["scene.target.center.0"] - 0.01) > 5e-3 and exact(dec, Y, T) == 0


@pytest.mark.slow
def test_three_bounce_self_calibration_fails_under_the_pair_terms(moved):
    """The same scene assumed with three bounces (``transport.orders=0``), self-calibrated from
    the same known capture and 7 stacks: at most 5 of the 7 decode exactly (its model lacks
    the pair terms, a third of the light here), where the radiosity model's recovers all 7."""
    from nlos_learn.decoders.calibrate import SelfCalibratingDecoder
    from nlos_learn.decoders.refine import LikelihoodSearch
    from nlos_render.corpus.config import compose

    cache, _, _, _, _, Y, T, known = moved
    flat = compose([*TINY, "transport.orders=0", f"corpus.basis_cache={cache}"])
    flat = OmegaConf.to_container(flat, resolve=True)
    like = LikelihoodSearch(flat, "all", cache)
    three = SelfCalibratingDecoder(like, flat, SPREAD | LATERAL, 0.05, basis_cache=cache)
    three.calibrate(Y, known=known)
    assert exact(three, Y, T) <= 5


def compass(energy, sigma):
    """:func:`compass_search` about 0 of an energy of the offsets in spreads, ``energy(u)``,
    u (K,) = theta / sigma: (theta, the offsets it scored, in spreads)."""
    from nlos_learn.decoders.calibrate_pairs import compass_search

    sigma = np.asarray(sigma, dtype=np.float64)
    scored = []

    def score(theta):
        scored.append(theta / sigma)
        return float(energy(theta / sigma))

    return compass_search(score, sigma, np.zeros(sigma.size)), np.array(scored)


def rough(u) -> float:
    """A deterministic roughness of the offsets u, amplitude 0.2 (no basin of its own wider
    than a quarter spread)."""
    return 0.1 * (np.sin(37.0 * u).sum() + np.cos(23.0 * u[::-1] * (1 + u)).sum()) / u.size


def test_the_search_finds_a_basin_one_spread_off_behind_a_rim():
    """As measured at a 1 deg tilt in the attainable scene (calibrate_pairs.profile): away from
    the truth the energy is a rough plateau, and a quarter-spread step toward the truth can
    rise (there, with the distance 2.5 mm off, yaw +0.25 deg rose from 205209 to 241194
    nats). Here the basin (the truth one spread along the second key) lies behind a rim a
    quarter step rises onto; the search's long step passes it and ends within a tenth of a
    spread of the truth (a walk key by key in quarter spreads, the search before this one,
    ends at (0.5, -0.25, 0.25) spreads), every scene it scores within the 3-spread bounds,
    the first the assumption."""
    truth = np.array([0.0, 1.0, 0.0])

    def energy(u):
        r = np.sqrt(np.sum((u - truth) ** 2))
        return 4.0 * min(r * r / 0.25, 1.0) + np.exp(-(((r - 0.75) / 0.15) ** 2)) + rough(u)

    theta, scored = compass(energy, [0.01, 1.0, 1.0])
    assert np.allclose(theta / [0.01, 1.0, 1.0], truth, atol=0.1)
    assert np.all(np.abs(scored) <= 3 + 1e-9) and np.allclose(scored[0], 0)


def test_the_search_follows_a_valley_across_the_keys_and_stops_at_its_bounds():
    """A smooth valley along no key (distance and yaw traded, coupling 0.5) with its floor 2
    spreads out on both is followed to its floor; an energy that falls without end along one
    key stops at that key's 3-spread bound. (A narrower valley, coupling 0.9, stops short of
    its floor where no single key's step lowers it: what the search leaves to the alternation
    of decodes and fits.)"""
    floor = np.array([2.0, 2.0, 0.0])
    turn = np.array([[1.0, -0.5, 0.0], [-0.5, 1.0, 0.0], [0.0, 0.0, 1.0]])

    def valley(u):
        d = u - floor
        return float(d @ turn @ d)

    theta, _ = compass(valley, [0.01, 1.0, 1.0])
    assert np.allclose(theta / [0.01, 1.0, 1.0], floor, atol=0.125)
    theta, scored = compass(lambda u: -u[0] + 0.1 * u[1] ** 2, [0.01, 1.0, 1.0])
    assert theta[0] == pytest.approx(0.03) and np.max(scored[:, 0]) <= 3 + 1e-9
