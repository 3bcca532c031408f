"""corpus.factor_tol: y_clean from the basis's low-rank factors (transport/basis_factors.py).
Checked against the float64 basis sum (linearity: every stack within n_lit x tol of it), the
rank is the least that passes, a full-rank basis is refused, the factors are deterministic and
cached beside the basis (a corrupt cache is recomputed), the corpus records them and equals
the stream, and bad values are one-line config errors."""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_background_capture import SMALL  # three bounces (every order: RadiosityFactors)

from nlos_render.config import ConfigError
from nlos_render.corpus.config import compose, config_hash, identity, validate_generate
from nlos_render.corpus.reader import Corpus
from nlos_render.corpus.sampler import Sampler
from nlos_render.corpus.writer import generate
from nlos_render.transport.basis_factors import FactorError, combine, factorise

TOL = 1e-5


def cfg_of(tmp, *extra):
    return compose([*SMALL, f"corpus.basis_cache={tmp / 'basis'}", *extra])


@pytest.fixture(scope="module")
def sampler(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("factors")
    return Sampler(cfg_of(tmp, f"corpus.factor_tol={TOL}"))


def test_stacks_within_the_bound_of_the_basis_sum(sampler):
    F, cols = sampler.factors, np.asarray(sampler._cols, dtype=np.float64)
    J, LP = cols.shape
    peak = np.abs(cols).max()
    assert F.max_error <= TOL and F.rank < min(J * sampler.stack_shape[0], LP // F.U.shape[1])
    rng = np.random.default_rng(3)
    for kind in ("binary", "fractional", "all on"):
        for _ in range(4):
            if kind == "binary":
                f = (rng.random(J) < 0.4).astype(float)
            elif kind == "fractional":
                f = rng.random(J) * (rng.random(J) < 0.5)
            else:
                f = np.ones(J)
            y = sampler.stack(f).reshape(-1).astype(np.float64)
            exact = f @ cols
            # each cell alone is within tol peak; linearity bounds the sum by sum_j f_j tol peak
            assert np.abs(y - exact).max() <= f.sum() * TOL * peak + 1e-6 * np.abs(exact).max()
    # and the factored stack is not just the basis sum: the error is there, and small
    f = np.ones(J)
    assert 0 < np.abs(sampler.stack(f).reshape(-1) - f @ cols).max()


def test_the_rank_is_the_least_that_passes(sampler):
    F, cols = sampler.factors, np.asarray(sampler._cols)
    L, P = sampler.stack_shape[0], F.V.shape[1]
    peak = float(np.abs(cols).max())
    out = np.empty((L, P), dtype=np.float32)

    def error(r):  # the SVD is nested: the first r - 1 factors are the rank r - 1 ones
        worst = 0.0
        for j in range(cols.shape[0]):
            combine(np.ascontiguousarray(F.U[j, :, :r]), np.ascontiguousarray(F.V[:r]), out)
            worst = max(worst, float(np.abs(out - cols[j].reshape(L, P)).max()))
        return worst / peak

    assert error(F.rank) == pytest.approx(F.max_error) and error(F.rank - 1) > TOL
    looser = factorise(cols, L, 10 * TOL)
    assert looser.rank < F.rank and looser.max_error <= 10 * TOL


def test_combine_matches_float64():
    rng = np.random.default_rng(0)
    c = rng.standard_normal((5, 7)).astype(np.float32)
    V = rng.standard_normal((7, 3000)).astype(np.float32)  # more than a tile, a ragged end
    out = np.empty((5, 3000), dtype=np.float32)
    combine(c, V, out)
    ref = c.astype(np.float64) @ V.astype(np.float64)
    assert np.abs(out - ref).max() <= 7 * 2**-23 * (np.abs(c) @ np.abs(V)).max()


def test_a_full_rank_basis_is_refused():
    cols = np.random.default_rng(1).standard_normal((40, 4 * 50)).astype(np.float32)
    with pytest.raises(FactorError, match="not low rank"):
        factorise(cols, 4, 1e-6)


def test_deterministic_cached_and_recomputed_when_corrupt(tmp_path, sampler):
    cfg = cfg_of(tmp_path, f"corpus.factor_tol={TOL}")
    first = Sampler(cfg)
    info = first.basis_info["factors"]
    assert not info["cached"] and info["rank"] == sampler.factors.rank
    again = Sampler(cfg)
    assert again.basis_info["factors"]["cached"]
    assert again.basis_info["factors"]["sha256"] == info["sha256"]
    assert np.array_equal(again.factors.V, first.factors.V)
    assert np.array_equal(again.factors.U, sampler.factors.U)  # another cache, same factors
    (path,) = (tmp_path / "basis").glob("*.factors-*.npz")
    path.write_bytes(path.read_bytes()[:-8] + b"\0" * 8)
    third = Sampler(cfg)
    assert not third.basis_info["factors"]["cached"]
    assert np.array_equal(third.factors.U, first.factors.U)


def test_corpus_records_the_factors_and_equals_the_stream(tmp_path):
    from nlos_learn.data import BasisStream, CorpusDataset

    cfg = cfg_of(tmp_path, f"corpus.factor_tol={TOL}")
    out = tmp_path / "c" / "corpus"
    generate(cfg, out)
    m = json.loads((out / "manifest.json").read_text())
    rec = m["composition"]["factors"]
    sampler = Sampler(cfg)
    assert rec["rank"] == sampler.factors.rank and rec["tol"] == TOL
    assert rec["sha256"] == sampler.basis_info["factors"]["sha256"] and rec["max_error"] <= TOL
    stored, stream = CorpusDataset(out, split=None), BasisStream(cfg)
    for i in (0, 5, 11):
        assert np.array_equal(stored[i][0].numpy(), stream[i][0].numpy())
        assert np.array_equal(Corpus(out).read_array("f", i), sampler.sample(i).f)
    # the plain basis sum gives other bytes (the factors are in use), equal in distribution
    plain = Sampler(cfg_of(tmp_path))
    assert not np.array_equal(plain.sample(0).y_clean, sampler.sample(0).y_clean)


def test_null_keeps_the_config_hash():
    """null (the basis summed) is left out of the identity, as corpora made before the key;
    auto (the default) and a tolerance are in it."""
    cfg = compose([*SMALL, "corpus.factor_tol=null"])
    assert cfg.corpus.factor_tol is None and "factor_tol" not in identity(cfg)["corpus"]
    assert compose(SMALL).corpus.factor_tol == "auto"
    hashes = {config_hash(compose([*SMALL, f"corpus.factor_tol={t}"])) for t in ("auto", 1e-5)}
    assert len(hashes | {config_hash(cfg)}) == 3


def test_auto_factors_where_the_basis_has_them(tmp_path):
    """factor_tol=auto composes from the factors at AUTO_FACTOR_TOL where the three-bounce
    basis has them (its stacks then within that of the plain sum), and sums the basis where
    a calibration spread is drawn; the composition says which."""
    from nlos_render.corpus.sampler import AUTO_FACTOR_TOL

    auto = Sampler(cfg_of(tmp_path))
    assert auto.factors is not None and auto.basis_info["factors"]["tol"] == AUTO_FACTOR_TOL
    plain = Sampler(cfg_of(tmp_path, "corpus.factor_tol=null"))
    assert plain.factors is None
    f = auto.sample(3).f.reshape(-1)
    cols = np.asarray(plain._cols, dtype=np.float64)
    exact = f @ cols  # linearity: each cell alone within tol x the peak (as above)
    bound = f.sum() * AUTO_FACTOR_TOL * np.abs(cols).max() + 1e-6 * np.abs(exact).max()
    assert np.abs(auto.stack(f).reshape(-1) - exact).max() <= bound
    spread = Sampler(cfg_of(tmp_path, "calibration=user"))
    assert spread.factors is None and spread.spread_bases is not None


@pytest.mark.parametrize(
    "overrides, message",
    [
        (["corpus.factor_tol=0"], "corpus.factor_tol=0: must be auto, lie in"),
        (["corpus.factor_tol=0.5"], "corpus.factor_tol=0.5: must be auto, lie in"),
        (["corpus.factor_tol=exact"], "corpus.factor_tol='exact': must be auto, lie in"),
        (["corpus.factor_tol=1e-5", "corpus.compose=render"], "needs corpus.compose=basis"),
    ],
)
def test_config_errors(overrides, message):
    with pytest.raises(ConfigError, match=message) as err:
        validate_generate(compose([*SMALL, *overrides]))
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("images", [3, 9])
@pytest.mark.parametrize("rank", [1, 2, 4, 5, 8, 11])
def test_combine_sums_in_k_order_in_float32(rank, images):
    """combine against numpy's float32 sum term by term (k order, each product rounded, then
    the addition): the same bits for every rank (its four-term passes and the rest), images
    combined four at once and one by one (9 = two groups and one), and a pixel count that no
    tile divides."""
    rng = np.random.default_rng(rank)
    c = rng.normal(size=(images, rank)).astype(np.float32)
    V = rng.normal(size=(rank, 2 * 1024 + 37)).astype(np.float32)
    want = c[:, :1] * V[0]
    for k in range(1, rank):
        want = want + c[:, k : k + 1] * V[k]
    out = np.empty_like(want)
    combine(c, V, out)
    assert np.array_equal(out, want)
