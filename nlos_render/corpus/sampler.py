"""One corpus sample: target, clean stack, calibrated camera capture (:class:`Sampler`), and
the stored encoding of a stack (:func:`storage_scale`, :func:`encode`)."""

from __future__ import annotations

import copy
import functools
import logging
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from omegaconf import DictConfig

from nlos_render.camera.noise import NoiseModel, background, model_kwargs, noise_from_config
from nlos_render.config import GLYPHS, KERNEL_SAMPLERS, ConfigError
from nlos_render.corpus.basis import basis_columns, cached_factors
from nlos_render.corpus.calibration import OFFSETS, SpreadBases, draw, spread_of
from nlos_render.corpus.half import encode_half_into
from nlos_render.corpus.manifest import (
    CorpusError,
)
from nlos_render.corpus.seeds import STREAM_BACKGROUND, sample_seed
from nlos_render.pipeline import STREAM_NOISE, STREAM_TARGET, make_transport, rng_for
from nlos_render.scene.geometry import Scene
from nlos_render.scene.spot import SpotProfile
from nlos_render.scene.targets import place_glyph, rasterize, units_target
from nlos_render.transport.basis_factors import BasisFactors, FactorError

log = logging.getLogger(__name__)

RADIOSITY_TOL = 1e-6  # factors of a radiosity corpus without corpus.factor_tol (x K's peak)
# corpus.factor_tol=auto (the default): the three-bounce basis's factors within this (x the
# basis peak: far below float32 stacks' rounding), where the basis has them; else the basis
AUTO_FACTOR_TOL = 1e-6
BY_IMAGE_VALUES = 2**19  # stack values (2 MB of float32) above which samples go by image
FLOAT16_PEAK = 1024.0  # the all-cells-on stack's peak maps below this after scaling


# --------------------------------------------------------------------------------------------
# one sample
@dataclass
class Sample:
    f: np.ndarray  # (rows, cols) float32 in [0, 1]
    y_clean: np.ndarray  # (L, H, W) float32, W m^-2 sr^-1
    y: np.ndarray  # (L, H, W) float32, noisy and background-subtracted (y_clean without noise)
    params: dict  # name -> scalar or (k,) array
    noise_k: float  # e- per W m^-2 sr^-1 (0 without noise)


def usable_cores() -> int:
    """The CPU cores this process may use (its affinity where the OS has one)."""
    cores = (
        os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else range(os.cpu_count() or 1)
    )
    return max(1, len(cores))


def calibration_threads() -> int:
    """Threads that make a corpus's calibration stacks: the cores this process may use
    (at most 8; the calibration runs before any worker starts)."""
    return min(8, usable_cores())


