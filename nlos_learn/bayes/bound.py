"""What a scene allows: the linear and the Bayes bounds of a corpus config (``nlos-bound``).

For the test targets of the corpus the config would write (its test split, first ``targets``
of them, noise included) this measures

- ``cond``: cond(A) of the basis (radiance per lit cell), ``above_noise``: how many singular
  values of the whitened basis W^1/2 A exceed 1 (components of f measured to better than one
  cell value), with W the mean inverse noise variance over the targets;
- ``lmmse_psnr``: the best *linear* (affine) estimator, exact for the units prior (mean and
  covariance in closed form): error covariance (C^-1 + A^T W_t A)^-1 per target, PSNR of the
  mean per-cell MSE (what a nearest-upsampled image scores);
- the Bayes posterior (:mod:`nlos_learn.bayes.posterior`): its mean and the most probable state
  found, scored like nlos-eval (scikit-image SSIM and PSNR at ``metric_size``), with
  ``posterior_psnr`` the mean per-sample PSNR (MSE floored at 1e-6: an exact reconstruction
  counts 60 dB), ``posterior_dataset_psnr`` the PSNR of the mean MSE, ``exact_rate`` the MAP
  equal to the truth, ``better_than_truth_rate`` a state more probable than the truth found,
  and the convergence (split R-hat over the chain groups, swap acceptance).

Likelihood: Gaussian, per-pixel variance = the noise model's expected variance of the
background-subtracted value (:meth:`nlos_render.camera.noise.NoiseModel.variance`) at the sample's
recorded gain k (``noise_k``, a known exposure setting), evaluated at the prior-mean stack
A E[f] (not at the truth, which the estimator does not know) plus the background.
"""

from __future__ import annotations

import time

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from nlos_learn.bayes.posterior import GaussianPosterior, UnitsPrior, prior_moments, sharp_mean
from nlos_learn.bayes.tempering import ParallelTempering
from nlos_render.config import ConfigError, plain
from nlos_render.progress import Progress


def units_prior(cfg: DictConfig) -> UnitsPrior:
    """The corpus's target prior; ConfigError unless ``target=units``."""
    t = cfg.target
    if t.kind != "units":
        raise ConfigError("target", str(t.kind), "the Bayes reference needs target=units")
    rows, cols = (int(v) for v in cfg.scene.target.cells)
    return UnitsPrior(rows, cols, int(t.min_units), int(t.max_units), float(t.value))


def test_indices(cfg: DictConfig, count: int) -> np.ndarray:
    """The first ``count`` sample indices of the corpus's test split (ascending)."""
    from nlos_learn.datasets import split_indices

    idx = split_indices(cfg, "test")
    if count > len(idx):
        raise ConfigError("bound.targets", count, f"exceeds the {len(idx)} test samples")
    return idx[:count]


def problem(cfg: DictConfig, indices, basis_cache=None, assumed=None) -> dict:
    """A (M, J), y (T, M), var (T, M), truth (T, J) of the corpus samples ``indices``: the
    stacks and truths from ``cfg``, the model (A, noise variance, prior) from the ``assumed``
    corpus config (default ``cfg`` itself)."""
    from nlos_render.camera.noise import model_kwargs
    from nlos_render.corpus.sampler import Sampler

    model_cfg = cfg if assumed is None else OmegaConf.create(assumed)
    orders = int(model_cfg.transport.get("orders", 0))
    if orders:  # a radiosity corpus's basis is its cells alone: not the stacks' model
        raise ConfigError(
            "transport.orders",
            orders,
            "the linear posterior needs y = A f (orders 0); "
            "every order's is nlos_learn.bayes.pair_bound's",
        )
    if not model_cfg.noise.enabled:
        raise ConfigError("noise", "none", "the bound needs a noise model (noise.enabled=true)")
    cache = basis_cache if basis_cache is not None else cfg.corpus.basis_cache
    data = Sampler(cfg, cache)
    sampler = data if assumed is None else Sampler(model_cfg, cache)
    if sampler.compose != "basis":
        raise ConfigError("transport", model_cfg.transport.kind, "the bound needs a linear basis")
    prior = units_prior(model_cfg)
    A = np.asarray(sampler._cols, dtype=np.float64).T  # (M, J) radiance per unit cell value
    b = sampler.background
    mean_f, _ = prior_moments(prior)
    y_ref = (A @ mean_f).reshape(sampler.stack_shape)
    kw = model_kwargs(model_cfg)
    ys, var, truth = zip(*(sample_stack(data, int(i), kw, y_ref, b) for i in indices), strict=True)
    return {
        "A": A,
        "y": np.stack(ys),
        "var": np.stack(var),
        "truth": np.stack(truth),
        "prior": prior,
    }


