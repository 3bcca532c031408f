"""Self-calibration under interreflection (``transport.orders=-1``): the scene fitted to the
stacks where a stack is no longer A f.

The three-bounce :class:`~nlos_learn.decoders.calibrate.SelfCalibratingDecoder` fits the
geometry without f, by projecting out range(A(theta)); the pair terms (cell -> wall -> cell)
are not in that range, so here every fit is made with f known, the model exact in f:

- the radiosity stack is linearised in the offsets theta only, y(theta, f) ~ y_0(f) +
  sum_k theta_k (y_k+(f) - y_k-(f)) / (2 h_k), from the :class:`RadiosityFactors` of the
  assumed scene and of each key moved by +-h (:class:`RadiosityScene`); for a fixed f this is
  what ``fit_known`` fits (``terms``), and :class:`ShiftedFactors` gives the
  :class:`~nlos_learn.decoders.interreflection.PairTermDecoder` that model at any theta;
- known targets: (theta, gains) by :func:`fit_known`, re-linearised exactly at the estimate
  until the step is below 2% of the spread;
- unknown stacks of one setup (``calibrate(Y)``): first a coarse search (:meth:`profile`):
  a compass search, steps of one spread down to a quarter, for the scene whose decodes of a
  few stacks have the lowest exact-model energy; then the alternation: decode each stack
  under the current scene, fit (theta, gains) to the decodes, re-linearise; until the decodes
  repeat or the step is below 2% of the spread. The alternation alone stalls where the
  first decodes are wrong (beyond the pair-term decoder's own ~2 mm tolerance), and the
  three-bounce route, a variable projection that needs no f, is no help here: with the
  pair terms' coefficient free (the gain), the tangent's range absorbs a distance error
  almost whole (measured, 6 attainable-scene stacks 5 mm off: the distance's posterior sd 3-5
  mm, against 0.7 mm under three bounces). A decode's energy, f binary, does not;
- each stack: decoded under the calibrated scene, its gain (and, per stack, the geometry)
  refined with f known, decoded again until f repeats; the assumed scene's own decode is kept
  where the exact model's energy prefers it.

Units as in calibrate.py: stacks (M,) over the assumed scene's reference peak.
"""

from __future__ import annotations

import numpy as np
from omegaconf import OmegaConf

from nlos_learn.decoders.calibrate import STEP, KeyPrior, fit_known, value_of, with_values
from nlos_learn.decoders.interreflection import PairTermDecoder


def radiosity_factors_of(config: dict):
    """The :class:`RadiosityFactors` of a corpus config with ``transport.orders=-1``."""
    from nlos_render.corpus.sampler import config_radiosity_factors

    return config_radiosity_factors(OmegaConf.create(config))


def spot_indices(config: dict, spots) -> np.ndarray:
    """The spot indices (L',) of a spot selection (nlos_learn.data.spot_subset) of a config."""
    from nlos_learn.data import spot_subset
    from nlos_render.scene.geometry import Scene

    grid = Scene.from_config(OmegaConf.create(config), log_warnings=False).spot_grid
    return np.asarray(spot_subset(grid, spots))


def compass_search(score, sigma, mean, fractions=(1.0, 0.5, 0.25)) -> np.ndarray:
    """theta (K,) from 0: a compass search of ``score(theta)`` (each scene scored once) within
    ``mean`` +- 3 ``sigma`` (K,). At each step, ``fractions`` of sigma in turn: every key
    moved by +-step scored, the lowest taken while it lowers the score and followed on along
    its key while the score falls; then the next step. Last, the vertex of each key's
    parabola through its two final neighbours, kept if lower still. It ends where no key's
    step lowers the score: in a valley far from the keys' directions that is short of the
    floor."""
    sigma = np.asarray(sigma, dtype=np.float64)
    seen: dict[tuple, float] = {}  # offsets in eighths of a spread -> score

    def at(theta) -> tuple:
        return tuple(np.rint(8 * theta / sigma).astype(int).tolist())

    def scored(theta) -> float:
        if at(theta) not in seen:
            seen[at(theta)] = float(score(theta))
        return seen[at(theta)]

    def stepped(theta, k: int, step: float) -> np.ndarray | None:
        trial = theta.copy()
        trial[k] += step
        return trial if abs(trial[k] - mean[k]) <= 3 * sigma[k] + 1e-12 else None

    theta = np.zeros(sigma.size)
    best = scored(theta)
    for fraction in fractions:
        steps = fraction * sigma
        while True:
            polls = [
                (scored(trial), k, sign)
                for k in range(sigma.size)
                for sign in (1, -1)
                if (trial := stepped(theta, k, sign * steps[k])) is not None
            ]
            if not polls or min(polls)[0] >= best:
                break
            best, k, sign = min(polls)
            theta[k] += sign * steps[k]
            # on along that key while it falls (its next step is polled next anyway)
            while (trial := stepped(theta, k, sign * steps[k])) is not None:
                if (value := scored(trial)) >= best:
                    break
                theta, best = trial, value
    vertex = theta.copy()  # between the final steps
    for k in range(sigma.size):
        ends = [
            seen.get(at(t)) if (t := stepped(theta, k, s * steps[k])) is not None else None
            for s in (-1, 1)
        ]
        if None not in ends and (curve := ends[1] - 2 * best + ends[0]) > 0:
            vertex[k] += 0.5 * (ends[0] - ends[1]) / curve * steps[k]
    if np.any(np.abs(vertex - theta) > 0.1 * steps) and score(vertex) < best:
        return vertex
    return theta


