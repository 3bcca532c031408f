"""The ``nlos_phong`` BSDF against its numpy closed form, Mitsuba's chi^2 test and quadrature."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from nlos_render.mitsuba.phong_bsdf import (
    PLUGIN,
    load_phong,
    phong_brdf,
    phong_dict,
    validate_phong_params,
)
from nlos_render.mitsuba.variant import mitsuba as _mi


@pytest.fixture(scope="module")
def mi():
    mi = _mi()
    if not mi.variant().startswith(("llvm", "cuda")):
        pytest.skip(f"the Python BSDF tests run vectorised: need a JIT variant, not {mi.variant()}")
    return mi


def _dr():
    import drjit as dr

    return dr


def unit(v):
    v = np.asarray(v, np.float64)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def incident(theta_deg: float, phi_deg: float = 30.0) -> np.ndarray:
    t, p = np.radians(theta_deg), np.radians(phi_deg)
    return np.array([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)])


def surface(mi, wi, n: int | None = None):
    """A SurfaceInteraction3f batch with local-frame wi (3,) or (N, 3)."""
    wi = np.atleast_2d(np.asarray(wi, np.float32))
    n = len(wi) if n is None else n
    si = _dr().zeros(mi.SurfaceInteraction3f, n)
    si.wi = mi.Vector3f(np.broadcast_to(wi, (n, 3)).T.copy())
    return si


def vec3(mi, v):
    return mi.Vector3f(np.ascontiguousarray(np.asarray(v, np.float32).T))


@functools.lru_cache(maxsize=8)
def hemisphere_quadrature(n_mu: int = 400, n_phi: int = 800):
    """Gauss-Legendre in cos(theta) on [0, 1] x midpoint rule in phi: (dirs (N, 3), w (N,) sr)."""
    x, w = np.polynomial.legendre.leggauss(n_mu)
    mu, w_mu = 0.5 * (x + 1.0), 0.5 * w
    phi = (np.arange(n_phi) + 0.5) * (2.0 * np.pi / n_phi)
    mu, phi = np.meshgrid(mu, phi, indexing="ij")
    s = np.sqrt(1.0 - mu**2)
    dirs = np.stack([s * np.cos(phi), s * np.sin(phi), mu], axis=-1).reshape(-1, 3)
    weights = np.broadcast_to(w_mu[:, None] * (2.0 * np.pi / n_phi), mu.shape).ravel()
    dirs.setflags(write=False)  # cached: shared by the tests
    weights.setflags(write=False)
    return dirs, weights


@functools.lru_cache(maxsize=64)
def albedo_quadrature(theta_i, kd, ks, gamma, n_mu=400, n_phi=800) -> float:
    """Integral of f_r cos(theta_o) over the upper hemisphere from the numpy closed form."""
    wi = incident(theta_i)
    dirs, w = hemisphere_quadrature(n_mu, n_phi)
    f = phong_brdf(np.broadcast_to(wi, dirs.shape), dirs, kd, ks, gamma)
    return float(np.sum(f * dirs[:, 2] * w))


def draw(mi, bsdf, wi, n, seed, ctx=None):
    """n samples of ``bsdf.sample`` at wi: (bs, weight (n,), wo (n, 3))."""
    rng = np.random.default_rng(seed)
    u = rng.random((3, n), dtype=np.float32)
    ctx = mi.BSDFContext() if ctx is None else ctx
    bs, weight = bsdf.sample(ctx, surface(mi, wi, n), mi.Float(u[0]), mi.Vector2f(u[1:]))
    return bs, weight.numpy().ravel(), bs.wo.numpy().T


# -- 1. eval vs the closed form --------------------------------------------------------------


@pytest.mark.parametrize(
    "kd,ks,gamma",
    [(0.5, 0.0, 1.0), (0.5, 0.5, 1.0), (0.0, 1.0, 1.0), (0.2, 0.8, 50.0), (0.1, 0.9, 1e4)],
)
def test_eval_matches_numpy_closed_form(mi, kd, ks, gamma):
    rng = np.random.default_rng(int(gamma) + 7)
    n = 20000
    wi = unit(rng.normal(size=(n, 3)))
    wi[:, 2] = np.abs(wi[:, 2])
    wi[:1000, 2] = rng.uniform(1e-4, 1e-2, 1000)  # grazing incidence
    wi = unit(wi)
    wo = unit(rng.normal(size=(n, 3)))
    wo[:, 2] = np.abs(wo[:, 2])
    half = n // 2  # half of the pairs within a few lobe widths of the mirror direction
    mirror = wi[:half] * [-1.0, -1.0, 1.0]
    wo[:half] = mirror + rng.normal(size=(half, 3)) * (2.0 / np.sqrt(gamma + 1.0))
    wo[:half, 2] = np.abs(wo[:half, 2])
    wo[half : half + 1000, 2] = rng.uniform(1e-4, 1e-2, 1000)  # grazing exitance
    wi32, wo32 = unit(wi).astype(np.float32), unit(wo).astype(np.float32)

    bsdf = load_phong(kd, ks, gamma)
    got = bsdf.eval(mi.BSDFContext(), surface(mi, wi32), vec3(mi, wo32)).numpy().ravel()
    ref = phong_brdf(wi32, wo32, kd, ks, gamma) * unit(wo32)[:, 2]
    assert np.all(np.isfinite(got))
    cos_o = unit(wo32)[:, 2]
    assert np.all(ref >= 0.999 * kd / np.pi * cos_o)  # all pairs above the horizon
    peak = kd / np.pi + ks * (gamma + 2.0) / (2.0 * np.pi)
    # 1e-5 relative; the floor (1e-6 of the peak) is float32 rounding of wo . R near cos = 0
    tol = 1e-5 * ref + 1e-6 * peak
    err = np.abs(got - ref)
    assert np.all(err <= tol), f"max err / tol {np.max(err / tol):.3g}"
    bright = ref > 0.1 * peak * cos_o  # f_r within 10x of its peak, grazing pairs included
    assert np.max(err[bright] / ref[bright]) < 1e-5
    if ks > 0:
        assert bright.sum() > 100  # the lobe itself was tested, not just its tails


@pytest.mark.parametrize("gamma", [1.0, 50.0, 1e4])
def test_eval_and_pdf_vanish_below_the_horizon(mi, gamma):
    rng = np.random.default_rng(3)
    n = 4000
    up = rng.normal(size=(n, 3))
    up[:, 2] = np.abs(up[:, 2]) + 1e-3
    up = unit(up)
    down = up * [1.0, 1.0, -1.0]
    bsdf = load_phong(0.3, 0.7, gamma)
    ctx = mi.BSDFContext()
    for wi, wo in ((up, down), (down, up), (down, down)):
        si, w = surface(mi, wi), vec3(mi, wo)
        value, pdf = bsdf.eval_pdf(ctx, si, w)
        assert np.all(value.numpy() == 0) and np.all(pdf.numpy() == 0)
        assert np.all(bsdf.eval(ctx, si, w).numpy() == 0)
        assert np.all(bsdf.pdf(ctx, si, w).numpy() == 0)
    assert np.all(phong_brdf(up, down, 0.3, 0.7, gamma) == 0)
    _, weight, _ = draw(mi, bsdf, down[0], 1000, seed=1)  # light from below: no samples
    assert np.all(weight == 0)


def test_huge_exponent_stays_finite(mi):
    wi = incident(40.0)
    dirs, _ = hemisphere_quadrature(64, 128)
    for gamma in (1e4, 1e6):
        bsdf = load_phong(0.0, 1.0, gamma)
        value, pdf = bsdf.eval_pdf(mi.BSDFContext(), surface(mi, wi, len(dirs)), vec3(mi, dirs))
        assert np.all(np.isfinite(value.numpy())) and np.all(np.isfinite(pdf.numpy()))
        at_mirror = bsdf.eval(mi.BSDFContext(), surface(mi, wi), vec3(mi, wi * [-1, -1, 1]))
        expected = (gamma + 2.0) / (2.0 * np.pi) * wi[2]
        assert at_mirror.numpy().ravel()[0] == pytest.approx(expected, rel=1e-5)
        _, weight, _ = draw(mi, bsdf, wi, 10000, seed=2)
        assert np.all(np.isfinite(weight)) and np.all(weight >= 0)


# -- 2. chi^2 goodness of fit of sample vs pdf ----------------------------------------------


CHI2_CASES = [
    # (kd, ks, gamma, theta_i)
    (1.0, 0.0, 1.0, 0.0),
    (1.0, 0.0, 1.0, 60.0),
    (0.0, 1.0, 20.0, 0.0),
    (0.0, 1.0, 20.0, 70.0),
    (0.3, 0.7, 200.0, 30.0),
    (0.3, 0.7, 200.0, 75.0),
]


def chi2_test(mi, kd, ks, gamma, theta_i, pdf_gamma=None):
    from mitsuba.chi2 import BSDFAdapter, ChiSquareTest, SphericalDomain

    wi = incident(theta_i).tolist()
    sample_func, pdf_func = BSDFAdapter(PLUGIN, phong_dict(kd, ks, gamma), wi=wi)
    if pdf_gamma is not None:
        _, pdf_func = BSDFAdapter(PLUGIN, phong_dict(kd, ks, pdf_gamma), wi=wi)
    test = ChiSquareTest(
        domain=SphericalDomain(),
        sample_func=sample_func,
        pdf_func=pdf_func,
        sample_dim=3,
        sample_count=400_000,
        res=101 if gamma < 100 else 201,
        ires=6,
        seed=int(theta_i) + 11,
    )
    return test


@pytest.mark.parametrize("kd,ks,gamma,theta_i", CHI2_CASES)
def test_sampling_matches_pdf_chi2(mi, kd, ks, gamma, theta_i):
    test = chi2_test(mi, kd, ks, gamma, theta_i)
    passed = test.run(significance_level=0.01, test_count=len(CHI2_CASES), quiet=True)
    assert passed, test.messages
    assert test.p_value > 1e-4


def test_chi2_rejects_a_wrong_pdf(mi):
    """Power check: samples of gamma = 20 against the pdf of gamma = 24."""
    test = chi2_test(mi, 0.0, 1.0, 20.0, 45.0, pdf_gamma=24.0)
    assert not test.run(significance_level=0.01, quiet=True)
    assert test.p_value < 1e-6


def zoomed_lobe_chi2(mi, gamma, theta_i, pdf_gamma=None, zoom=4.0):
    """chi^2 of a narrow Phong lobe on the plane p = sqrt(gamma) (x, y) of the lobe frame
    around R = reflect(wi), |p_x|, |p_y| <= zoom (a sphere-wide grid cannot resolve it)."""
    from mitsuba.chi2 import ChiSquareTest, PlanarDomain

    dr = _dr()
    wi = incident(theta_i)
    frame = mi.Frame3f(mi.Vector3f(*(float(c) for c in wi * [-1.0, -1.0, 1.0])))
    scale = float(np.sqrt(gamma))
    sampler, density = load_phong(0.0, 1.0, gamma), load_phong(0.0, 1.0, pdf_gamma or gamma)

    def sample_func(u):
        n = dr.width(u)
        bs, weight = sampler.sample(
            mi.BSDFContext(), surface(mi, wi, n), u[0], mi.Vector2f(u[1], u[2])
        )
        local = frame.to_local(bs.wo)
        p = mi.Vector2f(local.x, local.y) * scale
        inside = (dr.abs(p.x) < zoom) & (dr.abs(p.y) < zoom) & (local.z > 0) & (bs.pdf > 0)
        return dr.select(inside, p, 0.0), dr.select(inside, mi.Float(1.0), 0.0)

    def pdf_func(p):
        n = dr.width(p)
        x, y = p.x / scale, p.y / scale
        z = dr.safe_sqrt(1.0 - x * x - y * y)
        wo = frame.to_world(mi.Vector3f(x, y, z))
        return density.pdf(mi.BSDFContext(), surface(mi, wi, n), wo) / (gamma * z)

    box = mi.ScalarBoundingBox2f([-zoom, -zoom], [zoom, zoom])
    return ChiSquareTest(
        domain=PlanarDomain(box),
        sample_func=sample_func,
        pdf_func=pdf_func,
        sample_dim=3,
        sample_count=400_000,
        res=61,
        ires=4,
        seed=int(theta_i) + 3,
    )


def test_sampling_matches_pdf_chi2_for_a_huge_exponent(mi):
    test = zoomed_lobe_chi2(mi, 1e4, 40.0)
    assert test.run(significance_level=0.01, quiet=True), test.messages
    assert test.histogram_sum[0] > 0.99  # the window holds the whole lobe
    wrong = zoomed_lobe_chi2(mi, 1e4, 40.0, pdf_gamma=1.1e4)  # power check
    assert not wrong.run(significance_level=0.01, quiet=True)


# -- 3. pdf normalisation, weights = eval / pdf ---------------------------------------------


def pdf_integral(mi, bsdf, wi, n_mu=400, n_phi=800) -> float:
    dirs, w = hemisphere_quadrature(n_mu, n_phi)
    pdf = bsdf.pdf(mi.BSDFContext(), surface(mi, wi, len(dirs)), vec3(mi, dirs)).numpy()
    return float(np.sum(pdf.astype(np.float64) * w))


@pytest.mark.parametrize(
    "kd,ks,gamma", [(1.0, 0.0, 1.0), (0.0, 1.0, 1.0), (0.0, 1.0, 20.0), (0.4, 0.6, 100.0)]
)
def test_pdf_integrates_to_one_at_normal_incidence(mi, kd, ks, gamma):
    """No Phong direction leaks below the horizon at normal incidence."""
    total = pdf_integral(mi, load_phong(kd, ks, gamma), incident(0.0))
    assert total == pytest.approx(1.0, abs=2e-4)


@pytest.mark.parametrize("kd,ks,gamma,theta_i", [(0.0, 1.0, 5.0, 60.0), (0.3, 0.7, 20.0, 80.0)])
def test_pdf_mass_equals_fraction_of_valid_samples(mi, kd, ks, gamma, theta_i):
    """At oblique incidence part of the Phong lobe is below the horizon: the pdf's mass over
    the upper hemisphere is the fraction of samples that sample() keeps (binomial z-test)."""
    bsdf = load_phong(kd, ks, gamma)
    wi = incident(theta_i)
    mass = pdf_integral(mi, bsdf, wi)
    n = 200_000
    bs, weight, _ = draw(mi, bsdf, wi, n, seed=5)
    kept = np.mean(bs.pdf.numpy() > 0)
    assert np.array_equal(bs.pdf.numpy() > 0, weight > 0)
    z = (kept - mass) / np.sqrt(mass * (1 - mass) / n)
    assert abs(z) < 5, (kept, mass, z)
    assert mass < 0.99  # the leak is real, so this case tests something


@pytest.mark.parametrize("kd,ks,gamma,theta_i", [(0.5, 0.5, 10.0, 20.0), (0.2, 0.7, 1e3, 70.0)])
def test_sample_weight_is_eval_over_pdf(mi, kd, ks, gamma, theta_i):
    bsdf = load_phong(kd, ks, gamma)
    wi = incident(theta_i)
    n = 20000
    bs, weight, wo = draw(mi, bsdf, wi, n, seed=9)
    ctx, si = mi.BSDFContext(), surface(mi, wi, n)
    value, pdf = (a.numpy().ravel() for a in bsdf.eval_pdf(ctx, si, bs.wo))
    ok = pdf > 0
    assert ok.mean() > 0.5
    np.testing.assert_allclose(bs.pdf.numpy()[ok], pdf[ok], rtol=1e-5)
    np.testing.assert_allclose(weight[ok], value[ok] / pdf[ok], rtol=1e-5)
    assert np.all(weight[~ok] == 0)
    assert np.all(bs.eta.numpy() == 1)
    np.testing.assert_allclose(np.linalg.norm(wo, axis=1), 1.0, atol=1e-5)
    comp, kind = bs.sampled_component.numpy(), bs.sampled_type.numpy()
    diffuse, glossy = int(mi.BSDFFlags.DiffuseReflection), int(mi.BSDFFlags.GlossyReflection)
    assert set(np.unique(comp)) == {0, 1}
    assert np.all(kind[comp == 0] == diffuse) and np.all(kind[comp == 1] == glossy)
    p_d = np.mean(comp == 0)  # lobe choice probability kd / (kd + ks)
    assert abs(p_d - kd / (kd + ks)) < 5 * np.sqrt(p_d * (1 - p_d) / n)


def test_context_selects_components(mi):
    kd, ks, gamma = 0.4, 0.6, 30.0
    bsdf = load_phong(kd, ks, gamma)
    wi = incident(35.0)
    dirs, w = hemisphere_quadrature(200, 400)
    si = surface(mi, wi, len(dirs))
    cos_o = dirs[:, 2]
    for component, (kd_on, ks_on) in ((0, (kd, 0.0)), (1, (0.0, ks))):
        ctx = mi.BSDFContext()
        ctx.component = component
        value, pdf = (a.numpy().ravel() for a in bsdf.eval_pdf(ctx, si, vec3(mi, dirs)))
        ref = phong_brdf(np.broadcast_to(wi, dirs.shape), dirs, kd_on, ks_on, gamma) * cos_o
        np.testing.assert_allclose(value, ref, rtol=1e-4, atol=1e-7 * ref.max())
        if component == 0:
            np.testing.assert_allclose(pdf, cos_o / np.pi, rtol=1e-5)
        bs, _, _ = draw(mi, bsdf, wi, 2000, seed=4, ctx=ctx)
        assert np.all(bs.sampled_component.numpy() == component)
    ctx = mi.BSDFContext()
    ctx.type_mask = int(mi.BSDFFlags.GlossyReflection)
    value = bsdf.eval(ctx, si, vec3(mi, dirs)).numpy().ravel()
    ref = phong_brdf(np.broadcast_to(wi, dirs.shape), dirs, 0.0, ks, gamma) * cos_o
    np.testing.assert_allclose(value, ref, rtol=1e-4, atol=1e-7 * ref.max())


# -- 4. directional albedo and energy conservation ------------------------------------------


ALBEDO_CASES = [
    # (kd, ks, gamma, theta_i)
    (0.8, 0.0, 1.0, 0.0),
    (0.8, 0.0, 1.0, 80.0),
    (0.0, 1.0, 1.0, 0.0),
    (0.0, 1.0, 1.0, 80.0),
    (0.0, 1.0, 20.0, 0.0),
    (0.0, 1.0, 20.0, 80.0),
    (0.3, 0.7, 200.0, 0.0),
    (0.3, 0.7, 200.0, 80.0),
    (0.5, 0.5, 1e4, 45.0),
]


@pytest.fixture(scope="module")
def albedos(mi):
    """{case: (MC mean weight, its standard error, closed-form quadrature)}."""
    out = {}
    for k, (kd, ks, gamma, theta) in enumerate(ALBEDO_CASES):
        wi = incident(theta)
        _, weight, _ = draw(mi, load_phong(kd, ks, gamma), wi, 500_000, seed=100 + k)
        weight = weight.astype(np.float64)
        se = weight.std(ddof=1) / np.sqrt(len(weight))
        quad = albedo_quadrature(theta, kd, ks, gamma)
        out[(kd, ks, gamma, theta)] = (weight.mean(), se, quad)
    return out


@pytest.mark.parametrize("case", ALBEDO_CASES)
def test_albedo_monte_carlo_matches_quadrature(albedos, case):
    mean, se, quad = albedos[case]
    z = (mean - quad) / max(se, 1e-6 * quad)  # floor: float32 summation
    assert abs(z) < 5, (mean, se, quad, z)


@pytest.mark.parametrize("case", ALBEDO_CASES)
def test_albedo_conserves_energy(albedos, case):
    kd, ks, gamma, theta = case
    mean, se, quad = albedos[case]
    assert quad <= kd + ks + 1e-6
    assert mean <= 1.0 + 5 * se
    if theta == 0.0:  # the normalisation is exact at normal incidence
        assert quad == pytest.approx(kd + ks, rel=2e-4)


def test_albedo_quadrature_resolves_the_lobe():
    """The quadrature behind the z-tests is converged (a coarser grid already agrees)."""
    for kd, ks, gamma, theta in ALBEDO_CASES:
        coarse = albedo_quadrature(theta, kd, ks, gamma, n_mu=256, n_phi=512)
        assert coarse == pytest.approx(albedo_quadrature(theta, kd, ks, gamma), rel=1e-6)


def test_albedo_z_test_detects_a_wrong_normalisation(albedos):
    """Power check: (gamma + 1) / (2 pi) in place of (gamma + 2) / (2 pi) is rejected."""
    kd, ks, gamma, theta = case = (0.0, 1.0, 20.0, 80.0)
    mean, se, _ = albedos[case]
    wrong = albedo_quadrature(theta, kd, ks, gamma) * (gamma + 1) / (gamma + 2)
    assert abs((mean - wrong) / se) > 5


# -- 5. parameters ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    "params,name",
    [
        ({"kd": 0.7, "ks": 0.4}, "kd + ks"),
        ({"gamma": -1.0}, "gamma"),
        ({"kd": -0.1}, "kd"),
        ({"ks": -0.1, "kd": 0.5}, "ks"),
        ({"gamma": float("inf")}, "gamma"),
    ],
)
def test_bad_parameters_raise(mi, params, name):
    full = {"kd": 0.5, "ks": 0.0, "gamma": 1.0, **params}
    with pytest.raises(ValueError, match=name.replace("+", r"\+")):
        validate_phong_params(**full)
    with pytest.raises(RuntimeError, match=name.replace("+", r"\+")):
        load_phong(**full)


def test_defaults_traverse_and_to_string(mi):
    dr = _dr()
    bsdf = mi.load_dict(phong_dict() | {"kd": 0.5, "ks": 0.0, "gamma": 1.0})
    default = mi.load_dict({"type": PLUGIN})
    assert str(default) == str(bsdf) == "PhongBSDF[kd=0.5, ks=0, gamma=1]"
    flags = default.flags()
    for f in ("DiffuseReflection", "GlossyReflection", "FrontSide"):
        assert flags & int(getattr(mi.BSDFFlags, f))
    assert not flags & int(mi.BSDFFlags.BackSide)
    assert default.component_count() == 2
    params = mi.traverse(bsdf)
    assert {"kd", "ks", "gamma"} <= set(params.keys())
    params["kd"], params["ks"], params["gamma"] = 0.2, 0.6, 8.0
    params.update()
    assert str(bsdf) == "PhongBSDF[kd=0.2, ks=0.6, gamma=8]"
    wi = incident(25.0)
    wo = unit([0.3, -0.2, 0.9])
    got = bsdf.eval(mi.BSDFContext(), surface(mi, wi), vec3(mi, wo)).numpy().ravel()[0]
    assert got == pytest.approx(phong_brdf(wi, wo, 0.2, 0.6, 8.0) * wo[2], rel=1e-5)
    params["ks"] = 0.9
    with pytest.raises(ValueError, match="kd \\+ ks"):
        params.update()
    assert dr.width(bsdf.kd) == 1
