"""``nlos_cell_paths``: every light path through a lit cell, up to ``max_depth``, as a Mitsuba
``SamplingIntegrator`` (``transport.estimator=cell_paths``).

It estimates what Mitsuba's stock ``path`` integrator with background subtraction (same seed,
cells black in the second render) estimates: the sum over the paths camera -> wall -> ... ->
spot of depth <= ``max_depth`` that meet a lit cell at least once. Paths that never meet a lit
cell are the same in both renders and cancel there; here they are never sampled. So it keeps
the cell -> wall -> cell orders and the occluder's relay that the three-bounce ``targeted``
estimator omits, at a cost that does not depend on how rarely the stock tracer finds the board.

Per camera ray, from the wall point it sees, one vertex v per iteration of a symbolic loop:

- next-event estimation toward every spot (one AOV per spot) when v is not on the wall and the
  path has met a lit cell (v itself or an earlier vertex). Wall vertices are skipped: the spot
  emitters lie in the wall's plane (filling its holes), so no wall point sees them. The
  emitters reflect as the wall does, so a vertex on one is a wall vertex (no next-event
  estimation, the occluder's relay);
- the next vertex from one of two disjoint parts of the surfaces, each estimate divided by the
  probability of choosing its part: with probability ``cell_fraction`` (``untouched_fraction``
  before the path has met a cell; FRACTIONS, or shared_paths's) a point on the lit cells,
  area-sampled (cell by area x albedo, as ``targeted``), kept if it is the first hit; otherwise
  a direction from the mixture of the BSDF and (from the wall) the occluder's area, weighted by
  the mixture's density (one-sample MIS, the occluder's density by a ray-rectangle test), and
  dropped if its first hit is on the cells' plane (that part belongs to the first). No cell is
  sampled from a cell or from behind the cells' plane (the occluder): they cannot see one.

The second vertex carries most of the light, so ``MitsubaTransport`` renders its two parts as
two passes (``first``: FIRST_CELLS, FIRST_REST) instead of choosing between them. Only the
spots' light is counted (pure next-event estimation). Cell targets only (``render(f)``).

With ``skip_three`` the paths wall -> cell -> spot (next-event estimation at the second vertex)
are not counted: ``MitsubaTransport(three_bounce="closed")`` adds their expectation from the
closed form instead, so only the longer paths carry Monte Carlo noise.

With ``visits`` = K > 0 (a MitsubaTransport's ``visits`` attribute) the AOVs are each path's tally
instead: the cells it meets, in order, and the light it sends each spot after each number of
visits, which :mod:`nlos_render.mitsuba.shared_paths` reweights for every target of a set.
"""

from __future__ import annotations

import numpy as np

from nlos_render.config import ConfigError
from nlos_render.mitsuba.targeted import area_shares, cell_point
from nlos_render.mitsuba.variant import mitsuba
from nlos_render.scene.geometry import Rectangle, Scene
from nlos_render.transport.auto import occluder_in_light_paths

# what the estimator estimates, as a number: raised whenever a change moves its expectation (2:
# the wall -> cell cosines along the segment, not the offset ray), so that stored renders
# (benchmarks' caches) of an earlier one are not reused
REVISION = 2
# the probability of the lit cells' part at a vertex that can see them, after the path has met
# a cell and before (the integrator's cell_fraction and untouched_fraction):
# MitsubaTransport's renders of one target
FRACTIONS = (0.5, 0.5)
# In the integrator's cell_choice "seen", the share of the cells' choice left to area x albedo
# alone (the rest by each cell's form factor from the vertex): it bounds the weight of a cell
# the form factor of its centre underrates by 1 / SEEN_FLOOR times its area share
SEEN_FLOOR = 0.1
# Of the rest, the share of a relay rectangle's area against the BSDF: from the wall the
# occluder, from the occluder the wall under the board (the board's outline grown by its
# distance from the wall: the wall the cells light)
RELAY_FRACTION = 0.8
FIRST_EITHER, FIRST_CELLS, FIRST_REST = 0, 1, 2  # the second vertex: either part, or one

_REGISTERED = False
mi = dr = None  # mitsuba (its variant set) and drjit, bound by register_cell_paths
_WALK = None  # _walk as a Dr.Jit symbolic loop (dr.syntax reads these module globals)