class RadiosityScene:
    """The radiosity model about ``config``, linear in the offsets theta (config units) of
    ``keys``: ``terms(f)`` = (y_0(f) (M,), dy/dtheta (M, K)) for cell values f (J,), the stacks
    of spot indices ``spots`` over ``peak``; the interface of LinearScene that ``fit_known``
    uses (``terms``, ``moved``, ``keys``, ``centre``)."""

    def __init__(self, config: dict, keys, spots, peak: float = 1.0, ends=None):
        self.config, self.keys = config, list(keys)
        self.spots, self.peak = np.asarray(spots), float(peak)
        self.centre = np.array([value_of(config, k) for k in self.keys])
        self.factors = radiosity_factors_of(config)
        self.steps = [
            STEP.get(k, 1e-3 * max(abs(v), 1.0))
            for k, v in zip(self.keys, self.centre, strict=True)
        ]
        # per key (factors at +h, at -h): the derivative's brackets, ``ends`` kept from a scene
        # less than a step away
        self.ends = ends or [
            tuple(radiosity_factors_of(with_values(config, {k: v + s})) for s in (h, -h))
            for k, v, h in zip(self.keys, self.centre, self.steps, strict=True)
        ]

    def stack(self, factors, f) -> np.ndarray:
        """(M,) float64: ``factors``' clean stack of f over ``peak``."""
        return factors.stack(f)[self.spots].reshape(-1).astype(np.float64) / self.peak

    def terms(self, f) -> tuple[np.ndarray, np.ndarray]:
        y0 = self.stack(self.factors, f)
        D = [
            (self.stack(up, f) - self.stack(down, f)) / (2 * h)
            for h, (up, down) in zip(self.steps, self.ends, strict=True)
        ]
        return y0, (np.stack(D, axis=1) if D else np.zeros((y0.size, 0)))

    def moved(self, theta) -> RadiosityScene:
        """The scene at ``theta``: its own factors exact; the derivative's brackets rebuilt
        about it unless every offset is within its difference step (a chord: the fit's fixed
        point, where the residual is exact, moves by the derivative's error times the
        residual only)."""
        theta = np.asarray(theta, dtype=np.float64)
        values = dict(zip(self.keys, self.centre + theta, strict=True))
        near = bool(np.all(np.abs(theta) <= np.asarray(self.steps)))
        return RadiosityScene(
            with_values(self.config, values),
            self.keys,
            self.spots,
            self.peak,
            self.ends if near else None,
        )


class ShiftedFactors:
    """A :class:`RadiosityScene`'s model at offsets ``theta``: the weighted sum of its factors
    (the assumed scene's, and each key's +-h ends by +-theta_k / (2 h_k)), with the interface
    the pair-term decoder reads (``stack`` (L, P), ``tangent``, ``V``), V the factors' V
    stacked (each has its own)."""

    def __init__(self, scene: RadiosityScene, theta):
        parts = [(1.0, scene.factors)]
        for t, h, (up, down) in zip(np.asarray(theta), scene.steps, scene.ends, strict=True):
            if t:
                parts += [(t / (2 * h), up), (-t / (2 * h), down)]
        self.parts = parts
        self.V = np.concatenate([p.V for _, p in parts], axis=0)

    def stack(self, f) -> np.ndarray:
        return sum(c * p.stack(f).astype(np.float64) for c, p in self.parts)

    def tangent(self, f) -> tuple[np.ndarray, np.ndarray]:
        got = [(c, p.tangent(f)) for c, p in self.parts]
        return (
            np.concatenate([c * t[0] for c, t in got], axis=1),
            np.concatenate([c * t[1] for c, t in got], axis=2),
        )


