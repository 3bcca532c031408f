"""The lattice decoder under interreflection (``transport.orders=-1``): a stack is no longer
A f, so decode, re-linearise the stack about the estimate, and decode again.

About a binary estimate f0 the radiosity model y(f) (nlos_render/transport/interreflection.py)
is, for every f one cell away from f0, exactly::

    y(f) = y(f0) + A0 (f - f0),   A0[:, j] = y(f0 with cell j lit) - y(f0 with cell j dark)

(per unit of the units' value). Far from f0 it is not, and a binary f0 that is wrong is a
fixed point of "linearise there, decode": measured, half the attainable scene's targets stuck
6-16 cells off. What converges is a statistical linearisation: the tangent of y(f) at the
*posterior mean* of the last decode (cells it is unsure of at intermediate values), decoded
by the lattice (its mean over the states within ``spread`` nats, and its MAP), until the MAP
repeats. The first tangent point is the uniform board as bright as the stack (every cell at
the value whose model stack carries the stack's total light: the pair terms of a target like
this one); the basis of each cell alone is the tangent at f = 0 and misses them all. A last
decode about the binary MAP (the exact one-cell linearisation) is kept where the exact
model's energy prefers it. Stacks y are peak-normalised like the likelihood's
(:class:`LikelihoodSearch`).
"""

from __future__ import annotations

import numpy as np

from nlos_learn.decoders.refine import LatticeDecoder


class PairTermDecoder:
    """y (M,) -> f (J,) under the radiosity model of a corpus config with
    ``transport.orders=-1``. ``likelihood``: the :class:`LikelihoodSearch` of that config (its
    A the cells-alone basis); ``factors``: its sampler's :class:`RadiosityFactors` (the model's
    stacks); ``rounds``: tangents at most; ``spread``: nats of the states each posterior
    mean is taken over; ``lattice``: LatticeDecoder keywords (``gain_sigma`` 0.03 unless
    given). ``last_rounds`` holds how many tangents the last stack took, ``last`` the lattice
    search (LatticeResult) that gave its answer."""

    def __init__(
        self, likelihood, factors, rounds: int = 5, spread: float = 12.0, spots=None, **lattice
    ):
        self.likelihood, self.factors = likelihood, factors
        self.spots = slice(None) if spots is None else np.asarray(spots)  # the stack's spots
        # the gain integrated out (sigma 3%): a linearisation's error is mostly a scale
        self.rounds, self.spread = int(rounds), float(spread)
        self.lattice = {"gain_sigma": 0.03, **lattice}
        self.value = float(likelihood.prior.value)
        self.peak = float(likelihood.peak)
        self.J = int(likelihood.A.shape[1])
        self.log_prior = LatticeDecoder(likelihood, **self.lattice).log_prior  # by count
        self.last_rounds, self.last = 0, None

    def model(self, f: np.ndarray) -> np.ndarray:
        """y(f) (M,) float64, peak-normalised: the radiosity model's clean stack."""
        return self.factors.stack(f)[self.spots].reshape(-1).astype(np.float64) / self.peak

    def linearised(self, f0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(A0 (M, J), offset (M,)) with y(f) = offset + A0 f for f within one cell of the
        binary f0 (values 0 or the units' value)."""
        lit = f0 > 0.5 * self.value
        base = self.model(f0)
        A0 = np.empty((base.size, f0.size))
        for j in range(f0.size):
            g = f0.copy()
            g[j] = 0.0 if lit[j] else self.value
            other = self.model(g)
            on, off = (base, other) if lit[j] else (other, base)
            A0[:, j] = (on - off) / self.value
        return A0, base - A0 @ f0

    def tangent(self, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(A (M, J), offset (M,)): the model's tangent at a continuous f (its exact
        derivative, :meth:`RadiosityFactors.tangent`)."""
        c, dc = self.factors.tangent(f)
        c, dc = c[self.spots], dc[:, self.spots]
        V = self.factors.V.astype(np.float64)
        A = np.einsum("jlk,kp->lpj", dc, V).reshape(-1, f.size) / self.peak
        return A, (c @ V).reshape(-1) / self.peak - A @ f

    def level(self, y: np.ndarray) -> float:
        """The uniform cell value m whose model stack y(m 1) carries the stack's total light
        (bisection, in [0, value]): the pair terms of a target as bright as this one."""
        total = float(y.sum())
        lo, hi = 0.0, self.value
        for _ in range(30):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if self.model(np.full(self.J, mid)).sum() < total else (lo, mid)
        return 0.5 * (lo + hi)

    def energy(self, y: np.ndarray, f: np.ndarray, var: np.ndarray) -> float:
        """U(f) = 1/2 sum (y - y(f))^2 / var - log prior(count f), nats: the exact model's
        energy under the noise variance ``var`` (M,)."""
        r = y - self.model(f)
        count = int(np.count_nonzero(f > 0.5 * self.value))
        return float(0.5 * np.sum(r * r / var) - self.log_prior[count])

    def __call__(self, y: np.ndarray) -> np.ndarray:
        y = np.asarray(y, dtype=np.float64)
        v = self.value
        point = np.full(self.J, self.level(y))
        f, previous = None, None
        self.last_rounds = 0
        for _ in range(self.rounds):
            A, offset = self.tangent(point)
            decoder = LatticeDecoder(
                self.likelihood.with_matrix(A), estimate="mean", spread=self.spread, **self.lattice
            )
            mean = decoder(y - offset)
            f, last = decoder.last.map * v, decoder.last
            self.last_rounds += 1
            if previous is not None and np.array_equal(f, previous):
                break
            previous, point = f, np.clip(mean, 0.02 * v, 0.98 * v)
        # the binary linearisation (exact one cell away): kept if the exact energy says so
        A, offset = self.linearised(f)
        like = self.likelihood.with_matrix(A)
        final = LatticeDecoder(like, **self.lattice)
        g = final(y - offset)
        var = like.noise_variance(y - offset)
        if self.energy(y, g, var) < self.energy(y, f, var):
            f, last = g, final.last
        self.last = last  # the lattice search that gave the answer (LatticeResult)
        return f


def pair_term_decoder(corpus_config: dict, spots="all", basis_cache=None, **lattice):
    """The :class:`PairTermDecoder` of a corpus config with ``transport.orders=-1`` for the
    stacks of ``spots`` (nlos_learn.data.spot_subset)."""
    from omegaconf import OmegaConf

    from nlos_learn.data import spot_subset
    from nlos_learn.decoders.refine import LikelihoodSearch
    from nlos_render.corpus.sampler import Sampler

    sampler = Sampler(OmegaConf.create(corpus_config), basis_cache)
    likelihood = LikelihoodSearch(corpus_config, spots, basis_cache, sampler=sampler)
    idx = spot_subset(sampler.scene.spot_grid, spots)
    return PairTermDecoder(likelihood, sampler.factors, spots=idx, **lattice)