class Sampler:
    """Makes sample i of a corpus config: target from its seed, y_clean = A f, noise.

    ``compose``: "basis" (the cached basis, y = sum over lit cells j, in index order, of
    f_j A_j: bitwise the same for any batching or thread count) or "render" (the transport
    per sample). Build it once per process; sampling is read-only. ``once``: the
    :attr:`exposure` of a sampler of the same config, passed to workers so that each does not
    calibrate the corpus exposure again (each captures the background itself, from the corpus
    seed: a few milliseconds, where pickling the 13 MB capture to each spawned worker held up
    the next one's start by its imports, ~0.9 s at 256 px)."""

    def __init__(
        self,
        cfg: DictConfig,
        basis_cache: str | Path | None = None,
        once: NoiseModel | None = None,
    ):
        self.cfg = cfg
        self.scene = Scene.from_config(cfg, log_warnings=False)
        self.spot = SpotProfile.from_config(cfg.scene.laser)
        L, (H, W), J = self.scene.n_spots, self.scene.shape, self.scene.n_cells
        self.stack_shape = (L, H, W)
        self.cells = tuple(int(v) for v in cfg.scene.target.cells)
        # config values a sample reads, read once (an OmegaConf lookup costs microseconds)
        self._seed = int(cfg.seed)
        t = cfg.target
        self._units = (
            (int(t.min_units), int(t.max_units), float(t.value)) if t.kind == "units" else None
        )
        # transport.orders != 0: stacks are not A f; they come from the radiosity system's
        # factors (radiosity_factors.py), the basis (each cell alone) serving the decoders
        self.radiosity = cfg.transport.kind == "analytic" and int(cfg.transport.orders) != 0
        self.compose = self._compose_mode(L * H * W * J * 4)
        self.basis_info: dict = {}
        self._cols = None
        self._transport = None
        # corpus.factor_tol: y_clean from the basis's low-rank factors (basis_factors.py)
        self.factors: BasisFactors | None = None
        tol, auto = factor_tol(cfg)
        # calibration spread (corpus/calibration.py): each sample's own offsets, its stack
        # composed from the nominal basis and the bases at the spread's ends
        self.spread = spread_of(cfg)
        self.spread_bases: SpreadBases | None = None
        if self.spread and (self.compose != "basis" or tol is not None):
            key, value = (
                ("corpus.factor_tol", tol) if tol is not None else ("corpus.compose", self.compose)
            )
            raise ConfigError(key, value, "a calibration spread composes from the basis alone")
        if self.compose == "basis":
            closed = radiosity_transport(cfg, self.scene) if self.radiosity else None
            cols, self.basis_info = basis_columns(cfg, basis_cache, closed)
            self._cols = np.asarray(cols)  # the memory map as a plain array: no per-row hooks
            if self.spread:
                self.spread_bases = SpreadBases(cfg, self._cols, basis_cache)
                self.basis_info["calibration"] = self.spread_bases.meta()
            if self.radiosity:
                self.factors = radiosity_factors(closed, tol)
                self.basis_info["factors"] = self.factors.meta()
            elif tol is not None or (auto and not self.spread):
                try:
                    self.factors, self.basis_info["factors"] = cached_factors(
                        self._cols, self.basis_info, L, AUTO_FACTOR_TOL if auto else float(tol)
                    )
                except FactorError as err:
                    if not auto:
                        raise ConfigError("corpus.factor_tol", tol, str(err)) from None
                    self.basis_info["factors"] = {"used": False, "why": str(err)}
        else:
            if tol is not None:
                raise ConfigError(
                    "corpus.factor_tol", tol, "needs the basis (this corpus renders per sample)"
                )
            self._transport = make_transport(cfg, self.scene)
        self.background = (
            background(self.scene, self.spot, float(cfg.noise.ambient_radiance))
            if cfg.noise.enabled
            else None
        )
        self._fov = self.scene.fov_rectangle().center
        self._noise_kw = model_kwargs(cfg) if cfg.noise.enabled else None
        # noise.background_capture=once: the corpus's one exposure (NoiseModel) and its one
        # background capture (L, H, W) float64 radiance, subtracted from every stack (None
        # without background_subtraction=captured)
        self.once: tuple[NoiseModel, np.ndarray | None] | None = None
        if cfg.noise.enabled and cfg.noise.get("background_capture", "per_sample") == "once":
            model = self._corpus_exposure() if once is None else once
            captured = None  # ideal or no subtraction: the one exposure, no capture
            if cfg.noise.background_subtraction == "captured":
                captured = model.capture(self.background, rng_for(self._seed, STREAM_BACKGROUND))
            self.once = (model, captured)

    @property
    def exposure(self) -> NoiseModel | None:
        """The corpus's one exposure (``noise.background_capture=once``), else None."""
        return None if self.once is None else self.once[0]

    def _corpus_exposure(self) -> NoiseModel:
        """One exposure for the corpus: k calibrated so that the clean stacks of its first
        ``noise.calibration_stacks`` samples (all of them in a smaller corpus) have an average
        SNR of ``noise.snr_db`` (or the
        camera's physical k); the background is captured once at it, from the corpus seed."""
        n, b = self.cfg.noise, self.background
        if n.snr_db is None:
            model = noise_from_config(self.cfg, b, b, self.scene.pixel_area, self._fov)
        else:
            # a corpus smaller than calibration_stacks calibrates on all of its samples
            count = min(int(n.calibration_stacks), int(self.cfg.corpus.n))
            closed = None
            if self.compose != "basis":  # one closed form for every calibration stack
                from nlos_render.transport.analytic import AnalyticTransport

                closed = AnalyticTransport(self.scene, self.spot)
            # made and summed in threads (numpy and the compiled kernels release the GIL);
            # each stack's sums are its own, so k is the same for any thread count
            stacks = [functools.partial(self._calibration_stack, i, closed) for i in range(count)]
            model = NoiseModel.calibrated_over(
                float(n.snr_db), stacks, b, threads=calibration_threads(), **self._noise_kw
            )
        return model

    def _calibration_stack(self, index: int, closed=None) -> np.ndarray:
        """Sample ``index``'s clean stack (L, H, W) for the corpus's calibration: A f by the
        basis, else by the closed form ``closed`` (a path-traced corpus agrees with it within
        MC noise; a glyph mesh's pose is represented by its rasterised cells)."""
        _, f, _ = self.target_of(index)
        if closed is None:
            return self.stack(f)
        return np.asarray(closed.render(f.reshape(-1)), dtype=np.float64).reshape(self.stack_shape)

    @functools.cached_property
    def uses_mesh(self) -> bool:
        """A path-traced glyph corpus renders each pose's foam-board mesh (not linear in f)."""
        from nlos_render.scene.meshes import renders_glyph_mesh

        return renders_glyph_mesh(self.cfg)

    def _compose_mode(self, basis_bytes: int) -> str:
        c = self.cfg.corpus
        if c.compose != "auto":
            return str(c.compose)
        t = self.cfg.transport
        linear = t.kind == "analytic" or (t.kind == "mitsuba" and t.estimator == "targeted")
        # (an analytic corpus with orders != 0 composes from the radiosity system's factors)
        if self.uses_mesh or not linear:
            return "render"
        return "basis" if basis_bytes <= c.basis_max_bytes else "render"

    @property
    def transport(self):
        if self._transport is None:
            self._transport = make_transport(self.cfg, self.scene)
        return self._transport

    # ---------------------------------------------------------------- target
    def target(self, seed: int, glyph: int = 0) -> tuple[np.ndarray, dict]:
        """f (rows, cols) float64 and its parameters for a sample seed (glyph corpora: of
        glyph ``GLYPHS[glyph]``, pose drawn from the seed)."""
        rng = rng_for(seed, STREAM_TARGET)
        if self._units is not None:  # make_target's units, from the values read at init
            f = units_target(self.cells, rng, *self._units)
            return f, {"n_units": int(np.count_nonzero(f))}
        t = self.cfg.target
        aug = self.cfg.corpus.augment
        rotation = float(rng.uniform(*aug.rotation))
        shift = rng.uniform(aug.shift[0], aug.shift[1], size=2)
        height = float(rng.uniform(*aug.height))
        size = tuple(float(v) for v in self.cfg.scene.target.size)
        shape = place_glyph(
            GLYPHS[glyph], size, font=t.font, height=height, rotation=rotation, shift=tuple(shift)
        )
        f = t.value * rasterize(shape, size, self.cells)
        return f, {"glyph": glyph, "rotation": rotation, "shift": shift, "height": height}

    def target_of(self, index: int) -> tuple[int, np.ndarray, dict]:
        """(seed, f, params) of sample ``index``: its own seed and the target drawn from it
        (glyph corpora cycle through the glyphs: glyph = index mod 18)."""
        seed = sample_seed(self._seed, index)
        f, params = self.target(seed, index % len(GLYPHS))
        if self.spread:  # its calibration offsets, in OFFSETS order
            params["calibration"] = list(draw(self.cfg, seed).values())
        return seed, f, params

    # ---------------------------------------------------------------- sample
    def sample(self, index: int) -> Sample:
        """Sample ``index`` (glyph corpora cycle through the glyphs: glyph = index mod 18)."""
        seed, f, params = self.target_of(index)
        y_clean = self.stack(f, seed, params)
        y, k = self.capture(y_clean, seed)
        return Sample(f.astype(np.float32), y_clean, y, params, k)

    def capture(self, y_clean: np.ndarray, seed: int) -> tuple[np.ndarray, float]:
        """(y, k): the noisy, background-subtracted stack (L, H, W) float32 of a clean one, the
        noise drawn from ``seed``'s noise stream, and its gain k (e- per W m^-2 sr^-1); without
        noise (y_clean, 0)."""
        if self.background is None:
            return y_clean, 0.0
        rng = rng_for(seed, STREAM_NOISE)
        if self.once is not None:  # the corpus's exposure and background capture
            model, captured = self.once
            y = model.apply(y_clean, self.background, rng, background=captured, dtype=np.float32)
            return y, float(model.k)
        model = noise_from_config(
            self.cfg, y_clean, self.background, self.scene.pixel_area, self._fov, self._noise_kw
        )
        return model.apply(y_clean, self.background, rng, dtype=np.float32), float(model.k)

    def stack(self, f: np.ndarray, seed: int = 0, params: dict | None = None) -> np.ndarray:
        """y_clean (L, H, W) float32 = A f; a path-traced glyph corpus (``target.mesh``)
        renders the posed foam-board mesh of ``params`` instead of the cells f."""
        if self.uses_mesh and params is not None:
            from nlos_render.scene.meshes import glyph_mesh

            pose = copy.deepcopy(self.cfg)
            pose.target.glyph = GLYPHS[int(params["glyph"])]
            pose.target.rotation = float(params["rotation"])
            pose.target.shift = [float(v) for v in params["shift"]]
            pose.target.height = float(params["height"])
            mesh = glyph_mesh(pose, self.scene)
            y = self.transport.render_mesh(mesh, self.cfg.target.value, seed=seed % 2**31)
            return np.asarray(y, dtype=np.float32).reshape(self.stack_shape)
        flat = np.asarray(f, dtype=np.float64).reshape(-1)
        if self.spread_bases is not None and params is not None and "calibration" in params:
            offsets = dict(zip(OFFSETS, params["calibration"], strict=True))
            return self.spread_bases.stack(flat, offsets).reshape(self.stack_shape)
        if self.factors is not None:
            return self.factors.stack(flat).reshape(self.stack_shape)
        if self.compose == "basis":
            return self._compose(flat, slice(None)).reshape(self.stack_shape)
        if self.cfg.transport.kind == "mitsuba":
            y = self.transport.render(flat, seed=seed % (2**32 - 2**16))
        else:
            y = self.transport.render(flat)
        return np.asarray(y, dtype=np.float32).reshape(self.stack_shape)

    def _compose(self, flat: np.ndarray, part: slice) -> np.ndarray:
        """The basis sum over the lit cells of ``flat`` (J,), in index order and float32, of
        the flat stack's values ``part``: elementwise the same for any ``part``."""
        y = np.zeros(len(range(*part.indices(self._cols.shape[1]))), dtype=np.float32)
        for j in np.flatnonzero(flat):
            v = np.float32(flat[j])
            y += self._cols[j, part] if v == 1 else v * self._cols[j, part]
        return y

    @property
    def _kernel_once(self) -> bool:
        """One exposure for the corpus (``noise.background_capture=once``) and
        a kernel sampler (``noise.sampler=fast`` or ``vector``), which draws each image from
        its own generator."""
        return self.once is not None and self.once[0].sampler in KERNEL_SAMPLERS

    @property
    def by_image(self) -> bool:
        """Whether samples are best made by :meth:`noisy_images`: stacks too big for the
        cache (> BY_IMAGE_VALUES values; at the 32 px protocol the per-image calls cost more
        than they save), from the basis, with one exposure (``noise.background_capture=once``)
        and a kernel sampler (``noise.sampler=fast`` or ``vector``), which draws each image
        from its own generator, so image-by-image calls give the whole stack's bytes."""
        big = math.prod(self.stack_shape) > BY_IMAGE_VALUES
        return self.compose == "basis" and self._kernel_once and big and not self.spread

    def noisy_images(self, index: int):
        """(f, params, images) of sample ``index`` (:attr:`by_image` configs): its target
        (rows, cols) float32, its parameters, and its noisy images (H, W) float32 in stack
        order, each equal to ``sample(index).y[l]``: from the basis an iterator over them, one
        image's work staying in cache; from its factors the stack (L, H, W) itself, composed
        and captured in one call each (V read once)."""
        seed, f, params = self.target_of(index)
        model, _ = self.once
        b, captured = self._kernel_inputs  # vector's float32 copies, made once
        rng, flat = rng_for(seed, STREAM_NOISE), f.reshape(-1)
        (L, H, W), n = self.stack_shape, self.stack_shape[1] * self.stack_shape[2]

        if self.factors is not None:  # the whole stack at once: V is read once, one call
            y = self.stack(f)
            noisy = model.apply(y, b, rng, background=captured, dtype=np.float32)
            return f.astype(np.float32), params, noisy

        def images():  # the basis image by image
            for l in range(L):
                y = self._compose(flat, slice(l * n, (l + 1) * n)).reshape(H, W)
                given = None if captured is None else captured[l]
                yield model.apply(y, b[l], rng, background=given, dtype=np.float32)

        return f.astype(np.float32), params, images()

    @property
    def one_pass(self) -> bool:
        """Whether :meth:`stored` makes a stored stack in one compiled pass
        (nlos_render/camera/factored_capture.py): float16 corpora from the basis's factors with one
        exposure (``noise.background_capture=once``) and ``noise.sampler=fast`` or
        ``vector``."""
        return self.factors is not None and self._kernel_once and self.cfg.corpus.dtype == "float16"

    @functools.cached_property
    def _kernel_inputs(self) -> tuple[np.ndarray, np.ndarray]:
        """(background, its one capture) as the kernel of :meth:`stored` and
        :meth:`noisy_images` takes them: float32 for ``noise.sampler=vector`` (converted
        once, not per sample), else as they are."""
        model, captured = self.once
        if model.sampler != "vector":
            return self.background, captured
        from nlos_render.camera.vector_capture import as_float32

        shape = self.background.shape
        return as_float32(self.background, shape), (
            None if captured is None else as_float32(captured, shape)
        )

    def stored(self, index: int, scale: float, out: np.ndarray) -> tuple[np.ndarray, dict]:
        """(f, params) of sample ``index`` (:attr:`one_pass` configs), its stored noisy stack
        written into ``out`` (L, H, W) float16: the bytes of
        ``encode(sample(index).y, "float16", scale)``."""
        from nlos_render.camera.factored_capture import stored_half_stack

        seed, f, params = self.target_of(index)
        model, _ = self.once
        rng = rng_for(seed, STREAM_NOISE)
        try:
            stored_half_stack(
                model, self.factors, f.reshape(-1), *self._kernel_inputs, rng, scale, out
            )
        except OverflowError as err:
            raise CorpusError(f"{err}; use corpus.dtype=float32") from None
        return f.astype(np.float32), params

    def reference_peak(self) -> float:
        """max of the all-cells-on clean stack (W m^-2 sr^-1): the corpus's normalisation.
        A path-traced corpus takes it from the closed form it must agree with (noise-free,
        the same for every job)."""
        ones = np.ones(self.cells)
        if self.cfg.transport.kind == "analytic":
            return float(np.max(np.abs(self.stack(ones))))
        from nlos_render.transport.analytic import AnalyticTransport

        closed_form = AnalyticTransport(self.scene, self.spot)
        return float(closed_form.render(ones).abs().max())


