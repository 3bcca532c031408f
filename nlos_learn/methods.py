"""The reconstruction methods ``nlos-eval`` scores, each a callable x (1, C, H, W) (paper
layout) -> image (H, W): a trained model, a solver on the analytic basis, the lattice decoder,
a refinement by local search, and the Bayes reference (``batch``: a whole split at once)."""

from __future__ import annotations

import time

import numpy as np
import torch
from omegaconf import OmegaConf

from nlos_learn.datasets import analytic_matrix
from nlos_learn.metrics import cell_values
from nlos_learn.models.unet import target_images
from nlos_render.config import ConfigError


def stack_of(x: torch.Tensor, n_images: int) -> np.ndarray:
    """The stack y (n_images H W,) float64 of a paper-layout input x (1, 3 L, H, W): every
    third channel (the images; the others are spot coordinates), peak-normalised as x is."""
    return x[0, 0 : 3 * n_images : 3].double().numpy().reshape(-1)


class ModelMethod:
    """x (1, C, H, W) -> image (H, W) with a trained UNet."""

    def __init__(self, model, device):
        self.model, self.device = model, device

    @torch.no_grad()
    def __call__(self, x: torch.Tensor) -> np.ndarray:
        return self.model.reconstruct(x.to(self.device))[0, 0].float().cpu().numpy()


class SolverMethod:
    """x (1, C, H, W) (paper layout) -> image (H, W) by a solver on the analytic basis, A
    scaled like x (radiance / reference peak), rows in the order of x's images."""

    def __init__(self, solver_cls, corpus_config: dict, spots, size, cells, basis_cache=None, **kw):
        A = analytic_matrix(corpus_config, spots, basis_cache)
        self.n_images = A.shape[0] // (size[0] * size[1])
        self.solver = solver_cls(A, **kw)
        self.size, self.cells = tuple(size), tuple(cells)

    def __call__(self, x: torch.Tensor) -> np.ndarray:
        y = stack_of(x, self.n_images)
        f = torch.from_numpy(self.solver(y).reshape(1, 1, *self.cells))
        return target_images(f, [self.size])[0][0, 0].numpy()


class RefinedMethod:
    """A method's image refined by :class:`nlos_learn.decoders.refine.LikelihoodSearch` on its stack
    (x's images, peak-normalised): image -> cell values -> searched f -> image."""

    def __init__(self, method, search, size, cells):
        self.method, self.search = method, search
        self.size, self.cells = tuple(size), tuple(cells)
        self.n_images = search.A.shape[0] // (self.size[0] * self.size[1])

    def __call__(self, x: torch.Tensor) -> np.ndarray:
        proposal = cell_values(np.clip(self.method(x), 0.0, 1.0), self.cells)
        y = stack_of(x, self.n_images)
        f = torch.from_numpy(self.search(y, proposal).reshape(1, 1, *self.cells))
        return target_images(f, [self.size])[0][0, 0].numpy()


class DecoderMethod:
    """x (1, C, H, W) -> image (H, W) by :class:`nlos_learn.decoders.refine.LatticeDecoder` on its
    stack (x's images, peak-normalised)."""

    def __init__(self, decoder, size, cells):
        self.decoder = decoder
        self.size, self.cells = tuple(size), tuple(cells)
        self.n_images = decoder.likelihood.A.shape[0] // (self.size[0] * self.size[1])
        self.calls = self.certified = 0
        self.seconds = 0.0

    def __call__(self, x: torch.Tensor) -> np.ndarray:
        t0 = time.perf_counter()
        y = stack_of(x, self.n_images)
        f = torch.from_numpy(self.decoder(y).reshape(1, 1, *self.cells))
        self.seconds += time.perf_counter() - t0
        self.calls += 1
        self.certified += bool(self.decoder.last.complete)
        return target_images(f, [self.size])[0][0, 0].numpy()

    @property
    def diagnostics(self) -> dict:
        """Over every decode so far (the split's and the FPS loop's): the share certified,
        and decodes per second (the search's time varies per stack: ``fps`` times one)."""
        n = max(self.calls, 1)
        out = {"certified_rate": self.certified / n, "decodes_per_second": n / self.seconds}
        history = getattr(self.decoder, "history", None)
        if history:  # SelfCalibratingDecoder: the fitted scene and gains
            gains = np.array([h["gain"] for h in history])
            out["calibration"] = {
                "joint": self.decoder.joint,
                "gain_mean": float(gains.mean()),
                "gain_std": float(gains.std()),
                "kept_assumed_rate": float(np.mean([bool(h.get("assumed")) for h in history])),
                "last": history[-1],
            }
            if self.decoder.known_gains:  # calibrate.known: the known captures' fitted gains
                out["calibration"]["known_gains"] = self.decoder.known_gains
            searched = getattr(self.decoder, "searched", None)
            if searched:  # orders=-1: the coarse search's scenes and their energies
                out["calibration"]["searched"] = searched
        chosen = getattr(self.decoder, "chosen", None)
        if chosen:  # GeometrySearch: how often each candidate value was picked
            values, counts = np.unique(chosen, return_counts=True)
            out["geometry_chosen"] = {f"{v:g}": int(c) for v, c in zip(values, counts, strict=True)}
        return out


