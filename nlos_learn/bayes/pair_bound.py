"""What a scene allows under interreflection (``nlos-bound transport.orders=-1``).

The stacks are the radiosity model's (every wall <-> board order), not A f, so the lattice
cannot enumerate their posterior and nothing here is certified the way the three-bounce bound
(:mod:`nlos_learn.bayes.bound`) is. The energy is exact: U(f) = 1/2 sum (y - y(f))^2 / var -
log p(f), y(f) the model's stack, var the three-bounce bound's (the noise model at the
recorded gain, evaluated at the prior-mean stack, here y(E f)). Per test target:

- the estimate: the pair-term decoder (:mod:`nlos_learn.decoders.interreflection`), then a
  descent on U (one cell flipped, or one unit moved to a dark cell) until no move lowers it,
  from its answer and from the ``RESTARTS`` most probable states of its last lattice search;
  the lowest end. ``exact_rate`` is how often it is the truth, what this estimator achieves;
- ``better_than_truth_rate``: a state with U below the truth's found (by the estimate, or by
  the same descent started at the truth): on those targets the MAP is not the truth, a fact.
  ``exact_upper`` = 1 - that rate bounds from above how many of these targets the MAP gets
  exact (the estimator's ``exact_rate`` is below it);
- ``posterior_*``: the exp(-U)-weighted mean over every state the estimate's search met (the
  last tangent's lattice states and the descent's) within ``bound.spread`` nats of the best:
  the posterior as far as those states carry it (the truth's descent is not used);
- ``lmmse_psnr``: the affine estimator E f + Cov(f, y) Cov(y)^-1 (y - E y) of the nonlinear
  model, its moments from ``LMMSE_DRAWS`` prior draws (whitened by the mean inverse noise
  variance), scored on the test stacks; ``cond``, ``above_noise`` and the whitened singular
  values are those of the model's tangent at the prior mean.
"""

from __future__ import annotations

import time

import numpy as np
from omegaconf import DictConfig, OmegaConf

from nlos_learn.bayes.bound import (
    model_variance,
    sample_stack,
    score,
    spectrum,
    test_indices,
    units_prior,
)
from nlos_learn.bayes.posterior import prior_moments
from nlos_render.config import ConfigError, plain
from nlos_render.progress import Progress

LMMSE_DRAWS = 1000  # prior draws behind the affine estimator's moments
RESTARTS = 4  # descents besides the decoder's answer: from its search's most probable states


class ExactEnergy:
    """U(f) (nats) of one stack y (M,) under the radiosity ``factors``
    (:class:`~nlos_render.transport.radiosity_factors.RadiosityFactors`), noise variance
    ``var`` (M,) and the units prior; states are (J,) 0/1 indicators. ``seen`` maps every
    state evaluated (its bytes) to its U."""

    def __init__(self, y, var, factors, prior):
        self.y, self.var, self.factors, self.prior = y, var, factors, prior
        self.log_prior = prior.count_table()
        self.seen: dict[bytes, float] = {}

    def __call__(self, s: np.ndarray) -> float:
        key = s.astype(np.uint8).tobytes()
        if key not in self.seen:
            lp = self.log_prior[int(s.sum())]
            if np.isfinite(lp):
                r = self.y - model_stack(self.factors, s * self.prior.value)
                self.seen[key] = float(0.5 * np.sum(r * r / self.var) - lp)
            else:
                self.seen[key] = np.inf
        return self.seen[key]

    def states(self) -> tuple[np.ndarray, np.ndarray]:
        """(S, J) float64 states seen and their (S,) U."""
        keys = list(self.seen)
        S = np.frombuffer(b"".join(keys), dtype=np.uint8).reshape(len(keys), -1)
        return S.astype(np.float64), np.array([self.seen[k] for k in keys])


def model_stack(factors, f: np.ndarray) -> np.ndarray:
    """y(f) (M,) float64, W m^-2 sr^-1: the radiosity model's clean stack of cell values f."""
    return factors.stack(f).reshape(-1).astype(np.float64)