def lit_wall(scene: Scene) -> Rectangle:
    """The wall the cells light most: the board's outline projected on the wall (z = 0), grown
    on every side by the board's distance from it (m)."""
    b = scene.board
    d = float(b.center[2])
    grow = [h * (1.0 + d / np.linalg.norm(h)) for h in (b.half_u, b.half_v)]
    return Rectangle(np.array([b.center[0], b.center[1], 0.0]), *grow)


def check_three_bounce(three_bounce: str, estimator: str, scene: Scene, spot) -> None:
    """``transport.three_bounce``: "traced", or "closed" with this estimator and only where the
    closed form is exact (no occluder in the three-bounce light paths); else a ConfigError."""
    if three_bounce not in ("traced", "closed"):
        raise ConfigError("transport.three_bounce", three_bounce, "choose traced or closed")
    if three_bounce == "traced":
        return
    if estimator != "cell_paths":
        raise ConfigError(
            "transport.three_bounce",
            three_bounce,
            f"needs transport.estimator=cell_paths (not {estimator}): only it can leave "
            "the three-bounce paths out",
        )
    if any(occluder_in_light_paths(scene, spot).values()):
        raise ConfigError(
            "transport.three_bounce",
            three_bounce,
            "the occluder meets the three-bounce light paths: the closed form is not exact "
            "for this scene (trace them: three_bounce=traced)",
        )


def integrator_dict(
    n_spots: int,
    max_depth: int,
    point,
    normal,
    eps: float,
    occluder,
    footprint,
    skip_three: bool = False,
    visits: int = 0,
    fractions: tuple[float, float] = FRACTIONS,
    cell_choice: str = "area",
) -> dict:
    """The ``nlos_cell_paths`` integrator's dict: the cells' plane through ``point`` with unit
    ``normal`` (m), hits within ``eps`` (m) of it on a cell; ``occluder`` a Rectangle or None;
    ``footprint`` the Rectangle of wall that the occluder's relay samples; ``skip_three``: leave
    out the three-bounce paths (wall -> cell -> spot); ``visits`` > 0: the path tally of
    :mod:`nlos_render.mitsuba.shared_paths` instead of the spots' light; ``fractions``: the
    cells' part's probability after a cell and before (FRACTIONS); ``cell_choice``: "area"
    (a cell by area x albedo) or "seen" (also by its form factor from the vertex)."""
    if cell_choice not in ("area", "seen"):
        raise ValueError(f"cell_choice={cell_choice!r}: choose area or seen")
    register_cell_paths()
    d = {"type": "nlos_cell_paths", "n_spots": int(n_spots), "max_depth": int(max_depth)}
    d["skip_three"] = bool(skip_three)
    d["visits"] = int(visits)
    d["cell_fraction"], d["untouched_fraction"] = (float(p) for p in fractions)
    d["cell_choice"] = cell_choice
    vectors = {"plane_p": point, "plane_n": normal}
    if occluder is not None:
        vectors.update(occ_c=occluder.center, occ_u=occluder.half_u, occ_v=occluder.half_v)
        vectors.update(foot_c=footprint.center, foot_u=footprint.half_u, foot_v=footprint.half_v)
    for key, vec in vectors.items():
        d.update({f"{key}{a}": float(v) for a, v in zip("xyz", vec, strict=True)})
    d["plane_eps"] = float(eps)
    return d


