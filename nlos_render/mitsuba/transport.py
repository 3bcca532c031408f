"""Path-traced stacks with Mitsuba 3: the same validated scene, rendered.

Scene: the wall (diffuse rectangle), one small emitting rectangle per spot filling a hole in the
wall (radiance rho_w E(s)/pi from the spot profile, so the spot is the wall's own reflection of
the beam; the wall's BSDF, so light from the board reflects there as on the rest of the wall),
the board's cells (diffuse, albedo rho_t f_j, unlit ones black: they tile the board, so they
are its only surface) or a glyph mesh on a black board, the occluder, and a perspective camera
whose sensor is parallel to the wall (shifted principal point) so that its pixels see exactly
the wall points of ``meta.json``.

Estimators:
``targeted`` (default): a three-bounce estimator written as a Mitsuba ``SamplingIntegrator``.
For each camera ray it takes the wall point w, area-samples one point x on the lit cells (by
area), traces w -> x (visibility, and x's surface), and for every spot l samples that spot's
emitter from x (next-event estimation, with visibility). One pass fills one AOV per spot. It is
unbiased for the paths wall -> target -> spot and omits every other path: more bounces, light
via the occluder or the black board, the target's shadow, and the spot seen directly.
``cell_paths``: every path through a lit cell up to ``max_depth`` (the wall <-> cell orders and
the occluder's relay included; :mod:`nlos_render.mitsuba.cell_paths`): what ``path`` with
background subtraction estimates, the light that cancels in it never sampled. With
``three_bounce="closed"`` it leaves the paths wall -> cell -> spot to the three-bounce closed
form (quadrature error below 3e-6 of the light, CLOSED_ORDERS) and traces the longer ones: a
control variate, exact in expectation wherever the closed form is (tested against every path
traced), with the three-bounce part's Monte Carlo noise gone.
``path``: Mitsuba's stock path tracer with ``max_depth``, one render per spot from one scene
load (the others off through ``mi.traverse``): the reference for any geometry. With
``background=subtract`` the render with the target minus the one without, as the paper's.

Targets: the lit cells as rectangles (``render(f)``, linear in f), or a foam-board glyph mesh
(``render_mesh``, :mod:`nlos_render.scene.meshes`). A specular target uses the ``nlos_phong`` BSDF
(:mod:`nlos_render.mitsuba.phong_bsdf`), the same normalised Phong lobe as the analytic transport.
"""

from __future__ import annotations

import math

import numpy as np

from nlos_render.config import ConfigError, check_sample_count
from nlos_render.mitsuba.cell_paths import (
    FIRST_CELLS,
    FIRST_REST,
    check_three_bounce,
    integrator_dict,
    lit_wall,
)
from nlos_render.mitsuba.phong_bsdf import phong_dict
from nlos_render.mitsuba.render import render_means
from nlos_render.mitsuba.targeted import register_targeted
from nlos_render.mitsuba.variant import mitsuba
from nlos_render.progress import Progress
from nlos_render.scene.geometry import Scene
from nlos_render.scene.meshes import TargetMesh, wall_mesh
from nlos_render.scene.spot import SpotProfile
from nlos_render.transport.analytic import AnalyticTransport

POINT_SPOT_SIZE = 1e-3  # m, edge of the emitting square of a `point` spot
BOARD_GAP = 1e-3  # m behind the target plane: the black board of a scene without cells
OTHER_SPOTS_SCALE = 1e-30  # radiance factor of the spots not being rendered (path estimator)
SPOT_ORDER = 8  # spot quadrature order that sizes and normalises the emitter bitmap
# (cell, pixel, spot) quadrature orders of three_bounce="closed": against (8, 8, 24) a pixel's
# error is < 3e-6 of the brightest at 0.1 and 0.3 m (the corpus's (2, 1, 8): 1.2e-3), far
# below the Monte Carlo noise of the traced part
CLOSED_ORDERS = (4, 4, 12)


_mi = mitsuba  # the mitsuba module with its variant set (mitsuba_variant.mitsuba)


