"""Mitsuba's JIT render loop with each pixel's samples averaged in a fixed order.

``mi.render`` adds each sample into the film by atomic scatter-adds. Where one pixel's samples
fall into more than one of Dr.Jit's parallel work blocks (an spp that is not a power of two),
the order of those adds follows the threads' timing, so the same seed gives stacks that differ
by ~1e-8 of their value from run to run (*measured*: 384 and 768 spp differ between two renders
in one process, 256, 512 and 1024 do not). :func:`render_means` draws the same samples as
``mi.render`` (the sensor's sampler set up, seeded and queried in the same order, the same
rays), evaluates every sample's values in one kernel, and averages each pixel's ``spp`` samples
in numpy, in float64, in sample order: the same bytes for the same seed on any thread count.

A sample belongs to the pixel it was drawn for. (The film bins it by the floor of its position,
which float32 rounds up into the next pixel with probability ~1e-6 per sample at x ~ 30.)
"""

from __future__ import annotations

import math

import numpy as np

from nlos_render.mitsuba.variant import mitsuba


def render_means(
    scene, spp: int, seed: int, aovs: bool = True, max_bytes: int = 2**30
) -> np.ndarray:
    """(H, W, C) float32: each pixel's mean over its ``spp`` samples of the integrator's AOVs
    (``aovs``, C = their count) or of its radiance times the sensor's ray weight (C = 1), for
    the scene's first sensor, its sampler seeded with ``seed``. Same units as the scene's
    radiance (W m^-2 sr^-1 here). The samples' values (4 C bytes each) are held at most
    ``max_bytes`` at a time: past that the spp are drawn in equal passes from the one seeded
    sampler, advanced between them (as mi.render's multi-pass mode does). Without a JIT variant
    (``scalar_rgb``), ``mi.render``, whose blocks each own their pixels."""
    mi = mitsuba()
    import drjit as dr

    spp = int(spp)
    if not dr.is_jit_v(mi.Float):
        img = np.array(mi.render(scene, spp=spp, seed=int(seed)), np.float32)
        return img[..., 1:] if aovs else img[..., :1]
    w, h = (int(v) for v in scene.sensors()[0].film().crop_size())
    sums = None
    for _, values in sample_passes(scene, spp, seed, aovs, max_bytes):
        if sums is None:
            sums = np.zeros((h * w, len(values)), np.float64)
        for c, v in enumerate(values):
            sums[:, c] += v.reshape(h * w, -1).sum(axis=1)
    return (sums / spp).reshape(h, w, -1).astype(np.float32)


def sample_passes(scene, spp: int, seed: int, aovs: bool = True, max_bytes: int = 2**30):
    """Every sample of :func:`render_means` (JIT variants only), in passes: yields (pixel (n,)
    int64, the row-major index of each sample's pixel; values (C, n) float64, each sample's
    AOVs or weighted radiance), the samples of a pass grouped by pixel, in sample order."""
    mi = mitsuba()
    import drjit as dr

    spp = int(spp)
    sensor = scene.sensors()[0]
    film = sensor.film()
    if film.sample_border():
        raise ValueError("render_means needs a film without sample_border")
    w, h = (int(v) for v in film.crop_size())
    ox, oy = (int(v) for v in film.crop_offset())
    if w * h * spp >= 2**32:
        raise ValueError(f"{w} x {h} px at {spp} spp is over the LLVM wavefront limit of 2^32")
    integrator = scene.integrator()
    n_channels = len(integrator.aov_names()) if aovs else 1
    per_pass = max(
        [d for d in range(1, spp + 1) if spp % d == 0 and w * h * d * 4 * n_channels <= max_bytes]
        or [1]
    )
    n = w * h * per_pass
    sampler = sensor.sampler()
    sampler.set_sample_count(spp)
    sampler.set_samples_per_wavefront(per_pass)
    sampler.seed(dr.opaque(mi.UInt32, int(seed) % 2**32), n)

    pixel = dr.arange(mi.UInt32, n) // dr.opaque(mi.UInt32, per_pass)
    row = pixel // w
    pos = mi.Vector2f(mi.Float(pixel - row * w) + ox, mi.Float(row) + oy)
    pixel_np = np.arange(n, dtype=np.int64) // per_pass
    scale = mi.ScalarVector2f(1.0 / w, 1.0 / h)
    for p in range(spp // per_pass):
        sample_pos = pos + sampler.next_2d()
        adjusted = dr.fma(sample_pos, scale, -mi.ScalarVector2f(ox, oy) * scale)
        aperture = sampler.next_2d() if sensor.needs_aperture_sample() else mi.Point2f(0.5)
        time = mi.Float(sensor.shutter_open())
        if sensor.shutter_open_time() > 0:
            time += sampler.next_1d() * sensor.shutter_open_time()
        wavelength = sampler.next_1d() if mi.is_spectral else mi.Float(0.0)
        ray, weight = sensor.sample_ray_differential(time, wavelength, adjusted, aperture)
        if ray.has_differentials:
            ray.scale_differential(1.0 / math.sqrt(spp))
        spec, _, extra = integrator.sample(scene, sampler, ray, sensor.get_medium(), True)
        channels = list(extra) if aovs else [mi.unpolarized_spectrum(weight * spec)[0]]
        dr.eval(*channels)
        values = np.empty((n_channels, n), np.float64)
        for c, v in enumerate(channels):
            values[c] = np.asarray(v, np.float64)  # a literal broadcasts: one value
        yield pixel_np, values
        if p + 1 < spp // per_pass:
            sampler.advance()
            sampler.schedule_state()
