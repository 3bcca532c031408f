"""The light the three-bounce chain leaves out: radiosity between the wall, the lit cells and
the occluder (``transport.orders``).

Every surface is Lambertian; the wall is the plane z = 0, the cells face it, the occluder's
wall-facing side faces it, and the black board (the cells' plane) blocks occluder <-> wall and
spot <-> occluder lines. Cells never see the occluder and no plane sees itself, so every
exchange passes through the wall. With E the irradiance (W m^-2) at the cells' and the
occluder's quadrature nodes, per spot, and B = (rho f / pi) E their radiance::

    E = S + T D E,   T[n, m] = (rho_w / pi) sum_k G(k, n) dA_k G(m, k) a_m

S is the spot's direct irradiance, D = diag(rho f / pi) (rho_t f_j on cell nodes, rho_o on the
occluder's), G(a, b) = cos_a cos_b / |a - b|^2 with visibility, k the wall's quadrature nodes
(Gauss-Legendre panels, fine on the scale of the board's distance near it, graded outward)
and a_m the area of node m. A pixel reads the wall radiance the lit cells and the occluder
send it; the stack minus the same scene with every cell black (background subtraction, as
Mitsuba's ``path`` is compared) is, for the cells' nodes n::

    y[l, p] = sum_n kappa a_n f_n E_c[n, l] (G(n, p) + R[n, p])

kappa = (rho_w / pi)(rho_t / pi), R the relay cell -> wall -> occluder (-> wall ...) -> pixel.
``orders = 0`` is the three-bounce closed form (E_c = S_c, R = 0); ``orders = k`` keeps the
terms with at most k extra wall bounces (Mitsuba ``max_depth = 3 + 2 k``); ``orders = -1``
all of them, by eliminating the occluder once (f-independent) and solving the lit cells'
(I - C D_c) E_c = S'_c per target.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from nlos_render.errors import ConfigError
from nlos_render.scene.geometry import WALL_NORMAL, Rectangle, Scene

PANEL_ORDER = 4  # Gauss-Legendre nodes per wall panel axis
# the occluder's quadrature: n^2 Gauss-Legendre nodes, n from the board's distance to it
# (:func:`occluder_nodes`), each node's visibility the part of its patch outside the board's
# shadow, exact (:meth:`Occluder.hidden`; OCCLUDER_SUB^2 sample points of the patch only
# where the board is not wholly between a point and the occluder). The rule before (12^2
# nodes, 2^2 points) left the default scene's stacks 1.1e-4 of the light off, chi2 ~2.7
# against the protocol's camera noise (1.7 at 0.3 m): benchmarks/bench_occluder_quadrature.py
OCCLUDER_NODES = 12  # the fewest nodes a side
OCCLUDER_SPACING = 1 / 6  # the nodes' spacing at most this x the board's distance to it
OCCLUDER_MAX_NODES = 48
OCCLUDER_SUB = 8
HIDDEN_CHUNK = 4096  # points whose shadows on the occluder's patches are taken in one array
# the board's shadow (its integrand is smooth): Gauss-Legendre panels of SHADOW_ORDER^2 nodes,
# their sides SHADOW_SIDE x the wall's fine panels' (within 2.3e-5 of an adaptive quadrature a
# cell -> occluder pair at 0.1-0.5 m, at 0.39x the nodes of the wall's own rule: 1.8e-6)
SHADOW_ORDER = 5
SHADOW_SIDE = 2.0
SHADOW_CHUNK = 16  # occluder nodes whose board shadows are integrated in one array
FINE_FRACTION = 0.5  # fine wall panels: this fraction of the board's least distance
MARGIN = 4.0  # fine panels reach this many board distances past the board's footprint
GROWTH = 1.5  # panel growth factor outside the fine region
_OCC_NORMAL = -WALL_NORMAL  # the occluder side that faces the wall


def quadrature_meta() -> dict:
    """The radiosity system's quadrature, for meta.json and the basis cache's key (a change
    here changes every orders != 0 basis)."""
    return {
        "panel_order": PANEL_ORDER,
        "fine_fraction": FINE_FRACTION,
        "margin": MARGIN,
        "growth": GROWTH,
        "occluder_nodes": [OCCLUDER_NODES, OCCLUDER_MAX_NODES],
        "occluder_spacing": OCCLUDER_SPACING,
        "occluder_sub": OCCLUDER_SUB,
        "occluder_shadow": "exact",
        # the cells' kernel to the occluder: the whole wall minus the board's shadow
        "board_shadow": {"order": SHADOW_ORDER, "side": SHADOW_SIDE},
    }


@functools.cache
def _legendre(order: int) -> tuple[np.ndarray, np.ndarray]:
    return np.polynomial.legendre.leggauss(order)


def gauss_segment(lo: float, hi: float, order: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on [lo, hi]."""
    t, w = _legendre(order)
    half = 0.5 * (hi - lo)
    return lo + half * (t + 1.0), half * w