def radiosity_transport(cfg: DictConfig, scene: Scene):
    """The analytic transport of a config with ``transport.orders=-1`` (a corpus composes every
    order or none: a truncated series is for renders)."""
    from nlos_render.transport.analytic import AnalyticTransport

    if int(cfg.transport.orders) != -1:
        raise ConfigError(
            "transport.orders",
            cfg.transport.orders,
            "a corpus composes every order (-1) or none (0); a truncated series is for renders",
        )
    return AnalyticTransport.from_config(cfg, scene)


def factor_tol(cfg: DictConfig) -> tuple[float | None, bool]:
    """(``corpus.factor_tol``, None where unset or auto; whether it is auto: the factors where
    they apply, AUTO_FACTOR_TOL, else the basis)."""
    tol = cfg.corpus.get("factor_tol")
    return (None, True) if tol == "auto" else (tol, False)


def config_radiosity_factors(cfg: DictConfig):
    """The :class:`RadiosityFactors` a Sampler of a ``transport.orders=-1`` config composes
    from, without its basis or noise calibration."""
    scene = Scene.from_config(cfg, log_warnings=False)
    return radiosity_factors(radiosity_transport(cfg, scene), factor_tol(cfg)[0])


def radiosity_factors(transport, tol: float | None):
    """The :class:`RadiosityFactors` of a radiosity transport within ``corpus.factor_tol``
    (None: RADIOSITY_TOL, as exact as float32 stacks need)."""
    from nlos_render.transport.radiosity_factors import RadiosityFactors

    try:
        return RadiosityFactors(transport, RADIOSITY_TOL if tol is None else float(tol))
    except FactorError as err:
        raise ConfigError("corpus.factor_tol", tol, str(err)) from None


