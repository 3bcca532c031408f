"""noise.sampler=fast (camera/fast_capture.py) and vector (camera/vector_capture.py,
the same law by a vectorised float32 kernel): exact below ``exact_below`` electrons, the
second-order Cornish-Fisher quantile above. Both kernels are checked against the exact sampler
(per-pixel mean, variance and skewness, a two-sample KS test on pooled standardised values)
and against the law itself, the Poisson pmf convolved with the Gaussian floor, by quadrature
(one-sample KS tests of the kernel's draws, and the formula's CDF error bound that
docs/corpora.md quotes); then the stream's image-by-image path (the same bytes as the
corpus), determinism and config errors. tests/test_vector_sampler.py checks vector's
generator and normals."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats
from test_background_capture import ONCE
from test_background_capture import SMALL as BACKGROUND_SMALL
from test_background_capture import digests as digests_of

from nlos_render.camera.noise import NoiseModel
from nlos_render.config import ConfigError
from nlos_render.corpus.config import compose

N = 40_000  # draws per pixel value and sampler
# summed mean electrons: below and above the switch at 3, up to near 8 full wells
LAMBDAS = np.array([0.5, 2.9, 3.1, 10.0, 40.0, 400.0, 2000.0, 8000.0])


def draws(sampler: str, lam_e, pixels: int, seed: int, n: int = N, **kw) -> np.ndarray:
    """(n, P) captures of P values of summed mean electrons ``lam_e``, in e- of the sum."""
    model = NoiseModel(k=1.0, dark_current=0.0, pixels=pixels, sampler=sampler, **kw)
    radiance = np.broadcast_to(np.asarray(lam_e, dtype=np.float64) / pixels, (n, len(lam_e)))
    return model.capture(radiance, np.random.default_rng(seed)) * pixels


KERNELS = ("fast", "vector")


@pytest.mark.parametrize("sampler", KERNELS)
@pytest.mark.parametrize("pixels", [1, 64], ids=["unbinned", "binning 8"])
def test_fast_matches_exact_in_distribution(pixels, sampler):
    exact, fast = draws("exact", LAMBDAS, pixels, 1), draws(sampler, LAMBDAS, pixels, 2)
    model = NoiseModel(k=1.0, dark_current=0.0, pixels=pixels)
    if pixels == 1:  # on the 12-bit grid: vector's float32 grid points are float64's to 1 ulp,
        # which would count as different values (ties) in the KS tests
        exact, fast = (np.rint(a / model.step) * model.step for a in (exact, fast))
    floor = pixels * model.read_noise**2 + pixels * model.step**2 / 12.0  # rounding as noise
    var = LAMBDAS + floor
    gamma = LAMBDAS / var**1.5  # the sum's skewness: a Poisson's third cumulant is lam
    for a in (exact, fast):
        z_mean = (a.mean(0) - LAMBDAS) / np.sqrt(var / N)
        assert np.all(np.abs(z_mean) < 4.5), z_mean
        z_var = (a.var(0, ddof=1) - var) / (var * math.sqrt(2.0 / (N - 1)))
        assert np.all(np.abs(z_var) < 5.0), z_var
        # unlike hybrid's normal, the Cornish-Fisher branch keeps the skewness
        assert np.all(np.abs(stats.skew(a, axis=0) - gamma) < 5 * math.sqrt(6 / N))
    za = ((exact - LAMBDAS) / np.sqrt(var)).ravel()
    zb = ((fast - LAMBDAS) / np.sqrt(var)).ravel()
    assert stats.ks_2samp(za, zb).pvalue > 1e-4
    if pixels > 1:
        return  # binned, the floor (291 e-^2) leaves too little skewness to see at N
    # the test has the power to see what the Cornish-Fisher terms add: a normal of the same
    # mean and variance (no skewness) fails it
    rng = np.random.default_rng(3)
    normal = LAMBDAS + np.sqrt(var) * rng.standard_normal((N, len(LAMBDAS)))
    zn = ((normal - LAMBDAS) / np.sqrt(var))[:, LAMBDAS < 100].ravel()
    assert stats.ks_2samp(za.reshape(N, -1)[:, LAMBDAS < 100].ravel(), zn).pvalue < 1e-6


def exact_cdf(x, lam: float, floor: float) -> np.ndarray:
    """CDF of Poisson(lam) + N(0, floor) at x (the pmf convolved with the Gaussian)."""
    k = np.arange(0, int(lam + 40 * math.sqrt(lam) + 60))
    pmf = stats.poisson.pmf(k, lam)
    x = np.atleast_1d(np.asarray(x, dtype=np.float64))
    out = np.empty_like(x)
    for i in range(0, x.size, 4096):  # bounded memory
        part = x[i : i + 4096]
        out[i : i + 4096] = stats.norm.cdf((part[:, None] - k) / math.sqrt(floor)) @ pmf
    return out


@pytest.mark.parametrize("sampler", KERNELS)
@pytest.mark.parametrize(
    "lam, exact_below", [(1.5, 3.0), (3.5, 3.0), (12.0, 3.0), (150.0, 3.0), (0.7, 1.0), (1.5, 1.0)]
)
def test_fast_draws_follow_the_law(lam, exact_below, sampler):
    """One-sample KS tests of the kernel's draws (no rounding: bits=0) against the exact CDF,
    on either side of the switch (3 e-; at 1.5 e- the draws are the exact branch's), and with
    the switch at 1 e- (at the camera's read noise the Cornish-Fisher branch from 1 e- up)."""
    e = draws(sampler, [lam], 1, 11, n=60_000, bits=0, exact_below=exact_below)[:, 0]
    assert stats.kstest(e, lambda x: exact_cdf(x, lam, 4.0)).pvalue > 1e-4
    # and the KS test sees the skewness a plain normal would miss, here
    z = np.random.default_rng(12).standard_normal(60_000)
    if 1.0 < lam < 20:  # at 0.7 e- the 4 e-^2 floor leaves the law nearly normal
        normal = lam + math.sqrt(lam + 4.0) * z
        assert stats.kstest(normal, lambda x: exact_cdf(x, lam, 4.0)).pvalue < 1e-4


ABOVE_3 = (3.0, 5.0, 10.0, 30.0, 100.0, 1000.0)


@pytest.mark.parametrize(
    "floor, lams, bound",
    [
        (1.0, ABOVE_3, 3.5e-4),
        (4.0, ABOVE_3, 6e-5),
        (4.0, (0.1, 0.3, 0.7, 1.0, 2.0, *ABOVE_3), 9e-5),
    ],
)
def test_cornish_fisher_error_bound(floor, lams, bound):
    """sup |F_CF - F| over z in [-5, 5], f = read^2: at lam >= 3 (the default switch) the
    bounds docs/corpora.md quotes (read noise 1 e- and the camera's 2 e-); at the camera's read
    noise the bound holds from 0.1 e- up (noise.exact_below=1: 8.3e-5, near 0.7 e-)."""
    z = np.linspace(-5, 5, 801)
    worst = 0.0
    for lam in lams:
        var = lam + floor
        s = math.sqrt(var)
        c = lam / var**2
        g = c * s
        w = z + g / 6 * (z**2 - 1) + c / 24 * (z**3 - 3 * z) - g * g / 36 * (2 * z**3 - 5 * z)
        worst = max(
            worst, float(np.abs(exact_cdf(lam + s * w, lam, floor) - stats.norm.cdf(z)).max())
        )
    assert worst < bound
    assert worst > bound / 10  # the bound is the measured error, not a loose one


def test_ziggurat_normals():
    """The kernel's normals (xoshiro256++ words through a 256-layer ziggurat): a KS test
    against N(0, 1), and z-tests of the rates past the base strip's edge R (the tail path),
    past 4.5 and inside the top layers (the wedge path), on 2 million draws; the states
    drawn together equal those drawn one at a time."""
    from nlos_render.camera.fast_capture import ZIG_R, ZIG_X, generator_states, normals_into

    z = np.empty(2_000_000)
    normals_into(z, generator_states(np.random.default_rng(7), 1)[0])
    assert stats.kstest(z, "norm").pvalue > 1e-4
    for lo, hi in ((ZIG_R, np.inf), (4.5, np.inf), (0.0, ZIG_X[250]), (ZIG_X[20], ZIG_X[10])):
        p = 2 * (stats.norm.cdf(hi) - stats.norm.cdf(lo))  # both signs
        seen = np.count_nonzero((np.abs(z) >= lo) & (np.abs(z) < hi))
        assert abs(seen - p * z.size) < 5 * math.sqrt(p * z.size) + 1, (lo, hi, seen)
    assert abs(stats.skew(z)) < 5 * math.sqrt(6 / z.size)
    assert abs(stats.kurtosis(z)) < 5 * math.sqrt(24 / z.size)
    together = generator_states(np.random.default_rng(3), 5)
    g = np.random.default_rng(3)
    assert np.array_equal(together, np.concatenate([generator_states(g, 1) for _ in range(5)]))


@pytest.mark.parametrize("sampler", KERNELS)
def test_fast_is_deterministic_and_per_image_calls_give_the_whole_stack(sampler):
    """The same seed gives the same bytes, and capturing a stack image by image from one
    Generator gives the bytes of one call over the stack (what the stream's by-image path
    relies on)."""
    rng = np.random.default_rng(0)
    y = rng.uniform(0, 50, size=(4, 8, 8))
    b = rng.uniform(0, 2, size=(4, 8, 8))
    model = NoiseModel(k=1.0, sampler=sampler)
    whole = model.apply(y, b, np.random.default_rng(5))
    assert np.array_equal(whole, model.apply(y, b, np.random.default_rng(5)))
    g = np.random.default_rng(5)
    parts = np.stack([model.apply(y[l], b[l], g) for l in range(4)])
    assert np.array_equal(parts, whole)
    assert not np.array_equal(whole, model.apply(y, b, np.random.default_rng(6)))
    given = rng.uniform(0, 2, size=(4, 8, 8))
    g = np.random.default_rng(5)
    once = np.stack([model.apply(y[l], b[l], g, background=given[l]) for l in range(4)])
    assert np.array_equal(once, model.apply(y, b, np.random.default_rng(5), background=given))


@pytest.mark.parametrize(
    "override, message",
    [
        (
            ["noise.sampler=fast", "noise.read_noise=0.5"],
            "noise.read_noise=0.5: noise.sampler=fast needs >= 1 e-",
        ),
        (
            ["noise.sampler=vector", "noise.read_noise=0.5"],
            "noise.read_noise=0.5: noise.sampler=vector needs >= 1 e-",
        ),
        (["noise.exact_below=0.5"], "noise.exact_below=0.5: must lie in [1.0, 200.0]"),
    ],
)
def test_fast_config_errors(override, message):
    with pytest.raises(ConfigError) as err:
        compose(["corpus=units_small", *override])
    assert str(err.value).startswith(message) and "\n" not in str(err.value)


SMALL = [*BACKGROUND_SMALL, "noise.sampler=fast", *ONCE]  # 16 px, 3x3 spots, 12 samples


@pytest.mark.parametrize(
    "dtype, factors",
    [
        ("float16", []),
        ("float32", []),
        ("float16", ["corpus.factor_tol=1e-5"]),
        ("float16", ["corpus.factor_tol=1e-5", "noise.sampler=vector"]),
        ("float32", ["noise.sampler=vector"]),
    ],
)
def test_stream_by_image_is_the_corpus(tmp_path, dtype, factors, monkeypatch):
    """With fast + once (and big stacks: here any size) the stream composes, captures and
    stores each image in cache (BasisStream's by-image path): the items are the corpus's
    bytes, for every layout and a spot subset, in DataLoader workers too (which take the
    parent's exposure); with the basis summed or factored (corpus.factor_tol)."""
    import torch
    from torch.utils.data import DataLoader

    from nlos_learn.data import BasisStream, CorpusDataset
    from nlos_render.corpus import sampler as corpus_module
    from nlos_render.corpus.reader import Corpus
    from nlos_render.corpus.sampler import Sampler, encode
    from nlos_render.corpus.writer import generate

    assert not Sampler(compose([*SMALL, f"corpus.basis_cache={tmp_path / 'b'}"])).by_image
    monkeypatch.setattr(corpus_module, "BY_IMAGE_VALUES", 0)
    cfg = compose(
        [*SMALL, *factors, f"corpus.dtype={dtype}", f"corpus.basis_cache={tmp_path / 'b'}"]
    )
    sampler = Sampler(cfg)
    assert sampler.by_image
    out = tmp_path / "c" / "corpus"
    generate(cfg, out)  # written image by image too
    stored = Corpus(out)
    for i in (0, 7, 11):  # against the whole-stack path
        whole = sampler.sample(i)
        assert np.array_equal(stored.read_array("y", i), encode(whole.y, dtype, stored.scale))
        assert stored.read_array("noise_k", i) == whole.noise_k
        assert stored.read_array("params/n_units", i) == whole.params["n_units"]
    for kw in ({}, {"layout": "stack"}, {"spots": "1"}):
        corpus, stream = CorpusDataset(out, split=None, **kw), BasisStream(cfg, **kw)
        for i in (0, 7, 11):
            (xc, fc), (xs, fs) = corpus[i], stream[i]
            assert torch.equal(xc, xs) and torch.equal(fc, fs)
    stream = BasisStream(cfg)
    loader = DataLoader(stream, batch_size=4, num_workers=2)
    got = torch.cat([x for x, _ in loader])
    assert torch.equal(got, torch.stack([CorpusDataset(out, split=None)[i][0] for i in range(12)]))
    # and the regular path (per-sample background) is not taken by image
    per_sample = compose(
        [
            *BACKGROUND_SMALL,
            "noise.sampler=fast",
            "noise.background_capture=per_sample",
            f"corpus.basis_cache={tmp_path / 'b'}",
        ]
    )
    assert not Sampler(per_sample).by_image


@pytest.mark.parametrize("sampler", KERNELS)
def test_worker_pool_takes_the_parent_exposure(tmp_path, sampler):
    """fast (or vector) + once with corpus.workers=2: the workers inherit (forked) or receive
    (spawned, which draw the background capture again and check it) the parent's calibrated
    gain and background capture, and the corpus is the single process's, byte for byte."""

    from nlos_render.corpus.writer import generate

    cache = f"corpus.basis_cache={tmp_path / 'b'}"
    digests = []
    for workers, method in ((1, "auto"), (2, "fork"), (2, "spawn")):
        out = tmp_path / f"w{workers}{method}" / "corpus"
        over = [f"corpus.workers={workers}", f"corpus.start_method={method}"]
        generate(compose([*SMALL, cache, *over, f"noise.sampler={sampler}"]), out)
        digests.append(digests_of(out))
    assert digests[0] == digests[1] == digests[2] and len(digests[0]) > 0