def descend(s: np.ndarray, energy: ExactEnergy) -> np.ndarray:
    """The state reached from ``s`` (J,) 0/1 by steepest descent on ``energy`` over single
    flips and single moves (a lit cell dark, a dark one lit), until no move lowers U."""
    s = s.astype(np.float64).copy()
    best = energy(s)
    while True:
        moves = [[j] for j in range(s.size)]
        lit, dark = np.flatnonzero(s > 0.5), np.flatnonzero(s < 0.5)
        moves += [[i, j] for i in lit for j in dark]
        step, U = None, best
        for m in moves:
            t = s.copy()
            t[m] = 1.0 - t[m]
            u = energy(t)
            if u < U:
                step, U = t, u
        if step is None:
            return s
        s, best = step, U


def affine_estimates(factors, prior, Y, w, draws: int, seed: int) -> np.ndarray:
    """(T, J) estimates E f + Cov(f, y) Cov(y)^-1 (y - E y) of the stacks Y (T, M), the
    moments from ``draws`` prior draws of the model's clean stacks, whitened by w (M,) (the
    noise then unit variance): with Yw (n, M) the centred whitened draws and G = Yw Yw^T,
    Cov(f, y) Cov(y)^-1 = Fc^T (G + n I)^-1 Yw."""
    import torch

    gen = torch.Generator().manual_seed(seed)
    F = prior.draw((draws,), gen).numpy() * prior.value  # (n, J)
    sw = np.sqrt(w)
    Yw = np.stack([model_stack(factors, f) * sw for f in F])  # (n, M)
    y_mean = Yw.mean(0)
    Yw -= y_mean
    Fc = F - F.mean(0)
    mean_f, _ = prior_moments(prior)
    gain = np.linalg.solve(Yw @ Yw.T + draws * np.eye(draws), Yw)  # (n, M)
    centred = Y * sw - y_mean
    return mean_f + (centred @ gain.T) @ Fc