def storage_scale(dtype: str, reference_peak: float) -> float:
    """Power of two s with stored = radiance x s: float16 maps ``reference_peak`` to at most
    FLOAT16_PEAK (far above float16's subnormals, 64x below its 65504 limit); float32: 1."""
    if dtype == "float32" or reference_peak <= 0:
        return 1.0
    return float(2.0 ** math.floor(math.log2(FLOAT16_PEAK / reference_peak)))


def encode(stack: np.ndarray, dtype: str, scale: float, out: np.ndarray | None = None):
    """Radiance -> stored values, float32(stack) x float32(scale) cast to ``dtype`` (float16:
    compiled, rounded as numpy's cast; nlos_render/corpus/half.py), into ``out`` (C-contiguous) if
    given. Raises CorpusError where float16 would overflow."""
    values = np.ascontiguousarray(stack, dtype=np.float32)
    out = np.empty(values.shape, dtype) if out is None else out
    if np.dtype(dtype) == np.float16:
        bad = encode_half_into(values, np.float32(scale), out)
    else:
        np.multiply(values, np.float32(scale), out=out)
        bad = not np.all(np.isfinite(out))
    if bad:
        raise CorpusError(f"a stack overflows {dtype} at scale {scale:g}; use corpus.dtype=float32")
    return out
