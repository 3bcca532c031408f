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
OCCLUDER_NODES = 12  # occluder quadrature: OCCLUDER_NODES^2 Gauss-Legendre nodes
OCCLUDER_SUB = 2  # an occluder node's visibility: the mean over SUB^2 points of its patch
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
        "occluder_nodes": OCCLUDER_NODES,
        "occluder_sub": OCCLUDER_SUB,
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


@dataclass(frozen=True)
class Occluder:
    """The occluder's wall-facing side as quadrature nodes: ``x`` (O, 3), areas ``a`` (O,)."""

    x: np.ndarray
    a: np.ndarray
    albedo: float
    patch: np.ndarray  # (O, M, 3): M points spread over each node's patch (its visibility)

    @classmethod
    def of(
        cls, rect: Rectangle, albedo: float, n: int = OCCLUDER_NODES, sub: int = OCCLUDER_SUB
    ) -> Occluder:
        t, w = gauss_segment(-1.0, 1.0, n)
        x = rect.center + t[:, None, None] * rect.half_u + t[None, :, None] * rect.half_v
        area = 4 * np.linalg.norm(rect.half_u) * np.linalg.norm(rect.half_v)
        # node i's patch: the partition of [-1, 1] by the weights' cumulative sums (it holds
        # node i), the midpoints of sub equal parts of it
        edges = np.concatenate([[-1.0], -1.0 + np.cumsum(w)])
        q = edges[:-1, None] + np.diff(edges)[:, None] * ((np.arange(sub) + 0.5) / sub)
        pu, pv = q[:, None, :, None, None], q[None, :, None, :, None]
        patch = rect.center + pu * rect.half_u + pv * rect.half_v  # (n, n, sub, sub, 3)
        a = (np.outer(w, w) / 4 * area).reshape(-1)
        return cls(x.reshape(-1, 3), a, float(albedo), patch.reshape(n * n, sub * sub, 3))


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
            occ = Occluder.of(scene.occluder, scene.occluder_albedo)
            board = [scene.board]
            g_ow = transfer(occ.x, self.w, _OCC_NORMAL, WALL_NORMAL, board)  # (O, K)
            through = self._through_wall(g_cw, occ)  # (N, O)
            self.T_co = rho_w / math.pi * through * occ.a[None, :]  # (N, O)
            self.T_oc = rho_w / math.pi * through.T * self.a[None, :]  # (O, N)
            self.T_oo = rho_w / math.pi * (g_ow * self.dA) @ g_ow.T * occ.a[None, :]
            pts = np.asarray(spot_points, np.float64)
            L, S = pts.shape[:2]
            g_so = transfer(occ.x, pts.reshape(-1, 3), _OCC_NORMAL, WALL_NORMAL, board, occ.patch)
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
        board = [self.scene.board]
        g = transfer(occ.x, w.reshape(-1, 3), _OCC_NORMAL, WALL_NORMAL, board, occ.patch)
        return (g.reshape(-1, P, R) @ weights) * occ.a[:, None]

    def relay(self, view: np.ndarray, dE_o: np.ndarray) -> np.ndarray:
        """(L, P, ...) radiance W m^-2 sr^-1 that the occluder's extra irradiance dE_o
        (O, L, ...) sends to the wall points of ``view`` (O, P) (:meth:`occluder_view`)."""
        rho_w = self.scene.wall_albedo
        return rho_w / math.pi * self.d_o * np.moveaxis(np.tensordot(view, dE_o, (0, 0)), 0, 1)