def register_cell_paths() -> None:
    """Register the ``nlos_cell_paths`` integrator with Mitsuba (once per process)."""
    global _REGISTERED, _WALK, mi, dr
    if _REGISTERED:
        return
    mi = mitsuba()
    import drjit as dr

    _WALK = dr.syntax(_walk)

    class CellPaths(mi.SamplingIntegrator):
        """Paths through the lit cells up to max_depth; one AOV per spot."""

        def __init__(self, props):
            super().__init__(props)
            self.n_spots = int(props.get("n_spots", 1))
            self.max_depth = int(props.get("max_depth", 3))
            # next-event estimation from this vertex depth on: 2 counts wall -> cell -> spot
            self.first_nee = 3 if bool(props.get("skip_three", False)) else 2

            def vec(key):
                return [float(props[f"{key}{a}"]) for a in "xyz"]

            self.plane_point, self.plane_normal = vec("plane_p"), vec("plane_n")
            self.plane_eps = float(props.get("plane_eps", 5e-4))
            # > 0: the path tally of nlos_render.mitsuba.shared_paths, up to this many cell
            # visits (no albedo weighting by the target: every cell lit)
            self.visits = int(props.get("visits", 0))
            self.cell_fraction = float(props.get("cell_fraction", FRACTIONS[0]))
            self.untouched_fraction = float(props.get("untouched_fraction", FRACTIONS[1]))
            self.cell_choice = str(props.get("cell_choice", "area"))
            self.occluder = self.footprint = None
            if "occ_cx" in props:
                self.occluder = (vec("occ_c"), vec("occ_u"), vec("occ_v"))
                self.footprint = (vec("foot_c"), vec("foot_u"), vec("foot_v"))
            # Set by MitsubaTransport between renders, as opaque JIT values (no recompile):
            # the cell-choice pmf and cdf (area x albedo, one value per target shape), the pass
            self.pmf = self.cdf = None
            self.first = None

        def aov_names(self):
            spots = [f"l{l:03d}" for l in range(self.n_spots)]
            if not self.visits:
                return spots
            ids = [f"cell{k}" for k in range(self.visits)]
            return ids + [f"v{k + 1}{s}" for k in range(self.visits) for s in spots]

        def sample(self, scene, sampler, ray, medium=None, active=True):
            by_id = {s.id(): s for s in scene.shapes()}
            cells = [s for key, s in sorted(by_id.items()) if key.startswith("target_")]
            spots = [by_id[f"spot_{l:03d}"].emitter() for l in range(self.n_spots)]
            si = scene.ray_intersect(ray, active)
            on_wall = active & si.is_valid() & (si.shape == mi.ShapePtr(by_id["wall"]))
            if not cells:
                n_aovs = len(self.aov_names())
                return mi.Spectrum(0.0), on_wall, [mi.Float(0.0)] * n_aovs
            first = self.first if self.first is not None else mi.UInt32(FIRST_EITHER)
            shapes = (by_id["wall"], by_id.get("occluder"), cells, spots)
            aovs = _WALK(self, scene, sampler, si, on_wall, shapes, first)
            return mi.Spectrum(0.0), on_wall, aovs

    mi.register_integrator("nlos_cell_paths", lambda props: CellPaths(props))
    _REGISTERED = True


def _choose_rectangle(mask, a, b):
    """(centre, half_u, half_v) as mi.Vector3f: rectangle a where ``mask``, else b (each a
    triple of 3-lists)."""
    return [dr.select(mask, mi.Vector3f(*u), mi.Vector3f(*v)) for u, v in zip(a, b, strict=True)]


def _rectangle_density(rect, o, d):
    """Solid-angle density at o of direction d (unit) under uniform area sampling of the
    rectangle ``rect`` = (centre, half_u, half_v) (mi.Vector3f): t^2 / (area |cos|) where the
    ray meets it, else 0."""
    c, hu, hv = rect
    n = dr.normalize(dr.cross(hu, hv))
    cos = dr.dot(d, n)
    t = dr.dot(c - o, n) / dr.select(cos == 0.0, 1e-30, cos)
    rel = o + t * d - c
    inside = (
        (t > 0.0)
        & (dr.abs(dr.dot(rel, hu)) <= dr.squared_norm(hu))
        & (dr.abs(dr.dot(rel, hv)) <= dr.squared_norm(hv))
    )
    area = 4.0 * dr.norm(dr.cross(hu, hv))
    return dr.select(inside, dr.square(t) / (area * dr.maximum(dr.abs(cos), 1e-30)), 0.0)