def stream_indices(data):
    """(the BasisStream, its sample indices) under a split's Subset layers; ConfigError for
    data that are not streamed."""
    from torch.utils.data import Subset

    from nlos_learn.assumption import InAssumedUnits
    from nlos_learn.data import BasisStream

    idx = None
    while isinstance(data, (Subset, InAssumedUnits)):  # outer first: item k -> inner[outer[k]]
        if isinstance(data, InAssumedUnits):  # the posterior reads radiance, not x
            data = data.base
            continue
        inner = list(data.indices)
        idx = inner if idx is None else [inner[i] for i in idx]
        data = data.dataset
    if not isinstance(data, BasisStream):
        raise ConfigError("method", "posterior", "needs a streamed run (data.source=stream)")
    return data, np.arange(len(data)) if idx is None else np.asarray(idx)


class PosteriorMethod:
    """The Bayes reference (:mod:`nlos_learn.bayes.bound`, :mod:`nlos_learn.bayes.posterior`) on a
    split: every sample's posterior at once (``batch``), its mean or most probable state
    found as the image; ``diagnostics`` holds R-hat, swap acceptance, better-than-truth.
    Under every wall <-> board order (the assumed ``transport.orders=-1``) the posterior is
    ``nlos-bound``'s: the pair-term search on the exact energy, not certified."""

    def __init__(
        self,
        sampler_cfg,
        estimate: str,
        size,
        cells,
        metric_size=None,
        progress=True,
        threshold: float = 0.5,
        assumed: dict | None = None,
    ):
        self.sampler_cfg, self.estimate, self.threshold = sampler_cfg, estimate, float(threshold)
        self.assumed = assumed  # the corpus config the model (A, noise, prior) comes from
        self.size, self.cells = tuple(size), tuple(cells)
        self.metric_size = tuple(metric_size or size)
        self.progress = bool(progress)
        self.diagnostics: dict = {}

    def batch(self, data) -> list[np.ndarray]:
        from nlos_learn.bayes.bound import score
        from nlos_learn.bayes.posterior import sharp_mean

        stream, idx = stream_indices(data)
        if stream.spots != "all":
            raise ConfigError("data.spots", stream.spots, "method=posterior uses every spot")
        model = self.assumed or OmegaConf.to_container(stream.cfg)
        orders = int(model["transport"].get("orders", 0))  # Mitsuba's transports have none
        if orders:  # the stacks are not A f: the exact energy, as nlos-bound's
            mean, best, truth, v = self._pair_terms(stream, idx, model)
        else:
            mean, best, truth, v = self._linear(stream, idx)
        estimates = {"mean": mean, "map": best, "sharp": sharp_mean(mean, v, self.threshold)}
        est = estimates[self.estimate]
        for name, e in estimates.items():  # every estimate, scored alike
            sc = score(e, v * truth, self.cells, self.metric_size)
            self.diagnostics |= {f"{name}_ssim": sc["ssim"], f"{name}_psnr": sc["psnr"]}
            self.diagnostics[f"{name}_dataset_psnr"] = sc["dataset_psnr"]
        f = torch.from_numpy(est.reshape(-1, 1, *self.cells))
        return list(target_images(f, [self.size])[0][:, 0].numpy())

    def _linear(self, stream, idx):
        """(mean (T, J), MAP (T, J) f units, truth (T, J) 0/1, cell value): the Gaussian
        posterior of y = A f (three bounces) by the configured engine."""
        from nlos_learn.bayes.bound import problem, run_engine
        from nlos_learn.bayes.posterior import GaussianPosterior

        p = problem(stream.cfg, idx, basis_cache=stream.basis_cache, assumed=self.assumed)
        post = GaussianPosterior.from_stacks(p["A"], p["y"], p["var"], p["prior"])
        res = run_engine(self.sampler_cfg, post, p["truth"], "nlos-eval: posterior", self.progress)
        self.diagnostics = res.diagnostics() | {"engine": str(self.sampler_cfg.engine)}
        return res.mean, res.map, p["truth"], p["prior"].value

    def _pair_terms(self, stream, idx, model: dict):
        """As :meth:`_linear` under every wall <-> board order (``model``: the assumed corpus
        config, a plain dict): per stack the pair-term
        search on the exact energy (:class:`nlos_learn.bayes.pair_bound.PairTermBound`), its
        mean over the states it met; not certified (``better_than_truth_rate``: a state below
        the truth's energy found, so the MAP is not the truth there)."""
        from nlos_learn.bayes.pair_bound import PairTermBound
        from nlos_render.corpus.sampler import Sampler
        from nlos_render.progress import Progress

        s = self.sampler_cfg
        if s.engine != "lattice":
            raise ConfigError(
                "posterior.engine",
                s.engine,
                "under transport.orders=-1 the posterior is the "
                "pair-term search's (engine=lattice)",
            )
        search = {"lam": s.lam, "max_nodes": s.max_nodes, "spread": s.spread}
        pb = PairTermBound(OmegaConf.create(model), search, stream.basis_cache)
        same = model == OmegaConf.to_container(stream.cfg)  # the model is the run's own
        data = pb.sampler if same else Sampler(stream.cfg, stream.basis_cache)
        rows, truth = [], []
        with Progress(len(idx), "nlos-eval: posterior (pair terms): targets", self.progress) as bar:
            for i in idx:
                y, var, t = pb.stack(int(i), data)
                rows.append(pb.target(y, var, t)), truth.append(t)
                bar.update(1)
        better = np.array([r["better"] for r in rows])
        self.diagnostics = {
            "engine": "pair_terms",
            "better_than_truth_rate": float(np.mean(better)),
            "exact_upper": float(1.0 - np.mean(better)),
        }
        v = pb.prior.value
        mean = np.stack([r["mean"] for r in rows])
        return mean, v * np.stack([r["map"] for r in rows]), np.stack(truth), v