def _frame_matrix(center, half_u, half_v, normal):
    """4x4 to_world of a Mitsuba rectangle spanning +-half_u, +-half_v with the given normal."""
    u, v, n = (np.asarray(a, float) for a in (half_u, half_v, normal))
    if np.cross(u, v) @ n < 0:
        u, v = v, u
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = u, v, n / np.linalg.norm(n), center
    return m


def _diffuse(albedo: float, twosided: bool = False) -> dict:
    bsdf = {"type": "diffuse", "reflectance": {"type": "uniform", "value": float(albedo)}}
    return {"type": "twosided", "bsdf": bsdf} if twosided else bsdf


def spot_half_extent(scene: Scene, spot: SpotProfile, l: int) -> tuple[float, float]:
    """(hx, hy) m: half sides of spot l's emitting rectangle (and of the wall's hole under it)."""
    if spot.kind == "point":
        return 0.5 * POINT_SPOT_SIZE, 0.5 * POINT_SPOT_SIZE
    s = scene.spots[l]
    extent = np.abs(spot.nodes(s, SPOT_ORDER).points[:, :2] - s[:2]).max(axis=0) * 1.05
    return float(extent[0]), float(extent[1])


def spot_emitter(scene: Scene, spot: SpotProfile, l: int, texels: int = 32) -> dict:
    """The emitting rectangle of spot l in the wall plane (it fills the wall's hole there):
    radiance rho_w E / pi as a raw bitmap (W m^-2 sr^-1), and the wall's diffuse BSDF (a black
    one took 0.43% of the 0.3 m scene's interreflection: 25 holes of ~7 cm^2 beside the board)."""
    mi = _mi()
    s = scene.spots[l]
    center = s.copy()
    hx, hy = spot_half_extent(scene, spot, l)
    if spot.kind == "point":
        radiance = (
            scene.wall_albedo * spot.power * spot.transmission / (math.pi * POINT_SPOT_SIZE**2)
        )
        emitter = {"type": "area", "radiance": {"type": "uniform", "value": radiance}}
        m = _frame_matrix(center, [hx, 0, 0], [0, hy, 0], [0, 0, 1])
    else:
        nodes = spot.nodes(s, SPOT_ORDER)
        t = (np.arange(texels) + 0.5) / texels * 2.0 - 1.0
        xx, yy = np.meshgrid(s[0] + t * hx, s[1] - t * hy)  # row 0 at +v (top)
        pts = np.stack([xx.ravel(), yy.ravel(), np.zeros(xx.size)], axis=1)
        e = spot.irradiance(s, pts).reshape(texels, texels)
        e *= nodes.weights.sum() / max(e.sum() * (4 * hx * hy / texels**2), 1e-300)
        radiance = (scene.wall_albedo / math.pi) * e
        bitmap = mi.Bitmap(radiance.astype(np.float32)[..., None])
        emitter = {
            "type": "area",
            "radiance": {"type": "bitmap", "bitmap": bitmap, "raw": True, "wrap_mode": "clamp"},
        }
        m = _frame_matrix(center, [hx, 0, 0], [0, -hy, 0], [0, 0, 1])
    return {
        "type": "rectangle",
        "to_world": mi.ScalarTransform4f(m.tolist()),
        "bsdf": _diffuse(scene.wall_albedo),
        "emitter": emitter,
    }


def target_bsdf(scene: Scene, value: float) -> dict:
    """The BSDF of a target surface of value f in [0, 1]: diffuse albedo rho_t f, plus the
    normalised Phong lobe (``nlos_phong``) when the scene's target is specular."""
    if scene.target_specular == 0.0:
        return _diffuse(scene.target_albedo * value)

    return phong_dict(
        scene.target_albedo * value, scene.target_specular * value, scene.target_shininess
    )