def _seen_cell_point(self, cells, sampler, si, active):
    """(PositionSample3f, pmf, shape pointer) as :func:`cell_point` draws them (the same sample
    dimensions), the cell chosen instead with probability (1 - SEEN_FLOOR) b_j g_j / sum_k b_k
    g_k + SEEN_FLOOR b_j: b_j its area x albedo share (the integrator's pmf, or by area), g_j
    the form factor of its centre from the vertex si, |cos_v cos_j| / r^2 (the cells' plane
    normal; by area alone where no centre is seen). Unbiased for any such pmf > 0: the point's
    weight divides by it; it moves samples to the cells the vertex sees best (from the wall
    under a board 0.1 m away, the cell above it ~50x a corner's)."""
    u = sampler.next_1d(active)
    if self.pmf is not None:
        base = [dr.gather(mi.Float, self.pmf, mi.UInt32(j), active) for j in range(len(cells))]
    else:
        base = [mi.Float(a) for a in area_shares(cells)]
    normal = mi.Vector3f(*self.plane_normal)
    seen, total = [], mi.Float(0.0)
    for cell, b in zip(cells, base, strict=True):
        to_c = mi.Point3f(*(float(v) for v in cell.bbox().center())) - si.p
        r2 = dr.squared_norm(to_c)
        g = dr.abs(dr.dot(si.n, to_c) * dr.dot(normal, to_c)) / dr.maximum(dr.square(r2), 1e-30)
        seen.append(b * g)
        total += b * g
    ok = total > 0.0
    index, pmf = mi.UInt32(len(cells) - 1), mi.Float(0.0)
    acc, found = mi.Float(0.0), mi.Bool(False)
    for j, (b, w) in enumerate(zip(base, seen, strict=True)):
        p_j = dr.select(ok, (1.0 - SEEN_FLOOR) * w / dr.maximum(total, 1e-30), 0.0)
        p_j += dr.select(ok, SEEN_FLOOR, 1.0) * b
        acc += p_j
        pick = ~found & (u < acc)
        index, pmf = dr.select(pick, j, index), dr.select(pick, p_j, pmf)
        found |= pick
    pmf = dr.select(found, pmf, p_j)  # u past the sum's rounding: the last cell
    ptrs = dr.gather(mi.ShapePtr, mi.ShapePtr(cells), index, active)
    ps = ptrs.sample_position(si.time, sampler.next_2d(active), active)
    return ps, pmf, ptrs


