"""Hydra structured configs of a render: scene, target, noise, transport (typed dataclasses).

Every length is in metres, powers in watts, times in seconds, angles in degrees. Defaults are
the paper's long-range scene (Chen et al. 2023, Sec. 2.1 and 3.1); the geometry the paper leaves
open is chosen here and documented in docs/physics.md ("Default geometry")."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from omegaconf import MISSING

CONF_DIR = str(Path(__file__).resolve().parents[2] / "conf")  # the Hydra config groups
GLYPHS = tuple("0123456789AHVXFLKZ")
# noise.sampler values drawn by a compiled kernel, each image from its own generator
# (nlos_render/camera/fast_capture.py, nlos_render/camera/vector_capture.py)
KERNEL_SAMPLERS = ("fast", "vector")
# the settings of results measured before the defaults became vector, once and factored
# (2026-12-20): the reference sampler, a background capture (and gain) per sample, the basis
# summed; the benchmarks and the experiments with recorded numbers pin them
# (conf/experiment/*.yaml list the same overrides)
REFERENCE_SETTINGS = (
    "noise.sampler=exact",
    "noise.exact_below=3",
    "noise.background_capture=per_sample",
    "corpus.factor_tol=null",
    "transport.pixel_order=1",  # a binned pixel's centre, as before the default followed binning
)
# the light of results measured before every wall <-> board order became the closed form's
# default (2026-12-24): three bounces; the benchmarks and the experiments whose recorded numbers
# were made on it pin it (make demo and experiment=demo take the default)
THREE_BOUNCE = "transport.orders=0"


# --------------------------------------------------------------------------------------------
# scene group
@dataclass
class WallConfig:
    """The relay wall: the plane z = 0, normal +z, a Lambertian rectangle centred at the origin."""

    width: float = 3.0  # m, along x
    height: float = 2.0  # m, along y
    albedo: float = 0.8  # white foam board


@dataclass
class CameraConfig:
    """Telephoto camera whose sensor is parallel to the wall (shifted lens).

    Pixel (r, c) sees the wall point ``origin + (c + 0.5) du + (r + 0.5) dv`` exactly; row 0 is the
    top of the field of view (largest y), column 0 its left (smallest x).
    """

    position: list[float] = field(default_factory=lambda: [0.7, 0.0, 53.9])  # m; z = range
    fov_center: list[float] = field(default_factory=lambda: [0.7, 0.0])  # m, (x, y) on the wall
    fov_size: list[float] = field(default_factory=lambda: [0.6, 0.6])  # m, (width, height)
    resolution: list[int] = field(default_factory=lambda: [256, 256])  # (H, W) pixels
    # Sensor pixels per stack pixel along each axis, summed on read-out (hardware binning): a
    # stack pixel collects the light and the noise of binning^2 sensor pixels; noise.snr_db
    # refers to the sensor's pixels, so binning 8 at resolution 32 carries the information of
    # a 256 px capture in a 32 px stack.
    binning: int = 1
    aperture_diameter: float = 0.05  # m, entrance pupil of the telescope lens
    exposure: float = 1.0  # s (paper: 1000 ms)
    quantum_efficiency: float = 0.6  # e- per photon at the laser wavelength (CS235MU class)
    transmission: float = 0.5  # optics x 525/55 nm band-pass filter


@dataclass
class LaserConfig:
    """CW laser behind a galvanometer scanner; the spot profile is computed from these."""

    position: list[float] = field(default_factory=lambda: [0.5, -0.2, 53.9])  # m, scanner
    power: float = 0.1  # W leaving the laser (paper: 200 mW max, run at 0.6 A)
    wavelength: float = 532e-9  # m
    waist_radius: float = 1.0e-3  # m, 1/e^2 intensity radius of the beam waist at the scanner
    aperture_diameter: float = 5.0e-3  # m, galvanometer mirror clear aperture
    profile: str = "diffraction"  # "diffraction" (Gaussian beam through the aperture) or "point"
    spot_window: float = 3.0  # window half-width for spot quadrature, in 1/e^2 spot radii


@dataclass
class ScanConfig:
    """The laser scan grid on the wall; spots are numbered in ``order``."""

    grid: list[int] = field(default_factory=lambda: [5, 5])  # (rows, cols)
    spacing: list[float] = field(default_factory=lambda: [0.1, 0.1])  # m, (dx, dy)
    center: list[float] = field(default_factory=lambda: [-0.6, 0.0])  # m, (x, y) on the wall
    # "paper": bottom to top, then right to left (Sec. 2.1); "raster": left to right, top to bottom
    order: str = "paper"


@dataclass
class BoardConfig:
    """The hidden foam board carrying the target, split into a grid of cells."""

    center: list[float] = field(default_factory=lambda: [0.0, 0.0])  # m, (x, y)
    distance: float = 0.5  # m, board centre to the wall (z of the centre)
    size: list[float] = field(default_factory=lambda: [0.4, 0.4])  # m, (width, height)
    cells: list[int] = field(default_factory=lambda: [8, 8])  # (rows, cols)
    albedo: float = 0.8  # white foam; a cell's reflectance is albedo * f_j
    # Radiometric form and Mitsuba: a normalised Phong lobe on top of the Lambertian albedo,
    # f_r = f_j (albedo / pi + specular (shininess + 2) / (2 pi) cos^shininess(mirror, out)),
    # sr^-1; albedo + specular <= 1 conserves energy. (The paper form has its own target_phong.)
    specular: float = 0.0
    shininess: float = 1.0
    # Rotation of the board about its vertical axis and then its horizontal axis, degrees.
    # (0, 0): the board is parallel to the wall and faces it (normal -z).
    yaw: float = 0.0
    pitch: float = 0.0


@dataclass
class OccluderConfig:
    """An opaque panel between the camera and the target, parallel to the wall.

    The analytic transport does not model it (it is checked to block no wall-target path); the
    path tracer does.
    """

    enabled: bool = True
    center: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.6])  # m
    size: list[float] = field(default_factory=lambda: [0.5, 0.5])  # m, (width, height)
    albedo: float = 0.5


@dataclass
class SceneConfig:
    wall: WallConfig = field(default_factory=WallConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    laser: LaserConfig = field(default_factory=LaserConfig)
    scan: ScanConfig = field(default_factory=ScanConfig)
    target: BoardConfig = field(default_factory=BoardConfig)
    occluder: OccluderConfig = field(default_factory=OccluderConfig)


# --------------------------------------------------------------------------------------------
# target group: what the board shows, f (rows, cols) in [0, 1]
@dataclass
class UnitsTargetConfig:
    """The paper's random targets: 5-20 of the board's cells switched on (Sec. 3.1)."""

    kind: str = "units"
    min_units: int = 5
    max_units: int = 20
    value: float = 1.0


@dataclass
class GlyphTargetConfig:
    """A glyph (0-9, A H V X F L K Z) from a font outline, area-rasterised onto the cell grid."""

    kind: str = "glyph"
    glyph: str = "H"
    font: str = "DejaVu Sans:bold"  # matplotlib font spec; the outline is reused for meshes
    height: float = 0.8  # glyph height as a fraction of the board height
    rotation: float = 0.0  # degrees, counter-clockwise as seen from the camera
    shift: list[float] = field(default_factory=lambda: [0.0, 0.0])  # fraction of board (x, y)
    value: float = 1.0
    # Path tracing only: the glyph as a foam-board cut-out (front, back and edge faces) instead
    # of its rasterised cells. The analytic transport always uses the rasterised cells.
    mesh: bool = True
    thickness: float = 0.005  # m, foam-board thickness (extrusion depth, away from the wall)
    standoff: float = 0.001  # m, gap between the glyph's back face and the black board


@dataclass
class PatternTargetConfig:
    """An explicit pattern: rows of cell values in [0, 1], row 0 at the top."""

    kind: str = "pattern"
    rows: list[list[Any]] = MISSING  # numbers; Any so that 0 and 1 need no decimal point


# --------------------------------------------------------------------------------------------
# noise group
@dataclass
class NoiseConfig:
    """Poisson-Gaussian sensor noise on electrons (Sec. 2.2.1: b = Poisson(kappa) + N(0, sigma)).

    Electrons per pixel = radiance x ``electrons_per_radiance``; that factor comes from the camera
    (aperture, exposure, QE, pixel footprint, range) unless ``snr_db`` is set, in which case it is
    calibrated so the average SNR of a projected image is ``snr_db`` (paper: 15.76 dB).
    """

    enabled: bool = True
    snr_db: float | None = 15.76  # noqa: UP007 (OmegaConf needs Optional)
    read_noise: float = 2.0  # e- rms
    dark_current: float = 0.5  # e- per pixel per exposure
    full_well: float = 10500.0  # e-
    bits: int = 12  # ADC bits; 0 disables quantisation
    ambient_radiance: float = 0.0  # W m^-2 sr^-1 reaching the wall besides the laser
    # How the background (light that reaches a pixel without the target) is removed:
    # "captured": subtract a second, independently noisy capture without the target (paper);
    # "ideal": subtract its expectation; "none": leave it in.
    background_subtraction: str = "captured"
    # What snr_db measures (the paper does not say): "subtracted", the background-subtracted
    # projected image (signal y, the variance of the subtracted value); "raw", one capture
    # before subtraction (signal y + b, its own shot and floor noise).
    snr_image: str = "subtracted"
    # How captures are drawn (nlos_render/camera/noise.py): "exact", the reference: Poisson
    # and Gaussian terms as written; "fast": exact below exact_below mean electrons (of a
    # binned value), the second-order Cornish-Fisher quantile (the sum's mean, variance,
    # skewness and kurtosis) above, in one compiled pass (CDF within 3.2e-4 of the exact law
    # at read_noise 1 e-; nlos_render/camera/fast_capture.py, tests/test_fast_sampler.py);
    # "vector" (the default): fast's law by a vectorised float32 kernel, with bytes of its own
    # (interleaved generators, normals by inversion; camera/vector_capture.py,
    # tests/test_vector_sampler.py). fast and vector need read_noise >= 1 e-. Measured side by
    # side in benchmarks/results/stream.md (vector the fastest per sample and per corpus).
    sampler: str = "vector"
    # e- of a summed value: fast and vector are exact below, Cornish-Fisher above (at the
    # camera's 2 e- read noise, 1 keeps the CDF within 8.3e-5 at every count and skips the
    # exact branch's cost; at read_noise 1 e-, 3 keeps it within 3.2e-4)
    exact_below: float = 1.0
    # The background capture of a corpus (or stream) with background_subtraction=captured:
    # "once" (the default, as the paper does, Sec. 3.2.2), one exposure for the corpus, k
    # calibrated so that the first calibration_stacks samples' clean stacks average snr_db,
    # and one background capture at it, drawn from the corpus seed, subtracted from every
    # stack (with ideal or no subtraction: the one exposure, no capture); "per_sample", a
    # fresh capture per sample, each sample with its own gain k (its stack calibrated to
    # snr_db). docs/corpora.md measures the difference in the noise.
    background_capture: str = "once"
    # (at most corpus.n) sd of the corpus mean SNR ~2.4 dB / sqrt(256) = 0.15 dB
    calibration_stacks: int = 256


# --------------------------------------------------------------------------------------------
# transport group
@dataclass
class AnalyticTransportConfig:
    """Closed-form transport A(l): ``radiometric`` (physical chain) or ``paper`` (Eq. 6)."""

    kind: str = "analytic"
    form: str = "radiometric"
    dtype: str = "float32"  # "float32" or "float64"
    cell_order: int = 2  # Gauss-Legendre nodes per cell axis
    # Gauss-Legendre nodes per pixel axis; 0: by the camera's binning, 1 (the pixel centre)
    # unbinned, 2 binned. A binned value is the mean over binning^2 sensor pixels: at the 32 px
    # protocol (binning 8, 0.3 m) its centre is 3e-4 of the light off, chi2 ~6 against the
    # camera noise, past transport=auto's noise tolerance (on 60 path-traced targets decoding
    # did not measurably change: results/path_traced_posterior_03m_set9_pixel2.md); 2 nodes
    # leave chi2 1e-4
    pixel_order: int = 0
    spot_order: int = 8  # Gauss-Legendre nodes per spot-window axis (extended spot only)
    chunk_elements: int = 16_000_000  # bound on temporaries: cell nodes x pixel nodes per chunk
    threads: int = 0  # torch intra-op threads; 0 keeps torch's default
    report_conditioning: bool = False  # singular values of A in meta.json (float64, chunked QR)
    # wall <-> board (and occluder) interreflection: extra wall bounces beyond the three-bounce
    # chain (Mitsuba max_depth 3 + 2 orders); -1 all (a linear solve, the default: what the
    # stock path tracer sends); 0 the three-bounce form (linear in f)
    orders: int = -1
    # paper form only (Eq. 2-3): D = cos / (K |.|^2), rho = Ka + Kd cos + Ks cos^gamma
    K: float = 1.0
    target_phong: list[float] = field(default_factory=lambda: [0.0, 1.0, 0.0, 1.0])  # Ka Kd Ks g
    wall_phong: list[float] = field(default_factory=lambda: [0.0, 1.0, 0.0, 1.0])  # Ka Kd Ks g


@dataclass
class MitsubaTransportConfig:
    """Path tracing with Mitsuba 3 (sample counts etc. in the top-level ``render`` node)."""

    kind: str = "mitsuba"
    # "targeted": wall -> area-sampled cell -> spot, unbiased for those paths only;
    # "cell_paths": every path through a lit cell up to max_depth (the interreflection orders),
    # next-event estimation toward the cells: path with background=subtract, minus its noise;
    # "path": Mitsuba's stock path tracer up to max_depth (3 = the three-bounce signal).
    estimator: str = "targeted"
    max_depth: int = 3
    # "subtract": stack = render(with target) - render(without), same seed (the paper's
    # background subtraction; keeps the target's shadow and higher bounces, drops light that
    # never meets the target). Needs estimator=path.
    background: str = "none"
    # "closed" (cell_paths only): the three-bounce paths from the closed form, only the longer
    # paths traced (their Monte Carlo noise removed); "traced": every path traced
    three_bounce: str = "traced"


@dataclass
class AutoTransportConfig:
    """The closed form where it is exact for the scene, Mitsuba otherwise (transport.auto)."""

    kind: str = "auto"
    # relative error accepted from omitted light (bounces, spot model); 0.005: half the 1% model
    # error (gain -1%, board +1 mm) at which exact decoding already fails (results/model_error.md)
    tolerance: float = 0.005
    # chi2 accepted from omitted light against the camera noise (sum over the stack of
    # error^2 / noise variance; with noise only): 0.01 moves the truth's log-likelihood by 0.1
    # nats sd. Conservative: dosed with the orders past depth 5 at 0.3 m the pair-term decoder
    # loses 3-4 of 60 targets at every chi2 from 0.001 to 10, not growing with the dose, 6 at
    # 100 and 11 at the depth-5 omission itself (chi2 ~190, p 0.001; results/tolerance.md)
    noise_tolerance: float = 0.01
    estimator: str = "path"  # Mitsuba estimator when the closed form is not enough
    max_depth: int = 9  # upper bound of the depth the choice may pick


@dataclass
class MonteCarloConfig:
    """Monte Carlo settings of the path-traced transport."""

    spp: int = 64  # samples per pixel
    sampler: str = "independent"  # Mitsuba sampler: independent, stratified, ldsampler, ...
    threads: int = 0  # Dr.Jit threads; 0 keeps its default


# --------------------------------------------------------------------------------------------
@dataclass
class RenderConfig:
    """Top-level config of ``nlos-render``."""

    scene: SceneConfig = MISSING
    target: Any = MISSING
    noise: NoiseConfig = MISSING
    transport: Any = MISSING
    render: MonteCarloConfig = field(default_factory=MonteCarloConfig)
    seed: int = 0
    pictures: bool = True  # write stack.png / target.png
    progress: bool = True  # a bar on a terminal, a line per 10% otherwise (basis passes)
    # "xml": also write the scene as Mitsuba 3 XML into <run dir>/mitsuba (nlos_render/
    # scene_xml.py: one file per spot for the stock path integrator, bitmaps and meshes)
    export: str = "none"
