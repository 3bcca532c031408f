"""``nlos_targeted``: the three-bounce estimator (``transport.estimator=targeted``) as a Mitsuba
``SamplingIntegrator``: wall point w -> area-sampled cell point x -> every spot, one AOV per
spot (the paths wall -> target -> spot only; :mod:`nlos_render.mitsuba.transport`)."""

from __future__ import annotations

import numpy as np

from nlos_render.mitsuba.variant import mitsuba

_mi = mitsuba

_REGISTERED = False


def register_targeted() -> None:
    """Register the ``nlos_targeted`` integrator with Mitsuba (once per process)."""
    global _REGISTERED
    if _REGISTERED:
        return
    mi = _mi()
    import drjit as dr

    class TargetedThreeBounce(mi.SamplingIntegrator):
        """wall point w -> area-sampled cell point x -> each spot emitter; one AOV per spot."""

        def __init__(self, props):
            super().__init__(props)
            self.n_spots = int(props.get("n_spots", 1))
            # Set by MitsubaTransport between renders, as opaque JIT values so that no render
            # recompiles: ``only`` (mi.UInt32) samples one target shape (basis mode); ``pmf``
            # and ``cdf`` (mi.Float, one per target shape) choose the shape (the cells, by
            # area x albedo); with neither, shapes are chosen by area.
            self.only = None
            self.pmf = self.cdf = None

        def aov_names(self):
            return [f"l{l:03d}" for l in range(self.n_spots)]

        def _targets(self, scene):
            by_id = {s.id(): s for s in scene.shapes()}
            cells = [s for key, s in sorted(by_id.items()) if key.startswith("target_")]
            spots = [by_id[f"spot_{l:03d}"].emitter() for l in range(self.n_spots)]
            return by_id["wall"], cells, spots

        def sample(self, scene, sampler, ray, medium=None, active=True):
            wall, shapes, spots = self._targets(scene)
            zero = mi.Float(0.0)
            si_w = scene.ray_intersect(ray, active)
            on_wall = active & si_w.is_valid() & (si_w.shape == mi.ShapePtr(wall))
            if not shapes:
                return mi.Spectrum(0.0), on_wall, [zero] * self.n_spots
            ps, pmf, ptrs = cell_point(self, shapes, sampler, si_w, on_wall)
            to_x = ps.p - si_w.p
            dist2 = dr.squared_norm(to_x)
            dir_x = dr.normalize(to_x)
            # Trace w -> x for visibility and the surface at x. Aim from the offset origin
            # that spawn_ray_to uses: a ray spawned along dir_x would run parallel to it,
            # shifted by the self-intersection offset (~1e-4 m), and miss points near a
            # cell's edge (a 0.2% bias that the cross-check test caught).
            ray_x = si_w.spawn_ray_to(ps.p)
            ray_x.maxt = dr.largest(mi.Float)
            si_x = scene.ray_intersect(ray_x, on_wall)
            visible = on_wall & si_x.is_valid() & (si_x.shape == ptrs)
            ctx = mi.BSDFContext()
            f_w = si_w.bsdf().eval(ctx, si_w, si_w.to_local(dir_x), visible)  # rho_w/pi cos_w
            cos_x = dr.abs(dr.dot(si_x.n, dir_x))
            geom = dr.select(visible, cos_x / (dist2 * pmf * ps.pdf), 0.0)
            si_x.wi = si_x.to_local(-dir_x)
            bsdf_x = si_x.bsdf()
            aovs = []
            for emitter in spots:
                ds, w_e = emitter.sample_direction(si_x, sampler.next_2d(visible), visible)
                shadow = scene.ray_test(si_x.spawn_ray_to(ds.p), visible)
                f_x = bsdf_x.eval(ctx, si_x, si_x.to_local(ds.d), visible)  # rho_t f/pi cos_in
                value = dr.select(visible & ~shadow, f_w * f_x * w_e * geom, 0.0)
                aovs.append(value[0])
            return mi.Spectrum(0.0), on_wall, aovs

    mi.register_integrator("nlos_targeted", lambda props: TargetedThreeBounce(props))
    _REGISTERED = True


def area_shares(cells) -> np.ndarray:
    """(J,) float64: each of the target shapes ``cells``'s share of their total area."""
    areas = np.array([s.surface_area()[0] for s in cells], dtype=np.float64)
    return areas / areas.sum()


def cell_point(integrator, cells, sampler, si, active):
    """(PositionSample3f, pmf, shape pointer): a point on one of the target shapes ``cells``,
    the shape chosen by the integrator's opaque ``only`` index (basis passes), else by its
    ``pmf``/``cdf`` (area x albedo), else by area; the point by area on it. Draws one 1D and
    one 2D sample in every mode (the same sample dimensions). Shared by nlos_targeted and
    nlos_cell_paths."""
    mi = _mi()
    import drjit as dr

    u = sampler.next_1d(active)
    if getattr(integrator, "only", None) is not None:
        index = dr.zeros(mi.UInt32, dr.width(active)) + integrator.only
        pmf = mi.Float(1.0)
    elif integrator.cdf is not None:
        cdf = integrator.cdf
        index = dr.binary_search(
            0, len(cells) - 1, lambda i: dr.gather(mi.Float, cdf, i, active) <= u
        )
        pmf = dr.gather(mi.Float, integrator.pmf, index, active)
    else:
        dist = mi.DiscreteDistribution(mi.Float(area_shares(cells)))
        index, _, pmf = dist.sample_reuse_pmf(u, active)
    ptrs = dr.gather(mi.ShapePtr, mi.ShapePtr(cells), index, active)
    ps = ptrs.sample_position(si.time, sampler.next_2d(active), active)
    return ps, pmf, ptrs