def graded_breaks(lo: float, hi: float, a: float, b: float, h: float) -> np.ndarray:
    """Panel breakpoints of [lo, hi]: steps of ``h`` over [a, b] (clipped), growing by GROWTH
    from there to the ends."""
    a, b = max(lo, min(a, hi)), min(hi, max(b, lo))
    n = max(1, math.ceil((b - a) / h))
    inner = list(np.linspace(a, b, n + 1)) if b > a else [a]
    left, step, x = [], h, inner[0]
    while x > lo + 1e-12:
        step *= GROWTH
        x = max(lo, x - step)
        left.append(x)
    right, step, x = [], h, inner[-1]
    while x < hi - 1e-12:
        step *= GROWTH
        x = min(hi, x + step)
        right.append(x)
    return np.array(left[::-1] + inner + right)


def wall_nodes(scene: Scene, heights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(K, 3) wall quadrature points and (K,) weights (m^2) over the wall rectangle: panels of
    FINE_FRACTION x the least node height over the board's footprint plus MARGIN x its greatest
    height, graded outward to the wall's edges."""
    hx, hy = scene.wall_half_size
    foot = scene.board.corners
    h = FINE_FRACTION * float(heights.min())
    m = MARGIN * float(heights.max())
    axes = []
    for i, half in enumerate((hx, hy)):
        br = graded_breaks(-half, half, foot[:, i].min() - m, foot[:, i].max() + m, h)
        parts = [gauss_segment(br[k], br[k + 1], PANEL_ORDER) for k in range(len(br) - 1)]
        axes.append((np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])))
    (x, wx), (y, wy) = axes
    pts = np.stack(np.broadcast_arrays(x[:, None], y[None, :], 0.0), axis=-1).reshape(-1, 3)
    return pts, (wx[:, None] * wy[None, :]).reshape(-1)


def board_shadow(
    board: Rectangle, o: np.ndarray, h: float, wall_half
) -> tuple[np.ndarray, np.ndarray]:
    """(Q, 3) points and (Q,) weights (m^2) of a quadrature over the board's shadow on the wall
    (z = 0) seen from the point ``o`` behind it (none where the board lies beyond o): its
    corners projected from o span a quadrilateral (a plane's central projection keeps straight
    edges), clipped to the wall
    (``wall_half`` (hx, hy) m): one quadrilateral, or where the clip left more corners a fan
    of degenerate ones (triangles), each mapped bilinearly from rectangles of sides <= ``h``
    (m) with SHADOW_ORDER^2 Gauss-Legendre nodes."""
    c = board.corners
    if np.all(c[:, 2] >= o[2]):  # the board lies beyond o: it casts no shadow from o
        return np.zeros((0, 3)), np.zeros(0)
    if np.any(c[:, 2] >= o[2]):
        raise ConfigError(
            "scene.occluder.center",
            f"z = {o[2]:g} m",
            f"the board reaches the occluder's plane (a corner at z = {c[:, 2].max():.4g} m)",
        )
    quad = o[:2] + (c[:, :2] - o[:2]) * (o[2] / (o[2] - c[:, 2]))[:, None]  # (4, 2)
    poly = _clip_to_box(quad, *wall_half)
    if len(poly) < 3:
        return np.zeros((0, 3)), np.zeros(0)
    fan = [np.stack([poly[0], poly[i], poly[i + 1], poly[i + 1]]) for i in range(1, len(poly) - 1)]
    quads = [poly] if len(poly) == 4 else fan
    parts = [_quad_rule(q, h) for q in quads]
    xy, w = np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])
    return np.column_stack([xy, np.zeros(len(xy))]), w


