"""A normalised (energy-conserving, modified) Phong BRDF as a Mitsuba 3 Python BSDF plugin.

In the local shading frame (n = +z), with R = reflect(wi) = (-wi.x, -wi.y, wi.z),

    f_r(wi, wo) = kd / pi + ks (gamma + 2) / (2 pi) max(0, wo . R)^gamma       [sr^-1]

for wi.z > 0 and wo.z > 0, else 0 (one-sided, reflection only). ``kd + ks <= 1`` keeps the
directional albedo <= 1 (it equals kd + ks at normal incidence, less at oblique incidence).

``register_phong()`` registers the plugin as ``nlos_phong`` (properties ``kd``, ``ks``,
``gamma``; floats). Components: 0 = diffuse reflection, 1 = glossy reflection (the Phong lobe);
a ``BSDFContext`` that disables one drops it from ``eval``, ``pdf`` and ``sample`` alike.

Sampling is a one-sample mixture: the cosine-weighted hemisphere with probability
kd / (kd + ks), else cos^gamma around R; the reported pdf is the mixture density of the chosen
direction. Phong directions below the horizon are returned with pdf 0 and weight 0, so the pdf
integrates to 1 - P(leak) <= 1 over the upper hemisphere (exactly 1 at normal incidence).

Large exponents (gamma up to 1e4 and beyond) stay accurate in float32: the lobe is evaluated
as exp(gamma log1p(-d)) with d = 1 - cos(alpha) = |wo - R|^2 / 2, which keeps the relative
precision of d where cos(alpha) ~ 1.

``phong_brdf`` is an independent numpy (float64) closed form of f_r for the tests.
"""

from __future__ import annotations

import math

import numpy as np

from nlos_render.mitsuba.variant import mitsuba as _mi

PLUGIN = "nlos_phong"
DEFAULTS = {"kd": 0.5, "ks": 0.0, "gamma": 1.0}

_REGISTERED = False
PhongBSDF = None  # the plugin class, set by register_phong()


def validate_phong_params(kd: float, ks: float, gamma: float) -> tuple[float, float, float]:
    """Check (kd, ks, gamma): kd, ks >= 0, kd + ks <= 1, gamma >= 0 and finite."""
    kd, ks, gamma = float(kd), float(ks), float(gamma)
    for name, v in (("kd", kd), ("ks", ks), ("gamma", gamma)):
        if not math.isfinite(v):
            raise ValueError(f"nlos_phong: {name} must be finite, got {v}")
    if kd < 0.0:
        raise ValueError(f"nlos_phong: kd (diffuse albedo) must be >= 0, got {kd}")
    if ks < 0.0:
        raise ValueError(f"nlos_phong: ks (specular albedo) must be >= 0, got {ks}")
    if kd + ks > 1.0 + 1e-6:
        raise ValueError(
            f"nlos_phong: kd + ks must be <= 1 (energy conservation), got kd={kd} + ks={ks}"
            f" = {kd + ks}"
        )
    if gamma < 0.0:
        raise ValueError(f"nlos_phong: gamma (Phong exponent) must be >= 0, got {gamma}")
    return kd, ks, gamma


def phong_brdf(wi, wo, kd: float, ks: float, gamma: float) -> np.ndarray:
    """f_r(wi, wo) in sr^-1 (no cosine) for local-frame directions (..., 3), float64.

    Directions are normalised first; 0 where wi.z <= 0 or wo.z <= 0.
    """
    wi = np.asarray(wi, np.float64)
    wo = np.asarray(wo, np.float64)
    wi = wi / np.linalg.norm(wi, axis=-1, keepdims=True)
    wo = wo / np.linalg.norm(wo, axis=-1, keepdims=True)
    r = wi * np.array([-1.0, -1.0, 1.0])
    c = np.sum(wo * r, axis=-1)
    lobe = np.zeros_like(c)
    pos = c > 0
    lobe[pos] = c[pos] ** gamma
    f = kd / np.pi + ks * (gamma + 2.0) / (2.0 * np.pi) * lobe
    return np.where((wi[..., 2] > 0) & (wo[..., 2] > 0), f, 0.0)


