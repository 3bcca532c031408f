"""A reconstruction refined against the likelihood of its own stack: local search on the
posterior of unit targets (:func:`nlos_learn.bayes.search.local_search`) started from a model's
or solver's output (``nlos-eval refine=search``).

The decoder knows what a deployed one would: the analytic basis A, the background b, the
target prior and the noise model's *shape*, not the capture's gain. Its likelihood is
Gaussian with per-pixel variance s^2 p_i + t, p = A E[f] + c b (c = 2 with a captured
background, 1 otherwise: the captures' shot noise) and t >= 0 the read-out floor (dark shot,
read and quantisation noise: ~20% of a pixel's variance at the paper's exposure), s^2 and t
estimated from this stack alone: r, the residual of y / sqrt(p) outside range(W^1/2 A), has
E[r_i^2] ~ s^2 + t / p_i (the leverage J / M ~ 0.25% neglected), fitted by least squares over
its M - J ~ 25 000 degrees of freedom at the protocol. (With t neglected, as before, the
decoder's posterior mean in the default scene was 0.11 dB below the Bayes reference's dataset
PSNR on the 400 test targets; with t fitted, 0.05 dB below.) Starts: the output's cell
values ranked, its top n lit for n = n_hat - 3 .. n_hat + 3 (n_hat its rounded sum,
clipped to the prior); iterated local search from them (random kicks of the best state,
searched again); the state of lowest U wins. Units as the network input (radiance / reference peak).
"""

from __future__ import annotations

import copy
import math

import numpy as np
import torch
from omegaconf import OmegaConf

from nlos_learn.bayes.bound import units_prior
from nlos_learn.bayes.posterior import DTYPE, GaussianPosterior, prior_moments, sharp_mean
from nlos_learn.bayes.search import iterated_local_search


class LikelihoodSearch:
    """y (M,) peak-normalised stack and a proposal (J,) in [0, 1] -> refined f (J,)."""

    def __init__(
        self,
        corpus_config: dict,
        spots="all",
        basis_cache=None,
        spread: int = 3,
        model_error: bool = False,
        sampler=None,
        **kicks,
    ):
        from nlos_learn.data import spot_subset
        from nlos_learn.datasets import sampler_matrix
        from nlos_render.corpus.sampler import Sampler

        cfg = OmegaConf.create(corpus_config)
        self.prior = units_prior(cfg)
        if sampler is None:  # else the caller's, built from the same config
            sampler = Sampler(cfg, basis_cache)
        self.A = sampler_matrix(sampler, spots)  # (M, J), radiance / reference peak
        idx = spot_subset(sampler.scene.spot_grid, spots)
        # without a noise model there is no background (and the search is on clean stacks)
        b = 0.0 if sampler.background is None else sampler.background[idx].reshape(-1)
        self.peak = float(sampler.reference_peak())  # W m^-2 sr^-1: the units of y and A
        b = b / self.peak
        self._unit_mean, _ = prior_moments(self.prior)
        c = 2.0 if cfg.noise.background_subtraction == "captured" else 1.0
        self._cb = c * b  # the captures' background term of the variance
        self._use(self.A)
        self.spread, self.kicks = int(spread), kicks  # iterated_local_search's rounds etc.
        self.model_error = bool(model_error)  # fit a relative model-error term (noise_variance)
        self.last_model_error = 0.0

    def _use(self, A: np.ndarray) -> None:
        """Take A (M, J) as the model: the variance shape p and range(W^1/2 A) follow."""
        self.A = A
        p = A @ self._unit_mean + self._cb
        self.p = np.maximum(p, 1e-6 * p.max())
        Aw = A / np.sqrt(self.p)[:, None]
        self.U = np.linalg.svd(Aw, full_matrices=False)[0]  # (M, J)

    def with_matrix(self, A: np.ndarray) -> LikelihoodSearch:
        """The same likelihood (prior, background, noise model) with another A (M, J), e.g.
        the basis of a self-calibrated scene, in the same units."""
        other = copy.copy(self)
        other._use(np.asarray(A, dtype=np.float64))
        return other

    def noise_variance(self, y: np.ndarray) -> np.ndarray:
        """(M,) s^2 p + t, s^2 and t >= 0 fitted to this stack's residual (module docstring);
        with ``model_error``, + e^2 yhat^2 (yhat: y's part in range(A)), a model error
        proportional to the signal, its e^2 >= 0 fitted with s^2 and t (``last_model_error``
        holds e)."""
        yw = y / np.sqrt(self.p)
        fit = self.U @ (self.U.T @ yw)
        r = yw - fit
        cols = [np.ones_like(self.p), 1.0 / self.p]
        if self.model_error:
            cols.append(fit * fit)  # (yhat^2 / p): e^2 yhat^2 in whitened units
        coef, *_ = np.linalg.lstsq(np.stack(cols, axis=1), r * r, rcond=None)
        s2, t = coef[0], coef[1]
        e2 = max(float(coef[2]), 0.0) if self.model_error else 0.0
        if e2 > 0 and (s2 < 0 or t < 0):  # refit without it where it takes the others' place
            e2 = 0.0
            (s2, t), *_ = np.linalg.lstsq(np.stack(cols[:2], axis=1), r * r, rcond=None)
        self.last_model_error = math.sqrt(e2)
        if t < 0:  # no floor to speak of: the scale alone
            s2, t = float(np.mean(r * r)) * len(r) / (len(r) - self.A.shape[1]), 0.0
        # s^2 floored at a relative 1e-12 of the stack's power (clean stacks: the residual is
        # float32 rounding, and energies of ~1e18 would leave float64 no digits for their
        # differences)
        s2 = max(float(s2), 1e-12 * float(yw @ yw) / len(yw), 1e-300)
        return s2 * self.p + t + e2 * (fit * fit) * self.p

    def posterior(self, y: np.ndarray, prior=None) -> GaussianPosterior:
        """The posterior of one stack y (M,) under its estimated noise variance (``prior``:
        another units prior than the corpus's, e.g. any count)."""
        y = np.asarray(y, dtype=np.float64).reshape(-1)
        w = 1.0 / self.noise_variance(y)
        prior = prior or self.prior
        v = prior.value
        Awt = (self.A * w[:, None]).T  # (J, M)
        G = v * v * (Awt @ self.A)
        G = torch.as_tensor(0.5 * (G + G.T), dtype=DTYPE)[None]
        h = torch.as_tensor(v * (Awt @ y), dtype=DTYPE)[None]
        return GaussianPosterior(G, h, prior)

    def __call__(self, y: np.ndarray, proposal: np.ndarray) -> np.ndarray:
        post = self.posterior(y)
        v = self.prior.value
        q = np.asarray(proposal, dtype=np.float64).reshape(-1) / v
        n_hat = int(np.clip(round(q.sum()), self.prior.n_min, self.prior.n_max))
        lo = max(self.prior.n_min, n_hat - self.spread)
        hi = min(self.prior.n_max, n_hat + self.spread)
        rank = np.argsort(np.argsort(-q, kind="stable"), kind="stable")
        starts = [rank < n for n in range(lo, hi + 1)]
        if self.prior.n_min <= np.count_nonzero(q > 0.5) <= self.prior.n_max:
            starts.append(q > 0.5)
        starts = np.stack(starts).astype(np.float64)
        best, _ = iterated_local_search(post, torch.as_tensor(starts)[None], **self.kicks)
        return v * best[0].numpy()