def model_variance(k: float, noise_kw: dict, y_ref, background) -> np.ndarray:
    """(M,) the noise model's per-pixel variance (``noise_kw``, gain ``k`` e- per W m^-2
    sr^-1) at the reference stack ``y_ref`` (L, H, W) over ``background``: the likelihood's."""
    from nlos_render.camera.noise import NoiseModel

    return NoiseModel(k=k, **noise_kw).variance(y_ref, background).reshape(-1)


def sample_stack(sampler, index: int, noise_kw: dict, y_ref, background):
    """(y (M,) W m^-2 sr^-1, var (M,), truth (J,) 0/1) of sample ``index`` of ``sampler``:
    var the noise model (``noise_kw``, the sample's recorded gain) at the reference stack
    ``y_ref`` (L, H, W) over ``background``."""
    s = sampler.sample(index)
    var = model_variance(s.noise_k, noise_kw, y_ref, background)
    truth = (s.f.reshape(-1) > 0).astype(np.float64)
    return s.y.reshape(-1).astype(np.float64), var, truth


def spectrum(A, var, value: float) -> dict:
    """cond(A), ``above_noise`` (whitened singular values > 1) and those values of A (M, J)
    radiance per unit cell value, whitened by the mean inverse variance of var (T, M)."""
    w_mean = np.mean(1.0 / var, axis=0)
    sv = np.linalg.svd(np.sqrt(w_mean)[:, None] * A * value, compute_uv=False)
    raw = np.linalg.svd(A, compute_uv=False)
    return {
        "cond": float(raw[0] / raw[-1]),
        "above_noise": int(np.sum(sv > 1.0)),
        "whitened_singular_values": sv.tolist(),
    }


def linear_bound(A, var, prior: UnitsPrior) -> dict:
    """cond, above_noise and the linear-MMSE PSNR (dB, of the mean per-cell MSE)."""
    _, C = prior_moments(prior)
    Ci = np.linalg.inv(C)
    mses = []
    for w in 1.0 / var:
        E = np.linalg.inv(Ci + A.T @ (w[:, None] * A))
        mses.append(np.trace(E) / A.shape[1])
    return spectrum(A, var, prior.value) | {
        "lmmse_psnr": float(-10 * np.log10(np.mean(mses))),
        "prior_psnr": float(-10 * np.log10(np.trace(C) / A.shape[1])),
    }


def score(estimates: np.ndarray, truth: np.ndarray, cells, metric_size) -> dict:
    """SSIM / PSNR of (T, J) cell estimates against (T, J) truths at ``metric_size`` px, as
    nlos-eval scores (:func:`nlos_learn.evaluate.summary_scores`)."""
    from nlos_learn.metrics import floored_psnr, image_metrics, summary_scores, upsample

    rows = []
    for e, t in zip(estimates, truth, strict=True):
        e, t = np.clip(e.reshape(cells), 0, 1), t.reshape(cells)
        m = image_metrics(upsample(e, metric_size), upsample(t, metric_size))
        rows.append(m | {"exact": np.array_equal(e > 0.5, t > 0.5)})
    s = summary_scores(rows)
    return {
        "ssim": s["ssim_mean"],
        "psnr": s["psnr_mean"],
        "dataset_psnr": s["dataset_psnr"],
        "per_sample_ssim": [r["ssim"] for r in rows],
        "per_sample_psnr": [floored_psnr(r["mse"]) for r in rows],
    }


