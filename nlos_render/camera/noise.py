"""Sensor noise: Poisson-Gaussian on electrons, quantisation, background and its subtraction.

A pixel of radiance L (W m^-2 sr^-1) collects ``k * L`` signal electrons, ``k`` being
:func:`electrons_per_radiance` (pupil solid angle x pixel footprint x exposure x QE / photon
energy) or the value calibrated by :meth:`NoiseModel.calibrated` to hit an average SNR.
A capture is::

    e = Poisson(k (y + b) + dark) + N(0, read^2),   saturating at the full well,
    DN = round(e / q) on ``bits`` bits, q = full_well / (2^bits - 1)

returned in radiance units, ``(DN q - dark) / k``, after background subtraction: ``captured``
subtracts a second capture with the target removed (paper, Sec. 3.2.2), ``ideal`` subtracts b,
``none`` keeps it. b is the light that reaches a pixel without the target: the spot's halo in
the field of view and ambient light.

The SNR of projected image l is 10 log10(sum_i y_li^2 / sum_i Var_li) with Var the expected
noise variance of the background-subtracted value of a sensor pixel; the average SNR is its
mean over l. ``snr_image="raw"`` reads it on one capture before subtraction instead:
10 log10(sum_i (y + b)_li^2 / sum_i Var_raw,li), Var_raw of that single capture.

Binning (``pixels`` = n = binning^2 sensor pixels summed per stack pixel, each seeing radiance
L): the summed electrons are Poisson(n (k L + dark)) + N(0, n read^2) exactly (sums of
independent Poisson and Gaussian variables); the n per-pixel rounding errors are drawn as their
sum's Gaussian limit N(0, n q^2 / 12) and the sum saturates at n full wells (per-pixel clipping
is not modelled). The value returned is the per-sensor-pixel mean, so its variance is 1/n of a
sensor pixel's, while ``snr_db`` and calibration refer to sensor pixels (k is per sensor pixel).

Samplers (``noise.sampler``): ``exact``, the reference, draws the Poisson electrons and each
Gaussian term as written. ``fast`` is exact below ``exact_below`` and the second-order
Cornish-Fisher quantile of the exact law above, in one compiled pass
(nlos_render/camera/fast_capture.py, tests/test_fast_sampler.py). ``vector``, the default, draws
the same law by a vectorised float32 kernel (its own bytes: interleaved generators, normals by
inversion; nlos_render/camera/vector_capture.py, tests/test_vector_sampler.py);
benchmarks/bench_stream.py times them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from omegaconf import DictConfig

from nlos_render.config import KERNEL_SAMPLERS, ConfigError

PLANCK = 6.62607015e-34  # J s
LIGHT_SPEED = 299_792_458.0  # m s^-1


def electrons_per_radiance(cfg: DictConfig, pixel_area: float, fov_center: np.ndarray) -> float:
    """k in e- per (W m^-2 sr^-1) for one pixel and exposure, from the camera config.

    Power into the pupil from a wall footprint A at range r and angle theta (sensor parallel to
    the wall): L A cos(theta) * pi (D/2)^2 cos(theta) / r^2.
    """
    cam, lam = cfg.scene.camera, float(cfg.scene.laser.wavelength)
    to_cam = np.array([float(v) for v in cam.position]) - fov_center
    r = float(np.linalg.norm(to_cam))
    cos_t = to_cam[2] / r
    etendue = pixel_area * cos_t**2 * math.pi * (0.5 * cam.aperture_diameter) ** 2 / r**2
    photon = PLANCK * LIGHT_SPEED / lam
    return etendue * cam.transmission * cam.quantum_efficiency * cam.exposure / photon


@dataclass(frozen=True)
class NoiseModel:
    k: float  # e- per (W m^-2 sr^-1)
    read_noise: float = 2.0  # e- rms
    dark_current: float = 0.5  # e-
    full_well: float = 10500.0  # e-
    bits: int = 12
    background_subtraction: str = "captured"
    pixels: int = 1  # sensor pixels summed into one value (binning^2)
    snr_image: str = "subtracted"  # what snr_db and calibration read: "subtracted" or "raw"
    sampler: str = "exact"  # "exact", "fast" or "vector" (KERNEL_SAMPLERS)
    exact_below: float = 3.0  # e- of a summed value: fast's switch to Cornish-Fisher

    @property
    def step(self) -> float:
        """Electrons per digital number (0 without quantisation)."""
        return self.full_well / (2**self.bits - 1) if self.bits else 0.0

    def _floor_var(self) -> float:
        """Signal-independent variance per capture, e-^2: dark shot, read, quantisation."""
        return self.dark_current + self.read_noise**2 + self.step**2 / 12.0

    def variance(self, y: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Expected variance (radiance^2) of the background-subtracted value (the mean of
        ``pixels`` sensor pixels), same shape."""
        var = self.k * (y + b) + self._floor_var()
        if self.background_subtraction == "captured":
            var = var + self.k * b + self._floor_var()
        return var / (self.k**2 * self.pixels)

    def snr_db(self, y: np.ndarray, b: np.ndarray) -> np.ndarray:
        """(L,) expected SNR per projected image, dB. y, b: (L, H, W)."""
        return _snr_db(self.k, *self._sums(y, b), self)

    def _captures(self) -> int:
        """Captures whose noise the SNR's variance holds."""
        raw = self.snr_image == "raw"
        return 1 if raw or self.background_subtraction != "captured" else 2

    def _background_sums(self, b, shape) -> np.ndarray | float:
        """The sums of b over each image of a stack ``shape`` where a second capture's noise
        counts (background_subtraction=captured), else 0."""
        if self._captures() != 2:
            return 0.0
        b = np.broadcast_to(np.asarray(b, dtype=np.float64), shape)
        return b.sum(tuple(range(1, len(shape))))

    def _sums(self, y, b, yb=None, extra=None):
        """(sum y'^2, sum of Poisson means / k, pixels per image) per image of y, y' the
        signal snr_image measures; ``yb`` = y + b and ``extra`` = :meth:`_background_sums`
        where the caller has them."""
        y = np.asarray(y, dtype=np.float64)
        yb = y + np.broadcast_to(np.asarray(b, dtype=np.float64), y.shape) if yb is None else yb
        axes = tuple(range(1, y.ndim))
        signal = yb if self.snr_image == "raw" else y
        extra = self._background_sums(b, y.shape) if extra is None else extra
        return (signal * signal).sum(axes), yb.sum(axes) + extra, y[0].size

    def _stack_terms(self, y, b, extra) -> tuple[np.ndarray, np.ndarray, int, float]:
        """(:meth:`_sums`, :meth:`saturation_k`) of a stack y (L, ...) with background b and
        ``extra`` = :meth:`_background_sums`, in one compiled pass over the stack, with no
        float64 temporaries (at 256 px ~2.5 ms; numpy's passes took ~2.5-6 ms, the most when
        fresh pages fault slowly): the same values to the bit, each image summed as numpy
        sums a contiguous float64 array (nlos_render/camera/stack_sums.py)."""
        from nlos_render.camera.stack_sums import stack_sums

        s2, s1, peak = stack_sums(y, b, self.snr_image == "raw")
        return s2, s1 + extra, int(np.prod(np.shape(y)[1:])), self._saturation_at(peak)

    def capture(self, radiance: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """One noisy capture of ``radiance`` (any shape), returned in radiance units (binned:
        the mean over the ``pixels`` sensor pixels of a value)."""
        if self.sampler in KERNEL_SAMPLERS:
            return self._kernel_apply(radiance, 0.0, rng, None, np.float64, none=True)
        n = self.pixels
        mean_e = n * (self.k * np.asarray(radiance, dtype=np.float64) + self.dark_current)
        e = rng.poisson(mean_e).astype(np.float64)
        if self.read_noise > 0:
            e += rng.normal(0.0, self.read_noise * math.sqrt(n), size=e.shape)
        # Saturate at the full well; below zero the camera's black-level offset keeps the
        # read noise (it is subtracted with the dark frame), so there is no clip at 0.
        e = np.minimum(e, n * self.full_well)
        if self.bits and n == 1:
            e = np.round(e / self.step) * self.step
        elif self.bits:  # the sum of n independent rounding errors, uniform on +-q/2 each
            e += rng.normal(0.0, self.step * math.sqrt(n / 12.0), size=e.shape)
        return (e / n - self.dark_current) / self.k

    def apply(
        self,
        y: np.ndarray,
        b: np.ndarray,
        rng: np.random.Generator,
        background: np.ndarray | None = None,
        dtype=np.float64,
    ) -> np.ndarray:
        """Noisy, background-subtracted stack (same shape as y), radiance in ``dtype``
        (computed in float64). ``background``: a background capture already taken
        (radiance, y's shape: the corpus's one capture, ``noise.background_capture=once``),
        subtracted instead of a fresh one."""
        if self.sampler in KERNEL_SAMPLERS:
            return self._kernel_apply(y, b, rng, background, dtype)
        b = np.broadcast_to(np.asarray(b, dtype=np.float64), np.shape(y))
        measured = self.capture(np.asarray(y, dtype=np.float64) + b, rng)
        if self.background_subtraction == "captured":
            out = measured - (self.capture(b, rng) if background is None else background)
        elif self.background_subtraction == "ideal":
            out = measured - b
        else:
            out = measured
        return out.astype(dtype, copy=False)

    def fast_subtraction(self, given: bool) -> int:
        """What the fast and vector kernels subtract from a capture
        (nlos_render/camera/fast_capture.py's SUBTRACT_*); ``given``: whether a background capture
        is passed in."""
        from nlos_render.camera import fast_capture as fc

        if self.background_subtraction == "captured":
            return fc.SUBTRACT_GIVEN if given else fc.SUBTRACT_CAPTURE
        ideal = self.background_subtraction == "ideal"
        return fc.SUBTRACT_EXPECTED if ideal else fc.SUBTRACT_NONE

    def _kernel_apply(self, y, b, rng, background, dtype, none=False) -> np.ndarray:
        """``apply`` (``none``: ``capture``, nothing subtracted) by the sampler's compiled
        kernel: fast's one pass (the measured capture and the background's, interleaved per
        pixel; camera/fast_capture.py) or vector's (camera/vector_capture.py)."""
        from nlos_render.camera import fast_capture as fc

        mode = fc.SUBTRACT_NONE if none else self.fast_subtraction(background is not None)
        if self.sampler == "fast":
            return fc.fast_capture(self, y, b, rng, mode, background, dtype)
        from nlos_render.camera.vector_capture import vector_capture

        return vector_capture(self, y, b, rng, mode, background, dtype)

    def saturation_k(self, y: np.ndarray, b: np.ndarray, yb=None) -> float:
        """The largest k at which no expected pixel exceeds the full well (``yb``: y + b,
        where the caller has it)."""
        return self._saturation_at(
            float(np.max(np.asarray(y) + np.asarray(b) if yb is None else yb))
        )

    def _saturation_at(self, peak: float) -> float:
        """The k at which a pixel of expected radiance ``peak`` reaches the full well."""
        return (self.full_well - self.dark_current) / peak if peak > 0 else math.inf

    @classmethod
    def calibrated(cls, snr_db: float, y: np.ndarray, b: np.ndarray, **kw) -> NoiseModel:
        """The model whose k gives an average SNR of ``snr_db`` on the stack y with background b.

        Raises ConfigError when the SNR cannot be reached before the brightest pixel saturates.
        """
        return cls.calibrated_over(snr_db, [y], b, **kw)

    @classmethod
    def calibrated_over(
        cls, snr_db: float, stacks, b: np.ndarray, threads: int = 1, **kw
    ) -> NoiseModel:
        """The model whose one k gives an average SNR of ``snr_db`` over the images of every
        stack in ``stacks`` (an iterable of (L, H, W), each with background b, or of functions
        that make one): the mean of each stack's average SNR, the stacks being equally long.
        Saturation: the brightest pixel of any stack. ``threads``: stacks made and summed at
        once (each stack's sums are numpy's own, kept in order: the same k for any count)."""
        probe = cls(k=1.0, **kw)
        extra = {}  # the background's sums, one per stack shape (the same for every stack)

        def terms(y):
            y = np.asarray(y() if callable(y) else y)
            if y.shape not in extra:
                extra[y.shape] = probe._background_sums(b, y.shape)
            return probe._stack_terms(y, b, extra[y.shape])

        if threads > 1:
            from concurrent.futures import ThreadPoolExecutor

            with ThreadPoolExecutor(threads) as pool:
                parts = list(pool.map(terms, stacks))
        else:
            parts = [terms(y) for y in stacks]
        k_hi = min(p[3] for p in parts)
        sums = (
            np.concatenate([np.atleast_1d(p[0]) for p in parts]),
            np.concatenate([np.atleast_1d(p[1]) for p in parts]),
            parts[0][2],
        )
        if not np.any(sums[0] > 0):
            raise ConfigError("noise.snr_db", snr_db, "the stack is zero: no SNR is reachable")
        best = float(np.mean(_snr_db(k_hi, *sums, probe))) if math.isfinite(k_hi) else math.inf
        if best < snr_db:
            raise ConfigError(
                "noise.snr_db",
                snr_db,
                f"unreachable: the sensor saturates (noise.full_well={probe.full_well:g} e-) "
                f"at an average SNR of {best:.2f} dB",
            )
        # Newton on u = log k, kept inside a bracket [lo, hi] (bisection steps where Newton
        # would leave it): the mean SNR is smooth and increasing in u, with slope between
        # 10 / ln 10 and 20 / ln 10 dB per unit of u, so a few steps reach float precision
        s2, s1, n = sums
        floor = probe._captures() * n * probe._floor_var()
        lo, hi = -200.0, math.log(k_hi) if math.isfinite(k_hi) else 200.0
        u = 0.5 * (lo + hi) if not math.isfinite(k_hi) else hi
        db = 10.0 / math.log(10.0)
        for _ in range(100):
            shot = math.exp(u) * s1
            with np.errstate(divide="ignore"):
                g = float(np.mean(db * (np.log(s2) + 2 * u - np.log(shot + floor)))) - snr_db
            if g < 0:
                lo = u
            else:
                hi = u
            slope = float(np.mean(db * (2.0 - shot / (shot + floor))))
            nxt = u - g / slope
            if not lo < nxt < hi:
                nxt = 0.5 * (lo + hi)
            if abs(nxt - u) <= 1e-15 * max(1.0, abs(u)) or abs(g) < 1e-12:
                break
            u = nxt
        # u where it hits the request to 1e-9 dB, else the bracket's upper end (never below)
        return cls(k=math.exp(u if g >= 0 or abs(g) < 1e-9 else hi), **kw)


def _snr_db(k, s2, s1, n, model: NoiseModel) -> np.ndarray:
    """Per-image SNR (dB) at gain k from sums: s2 = sum y^2, s1 = sum of Poisson means / k."""
    noise = (k * s1 + model._captures() * n * model._floor_var()) / k**2
    with np.errstate(divide="ignore"):
        return 10.0 * np.log10(s2 / noise)


def model_kwargs(cfg: DictConfig) -> dict:
    """The NoiseModel fields of a render config other than its gain k."""
    n = cfg.noise
    return dict(
        read_noise=float(n.read_noise),
        dark_current=float(n.dark_current),
        full_well=float(n.full_well),
        bits=int(n.bits),
        background_subtraction=str(n.background_subtraction),
        pixels=int(cfg.scene.camera.binning) ** 2,
        snr_image=str(n.get("snr_image", "subtracted")),
        sampler=str(n.get("sampler", "exact")),
        exact_below=float(n.get("exact_below", 3.0)),
    )


def noise_from_config(
    cfg: DictConfig,
    y: np.ndarray,
    b: np.ndarray,
    pixel_area: float,
    fov_center: np.ndarray,
    kw: dict | None = None,
) -> NoiseModel:
    """The NoiseModel of a render config: calibrated to ``noise.snr_db`` if set, else the
    camera's physical gain. ``kw``: :func:`model_kwargs` of ``cfg`` if already at hand (a
    corpus sampler reads the config once, not per sample)."""
    n = cfg.noise
    kw = model_kwargs(cfg) if kw is None else kw
    if n.snr_db is not None:
        return NoiseModel.calibrated(float(n.snr_db), y, b, **kw)
    sensor_pixel_area = pixel_area / kw["pixels"]  # a stack pixel's wall footprint / binning^2
    return NoiseModel(k=electrons_per_radiance(cfg, sensor_pixel_area, fov_center), **kw)


def background(scene, spot, ambient: float = 0.0) -> np.ndarray:
    """b (L, H, W) float64: radiance of the wall in the field of view without the target,
    rho_w E_l(w) / pi from each spot's halo, plus ``ambient`` (W m^-2 sr^-1)."""
    pts = scene.pixel_centers().reshape(-1, 3)
    out = np.empty((scene.n_spots, *scene.shape))
    for l, s in enumerate(scene.spots):
        out[l] = (scene.wall_albedo / math.pi) * spot.irradiance(s, pts).reshape(scene.shape)
    return out + ambient