class LatticeDecoder:
    """y (M,) peak-normalised stack -> f (J,): the MAP of the stack's own posterior (the
    likelihood of :class:`LikelihoodSearch`) by lattice decoding
    (:func:`nlos_learn.decoders.lattice.lattice_map`). ``counts="any"`` replaces the corpus's count
    range by 0..J (uniform), for targets outside the training prior; ``last`` holds the
    last search's :class:`~nlos_learn.decoders.lattice.LatticeResult`. ``estimate="mean"`` returns
    instead the exp(-dU)-weighted mean of every state within ``spread`` nats of the MAP (this
    stack's own posterior mean, as far as the listed states carry it: the MSE-optimal image
    where the MAP is the SSIM-sharp one); ``estimate="sharp"`` that mean with the cells lit
    with probability below ``threshold`` set dark
    (:func:`~nlos_learn.bayes.posterior.sharp_mean`).

    ``gain_sigma`` > 0: the stack's gain g (y = g A f + noise; laser power, exposure) is not
    taken as known but given a Gaussian prior of that relative spread around 1 and integrated
    out in closed form. With c = G^-1 h, the energy 1/2 (f - u c)^T G (f - u c) +
    (u - 1)^2 / (2 sigma^2) (u = 1/g, the factor g^2 ~ 1 dropped) minimised over u is again
    a quadratic in f, G_s = G - (G c)(G c)^T / a, h_s = G c / (sigma^2 a), a = c^T G c +
    1 / sigma^2 (sigma -> 0: the known-gain problem), so the lattice search is unchanged;
    ``last_gain`` is the gain h^T f / f^T G f of the state found. ``reduction``: the
    lattice basis reduction, B -> (B T, T) (None: the hand-written LLL; see
    :mod:`nlos_learn.decoders.reduction` for fplll's LLL and BKZ). (A gain known to only 0.5%
    already breaks the known-gain decoder in the attainable scene: its basin is that narrow.)"""

    def __init__(
        self,
        likelihood,
        lam=15.0,
        max_nodes=20_000_000,
        counts="prior",
        estimate="map",
        spread=12.0,
        max_states=256,
        threshold=0.5,
        gain_sigma=0.0,
        reduction=None,
    ):
        if estimate not in ("map", "mean", "sharp"):
            raise ValueError(f"estimate={estimate!r}: choose 'map', 'mean' or 'sharp'")
        from nlos_learn.bayes.posterior import UnitsPrior

        self.likelihood = likelihood
        p = likelihood.prior
        self.prior = p if counts == "prior" else UnitsPrior(p.rows, p.cols, 0, p.cells, p.value)
        self.log_prior = self.prior.count_table()
        self.lam, self.max_nodes = float(lam), int(max_nodes)
        self.estimate, self.max_states = estimate, int(max_states)
        self.spread = float(spread) if estimate != "map" else 0.0
        self.threshold = float(threshold)
        if not gain_sigma >= 0:
            raise ValueError(f"gain_sigma={gain_sigma!r}: must be >= 0")
        self.gain_sigma = float(gain_sigma)
        self.reduction = reduction  # the basis reduction of lattice_map (None: its LLL)
        self.last, self.last_gain = None, 1.0

    def __call__(self, y: np.ndarray) -> np.ndarray:
        from nlos_learn.decoders.lattice import lattice_map

        post = self.likelihood.posterior(y, self.prior)
        G, h = post.G[0].numpy(), post.h[0].numpy()
        Gs, hs = gain_marginal(G, h, self.gain_sigma) if self.gain_sigma else (G, h)
        self.last = lattice_map(
            Gs,
            hs,
            self.log_prior,
            self.lam,
            self.spread,
            self.max_states,
            self.max_nodes,
            self.reduction,
        )
        f = self.last.map
        self.last_gain = float(h @ f / (f @ G @ f)) if f.any() and self.gain_sigma else 1.0
        if self.estimate == "sharp":
            return self.prior.value * sharp_mean(self.last.mean, 1.0, self.threshold)
        est = self.last.mean if self.estimate == "mean" else self.last.map
        return self.prior.value * est


