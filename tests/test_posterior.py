"""The Bayes reference: parallel tempering against exact enumeration, R-hat, the units prior's
closed forms, and nlos-bound end to end."""

from __future__ import annotations

import itertools
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
import torch

from nlos_learn.bayes.posterior import GaussianPosterior, UnitsPrior, prior_moments, split_rhat
from nlos_learn.bayes.tempering import ParallelTempering


def _enumerated(prior: UnitsPrior):
    return torch.tensor(list(itertools.product([0, 1], repeat=prior.cells)), dtype=torch.float64)


def _problem(T=3, sigma=2.0, seed=0):
    """A 3x4-cell toy with a random A (40 pixels): small enough to enumerate its 4096 states."""
    rng = np.random.default_rng(seed)
    prior = UnitsPrior(3, 4, 1, 8)
    A = rng.normal(size=(40, prior.cells))
    gen = torch.Generator().manual_seed(seed)
    truth = prior.draw((T,), gen).numpy()
    y = truth @ A.T + rng.normal(scale=sigma, size=(T, 40))
    return prior, A, y, np.full(40, sigma**2), truth


def test_prior_normalises_and_draws_its_counts():
    prior = UnitsPrior(3, 4, 2, 7)
    states = _enumerated(prior)
    total = torch.logsumexp(prior.log_prior(states.sum(1).long()), 0).exp()
    assert total.item() == pytest.approx(1.0, rel=1e-12)
    n = prior.draw((4000,), torch.Generator().manual_seed(1)).sum(1)
    assert n.min() == 2 and n.max() == 7
    counts = torch.bincount(n.long(), minlength=8)[2:].double()
    # uniform over 6 counts: each ~ 667 +- 24 (binomial sd); 5 sd
    assert (counts - 4000 / 6).abs().max() < 5 * math.sqrt(4000 * (1 / 6) * (5 / 6))


def test_energy_is_the_whitened_residual():
    prior, A, y, var, truth = _problem()
    post = GaussianPosterior.from_stacks(A, y, var, prior)
    f = prior.draw((3, 5), torch.Generator().manual_seed(2))
    got = post.energy(f).numpy()
    resid = y[:, None, :] - f.numpy() @ A.T
    want = 0.5 * (resid**2 / var).sum(-1) - 0.5 * (y[:, None, :] ** 2 / var).sum(-1)
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-9)


def test_prior_moments_closed_form_against_draws():
    prior = UnitsPrior(8, 8, 5, 20)
    mean, cov = prior_moments(prior)
    F = prior.draw((20000,), torch.Generator().manual_seed(3)).numpy()
    # sd of a Bernoulli mean over 2e4 draws <= 0.0035; of a covariance entry ~ the same
    assert np.abs(F.mean(0) - mean).max() < 0.02
    assert np.abs(np.cov(F, rowvar=False) - cov).max() < 0.02


def test_split_rhat_cases():
    g = torch.Generator().manual_seed(4)
    iid = torch.randn(2, 4, 2000, generator=g, dtype=torch.float64)
    assert torch.all((split_rhat(iid) - 1).abs() < 0.01)
    stuck = torch.stack([torch.zeros(2000), torch.ones(2000)]).double()[None]  # two states
    assert math.isinf(split_rhat(stuck).item())
    assert split_rhat(torch.zeros(1, 3, 100, dtype=torch.float64)).item() == 1.0
    drift = torch.arange(2000.0, dtype=torch.float64).expand(1, 4, -1)  # non-stationary
    assert split_rhat(drift).item() > 1.5