class SelfCalibratingPairDecoder:
    """y (M,) -> f (J,): the pair-term decoder under a scene fitted to the stacks (module
    docstring). The arguments of :class:`SelfCalibratingDecoder`; ``likelihood`` is the
    :class:`LikelihoodSearch` of a config with ``transport.orders=-1``, ``spots`` the stacks'
    spots (nlos_learn.data.spot_subset); ``basis_cache`` is taken for that interface only (the
    radiosity factors are built, not cached). ``profile``: stacks the coarse search decodes
    (0: none), on a search budget of ``profile_nodes``. ``history`` holds per stack the
    fitted values, gain and rounds; ``searched`` the coarse search's scenes ({key: value,
    "energy": nats})."""

    def __init__(
        self,
        likelihood,
        corpus_config: dict,
        keys: dict[str, float],
        gain_sigma: float = 0.05,
        spots="all",
        basis_cache=None,
        rounds: int = 3,
        per_stack: bool = False,
        relinearise: int = 5,
        profile: int = 4,
        profile_nodes: int = 200_000,
        **lattice,
    ):
        self.keys = dict(keys)
        self.profile_stacks, self.profile_nodes = int(profile), int(profile_nodes)
        self.sigma = np.array(list(self.keys.values()), dtype=np.float64)
        self.gain_sigma, self.rounds = float(gain_sigma), int(rounds)
        self.per_stack, self.relinearise = bool(per_stack), int(relinearise)
        self.likelihood = likelihood
        self.spots = spot_indices(corpus_config, spots)
        self.scene = RadiosityScene(corpus_config, self.keys, self.spots, float(likelihood.peak))
        self.value = float(likelihood.prior.value)
        self.lattice = {"gain_sigma": self.gain_sigma, **lattice}
        self.assumed = self._decoder(self.scene.factors)  # the scene as assumed
        self.key_prior = KeyPrior(self.sigma)
        self.joint: dict | None = None
        self.known_gains: list[float] = []
        self.searched: list[dict] = []
        self.history: list[dict] = []
        self.last = None

    def _decoder(self, factors, **budget) -> PairTermDecoder:
        return PairTermDecoder(
            self.likelihood, factors, spots=self.spots, **(self.lattice | budget)
        )

    def _decode(self, y, theta, gain):
        """(f (J,) cell values, its decoder) of y / gain under the scene at ``theta``."""
        dec = self._decoder(ShiftedFactors(self.scene, theta))
        return dec(y / gain), dec

    def _fit(self, Y, F, gains, iterations: int = 10):
        """(theta, gains, precision) of :func:`fit_known` about the current scene, the prior
        what known targets left (else the assumption)."""
        W2 = np.stack([1.0 / self.likelihood.noise_variance(y) for y in Y.T], axis=1)
        centre, precision = self.key_prior()
        return fit_known(
            self.scene,
            Y,
            F,
            W2,
            np.zeros(len(self.sigma)),
            gains,
            self.sigma,
            self.gain_sigma,
            centre,
            iterations,
            precision=precision,
        )

    def _move(self, theta) -> None:
        """Re-linearise at ``theta``: the assumption and the prior's centre follow."""
        self.scene = self.scene.moved(theta)
        self.key_prior.shift(theta)

    def calibrate(self, Y: np.ndarray | None, known=None) -> dict:
        """As :meth:`SelfCalibratingDecoder.calibrate`: ``known`` = (Yk (M, S'), Fk (S', J)
        cell values) fitted first, then the stacks Y (M, S) of unknown targets by alternating
        decodes and fits. Returns {key: value}."""
        K = len(self.sigma)
        if known is not None and K:
            Yk = np.asarray(known[0], dtype=np.float64)
            Fk = np.asarray(known[1], dtype=np.float64)
            gains = np.ones(Yk.shape[1])
            for _ in range(self.relinearise):
                theta, gains, precision = self._fit(Yk, Fk, gains)
                self._move(theta)
                if np.all(np.abs(theta) < 0.02 * self.sigma):
                    break
            self.key_prior.after_known(precision)  # from here on what the known targets left
            self.known_gains = gains.tolist()
        if Y is not None and np.size(Y) and K:
            Y = np.asarray(Y, dtype=np.float64)
            if not self.key_prior.known and self.profile_stacks:  # no known capture pins it
                self._move(self.profile(Y[:, : self.profile_stacks]))
            gains, F = np.ones(Y.shape[1]), None
            for _ in range(self.relinearise):
                zero = np.zeros(K)
                G = np.stack([self._decode(y, zero, g)[0] for y, g in zip(Y.T, gains, strict=True)])
                if F is not None and np.array_equal(G, F):
                    break
                F = G
                theta, gains, _ = self._fit(Y, F, gains)
                self._move(theta)
                if np.all(np.abs(theta) < 0.02 * self.sigma):  # the decodes' scene: settled
                    break
        self.joint = dict(zip(self.scene.keys, self.scene.centre.tolist(), strict=True))
        return self.joint

    def searched_energy(self, Y: np.ndarray, theta) -> float:
        """Sum over the stacks Y (M, S) of the exact model's energy (nats) of each one's
        pair-term decode (gain integrated out, budget ``profile_nodes``) under the exact
        factors of the scene at offsets ``theta``."""
        values = dict(zip(self.scene.keys, (self.scene.centre + theta).tolist(), strict=True))
        if np.any(theta):
            factors = radiosity_factors_of(with_values(self.scene.config, values))
        else:  # the current scene: its factors are built
            factors = self.scene.factors
        dec = self._decoder(factors, max_nodes=self.profile_nodes)
        energy = sum(self.energy(y, factors, dec(y), 1.0)[0] for y in Y.T)
        self.searched.append(values | {"energy": energy})
        return energy

    def profile(self, Y: np.ndarray) -> np.ndarray:
        """theta (K,): a coarse search of the scene from stacks Y (M, S) of unknown targets,
        no f needed: :func:`compass_search` of :meth:`searched_energy` about the current
        scene, steps of one spread, a half, a quarter, within 3 spreads of the assumption.
        Right to within a step, the decodes are mostly exact, which the alternation then
        needs. Every key is polled at each step, long steps first, because away from the
        truth the energy is rough and not separable by key: a walk key by key in quarter
        spreads stalled at a 1 deg tilt (its first key took a small, spurious drop, the
        tilt's own short step then rose), where one spread of yaw falls from ~209000 to
        ~51000 nats on 4 stacks. (Measured in the attainable scene: 5 mm further, ~1000
        nats a stack a 2.5 mm step; 5 mm sideways, the lateral offset's basin is under 1 mm
        wide, which no step finds; benchmarks/results/mismatch_interreflection*.md.)"""
        return compass_search(
            lambda theta: self.searched_energy(Y, theta), self.sigma, self.key_prior.assumption
        )

    def energy(self, y, factors, f, gain) -> tuple[float, float]:
        """(U, gain): the exact model's energy (nats, up to a constant) of f under
        ``factors``, at its best gain about ``gain`` (the gain's prior included)."""
        m = self.scene.stack(factors, f)
        w2 = 1.0 / self.likelihood.noise_variance(y)
        pg = 1.0 / self.gain_sigma**2
        g = (float(m @ (w2 * y)) + pg * gain) / (float(m @ (w2 * m)) + pg)
        r = y - g * m
        count = int(np.count_nonzero(f > 0.5 * self.value))
        prior = self.assumed.log_prior[count]
        return 0.5 * float(w2 @ (r * r)) + 0.5 * pg * (g - gain) ** 2 - float(prior), g

    def __call__(self, y: np.ndarray) -> np.ndarray:
        y = np.asarray(y, dtype=np.float64).reshape(-1)
        K = len(self.sigma)
        fit = K and (self.joint is None or self.per_stack)
        theta, gain = np.zeros(K), 1.0
        f, dec = self._decode(y, theta, gain)
        rounds = 1
        while rounds < self.rounds:
            rounds += 1
            if fit:  # this stack's geometry and gain, with f known
                theta, gains, _ = self._fit(y[:, None], f[None], np.array([gain]))
                gain = float(gains[0])
            else:  # the gain alone
                gain = self.energy(y, ShiftedFactors(self.scene, theta), f, gain)[1]
            g, dec = self._decode(y, theta, gain)
            if np.array_equal(g, f):
                break
            f = g
        here = ShiftedFactors(self.scene, theta)
        u, gain = self.energy(y, here, f, gain)
        record = dict(zip(self.scene.keys, (self.scene.centre + theta).tolist(), strict=True))
        record |= {"gain": gain, "rounds": rounds}
        if K:  # the assumed scene as it is: where it explains the stack better, keep it
            f0 = self.assumed(y)
            u0, g0 = self.energy(y, self.assumed.factors, f0, 1.0)
            if u0 < u:
                f, dec = f0, self.assumed
                record |= dict(
                    zip(
                        self.scene.keys,
                        (self.scene.centre + self.key_prior.assumption).tolist(),
                        strict=True,
                    )
                )
                record |= {"gain": g0, "assumed": True}
        self.last = dec.last
        self.history.append(record)
        return f