def phong_dict(kd: float = 0.5, ks: float = 0.0, gamma: float = 1.0) -> dict:
    """A ``mi.load_dict`` entry for the plugin (registers it first)."""
    register_phong()
    return {"type": PLUGIN, "kd": float(kd), "ks": float(ks), "gamma": float(gamma)}


def load_phong(kd: float = 0.5, ks: float = 0.0, gamma: float = 1.0):
    """A ``nlos_phong`` BSDF instance."""
    return _mi().load_dict(phong_dict(kd, ks, gamma))


def register_phong() -> None:
    """Register the ``nlos_phong`` BSDF with Mitsuba (once per process)."""
    global _REGISTERED, PhongBSDF
    if _REGISTERED:
        return
    mi = _mi()
    import drjit as dr

    def log1p(x):
        """log(1 + x) for x >= -1, accurate for small |x| (Goldberg's trick)."""
        u = 1.0 + x
        small = u == 1.0
        return dr.select(small, x, dr.log(u) * x / dr.select(small, 1.0, u - 1.0))

    def expm1(x):
        """exp(x) - 1, accurate for small |x| (Kahan's trick)."""
        u = dr.exp(x)
        small = u == 1.0
        lu = dr.log(u)
        big = dr.abs(x) > 0.5
        ratio = (u - 1.0) * x / dr.select(small | (lu == 0.0), 1.0, lu)
        return dr.select(small, x, dr.select(big, u - 1.0, ratio))

    class _PhongBSDF(mi.BSDF):
        """Normalised Phong: kd / pi + ks (gamma + 2) / (2 pi) cos^gamma(alpha) [sr^-1]."""

        def __init__(self, props):
            super().__init__(props)
            vals = [props.get(k, v) for k, v in DEFAULTS.items()]
            kd, ks, gamma = validate_phong_params(*vals)
            # opaque: kernels take the values as inputs, so new values do not recompile them
            make = (lambda v: dr.opaque(mi.Float, v)) if dr.is_jit_v(mi.Float) else mi.Float
            self.kd, self.ks, self.gamma = (make(v) for v in (kd, ks, gamma))
            diffuse = mi.BSDFFlags.DiffuseReflection | mi.BSDFFlags.FrontSide
            glossy = mi.BSDFFlags.GlossyReflection | mi.BSDFFlags.FrontSide
            self.m_components = [diffuse, glossy]
            self.m_flags = diffuse | glossy

        # -- helpers ------------------------------------------------------------------------

        def _weights(self, ctx):
            """(kd, ks, probability of the diffuse lobe) for the components ctx enables."""
            zero = mi.Float(0.0)
            kd = self.kd if ctx.is_enabled(mi.BSDFFlags.DiffuseReflection, 0) else zero
            ks = self.ks if ctx.is_enabled(mi.BSDFFlags.GlossyReflection, 1) else zero
            total = kd + ks
            p_d = dr.select(total > 0.0, kd / dr.select(total > 0.0, total, 1.0), 0.0)
            return kd, ks, p_d

        def _lobe(self, wi, wo):
            """cos^gamma(alpha), alpha the angle between wo and reflect(wi); 0 past 90 deg."""
            r = mi.Vector3f(-wi.x, -wi.y, wi.z)
            d = 0.5 * dr.squared_norm(wo - r)  # 1 - cos(alpha) for unit vectors
            valid = d < 1.0
            log_c = log1p(-dr.minimum(d, 1.0))  # log(cos(alpha)), -inf at d = 1
            return dr.select(valid, dr.exp(self.gamma * log_c), 0.0)

        def _eval_pdf(self, ctx, si, wo, active):
            wi = si.wi
            cos_i, cos_o = mi.Frame3f.cos_theta(wi), mi.Frame3f.cos_theta(wo)
            active = active & (cos_i > 0.0) & (cos_o > 0.0)
            kd, ks, p_d = self._weights(ctx)
            lobe = self._lobe(wi, wo)
            f = kd * dr.inv_pi + ks * (self.gamma + 2.0) * (0.5 * dr.inv_pi) * lobe
            pdf_d = cos_o * dr.inv_pi
            pdf_s = (self.gamma + 1.0) * (0.5 * dr.inv_pi) * lobe
            pdf = p_d * pdf_d + (1.0 - p_d) * pdf_s
            pdf = dr.select(active & ((kd + ks) > 0.0), pdf, 0.0)
            value = dr.select(active, f * cos_o, 0.0)
            return value, pdf

        # -- BSDF interface -----------------------------------------------------------------

        def eval(self, ctx, si, wo, active=True):
            """f_r cos(theta_o) (sr^-1)."""
            return mi.Spectrum(self._eval_pdf(ctx, si, wo, active)[0])

        def pdf(self, ctx, si, wo, active=True):
            """Solid-angle density of ``sample`` (sr^-1)."""
            return self._eval_pdf(ctx, si, wo, active)[1]

        def eval_pdf(self, ctx, si, wo, active=True):
            value, pdf = self._eval_pdf(ctx, si, wo, active)
            return mi.Spectrum(value), pdf

        def sample(self, ctx, si, sample1, sample2, active=True):
            """(BSDFSample3f, weight = f_r cos / pdf); one-sample diffuse/Phong mixture."""
            wi = si.wi
            active = active & (mi.Frame3f.cos_theta(wi) > 0.0)
            kd, ks, p_d = self._weights(ctx)
            active = active & ((kd + ks) > 0.0)
            pick_d = sample1 < p_d

            wo_d = mi.warp.square_to_cosine_hemisphere(sample2)

            # cos(alpha) = u^(1/(gamma+1)), sin^2(alpha) = 1 - u^(2/(gamma+1)), both via log(u)
            t = dr.log(dr.maximum(sample2.x, 1e-30)) / (self.gamma + 1.0)
            cos_a = dr.exp(t)
            sin_a = dr.safe_sqrt(-expm1(2.0 * t))
            sin_p, cos_p = dr.sincos(dr.two_pi * sample2.y)
            r = mi.Vector3f(-wi.x, -wi.y, wi.z)
            wo_s = mi.Frame3f(r).to_world(mi.Vector3f(sin_a * cos_p, sin_a * sin_p, cos_a))

            bs = dr.zeros(mi.BSDFSample3f)
            bs.wo = dr.select(pick_d, wo_d, wo_s)
            bs.eta = 1.0
            bs.sampled_component = dr.select(pick_d, mi.UInt32(0), mi.UInt32(1))
            bs.sampled_type = dr.select(
                pick_d,
                mi.UInt32(+mi.BSDFFlags.DiffuseReflection),
                mi.UInt32(+mi.BSDFFlags.GlossyReflection),
            )
            value, pdf = self._eval_pdf(ctx, si, bs.wo, active)
            ok = active & (pdf > 0.0)
            bs.pdf = dr.select(ok, pdf, 0.0)
            weight = dr.select(ok, value / dr.select(ok, pdf, 1.0), 0.0)
            return bs, mi.Spectrum(weight)

        def traverse(self, callback):
            flags = mi.ParamFlags.Differentiable
            callback.put("kd", self.kd, flags)
            callback.put("ks", self.ks, flags)
            callback.put("gamma", self.gamma, flags)

        def parameters_changed(self, keys):
            validate_phong_params(*(dr.slice(v) for v in (self.kd, self.ks, self.gamma)))
            if dr.is_jit_v(mi.Float):
                dr.make_opaque(self.kd, self.ks, self.gamma)

        def to_string(self):
            kd, ks, gamma = (float(dr.slice(v)) for v in (self.kd, self.ks, self.gamma))
            return f"PhongBSDF[kd={kd:.6g}, ks={ks:.6g}, gamma={gamma:.6g}]"

    _PhongBSDF.__name__ = _PhongBSDF.__qualname__ = "PhongBSDF"
    mi.register_bsdf(PLUGIN, lambda props: _PhongBSDF(props))
    PhongBSDF = _PhongBSDF
    _REGISTERED = True