@pytest.mark.parametrize("block", [0, 2])
def test_posterior_mean_and_map_match_enumeration(block):
    """Chains from independent prior draws agree (R-hat < 1.05) and reproduce the exact
    posterior marginals: 16 groups x 360 kept sweeps (many short chains: a move costs the
    same for 4 or 16, the chains mix in a few sweeps); with an integrated autocorrelation of
    <= 4 sweeps a marginal's sd is <= 0.5 / sqrt(16 x 360 / 4) ~ 0.013, so 0.06 is 4.6 sd
    for the worst of the 36 marginals (measured: 0.026 and 0.018 off, blocks 0 and 2)."""
    prior, A, y, var, truth = _problem()
    post = GaussianPosterior.from_stacks(A, y, var, prior)
    states = _enumerated(prior)
    U = post.neg_log_posterior(states[None].expand(3, -1, -1))
    exact = torch.softmax(-U, dim=1) @ states
    pt = ParallelTempering(
        sweeps=450, burn=90, temperatures=4, beta_min=0.05, block=block, groups=16
    )
    res = pt.run(post, truth)
    assert np.abs(res.mean - exact.numpy()).max() < 0.06
    assert np.all(res.rhat < 1.05)
    np.testing.assert_allclose(res.map_u, U.min(1).values.numpy(), rtol=1e-9, atol=1e-9)
    assert np.all(res.swap_acceptance > 0.1)
    # "better than the truth" is exactly U(MAP) < U(truth)
    tu = post.neg_log_posterior(torch.as_tensor(truth)[:, None])[:, 0].numpy()
    assert np.array_equal(res.better_than_truth, res.map_u < tu - 1e-6)


@pytest.mark.parametrize("sigma", [2.0, 0.3])
def test_lattice_engine_matches_enumeration(sigma):
    """The lattice engine: the exact MAP of every target, certified, and (spread 30 nats,
    so the states left out weigh < 4096 exp(-30) ~ 4e-10 of the MAP's) the exact posterior
    mean; at sigma 2 the posterior is broad (hundreds of states within the spread)."""
    from nlos_learn.decoders.lattice import LatticeSearch

    prior, A, y, var, truth = _problem(sigma=sigma)
    post = GaussianPosterior.from_stacks(A, y, var, prior)
    states = _enumerated(prior)
    U = post.neg_log_posterior(states[None].expand(3, -1, -1))
    exact = (torch.softmax(-U, dim=1) @ states).numpy()
    res = LatticeSearch(spread=30.0).run(post, truth)
    assert res.certified.all()
    np.testing.assert_allclose(res.map_u, U.min(1).values.numpy(), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(res.mean, exact, atol=1e-8)
    tu = post.neg_log_posterior(torch.as_tensor(truth)[:, None])[:, 0].numpy()
    assert np.array_equal(res.better_than_truth, res.map_u < tu - 1e-6)
    if sigma == 2.0:
        assert res.states.min() > 50


def test_cold_chains_started_apart_in_two_modes_give_infinite_rhat():
    """A posterior with two far-apart modes and no ladder (one temperature): the groups stay
    where they start, and R-hat says so instead of averaging them."""
    prior = UnitsPrior(2, 2, 2, 2)  # exactly two of four cells lit: 6 states
    G = torch.eye(4, dtype=torch.float64)[None] * 400.0
    h = torch.tensor([[200.0, 200.0, 200.0, 200.0]], dtype=torch.float64)  # every state ties
    G = G - 400.0 * torch.tensor([[0, 1, 0, 0], [1, 0, 0, 0], [0, 0, 0, 1], [0, 0, 1, 0.0]])[None]
    post = GaussianPosterior(G, h, prior)  # {0,1} and {2,3} favoured, everything else far up
    res = ParallelTempering(sweeps=200, burn=50, temperatures=1, block=0, groups=8).run(post)
    assert math.isinf(res.rhat[0]) or res.rhat[0] > 1.5


@pytest.mark.parametrize("engine", ["lattice", "tempering"])
def test_nlos_bound_writes_its_record(tmp_path, engine):
    """nlos-bound on a 4x4-cell, 16 px scene: bound.json with the issue's keys, a figure, a
    linear bound below the posterior's MAP on an easy (well-conditioned) scene."""
    cmd = [
        sys.executable,
        "-m",
        "nlos_learn.cli.bound",
        "corpus=units_small",
        "transport.orders=0",  # the certified three-bounce bound (every order: test_pair_bound)
        "scene.camera.resolution=[16,16]",
        "scene.camera.binning=1",
        "scene.target.cells=[4,4]",
        "target.max_units=8",
        "corpus.n=20",
        "corpus.split.test=6",
        f"corpus.basis_cache={tmp_path / 'basis'}",
        "noise.snr_db=30",
        f"bound.engine={engine}",
        "bound.targets=6",
        "bound.sweeps=60",  # the record's keys, not the sampler's accuracy (tested above)
        "bound.burn=20",
        "bound.temperatures=4",
        "bound.block=2",
        "bound.metric_size=[16,16]",
        f"bound.out_dir={tmp_path / 'out'}",
        f"hydra.run.dir={tmp_path / 'hydra'}",
    ]
    env = dict(os.environ, OMP_NUM_THREADS="2")
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=env)
    assert proc.returncode == 0, proc.stderr
    r = json.loads((tmp_path / "out" / "bound.json").read_text())
    for key in (
        "cond",
        "above_noise",
        "lmmse_psnr",
        "posterior_ssim",
        "posterior_psnr",
        "posterior_dataset_psnr",
        "map_ssim",
        "exact_rate",
        "better_than_truth_rate",
        "certified_rate" if engine == "lattice" else "rhat_max",
    ):
        assert key in r and r[key] == r[key]  # present, not NaN
    assert (tmp_path / "out" / "bound.png").stat().st_size > 0
    assert r["config"]["bound"]["targets"] == 6 and r["git"] and r["versions"]
    assert 0 <= r["exact_rate"] <= 1 and r["posterior_psnr"] <= 60.0
    assert "nlos-bound: 6 test targets" in proc.stdout