def _walk(self, scene, sampler, si, alive, shapes, first):
    """The path from the wall point ``si`` the camera sees (``alive`` where it sees the wall),
    one vertex per iteration; returns the AOVs: one mi.Float per spot, or with ``visits`` = K
    the path's tally: the indices of the cells it meets, in order (K, -1 past its last), then
    per number k = 1..K of cell visits made the light it sends each spot after exactly k."""
    wall, occluder, cells, spots = shapes
    ctx = mi.BSDFContext()
    wall_ptr = mi.ShapePtr(wall)
    occ_ptr = mi.ShapePtr(occluder) if occluder is not None else None
    normal = mi.Vector3f(*self.plane_normal)
    point = mi.Point3f(*self.plane_point)
    K = self.visits
    aovs = [mi.Float(0.0) for _ in range(self.n_spots * max(K, 1))]
    visited = [mi.Float(-1.0) for _ in range(K)]  # the cells met, in order
    n_visits = mi.UInt32(0)
    cell_ptrs = [mi.ShapePtr(c) for c in cells] if K else []
    beta = mi.Spectrum(1.0)
    touched = mi.Bool(False)
    depth = mi.UInt32(1)  # of the current vertex: its light has path depth + 1

    def on_cells(s):  # a hit on the cells' plane, not the occluder: the cells' part
        hit = s.is_valid() & (dr.abs(dr.dot(s.p - point, normal)) < self.plane_eps)
        return hit & (s.shape != occ_ptr) if occ_ptr is not None else hit

    while alive:
        on_cell = alive & on_cells(si)
        touched |= on_cell
        if dr.hint(K > 0, mode="scalar"):
            index = mi.Float(-1.0)
            for j, ptr in enumerate(cell_ptrs):  # the target shapes sorted by id: cell j
                index = dr.select(si.shape == ptr, j, index)
            for k in range(K):
                visited[k] = dr.select(on_cell & (n_visits == k), index, visited[k])
            n_visits += dr.select(on_cell, 1, 0)
        bsdf = si.bsdf()
        in_wall = (si.shape == wall_ptr) | si.shape.is_emitter()  # the spots fill its holes
        nee = alive & touched & ~in_wall & (depth >= self.first_nee)
        new = list(aovs)
        for l, emitter in enumerate(spots):
            ds, w_e = emitter.sample_direction(si, sampler.next_2d(nee), nee)
            shadow = scene.ray_test(si.spawn_ray_to(ds.p), nee)
            f = bsdf.eval(ctx, si, si.to_local(ds.d), nee)  # BSDF x cos
            light = dr.select(nee & ~shadow, (beta * f * w_e)[0], 0.0)
            if dr.hint(K > 0, mode="scalar"):  # to the tally of the visits made so far
                for k in range(K):
                    i = k * self.n_spots + l
                    new[i] = aovs[i] + dr.select(n_visits == k + 1, light, 0.0)
            else:
                new[l] = aovs[l] + light
        aovs = new
        alive &= depth + 1 < self.max_depth
        # which part of the surfaces the next vertex is drawn from
        front = dr.dot(si.p - point, normal) > self.plane_eps
        p = dr.select(touched, self.cell_fraction, self.untouched_fraction)
        p = dr.select(on_cell | ~front, 0.0, p)
        p = dr.select(
            depth == 1,
            dr.select(first == FIRST_CELLS, 1.0, dr.select(first == FIRST_REST, 0.0, p)),
            p,
        )
        to_cells = alive & (sampler.next_1d(alive) < p)
        rest = alive & ~to_cells
        # the cells' part: a lit cell point by area (and by its form factor from v)
        if dr.hint(self.cell_choice == "seen", mode="scalar"):
            ps, pmf, ptrs = _seen_cell_point(self, cells, sampler, si, to_cells)
        else:
            ps, pmf, ptrs = cell_point(self, cells, sampler, si, to_cells)
        pdf_a = pmf * ps.pdf  # area density: pmf / area
        ray_a = si.spawn_ray_to(ps.p)  # aimed from the offset origin (see targeted)
        # the rest: the BSDF, or a relay rectangle's area (from the wall the occluder, from
        # the occluder the wall the cells light), one-sample MIS
        q = mi.Float(0.0)
        u_tech = sampler.next_1d(rest)
        uv = sampler.next_2d(rest)
        bs, _ = bsdf.sample(ctx, si, sampler.next_1d(rest), sampler.next_2d(rest), rest)
        d_rest = si.to_world(bs.wo)
        if dr.hint(self.occluder is not None, mode="scalar"):
            q = dr.select(in_wall | (si.shape == occ_ptr), RELAY_FRACTION, 0.0)
            relay = _choose_rectangle(in_wall, self.occluder, self.footprint)
            c, hu, hv = relay
            on_relay = c + (2.0 * uv.x - 1.0) * hu + (2.0 * uv.y - 1.0) * hv
            d_rest = dr.select(u_tech < q, dr.normalize(on_relay - si.p), d_rest)
        ray_b = si.spawn_ray(d_rest)
        nxt = mi.Ray3f(
            dr.select(to_cells, ray_a.o, ray_b.o),
            dr.select(to_cells, dr.normalize(ray_a.d), ray_b.d),
            dr.largest(mi.Float),
            si.time,
            si.wavelengths,
        )
        si_next = scene.ray_intersect(nxt, alive)
        valid = si_next.is_valid()
        # the cells' weight: BSDF x cos at v, cos at x / (dist^2 density p), if x is hit first;
        # the cosines along v -> x itself, not along the traced ray: its origin is lifted off
        # the wall by Mitsuba's offset (~1e-4 m), which read both cosines short by offset /
        # distance (0.27% of every wall -> cell step with the board 0.1 m away, 0.07% at 0.3 m)
        to_x = ps.p - si.p
        dir_x = dr.normalize(to_x)
        f_a = bsdf.eval(ctx, si, si.to_local(dir_x), to_cells)
        hit_a = valid & (si_next.shape == ptrs)
        cos_x = dr.abs(dr.dot(si_next.n, dir_x))
        g_a = dr.select(hit_a, cos_x / (dr.squared_norm(to_x) * pdf_a * p), 0.0)
        si_next.wi = dr.select(to_cells, si_next.to_local(-dir_x), si_next.wi)
        # the rest's weight: BSDF x cos / mixture density / (1 - p), off the cells' plane
        wo = si.to_local(nxt.d)
        density = (1.0 - q) * bsdf.pdf(ctx, si, wo, rest)
        if dr.hint(self.occluder is not None, mode="scalar"):
            density += q * _rectangle_density(relay, si.p, nxt.d)
        f_b = bsdf.eval(ctx, si, wo, rest)
        ok_b = valid & ~on_cells(si_next) & (density > 0.0)
        w_b = dr.select(ok_b, f_b / (dr.maximum(density, 1e-30) * dr.maximum(1.0 - p, 1e-30)), 0.0)
        beta *= dr.select(to_cells, f_a * g_a, w_b)
        alive &= dr.max(beta) > 0.0
        si = si_next
        depth += 1
    return visited + aovs if K else aovs