def scene_dict(
    scene: Scene,
    spot: SpotProfile,
    f: np.ndarray | None = None,
    *,
    mesh: TargetMesh | None = None,
    mesh_value: float = 1.0,
    board_gap: float | None = None,
    integrator: dict,
    spp: int,
    sampler: str = "independent",
    seed: int = 0,
) -> dict:
    """The Mitsuba scene of ``scene`` showing target f (J,) as cells of albedo rho_t f_j (all
    J cells, unlit ones black, so every f gives the same scene structure and kernels), or the
    glyph ``mesh`` (of value ``mesh_value``), or no target when both are None. Without cells a
    black board sits ``board_gap`` behind the target plane (default: behind the mesh, or
    BOARD_GAP); the cells tile the board, so a cell target has no other board.

    Shapes whose id starts with ``target_`` are the ones the targeted estimator samples.
    """
    mi = _mi()
    T = mi.ScalarTransform4f
    h, w = scene.shape
    fov = scene.fov_rectangle()
    fw, fh = 2 * np.linalg.norm(fov.half_u), 2 * np.linalg.norm(fov.half_v)
    cam = scene.camera_position
    d = {
        "type": "scene",
        "integrator": integrator,
        "sensor": {
            "type": "perspective",
            "to_world": T().look_at(
                origin=cam.tolist(), target=[cam[0], cam[1], 0.0], up=[0, 1, 0]
            ),
            "fov": float(np.degrees(2 * np.arctan(0.5 * fw / cam[2]))),
            "fov_axis": "x",
            "principal_point_offset_x": float((fov.center[0] - cam[0]) / fw),
            "principal_point_offset_y": float((cam[1] - fov.center[1]) / fh),
            "near_clip": 1e-3,
            "far_clip": float(2 * cam[2] + 10.0),
            "film": {
                "type": "hdrfilm",
                "width": w,
                "height": h,
                "rfilter": {"type": "box"},
                "pixel_format": "luminance",
                "component_format": "float32",
            },
            "sampler": {"type": sampler, "sample_count": int(spp), "seed": int(seed)},
        },
        "wall": {
            "type": "ply",
            "filename": str(
                wall_mesh(
                    scene.wall_half_size,
                    [
                        (*scene.spots[l][:2], *spot_half_extent(scene, spot, l))
                        for l in range(len(scene.spots))
                    ],
                )
            ),
            "face_normals": True,
            "bsdf": _diffuse(scene.wall_albedo),
        },
    }
    for l in range(scene.n_spots):
        d[f"spot_{l:03d}"] = spot_emitter(scene, spot, l)
    half = 0.5 * scene.cell_axes
    for j in range(scene.n_cells) if f is not None else ():  # unlit cells are black
        m = _frame_matrix(scene.cells[j], half[0], half[1], scene.target_normal)
        d[f"target_cell_{j:05d}"] = {
            "type": "rectangle",
            "to_world": T(m.tolist()),
            "bsdf": target_bsdf(scene, float(f[j])),
        }
    gap = BOARD_GAP
    if mesh is not None:
        gap = mesh.thickness + mesh.standoff
        for key, path in (("target_glyph", mesh.facing), ("glyph_hidden", mesh.hidden)):
            if path is not None:
                d[key] = {
                    "type": "ply",
                    "filename": str(path),
                    "face_normals": True,
                    "bsdf": target_bsdf(scene, mesh_value),
                }
    if board_gap is not None:
        gap = board_gap
    if f is None:  # the cells tile the board: for a cell target they are the board
        b = scene.board
        m = _frame_matrix(
            b.center - gap * scene.target_normal, b.half_u, b.half_v, scene.target_normal
        )
        d["board"] = {"type": "rectangle", "to_world": T(m.tolist()), "bsdf": _diffuse(0.0, True)}
    if scene.occluder is not None:
        o = scene.occluder
        m = _frame_matrix(o.center, o.half_u, o.half_v, [0, 0, 1])
        d["occluder"] = {
            "type": "rectangle",
            "to_world": T(m.tolist()),
            "bsdf": _diffuse(scene.occluder_albedo, True),
        }
    return d