def gain_marginal(G: np.ndarray, h: np.ndarray, sigma: float) -> tuple[np.ndarray, np.ndarray]:
    """(G_s, h_s): the energy 1/2 f^T G f - h^T f with the stack's gain given a Gaussian prior
    of relative spread ``sigma`` and minimised out (:class:`LatticeDecoder`); G (J, J), h (J,)
    in nats. G c = h, and c^T G c = h^T G^-1 h is summed over G's eigenvectors (those above
    1e-14 of the largest: G = A^T W A squares cond(A), ~1e16 here, past a plain solve)."""
    lam, V = np.linalg.eigh(0.5 * (G + G.T))
    keep = lam > 1e-14 * lam[-1]
    a = float(np.sum((V[:, keep].T @ h) ** 2 / lam[keep])) + 1.0 / sigma**2
    return G - np.outer(h, h) / a, h / (sigma**2 * a)


class GeometrySearch:
    """y (M,) -> f (J,) decoded under the most likely of several scene geometries: one
    :class:`LatticeDecoder` per value of a config key (e.g. ``scene.target.distance``, the
    board's distance from the wall), each with its own basis. Per stack the value whose
    generalised least-squares residual |W^1/2 (y - A_d f)|^2 at the best unconstrained f is
    smallest wins (one weighting W = diag(1 / p) for every candidate, the middle candidate's,
    so the residuals compare; with f unconstrained the choice does not depend on the stack's
    gain), then that value's decoder decodes. The decoder is told the gain (the stack in its
    units): ~5% of gain error already breaks exact decoding, so the gain is a calibration, not
    estimated here. ``chosen`` lists the values picked; ``last`` is the chosen decoder's last
    search."""

    def __init__(self, corpus_config: dict, key: str, values, spots="all", basis_cache=None, **kw):
        if not len(values):
            raise ValueError("values: needs at least one candidate")
        self.key, self.values = str(key), [float(v) for v in values]
        self.decoders = []
        for v in self.values:
            cfg = OmegaConf.create(corpus_config)
            OmegaConf.update(cfg, self.key, v, merge=False)
            like = LikelihoodSearch(OmegaConf.to_container(cfg), spots, basis_cache)
            self.decoders.append(LatticeDecoder(like, **kw))
        self.likelihood = self.decoders[0].likelihood
        self.w = 1.0 / np.sqrt(self.decoders[len(self.values) // 2].likelihood.p)  # (M,)
        # orthonormal bases of range(W^1/2 A_d): the residual is |yw|^2 - |Q_d^T yw|^2
        self.Q = [np.linalg.qr(d.likelihood.A * self.w[:, None])[0] for d in self.decoders]
        self.chosen: list[float] = []
        self.last = None

    def residuals(self, y: np.ndarray) -> np.ndarray:
        """(len(values),) |W^1/2 (y - A_d f_ls)|^2 per candidate."""
        yw = np.asarray(y, dtype=np.float64).reshape(-1) * self.w
        return np.array([yw @ yw - np.sum((Q.T @ yw) ** 2) for Q in self.Q])

    def __call__(self, y: np.ndarray) -> np.ndarray:
        k = int(np.argmin(self.residuals(y)))
        self.chosen.append(self.values[k])
        out = self.decoders[k](y)
        self.last = self.decoders[k].last
        return out