def test_nlos_bound_bad_value_one_line(tmp_path):
    """A bad value: nlos-bound exits 2 with one line naming the key, nothing written."""
    cmd = [
        sys.executable,
        "-m",
        "nlos_learn.cli.bound",
        "bound.burn=2000",
        f"hydra.run.dir={tmp_path / 'r'}",
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("nlos-bound: invalid config: bound.burn=")
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize(
    "override, key",
    [
        ("bound.burn=2000", "bound.burn"),
        ("target=glyph", "target"),
        ("bound.block=9", "bound.block"),
        ("bound.engine=gibbs", "bound.engine"),
        ("bound.lam=0", "bound.lam"),
    ],
)
def test_nlos_bound_validation_names_the_key(override, key):
    """What nlos-bound validates before it writes (the CLI path above), in this process."""
    from conftest import bound_config

    from nlos_learn.config import validate_bound
    from nlos_render.config import ConfigError

    with pytest.raises(ConfigError) as err:
        validate_bound(bound_config(override))
    assert str(err.value).startswith(f"{key}=") and "\n" not in str(err.value)


def test_search_restores_corrupted_proposals(tmp_path):
    """LikelihoodSearch from the truth with 2 of 16 cells flipped, at SNR 30 dB on 4x4-cell
    stacks (the decoder estimates the noise scale itself): back to the truth for all 20 (the
    search only ever lowers U, and here the truth is the posterior's mode)."""
    from omegaconf import OmegaConf
    from test_eval import GEN4_LIST, PER_STACK_30DB

    from nlos_learn.data import BasisStream
    from nlos_learn.decoders.refine import LikelihoodSearch
    from nlos_render.corpus.config import compose

    cfg = compose([*GEN4_LIST, *PER_STACK_30DB, f"corpus.basis_cache={tmp_path}"])
    stream = BasisStream(cfg, basis_cache=str(tmp_path))
    search = LikelihoodSearch(OmegaConf.to_container(cfg, resolve=True), basis_cache=str(tmp_path))
    rng = np.random.default_rng(0)
    restored = 0
    for i in range(20):
        x, f = stream[i]
        f = f[0].numpy().reshape(-1)
        proposal = f.copy()
        flip = rng.choice(16, 2, replace=False)
        proposal[flip] = 1 - proposal[flip]
        out = search(x[0::3].double().numpy().reshape(-1), proposal)
        restored += np.array_equal(out > 0.5, f > 0.5)
    assert restored == 20