class MitsubaTransport:
    """Path-traced f (J,) -> y (L, H, W) float32, W m^-2 sr^-1, with the analytic transport's
    interface (``render``/``A``, ``to_meta``). The Mitsuba scene is built once per target."""

    def __init__(
        self,
        scene: Scene,
        spot: SpotProfile,
        *,
        estimator: str = "targeted",
        spp: int = 64,
        sampler: str = "independent",
        max_depth: int = 3,
        background: str = "none",
        three_bounce: str = "traced",
        seed: int = 0,
        threads: int = 0,
    ):
        check_sample_count(int(spp), sampler)
        check_three_bounce(three_bounce, estimator, scene, spot)
        if background == "subtract" and estimator != "path":
            raise ConfigError(
                "transport.background",
                background,
                f"needs transport.estimator=path ({estimator} samples only paths through the "
                "target: nothing to subtract)",
            )
        if estimator == "cell_paths" and sampler != "independent":
            raise ConfigError(
                "render.sampler",
                sampler,
                "transport.estimator=cell_paths needs independent (measured: ldsampler reads "
                "1.1% high, unrolled or not)",
            )
        self.scene, self.spot = scene, spot
        self.background = background
        self.estimator, self.spp, self.sampler = estimator, int(spp), sampler
        self.max_depth, self.seed, self.threads = int(max_depth), int(seed), int(threads)
        self.three_bounce, self.visits = three_bounce, 0  # visits > 0: shared_paths's tally
        self.sampling = {}  # integrator_dict's fractions, cell_choice (shared_paths sets its own)
        self._closed = None  # the three-bounce closed form of three_bounce="closed", on first use
        self.shape = (scene.n_spots, *scene.shape, scene.n_cells)
        self.spot_order = SPOT_ORDER
        self._cell_scene = None  # the loaded Mitsuba scene with every cell, built on first use

    @classmethod
    def from_config(cls, cfg, scene: Scene | None = None, **overrides) -> MitsubaTransport:
        from nlos_render.config import MitsubaTransportConfig

        t = cfg.transport if cfg.transport.kind == "mitsuba" else MitsubaTransportConfig()
        r = cfg.render
        kw = dict(
            estimator=t.estimator,
            max_depth=t.max_depth,
            background=t.background,
            three_bounce=t.three_bounce,
            spp=r.spp,
            sampler=r.sampler,
            threads=r.threads,
            seed=cfg.seed,
        )
        kw.update(overrides)
        return cls(scene or Scene.from_config(cfg), SpotProfile.from_config(cfg.scene.laser), **kw)

    @property
    def _own(self) -> bool:
        """Whether the estimator is one of ours (one pass, one AOV per spot, cells only)."""
        return self.estimator in ("targeted", "cell_paths")

    def _integrator(self) -> dict:
        if not self._own:
            return {"type": "path", "max_depth": self.max_depth, "hide_emitters": False}
        if not _mi().variant().startswith(("llvm_", "cuda_")):
            raise ConfigError(
                "transport.estimator",
                self.estimator,
                f"needs a JIT variant (llvm_ad_mono), not {_mi().variant()}: install "
                "libLLVM >= 16 (`make llvm`) or use transport.estimator=path",
            )
        if self.estimator == "cell_paths":
            sc = self.scene
            return integrator_dict(
                sc.n_spots,
                self.max_depth,
                sc.cells[0],
                sc.target_normal,
                0.5 * BOARD_GAP,
                sc.occluder,
                lit_wall(sc),
                skip_three=self.three_bounce == "closed",
                visits=self.visits,
                **self.sampling,
            )
        register_targeted()
        return {"type": "nlos_targeted", "n_spots": self.scene.n_spots}

    def render(self, f, seed: int | None = None) -> np.ndarray:
        """y = A f by path tracing; f (J,) or (rows, cols) cell values in [0, 1]. ``seed``
        defaults to the config's. The scene is loaded once per transport; each f only updates
        the cells' albedos (``mi.traverse``), so neither a new target nor a new seed loads or
        compiles anything."""
        f = np.asarray(f, dtype=np.float64).reshape(-1)
        if f.shape != (self.scene.n_cells,):
            raise ValueError(f"f has {f.size} values, the board has {self.scene.n_cells} cells")
        seed = self._prepare(seed)
        L, (H, W) = self.scene.n_spots, self.scene.shape
        if not np.any(f) and (self._own or self.background == "subtract"):
            return np.zeros((L, H, W), np.float32)
        mi_scene = self.loaded_scene(f)
        y = self._render_loaded(mi_scene, seed)
        if self.background == "subtract":  # same scene, cells black: the board alone
            y -= self._render_loaded(self.loaded_scene(np.zeros_like(f)), seed)
        if self.three_bounce == "closed":
            y += self.closed_form().render(f).numpy().astype(np.float32)
        return y

    def closed_form(self) -> AnalyticTransport:
        """The three-bounce closed form that ``three_bounce="closed"`` adds (float64, at
        CLOSED_ORDERS), built once."""
        if self._closed is None:
            co, po, so = CLOSED_ORDERS
            self._closed = AnalyticTransport(
                self.scene, self.spot, dtype="float64", cell_order=co, pixel_order=po, spot_order=so
            )
        return self._closed

    A = render

    def basis(self, seed: int | None = None) -> np.ndarray:
        """A as (L, H, W, J) float32 by the targeted estimator, one pass per cell from the one
        loaded scene: every cell is lit, the integrator samples only cell j (an opaque index,
        so no pass recompiles), and the other cells, in the same plane, block none of cell j's
        paths. Cell j uses seed ``(seed * 1000003 + j) mod 2^32``."""
        mi = _mi()
        import drjit as dr

        if self.estimator != "targeted":
            raise ConfigError(
                "transport.estimator", self.estimator, "the basis needs the targeted estimator"
            )
        seed = self._prepare(seed)
        L, (H, W), J = self.scene.n_spots, self.scene.shape, self.scene.n_cells
        mi_scene = self.loaded_scene(np.ones(J))
        integrator = mi_scene.integrator()
        out = np.empty((L, H, W, J), np.float32)
        bar = Progress(J, f"mitsuba basis ({self.spp} spp)", unit="cell")
        try:
            for j in range(J):  # target shapes are sorted by id: index j is cell j
                integrator.only = dr.opaque(mi.UInt32, j)
                img = render_means(mi_scene, self.spp, (seed * 1000003 + j) % 2**32)
                out[..., j] = np.moveaxis(img, -1, 0)
                bar.update(1)
        finally:
            integrator.only = None
            bar.close()
        return out

    def render_mesh(self, mesh: TargetMesh, value: float = 1.0, seed: int | None = None):
        """The stack (L, H, W) float32 of a glyph mesh target of reflectance factor ``value``
        (one scene load per call; background subtraction renders the board alone at the same
        depth)."""
        mi = _mi()
        if self.estimator == "cell_paths":
            raise ConfigError(
                "transport.estimator", "cell_paths", "renders cell targets only, not a glyph mesh"
            )
        seed = self._prepare(seed)
        kw = {"integrator": self._integrator(), "spp": self.spp, "sampler": self.sampler}
        d = scene_dict(self.scene, self.spot, mesh=mesh, mesh_value=float(value), **kw)
        y = self._render_loaded(mi.load_dict(d, optimize=False), seed)
        if self.background == "subtract":
            gap = mesh.thickness + mesh.standoff
            d = scene_dict(self.scene, self.spot, board_gap=gap, **kw)
            y -= self._render_loaded(mi.load_dict(d, optimize=False), seed)
        return y

    # ------------------------------------------------------------------ internals
    def _prepare(self, seed: int | None) -> int:
        import drjit as dr

        if self.threads:
            dr.set_thread_count(self.threads)
        return self.seed if seed is None else int(seed)

    def loaded_scene(self, f: np.ndarray):
        """The loaded Mitsuba scene (built on first use, then reused) showing cell values f
        (J,): the scene every ``render(f)`` traces, for callers that render it themselves
        (``render_means``). Albedos via mi.traverse, and for our estimators the cell-choice
        pmf proportional to area x albedo."""
        mi = _mi()
        import drjit as dr

        if self._cell_scene is None:
            d = scene_dict(
                self.scene,
                self.spot,
                np.ones(self.scene.n_cells),
                integrator=self._integrator(),
                spp=self.spp,
                sampler=self.sampler,
                seed=self.seed,
            )
            self._cell_scene = mi.load_dict(d, optimize=False)  # keep shape ids (no merging)
        params = mi.traverse(self._cell_scene)
        sc = self.scene
        for j, v in enumerate(f):
            key = f"target_cell_{j:05d}.bsdf"
            if sc.target_specular == 0.0:
                params[f"{key}.reflectance.value"] = sc.target_albedo * float(v)
            else:
                params[f"{key}.kd"] = sc.target_albedo * float(v)
                params[f"{key}.ks"] = sc.target_specular * float(v)
        params.update()
        if self._own and np.any(f):
            pmf = f / f.sum()  # the cells have equal areas
            cdf = np.cumsum(pmf)
            cdf[-1] = 1.0
            integrator = self._cell_scene.integrator()
            integrator.pmf, integrator.cdf = mi.Float(pmf), mi.Float(cdf)
            dr.make_opaque(integrator.pmf, integrator.cdf)
        return self._cell_scene

    def _render_loaded(self, mi_scene, seed: int) -> np.ndarray:
        if self.estimator == "cell_paths":  # two passes: second vertex on a cell, or not
            return self._render_aovs(mi_scene, seed, FIRST_CELLS) + self._render_aovs(
                mi_scene, (seed + 2**31) % 2**32, FIRST_REST
            )
        if self._own:
            return self._render_aovs(mi_scene, seed)
        return self._render_per_spot(mi_scene, seed)

    def _render_aovs(self, mi_scene, seed: int, first: int | None = None) -> np.ndarray:
        """One pass of our estimator: (L, H, W) float32, one AOV per spot; ``first`` the
        cell_paths pass (an opaque value: both passes share one kernel)."""
        mi = _mi()
        import drjit as dr

        if first is not None:
            mi_scene.integrator().first = dr.opaque(mi.UInt32, first)
        img = render_means(mi_scene, self.spp, seed)
        return np.ascontiguousarray(np.moveaxis(img, -1, 0), dtype=np.float32)

    def _render_per_spot(self, mi_scene, seed: int) -> np.ndarray:
        """The stock integrator, one render per spot from one scene load: the other spots'
        emitters get sampling weight 0 (no next-event samples wasted on them) and radiance x1e-30
        (not 0: a zero bitmap changes the compiled kernel, one 1-3 s recompile per spot; 1e-30
        of a spot's radiance is below float32 resolution of any pixel)."""
        mi = _mi()
        L, (H, W) = self.scene.n_spots, self.scene.shape
        params = mi.traverse(mi_scene)

        def spot_keys(suffixes):
            return sorted(
                k for k in params.keys() if k.startswith("spot_") and k.endswith(suffixes)
            )

        radiance = spot_keys((".radiance.value", ".radiance.data"))
        weights = spot_keys(".emitter.sampling_weight")
        originals = {k: type(params[k])(params[k]) for k in radiance}
        out = np.empty((L, H, W), np.float32)

        def switch(i: int, on: bool) -> None:
            params[radiance[i]] = originals[radiance[i]] * (1.0 if on else OTHER_SPOTS_SCALE)
            params[weights[i]] = 1.0 if on else 0.0

        for i in range(1, L):
            switch(i, False)
        try:
            for l in range(L):
                if l:  # only the two spots that change are updated
                    switch(l - 1, False)
                    switch(l, True)
                params.update()
                out[l] = render_means(mi_scene, self.spp, seed + l, aovs=False)[..., 0]
        finally:  # every spot back on: the loaded scene is reused by the next render
            for i in range(L):
                switch(i, True)
            params.update()
        return out

    def to_meta(self) -> dict:
        mi = _mi()
        omits = (
            [
                "paths other than wall -> lit cell -> spot (more bounces, the occluder, the "
                "board, the spot seen directly)"
            ]
            if self.estimator == "targeted"
            else [f"paths longer than max_depth={self.max_depth}"]
            + (
                ["light that never meets a lit cell (what background subtraction removes)"]
                if self.estimator == "cell_paths"
                else []
            )
            + (
                ["light that never meets the target (removed by background subtraction)"]
                if self.background == "subtract"
                else []
            )
        )
        return {
            "kind": "mitsuba",
            "estimator": self.estimator,
            "spp": self.spp,
            "sampler": self.sampler,
            "max_depth": self.max_depth,
            "background": self.background,
            "three_bounce": self.three_bounce,
            "three_bounce_orders": list(CLOSED_ORDERS) if self.three_bounce == "closed" else None,
            "variant": mi.variant(),
            "rfilter": "box",
            "omits": omits,
        }