class PairTermBound:
    """The pieces of the bound under interreflection for a corpus config ``cfg`` with
    ``transport.orders=-1``: the corpus's ``sampler`` and radiosity ``factors``, the pair-term
    ``decoder`` (its likelihood ``like``), the prior, and per target :meth:`stack` and
    :meth:`target`. ``search``: the lattice's ``lam``, ``max_nodes`` and ``spread`` (default:
    the bound config's ``cfg.bound``); ``basis_cache`` default ``cfg.corpus.basis_cache``."""

    def __init__(self, cfg: DictConfig, search=None, basis_cache=None):
        from nlos_learn.decoders.interreflection import PairTermDecoder
        from nlos_learn.decoders.refine import LikelihoodSearch
        from nlos_render.camera.noise import model_kwargs
        from nlos_render.corpus.sampler import Sampler

        if int(cfg.transport.orders) != -1:
            raise ConfigError(
                "transport.orders", cfg.transport.orders, "the bound takes 0 or -1 (every order)"
            )
        b = cfg.bound if search is None else search
        cache = cfg.corpus.basis_cache if basis_cache is None else basis_cache
        self.prior = units_prior(cfg)
        self.sampler = Sampler(cfg, cache)
        self.factors = self.sampler.factors
        config = OmegaConf.to_container(cfg, resolve=True)
        self.like = LikelihoodSearch(config, "all", cache, sampler=self.sampler)
        lattice = {"lam": float(b["lam"]), "max_nodes": int(b["max_nodes"])}
        self.spread = float(b["spread"])
        self.restarts = RESTARTS
        self.decoder = PairTermDecoder(self.like, self.factors, spread=self.spread, **lattice)
        self.mean_f, _ = prior_moments(self.prior)
        self._y_ref = model_stack(self.factors, self.mean_f).reshape(self.sampler.stack_shape)
        self._noise_kw = model_kwargs(cfg)

    def stack(self, index: int, data=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(y (M,) W m^-2 sr^-1, var (M,), truth (J,) 0/1) of sample ``index`` of ``data`` (a
        Sampler; default this config's own), var this config's noise model."""
        data = self.sampler if data is None else data
        return sample_stack(data, int(index), self._noise_kw, self._y_ref, self.sampler.background)

    def variance(self, k: float) -> np.ndarray:
        """(M,) the noise model's per-pixel variance at gain ``k`` (e- per W m^-2 sr^-1), at
        the prior-mean stack: the likelihood's, as :meth:`stack` gives it."""
        return model_variance(k, self._noise_kw, self._y_ref, self.sampler.background)

    def target(self, y, var, truth) -> dict:
        """One target: ``map`` (J,) 0/1 the estimate (decoder, then descent), ``mean`` (J,)
        the posterior mean over the states its search met, ``better`` a state below the
        truth's U found, ``distance`` the cells between the truth and its descent's end,
        ``decoded`` (J,) 0/1 the pair-term decoder's answer before the descents, ``u_map`` and
        ``u_truth`` the energies (nats) of the estimate and the truth."""
        v = self.prior.value
        energy = ExactEnergy(y, var, self.factors, self.prior)
        first = self.decoder(y / self.like.peak) > 0.5 * v
        starts = [first.astype(np.float64)]
        lattice = sorted(self.decoder.last.states, key=energy)  # the last tangent's states
        starts += lattice[: self.restarts]
        ends = [descend(s, energy) for s in starts]
        found = min(ends, key=energy)
        S, U = energy.states()  # everything the estimator met (not the truth's descent)
        near = U <= U.min() + self.spread
        wts = np.exp(-(U[near] - U.min()))
        reached = descend(truth, energy)  # a certificate only: not an estimate
        U_truth = energy(truth)
        return {
            "map": found,
            "mean": v * (wts @ S[near]) / wts.sum(),
            "better": bool(min(energy(reached), energy(found)) < U_truth),
            "distance": int(np.sum(reached != truth)),
            "decoded": starts[0],
            "u_map": float(energy(found)),
            "u_truth": float(U_truth),
        }


def measure_pair_terms(cfg: DictConfig) -> dict:
    """nlos-bound's record under ``transport.orders=-1`` (module docstring)."""
    b = cfg.bound
    idx = test_indices(cfg, int(b.targets))
    pb = PairTermBound(cfg)
    prior, v = pb.prior, pb.prior.value
    Y, V, T, rows = [], [], [], []
    t0 = time.perf_counter()
    label = "nlos-bound (pair terms): targets"
    with Progress(len(idx), label, bool(cfg.get("progress", True))) as bar:
        for i in idx:
            y, var, truth = pb.stack(int(i))
            rows.append(pb.target(y, var, truth))
            Y.append(y), V.append(var), T.append(truth)
            bar.update(1)
    seconds = time.perf_counter() - t0
    Y, V, T = np.stack(Y), np.stack(V), np.stack(T)
    maps = np.stack([r["map"] for r in rows])
    better = np.array([r["better"] for r in rows])
    w = np.mean(1.0 / V, axis=0)
    A, _ = pb.decoder.tangent(pb.mean_f)  # (M, J) per unit value, / peak
    affine = affine_estimates(pb.factors, prior, Y, w, LMMSE_DRAWS, int(cfg.seed))
    cells, size = (prior.rows, prior.cols), tuple(plain(b.metric_size))
    pm = score(np.stack([r["mean"] for r in rows]), v * T, cells, size)
    mp = score(v * maps, v * T, cells, size)
    exact = np.all(maps == T, axis=1)
    return {
        "targets": len(idx),
        "indices": idx.tolist(),
        **spectrum(A * pb.like.peak, V, v),  # of the model's tangent at the prior mean
        "lmmse_psnr": float(-10 * np.log10(np.mean((affine - v * T) ** 2))),
        "posterior_ssim": pm["ssim"],
        "posterior_psnr": pm["psnr"],
        "posterior_dataset_psnr": pm["dataset_psnr"],
        "map_ssim": mp["ssim"],
        "map_psnr": mp["psnr"],
        "exact_rate": float(np.mean(exact)),
        "better_than_truth_rate": float(np.mean(better)),
        "exact_upper": float(1.0 - np.mean(better)),
        "cell_accuracy": float(np.mean(maps == T)),
        "engine": "pair_terms",
        "seconds_per_target": seconds / len(idx),
        "metric_size": list(size),
        "likelihood": "gaussian, noise-model variance at the radiosity model's prior-mean "
        "stack, recorded gain; every wall <-> board order (transport.orders=-1)",
        "per_target": {
            "posterior_ssim": pm["per_sample_ssim"],
            "map_ssim": mp["per_sample_ssim"],
            "exact": exact.tolist(),
            "better_than_truth": better.tolist(),
            "better_distance": [r["distance"] for r in rows],
            "n_lit": T.sum(1).astype(int).tolist(),
        },
    }