def sampler_from(b: DictConfig):
    """The engine of a :class:`nlos_learn.config.SamplerConfig` node."""
    if b.engine == "lattice":
        from nlos_learn.decoders.lattice import LatticeSearch

        return LatticeSearch(
            lam=float(b.lam),
            spread=float(b.spread),
            max_states=int(b.max_states),
            max_nodes=int(b.max_nodes),
        )
    return ParallelTempering(
        sweeps=int(b.sweeps),
        burn=int(b.burn),
        temperatures=int(b.temperatures),
        beta_min=float(b.beta_min),
        groups=int(b.groups),
        block=int(b.block),
        block_every=int(b.block_every),
        seed=int(b.seed),
    )


def run_engine(b: DictConfig, post: GaussianPosterior, truth, label: str, progress: bool):
    """The engine of ``b`` on ``post`` with a progress bar (targets for the lattice search,
    sweeps for tempering) -> :class:`nlos_learn.bayes.posterior.PosteriorResult`."""
    lattice = b.engine == "lattice"
    steps = post.targets if lattice else int(b.sweeps)
    with Progress(steps, f"{label}: {'targets' if lattice else 'sweeps'}", progress) as bar:
        return sampler_from(b).run(post, truth, progress=lambda *_: bar.update(1))


def measure(cfg: DictConfig) -> dict:
    """The bound of a bound config (generate config + ``bound`` node) as a dict (under
    ``transport.orders=-1``: :func:`nlos_learn.bayes.pair_bound.measure_pair_terms`)."""
    b = cfg.bound
    idx = test_indices(cfg, int(b.targets))
    p = problem(cfg, idx)
    prior, truth = p["prior"], p["truth"]
    out = {"targets": len(idx), "indices": idx.tolist()}
    out |= linear_bound(p["A"], p["var"], prior)
    post = GaussianPosterior.from_stacks(p["A"], p["y"], p["var"], prior)
    threads = torch.get_num_threads()
    t0 = time.perf_counter()
    res = run_engine(b, post, truth, "nlos-bound", bool(cfg.get("progress", True)))
    seconds = time.perf_counter() - t0
    cells, size = (prior.rows, prior.cols), tuple(plain(b.metric_size))
    v = prior.value
    pm = score(res.mean, v * truth, cells, size)
    mp = score(res.map, v * truth, cells, size)
    marginal = score(v * (res.mean / v > 0.5), v * truth, cells, size)
    sharp = score(sharp_mean(res.mean, v), v * truth, cells, size)
    exact = np.all((res.map > 0.5 * v) == (truth > 0.5), axis=1)
    out |= {
        "posterior_ssim": pm["ssim"],
        "posterior_psnr": pm["psnr"],
        "posterior_dataset_psnr": pm["dataset_psnr"],
        "map_ssim": mp["ssim"],
        "map_psnr": mp["psnr"],
        "marginal_map_ssim": marginal["ssim"],
        "sharp_ssim": sharp["ssim"],  # the mean with cells of P(lit) < 0.5 dark
        "sharp_dataset_psnr": sharp["dataset_psnr"],
        "exact_rate": float(np.mean(exact)),
        "cell_accuracy": float(np.mean((res.mean > 0.5 * v) == (truth > 0.5))),
        "engine": str(b.engine),
    }
    out |= res.diagnostics()
    out |= {
        "seconds_per_target": seconds / len(idx),
        "threads": threads,
        "metric_size": list(size),
        "likelihood": "gaussian, noise-model variance at the prior-mean stack, recorded gain",
        "per_target": {
            "posterior_ssim": pm["per_sample_ssim"],
            "map_ssim": mp["per_sample_ssim"],
            "better_than_truth": res.better_than_truth.tolist(),
            "better_distance": res.better_distance.tolist(),
            "n_lit": truth.sum(1).astype(int).tolist(),
        },
    }
    if res.rhat is not None:
        out["per_target"]["rhat"] = res.rhat.tolist()
        out["swap_acceptance"] = res.swap_acceptance.tolist()
    if res.certified is not None:
        out["per_target"]["certified"] = res.certified.tolist()
    return out
