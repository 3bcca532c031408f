"""nlos-bound under interreflection (nlos_learn/bayes/pair_bound.py) against the posterior
enumerated state by state on a 3 x 3 board, every stack rendered by the radiosity transport
itself (not its factors)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

OVERRIDES = [
    "corpus=units_small",
    "scene.camera.resolution=[16,16]",
    "scene.scan.grid=[3,3]",
    "scene.target.cells=[3,3]",
    "target.min_units=1",
    "target.max_units=5",
    "corpus.n=40",
    "corpus.split.test=10",
    "corpus.factor_tol=1e-4",
    "noise.snr_db=-6",  # low enough that the truth is not always the MAP (measured: 3 of 10)
    "scene.target.distance=0.5",
    "transport.orders=-1",
    "bound.targets=10",
    "bound.metric_size=[9,9]",
    "progress=false",
]


def pair_bound_config(tmp_path, *extra):
    """The validated bound config of this file's scene, its basis under ``tmp_path``."""
    from conftest import bound_config

    from nlos_learn.config import validate_bound

    cfg = bound_config(*OVERRIDES, f"corpus.basis_cache={tmp_path / 'basis'}", *extra)
    validate_bound(cfg)
    return cfg


@pytest.fixture(scope="module")
def enumerated(tmp_path_factory):
    """The bound's pieces, its record, and every admissible state's exact stack."""
    from nlos_learn.bayes.bound import test_indices
    from nlos_learn.bayes.pair_bound import PairTermBound, measure_pair_terms
    from nlos_render.transport.analytic import AnalyticTransport

    cfg = pair_bound_config(tmp_path_factory.mktemp("pair_bound"))
    pb = PairTermBound(cfg)
    p = pb.prior
    states = np.array(list(itertools.product([0.0, 1.0], repeat=p.cells)))
    states = states[(states.sum(1) >= p.n_min) & (states.sum(1) <= p.n_max)]
    transport = AnalyticTransport.from_config(cfg, dtype="float64")
    assert transport.orders == -1
    stacks = np.stack([transport.render(p.value * s).numpy().reshape(-1) for s in states])
    targets = [pb.stack(int(i)) for i in test_indices(cfg, int(cfg.bound.targets))]
    return pb, measure_pair_terms(cfg), states, stacks, targets


def test_pair_bound_against_the_enumerated_posterior(enumerated):
    """Per target, against every admissible state's energy: the estimate is the MAP; a state
    reported more probable than the truth is one (the certificate is sound); the posterior mean
    over the states met is the full posterior's within 0.005 a cell (measured: 5e-4)."""
    pb, record, states, stacks, targets = enumerated
    log_prior = pb.prior.count_table()[states.sum(1).astype(int)]
    maps_exact, better_any = [], []
    for (y, var, truth), exact, better in zip(
        targets,
        record["per_target"]["exact"],
        record["per_target"]["better_than_truth"],
        strict=True,
    ):
        U = 0.5 * np.sum((y - stacks) ** 2 / var, axis=1) - log_prior
        best = states[np.argmin(U)]
        got = pb.target(y, var, truth)
        assert np.array_equal(got["map"], best)
        U_truth = U[np.flatnonzero((states == truth).all(1))[0]]
        assert better == (U.min() < U_truth)  # found exactly where one exists
        assert exact == np.array_equal(best, truth)
        w = np.exp(-(U - U.min()))
        mean = pb.prior.value * (w @ states) / w.sum()
        assert np.abs(got["mean"] - mean).max() < 0.005
        maps_exact.append(exact), better_any.append(better)
    assert 0 < sum(better_any) < len(targets)  # the case is one where both happen
    assert record["exact_upper"] == pytest.approx(1 - np.mean(better_any))
    assert record["exact_rate"] <= record["exact_upper"]


def test_pair_bound_affine_estimator_is_the_enumerated_lmmse(enumerated):
    """lmmse_psnr's estimator, its moments from 1000 prior draws, against the affine MMSE
    estimator from the prior's exact moments (every admissible state, its probability): the
    same estimates within their Monte Carlo error, and a record score near the exact one's."""
    from nlos_learn.bayes.pair_bound import LMMSE_DRAWS, affine_estimates

    pb, record, states, stacks, targets = enumerated
    p = pb.prior
    prob = np.exp(p.count_table()[states.sum(1).astype(int)])
    assert prob.sum() == pytest.approx(1.0)
    Y = np.stack([t[0] for t in targets])
    T = np.stack([t[2] for t in targets])
    w = np.mean(1.0 / np.stack([t[1] for t in targets]), axis=0)
    F = p.value * states
    mf, my = prob @ F, prob @ stacks
    Fc, Yw = F - mf, (stacks - my) * np.sqrt(w)
    C_fy = (Fc * prob[:, None]).T @ Yw  # (J, M)
    C_yy = (Yw * prob[:, None]).T @ Yw + np.eye(Yw.shape[1])  # the noise whitened: unit variance
    exact = mf + ((Y - my) * np.sqrt(w)) @ np.linalg.solve(C_yy, C_fy.T)
    mc = affine_estimates(pb.factors, p, Y, w, LMMSE_DRAWS, 0)
    assert np.abs(mc - exact).max() < 0.1  # measured: 0.067 a cell
    psnr = -10 * np.log10(np.mean((exact - p.value * T) ** 2))
    assert record["lmmse_psnr"] == pytest.approx(psnr, abs=0.2)  # measured: 0.03 dB


@pytest.mark.parametrize(
    "override, key",
    [("bound.engine=tempering", "bound.engine"), ("transport.orders=2", "transport.orders")],
)
def test_pair_bound_refuses_in_one_line(tmp_path, override, key):
    """Tempering has no energy under interreflection; a truncated series no bound."""
    from nlos_render.config import ConfigError

    with pytest.raises(ConfigError) as err:
        pair_bound_config(tmp_path, override)
    assert str(err.value).startswith(f"{key}=") and "\n" not in str(err.value)


def test_pair_bound_record_reads_as_nlos_bound_prints_it(enumerated):
    """The CLI's convergence line says what is not certified; its figure draws the record."""
    from nlos_learn.cli.bound import SHOWN, convergence, figure

    _, record, *_ = enumerated
    line = convergence(record)
    assert "no certificate" in line and f"{record['exact_upper']:.0%}" in line
    assert {"exact_rate", "better_than_truth_rate", "exact_upper"} <= set(SHOWN)
    assert figure(record, "pair terms").axes