def _clip_to_box(poly: np.ndarray, hx: float, hy: float) -> np.ndarray:
    """The convex polygon ``poly`` (M, 2) (ordered) clipped to |x| <= hx, |y| <= hy
    (Sutherland-Hodgman), as (M', 2)."""
    for axis, sign in ((0, 1.0), (0, -1.0), (1, 1.0), (1, -1.0)):
        bound = (hx, hy)[axis]
        out = []
        for i, cur in enumerate(poly):
            prev = poly[i - 1]
            cur_in, prev_in = sign * cur[axis] <= bound, sign * prev[axis] <= bound
            if cur_in != prev_in:  # the edge prev -> cur crosses the line sign x = bound
                t = (sign * bound - prev[axis]) / (cur[axis] - prev[axis])
                out.append(prev + t * (cur - prev))
            if cur_in:
                out.append(cur)
        poly = np.array(out)
        if len(poly) == 0:
            break
    return poly


def _quad_rule(p: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """(Q, 2) points and (Q,) weights over the quadrilateral with corners ``p`` (4, 2) in order
    (two equal corners: a triangle), bilinearly mapped from a grid of rectangles (sides in the
    quadrilateral <= h) of SHADOW_ORDER^2 Gauss-Legendre nodes."""
    m = [
        max(1, math.ceil(max(np.linalg.norm(p[a1] - p[a0]), np.linalg.norm(p[b1] - p[b0])) / h))
        for (a0, a1), (b0, b1) in (((0, 1), (3, 2)), ((0, 3), (1, 2)))  # xi's sides, eta's
    ]
    shape, d_xi, d_eta, w = _bilinear_grid(*m)
    (ax, ay), (bx, by) = (d_xi @ p).T, (d_eta @ p).T
    return shape @ p, w * np.abs(ax * by - ay * bx)


@functools.cache
def _bilinear_grid(m_xi: int, m_eta: int):
    """The bilinear map's corner weights (Q, 4), their xi and eta derivatives (Q, 4) and the
    Gauss-Legendre weights (Q,) on [-1, 1]^2 split into m_xi x m_eta rectangles."""
    rules = []
    for m in (m_xi, m_eta):
        parts = [
            gauss_segment(-1 + 2 * k / m, -1 + 2 * (k + 1) / m, SHADOW_ORDER) for k in range(m)
        ]
        rules.append([np.concatenate([q[i] for q in parts]) for i in (0, 1)])
    (t_xi, w_xi), (t_eta, w_eta) = rules
    xi, eta = (a.reshape(-1, 1) for a in np.meshgrid(t_xi, t_eta, indexing="ij"))
    sx, sy = np.array([-1, 1, 1, -1]), np.array([-1, -1, 1, 1])  # the corners' (xi, eta)
    shape = (1 + sx * xi) * (1 + sy * eta) / 4
    return shape, sx * (1 + sy * eta) / 4, sy * (1 + sx * xi) / 4, np.outer(w_xi, w_eta).ravel()


def transfer(
    src: np.ndarray,
    dst: np.ndarray,
    n_src: np.ndarray,
    n_dst: np.ndarray,
    blockers=(),
    src_patch: np.ndarray | None = None,
) -> np.ndarray:
    """(S, D) G = cos_src cos_dst / r^2 between point sets (float64), 0 behind either surface
    or where a blocker (:class:`Rectangle`) cuts the segment; with ``src_patch`` (S, M, 3)
    points over each source node's patch, times the fraction of them whose segment to dst no
    blocker cuts (a blocker's shadow edge then cuts a node's patch partly, not the node
    wholly). Every quantity is a projection of the segments on a fixed vector, so only (S, D)
    arrays are formed."""
    along = _along(src, dst)
    # (S, D) arrays are the cost: each one formed once, then updated in place
    g = along(n_src)
    np.maximum(g, 0.0, out=g)  # cos at src, 0 behind it
    cd = along(n_dst)
    np.negative(cd, out=cd)
    g *= np.maximum(cd, 0.0, out=cd)  # cos at dst
    # |dst - src|^2 by one product (coordinates ~1 m, distances >= ~1 cm: no cancellation)
    r2 = np.add((dst * dst).sum(1)[None, :], (src * src).sum(1)[:, None])
    cross = src @ dst.T
    cross *= 2.0
    r2 -= cross
    r2 *= r2
    g /= r2
    if not blockers:
        return g
    points = src[:, None] if src_patch is None else src_patch  # the node itself: M = 1
    seen = np.zeros(g.shape)
    for m in range(points.shape[1]):
        p = np.ascontiguousarray(points[:, m])
        open_ = np.ones(g.shape, dtype=bool)
        for rect in blockers:
            open_ &= ~_crosses(p, dst, rect, _along(p, dst))
        seen += open_
    return g * (seen / points.shape[1])


def _along(src: np.ndarray, dst: np.ndarray):
    """v -> (S, D) (dst - src) . v."""
    return lambda v: (dst @ v)[None, :] - (src @ v)[:, None]


def _crosses(src, dst, rect: Rectangle, along) -> np.ndarray:
    """(S, D) bool: the open segment src -> dst crosses the rectangle."""
    n = rect.normal
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.divide(((rect.center - src) @ n)[:, None], along(n))  # the plane's crossing
        inside = t > 1e-9
        inside &= t < 1 - 1e-9
        for half in (rect.half_u, rect.half_v):  # |offset + t along . half| <= |half|^2
            k = half @ half
            u = along(half)
            u *= t
            u += ((src - rect.center) @ half)[:, None]
            inside &= np.abs(u, out=u) <= k
    return inside


def occluder_nodes(scene: Scene) -> int:
    """The occluder rule's nodes a side: their spacing at most OCCLUDER_SPACING x the board's
    least distance to the occluder's plane (the scale on which the board's shadow and the light
    the occluder relays vary there), within [OCCLUDER_NODES, OCCLUDER_MAX_NODES]. 12 in the
    attainable scene and at 0.3 m, 30 in the default one (0.1 m between board and occluder)."""
    occ = scene.occluder
    gap = float(np.min(np.abs((scene.board.corners - occ.center) @ occ.normal)))
    side = 2 * max(np.linalg.norm(occ.half_u), np.linalg.norm(occ.half_v))
    n = math.ceil(side / (OCCLUDER_SPACING * max(gap, 1e-9)) - 1e-9)
    return int(min(max(n, OCCLUDER_NODES), OCCLUDER_MAX_NODES))


@dataclass(frozen=True)
class Occluder:
    """The occluder's wall-facing side as quadrature nodes: ``x`` (O, 3), areas ``a`` (O,);
    node i * n + j is the patch [edges[i], edges[i+1]] x [edges[j], edges[j+1]] of ``rect``
    (in units of its half edges)."""

    x: np.ndarray
    a: np.ndarray
    albedo: float
    patch: np.ndarray  # (O, M, 3): M points spread over each node's patch (its visibility)
    rect: Rectangle
    edges: np.ndarray  # (n + 1,) the patches' bounds along half_u and along half_v, in [-1, 1]

    @classmethod
    def of(
        cls, rect: Rectangle, albedo: float, n: int | None = None, sub: int | None = None
    ) -> Occluder:
        """The nodes of ``rect``: n^2 (default OCCLUDER_NODES, read at the call), each with
        sub^2 visibility points (default OCCLUDER_SUB) for where no shadow is exact."""
        n = OCCLUDER_NODES if n is None else n
        sub = OCCLUDER_SUB if sub is None else sub
        t, w = gauss_segment(-1.0, 1.0, n)
        x = rect.center + t[:, None, None] * rect.half_u + t[None, :, None] * rect.half_v
        area = 4 * np.linalg.norm(rect.half_u) * np.linalg.norm(rect.half_v)
        # node i's patch: the partition of [-1, 1] by the weights' cumulative sums (it holds
        # node i), the midpoints of sub equal parts of it
        edges = np.concatenate([[-1.0], -1.0 + np.cumsum(w)])
        edges[-1] = 1.0
        q = edges[:-1, None] + np.diff(edges)[:, None] * ((np.arange(sub) + 0.5) / sub)
        pu, pv = q[:, None, :, None, None], q[None, :, None, :, None]
        patch = rect.center + pu * rect.half_u + pv * rect.half_v  # (n, n, sub, sub, 3)
        a = (np.outer(w, w) / 4 * area).reshape(-1)
        patch = patch.reshape(n * n, sub * sub, 3)
        return cls(x.reshape(-1, 3), a, float(albedo), patch, rect, edges)

    def hidden(self, dst: np.ndarray, blocker: Rectangle) -> np.ndarray | None:
        """(O, D) the fraction of each node's patch that ``blocker`` hides from the points
        ``dst`` (D, 3), exactly: the patch's area inside the blocker's shadow, its central
        projection from the point onto the occluder's plane (a convex quadrilateral). None
        unless the blocker lies wholly between every point and that plane."""
        r = self.rect
        n_o = r.normal
        corners = blocker.corners  # (4, 3)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = ((r.center - dst) @ n_o)[:, None] / ((corners[None] - dst[:, None]) @ n_o)
        if not np.all(np.isfinite(t) & (t > 1.0 + 1e-12)):
            return None
        q = dst[:, None] + t[..., None] * (corners[None] - dst[:, None]) - r.center  # (D, 4, 3)
        u = q @ r.half_u / (r.half_u @ r.half_u)  # (D, 4): the shadow's corners, in the
        v = q @ r.half_v / (r.half_v @ r.half_v)  # patches' units
        e = self.edges
        out = np.empty((len(e) - 1, len(e) - 1, len(dst)))
        for start in range(0, len(dst), HIDDEN_CHUNK):
            part = slice(start, start + HIDDEN_CHUNK)
            out[..., part] = _covered(u[part], v[part], e[:-1], e[1:])
        return np.clip(out.reshape(-1, len(dst)), 0.0, 1.0)


def _covered(u: np.ndarray, v: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(n, n, D) the fraction of each rectangle [lo[i], hi[i]] x [lo[j], hi[j]] that the
    convex quadrilateral with corners (u, v) (D, 4), in order, covers: Green's theorem,
    area = (oriented) sum over its edges of the integral of phi(u) dv over the rectangle's
    rows, phi(u) = clip(u, u0, u1) - u0, on each edge a linear u(v) integrated in closed form
    (no difference of large terms, so a nearly vertical edge loses nothing)."""
    u0, u1 = lo[:, None, None], hi[:, None, None]  # (n, 1, 1): the columns
    v0, v1 = lo[:, None], hi[:, None]  # (n, 1): the rows
    total = np.zeros((len(lo), len(lo), len(u)))
    for k in range(4):
        ua, va, ub, vb = u[:, k], v[:, k], u[:, (k + 1) % 4], v[:, (k + 1) % 4]
        dv = vb - va
        slope = np.divide(ub - ua, dv, out=np.zeros_like(dv), where=dv != 0)
        r0, r1 = np.clip(va, v0, v1), np.clip(vb, v0, v1)  # (n, D): the edge within each row
        a, b = ua + (r0 - va) * slope, ua + (r1 - va) * slope  # u at those ends
        lo_u, hi_u = np.minimum(a, b)[None], np.maximum(a, b)[None]  # (1, n, D)
        m1, m2 = np.clip(lo_u, u0, u1), np.clip(hi_u, u0, u1)  # (n, n, D)
        integral = (m2 - m1) * ((m1 + m2) / 2 - u0) + (u1 - u0) * (
            np.maximum(hi_u, u1) - np.maximum(lo_u, u1)
        )
        width = hi_u - lo_u
        mean = np.divide(integral, width, out=m1 - u0, where=width > 0)
        total += (r1 - r0)[None] * mean
    sign = np.sign(np.sum(u * np.roll(v, -1, axis=1) - np.roll(u, -1, axis=1) * v, axis=1))
    return total * sign / ((u1 - u0) * (v1 - v0)[None])


def occluder_transfer(occ: Occluder, dst: np.ndarray, n_dst, blocker: Rectangle) -> np.ndarray:
    """(O, D) G from the occluder's nodes to the points ``dst`` (D, 3) (normal ``n_dst``),
    each node's visibility the part of its patch that ``blocker`` does not hide: exact
    (:meth:`Occluder.hidden`), else the mean over the patch's sample points. The shadow's
    edge crosses the patches; sampled by 2 x 2 points a 12 x 12 rule left the default scene's
    stacks 1.1e-4 of the light off (chi2 ~2.7 against the protocol's camera noise)."""
    hidden = occ.hidden(dst, blocker)
    if hidden is None:
        return transfer(occ.x, dst, _OCC_NORMAL, n_dst, [blocker], occ.patch)
    g = transfer(occ.x, dst, _OCC_NORMAL, n_dst)
    g *= 1.0 - hidden
    return g


class WallExchange:
    """The f-independent parts of the radiosity system of a scene, at the cell nodes ``x``
    (N, 3) (world frame, m) with areas ``a`` (N,) m^2, for the spots' direct irradiance
    ``S_c`` (N, L) W m^-2 at those nodes. ``spot_points`` (L, S, 3) and ``spot_power``
    (L, S) W are the spots' quadrature (for the occluder's direct light)."""

    def __init__(self, scene: Scene, x, a, S_c, spot_points, spot_power):
        self.scene = scene
        self.x, self.a = np.asarray(x, np.float64), np.asarray(a, np.float64)
        self.S_c = np.asarray(S_c, np.float64)
        rho_w = scene.wall_albedo
        self.kappa = rho_w / math.pi * scene.target_albedo / math.pi
        heights = self.x @ WALL_NORMAL
        self.w, self.dA = wall_nodes(scene, heights)
        nt = scene.target_normal
        g_cw = transfer(self.x, self.w, nt, WALL_NORMAL)  # (N, K)
        self.T_cc = rho_w / math.pi * (g_cw * self.dA) @ g_cw.T * self.a[None, :]
        self._fine = FINE_FRACTION * float(heights.min())  # the wall panels' side near the board
        self.occluder = None
        # every order's source and cell coupling (below: through the occluder too)
        self.S_eff, self.C, self.PT = self.S_c, self.T_cc, None
        if scene.occluder is not None and scene.occluder_albedo > 0:
            occ = Occluder.of(scene.occluder, scene.occluder_albedo, occluder_nodes(scene))
            g_ow = occluder_transfer(occ, self.w, WALL_NORMAL, scene.board)  # (O, K)
            through = self._through_wall(g_cw, occ)  # (N, O)
            self.T_co = rho_w / math.pi * through * occ.a[None, :]  # (N, O)
            self.T_oc = rho_w / math.pi * through.T * self.a[None, :]  # (O, N)
            self.T_oo = rho_w / math.pi * (g_ow * self.dA) @ g_ow.T * occ.a[None, :]
            pts = np.asarray(spot_points, np.float64)
            L, S = pts.shape[:2]
            g_so = occluder_transfer(occ, pts.reshape(-1, 3), WALL_NORMAL, scene.board)
            g_so = g_so.T.reshape(L, S, -1)
            self.S_o = rho_w / math.pi * np.einsum("ls,lso->ol", spot_power, g_so)  # (O, L)
            self.d_o = occ.albedo / math.pi
            # every order through the occluder, eliminated once: P = (I - T_oo D_o)^-1; then
            # the cells' source and coupling with it, f-independent
            P = np.linalg.inv(np.eye(len(occ.a)) - self.T_oo * self.d_o)
            self.PT = P @ self.T_oc  # (O, N)
            self.S_eff = self.S_c + self.T_co @ (self.d_o * (P @ self.S_o))
            self.C = self.T_cc + self.T_co @ (self.d_o * self.PT)
            self.occluder = occ
        self._views: dict = {}

    def _through_wall(self, g_cw: np.ndarray, occ: Occluder) -> np.ndarray:
        """(N, O) sum_k G(n, k) dA_k G(k, o) V(k, o): cell node n to occluder node o through
        the wall, V the board's visibility. The whole wall's integral (no visibility) minus
        that over the board's shadow from o (:func:`board_shadow`): both integrands are
        smooth, where V's edge in the wall's panels is not (it left the occluder's light
        uncertain by ~0.5%)."""
        g_open = transfer(occ.x, self.w, _OCC_NORMAL, WALL_NORMAL)  # (O, K), nothing blocked
        out = (g_cw * self.dA) @ g_open.T
        nt = self.scene.target_normal
        rules = [
            board_shadow(self.scene.board, o, SHADOW_SIDE * self._fine, self.scene.wall_half_size)
            for o in occ.x
        ]
        for start in range(0, len(occ.x), SHADOW_CHUNK):  # the shadows of a chunk of nodes at once
            part = rules[start : start + SHADOW_CHUNK]
            q = np.concatenate([r[0] for r in part])
            owner = np.repeat(np.arange(len(part)), [len(r[1]) for r in part])
            # G(k, o) dA_k of each shadow node k in the column of its own occluder node o
            g_oq = transfer(occ.x[start : start + len(part)], q, _OCC_NORMAL, WALL_NORMAL)
            by_node = np.where(owner[:, None] == np.arange(len(part)), g_oq.T, 0.0)
            by_node *= np.concatenate([r[1] for r in part])[:, None]
            out[:, start : start + len(part)] -= transfer(self.x, q, nt, WALL_NORMAL) @ by_node
        return out

    # ------------------------------------------------------------------ per target
    def cell_irradiance(self, lit: np.ndarray, f: np.ndarray, orders: int):
        """(E_c (N', L) at the lit nodes ``lit`` (indices), dE_o (O, L) or None): the cells'
        irradiance with up to ``orders`` extra wall bounces (-1: all), and the occluder's
        irradiance minus its value with every cell black. ``f`` (N',) node values."""
        d_c = self.scene.target_albedo / math.pi * np.asarray(f, np.float64)
        if orders < 0:
            C = self.C[np.ix_(lit, lit)]
            E = np.linalg.solve(np.eye(len(lit)) - C * d_c[None, :], self.S_eff[lit])
            return E, None if self.PT is None else self.PT[:, lit] @ (d_c[:, None] * E)
        S, T_cc = self.S_c[lit], self.T_cc[np.ix_(lit, lit)]
        if self.occluder is None:
            E, term = S.copy(), S
            for _ in range(orders):
                term = T_cc @ (d_c[:, None] * term)
                E += term
            return E, None
        T_co, T_oc = self.T_co[lit], self.T_oc[:, lit]
        # the series term by term, with and without the cells (the background's own orders)
        E_c, E_o, term_c, term_o = S.copy(), self.S_o.copy(), S, self.S_o
        dark_o, dark = self.S_o.copy(), self.S_o
        for _ in range(orders):
            term_c, term_o = (
                T_cc @ (d_c[:, None] * term_c) + T_co @ (self.d_o * term_o),
                T_oc @ (d_c[:, None] * term_c) + self.T_oo @ (self.d_o * term_o),
            )
            dark = self.T_oo @ (self.d_o * dark)
            E_c, E_o, dark_o = E_c + term_c, E_o + term_o, dark_o + dark
        return E_c, E_o - dark_o

    def tangent(self, f: np.ndarray, Q: int) -> tuple[np.ndarray, np.ndarray]:
        """(E (N, L), dE (N, J, L)): every node's irradiance with every order for node values
        ``f`` (N,) (J cells of Q nodes each), and its derivative by each cell's value,
        dE[:, j] = M^-1 C (rho_t / pi) 1_j E with M = I - C D (one factorisation)."""
        from scipy.linalg import lu_factor, lu_solve

        N, L = self.S_eff.shape
        J = N // Q
        d_c = self.scene.target_albedo / math.pi
        lu = lu_factor(np.eye(N) - self.C * (d_c * np.asarray(f, np.float64))[None, :])
        E = lu_solve(lu, self.S_eff)
        rhs = d_c * np.einsum("njq,jql->njl", self.C.reshape(N, J, Q), E.reshape(J, Q, L))
        return E, lu_solve(lu, rhs.reshape(N, J * L)).reshape(N, J, L)

    def occluder_view(self, w: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """(O, P) a_o G(o, w) between the occluder's nodes and the wall points ``w``
        (P, R, 3) (pixel nodes, averaged with ``weights`` (R,)), the board blocking; kept
        for the next target with the same points."""
        key = (w.shape, w.reshape(-1)[:3].tobytes(), w.reshape(-1)[-3:].tobytes())
        if key not in self._views:
            self._views[key] = self._occluder_view(w, weights)
        return self._views[key]

    def _occluder_view(self, w: np.ndarray, weights: np.ndarray) -> np.ndarray:
        occ = self.occluder
        P, R = w.shape[:2]
        g = occluder_transfer(occ, w.reshape(-1, 3), WALL_NORMAL, self.scene.board)
        return (g.reshape(-1, P, R) @ weights) * occ.a[:, None]

    def relay(self, view: np.ndarray, dE_o: np.ndarray) -> np.ndarray:
        """(L, P, ...) radiance W m^-2 sr^-1 that the occluder's extra irradiance dE_o
        (O, L, ...) sends to the wall points of ``view`` (O, P) (:meth:`occluder_view`)."""
        rho_w = self.scene.wall_albedo
        return rho_w / math.pi * self.d_o * np.moveaxis(np.tensordot(view, dE_o, (0, 0)), 0, 1)
