"""Closed-form three-bounce transport A(l): spot -> target cell -> wall pixel, no occlusion.

``radiometric`` (DESIGN.md, the chain a path tracer must agree with), for spot point s, cell
point x (normal n_t), wall point w (normal n_w = +z)::

    L(w) = (rho_w/pi) (rho_t f/pi) (rho_w/pi) * sum_s E_s dA_s * cos_s cos_in / |x-s|^2
           * integral_cell cos_out cos_w / |w-x|^2 dx                       [W m^-2 sr^-1]

``paper`` (Eq. 1-6 verbatim), with D(a, b) = cos(angle(a-b, n_b)) / (K |a-b|^2) and the Phong
rho(a, b, c) = Ka + Kd cos(angle(a-b, n_b)) + Ks cos^gamma(angle(c-b, R)), R the mirror of
(a-b)/|a-b| about n_b::

    [A(l)]_ij = rho_w(x_j, w_i, p) D(x_j, w_i) rho_t(l, x_j, w_i) D(l, x_j) I(l) a_j

where p is the camera and I(l) the spot power (W). It drops the spot's and the cell's emission
cosines and adds a second incidence cosine through Kd: not the same function as radiometric.
Both clamp negative cosines to 0 (light cannot arrive from behind a surface).

``orders`` (radiometric form only) adds the light that bounces wall <-> board (and the
occluder) more often: ``orders`` extra wall bounces, or all of them (-1), by the radiosity
system of :mod:`nlos_render.transport.interreflection`. The stack is then no longer linear
in f: ``render(f)`` solves for its target, and ``basis()`` holds each cell's stack alone
(every order of a cell with itself), so y(f) = A f + the terms in pairs of lit cells.

Integrals are Gauss-Legendre tensor rules: ``cell_order``^2 nodes per cell, ``pixel_order``^2 per
pixel footprint (the pixel value is the footprint average), and the spot's own quadrature
(:meth:`SpotProfile.nodes`). The Lambertian terms factor as A[l, p, j] = sum_q Gin[j, l, q]
Gout[j, q, p], so the basis and the stack are batched matrix products over bounded pixel
chunks; the paper form's target specular lobe (Ks_t > 0) couples l and p and is evaluated
in full, chunk by chunk.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from nlos_render.config import ConfigError
from nlos_render.progress import Progress
from nlos_render.scene.geometry import WALL_NORMAL, Scene
from nlos_render.scene.spot import SpotProfile
from nlos_render.transport.interreflection import WallExchange, quadrature_meta
from nlos_render.transport.quadrature import gauss_square

OMITS = (
    "occlusion (the occluder, the board shadowing the wall)",
    "paths with more or fewer than three diffuse bounces",
    "direct light from the spot into the field of view (enters as background in the noise model)",
)
OMITS_WITH_ORDERS = (
    "the target's specular lobe in the wall <-> board exchange (diffuse albedo only)",
    "light that never meets a lit cell (removed by background subtraction)",
    "direct light from the spot into the field of view (enters as background in the noise model)",
)


@dataclass(frozen=True)
class Phong:
    """rho = Ka + Kd cos(in) + Ks cos(mirror, out)^gamma (paper Eq. 3)."""

    ka: float
    kd: float
    ks: float
    gamma: float


def _pow_clamped(c: torch.Tensor, gamma: float) -> torch.Tensor:
    """max(c, 0)^gamma without NaN for huge gamma; exact 0 for c <= 0."""
    return torch.where(
        c > 0,
        torch.exp(gamma * torch.log(c.clamp_min(1e-300 if c.dtype == torch.float64 else 1e-37))),
        torch.zeros_like(c),
    )


def pixel_order_for(cfg: DictConfig) -> int:
    """``transport.pixel_order=0``'s rule: 1 (the pixel centre) for an unbinned camera, 2 for a
    binned one (its value the mean of binning^2 sensor pixels: the centre is too far off)."""
    return 1 if int(cfg.scene.camera.binning) == 1 else 2


class AnalyticTransport:
    """The linear operator f (J,) -> y (L, H, W), radiance in W m^-2 sr^-1 (paper form: the
    paper's units, laser power times the Phong constants over K^2).

    ``basis()`` gives A as (L, H, W, J); ``render(f)`` gives A f without forming A;
    ``A_adjoint(y)`` gives A^T y; ``singular_values()`` the singular values of A (all spots
    stacked, and per spot), in float64.
    """

    def __init__(
        self,
        scene: Scene,
        spot: SpotProfile,
        *,
        form: str = "radiometric",
        dtype: str = "float32",
        cell_order: int = 2,
        pixel_order: int = 1,
        spot_order: int = 8,
        chunk_elements: int = 4_000_000,
        K: float = 1.0,
        target_phong=(0.0, 1.0, 0.0, 1.0),
        wall_phong=(0.0, 1.0, 0.0, 1.0),
        orders: int = 0,
    ):
        if form not in ("radiometric", "paper"):
            raise ConfigError("transport.form", form, "choose radiometric or paper")
        self.orders = _checked_orders(orders, form)
        _check_exchange_size(self.orders, scene.n_cells * cell_order**2)
        self._wall = None  # the WallExchange, built on first use
        self.scene, self.spot, self.form = scene, spot, form
        self.dtype = {"float32": torch.float32, "float64": torch.float64}[dtype]
        self.cell_order, self.pixel_order, self.spot_order = cell_order, pixel_order, spot_order
        self.chunk_elements = int(chunk_elements)
        self.K = float(K)
        self.target_phong, self.wall_phong = Phong(*target_phong), Phong(*wall_phong)
        # Work relative to the board centre: keeps float32 differences small at any range.
        self._origin = scene.board.center.copy()
        offsets, weights = gauss_square(cell_order)
        ax = scene.cell_axes
        self._x = (
            scene.cells[:, None, :] - self._origin + offsets[:, :1] * ax[0] + offsets[:, 1:] * ax[1]
        )  # (J, Q, 3) float64
        self._a = np.broadcast_to(weights * scene.cell_area, self._x.shape[:2])  # (J, Q) m^2
        self._pix_offsets, self._pix_weights = gauss_square(pixel_order)
        nodes = [spot.nodes(s, spot_order) for s in scene.spots]
        self._s = np.stack([n.points for n in nodes]) - self._origin  # (L, S, 3)
        self._omega = np.stack([n.weights for n in nodes])  # (L, S) W
        self._gin = self._incoming()  # (J, L, Q) float64, scale folded in

    @classmethod
    def from_config(
        cls, cfg: DictConfig, scene: Scene | None = None, **overrides
    ) -> AnalyticTransport:
        """The transport of a render config; ``overrides`` replace ``cfg.transport`` values
        (e.g. ``dtype="float64"``)."""
        t = {**OmegaConf.to_container(cfg.transport), **overrides}
        t["pixel_order"] = t.get("pixel_order") or pixel_order_for(cfg)
        keys = ("form", "dtype", "cell_order", "pixel_order", "spot_order", "chunk_elements", "K")
        keys += ("orders",)
        return cls(
            scene or Scene.from_config(cfg),
            SpotProfile.from_config(cfg.scene.laser),
            **{k: t[k] for k in keys},
            target_phong=tuple(t["target_phong"]),
            wall_phong=tuple(t["wall_phong"]),
        )

    # ------------------------------------------------------------------ shapes
    @property
    def shape(self) -> tuple[int, int, int, int]:
        """(L, H, W, J)."""
        return (self.scene.n_spots, *self.scene.shape, self.scene.n_cells)

    @property
    def separable(self) -> bool:
        """No target specular lobe: A factors into incoming x outgoing kernels."""
        return self._target_lobe()[0] == 0.0

    def _target_lobe(self) -> tuple[float, float]:
        """(weight, exponent) of the target's specular lobe: radiometric, the normalised Phong
        ``specular (gamma + 2) / (2 pi)`` of the scene (sr^-1); paper, the config's Ks and gamma."""
        if self.form == "radiometric":
            sc = self.scene
            n = sc.target_shininess
            return sc.target_specular * (n + 2.0) / (2.0 * np.pi), n
        return self.target_phong.ks, self.target_phong.gamma

    # ------------------------------------------------------------------ kernels
    def _incoming(self) -> np.ndarray:
        """Gin[j, l, q] = C * a_jq * sum_s omega_ls g_in(s, x_jq) in float64 (separable part),
        computed over chunks of cells so temporaries stay within ``chunk_elements``."""
        J, Q = self._x.shape[:2]
        L, S = self._omega.shape
        step = max(1, self.chunk_elements // (L * S * Q * 3))
        return np.concatenate([self._incoming_cells(slice(j, j + step)) for j in range(0, J, step)])

    def _incoming_cells(self, cells: slice) -> np.ndarray:
        sc = self.scene
        x = self._x[cells]
        d = x[:, None, None, :, :] - self._s[None, :, :, None, :]  # (J', L, S, Q, 3) s->x
        r2 = (d * d).sum(-1)
        cos_in_r = np.maximum(-(d @ sc.target_normal), 0.0)  # n_t . (s - x) = cos_in * r
        if self.form == "radiometric":
            cos_s_r = np.maximum(d @ WALL_NORMAL, 0.0)
            g = cos_s_r * cos_in_r / r2**2
            c = sc.wall_albedo**2 * sc.target_albedo / np.pi**3
        else:
            cos_in = cos_in_r / np.sqrt(r2)
            ph = self.target_phong
            g = (ph.ka + ph.kd * cos_in) * cos_in / (self.K * r2)
            c = 1.0
        gin = np.einsum("ls,jlsq->jlq", self._omega, g) * self._a[cells, None, :]
        return c * gin

    def _wall_points(self, start: int, stop: int) -> np.ndarray:
        """(Pc, R, 3) pixel quadrature points for flat pixel indices [start, stop)."""
        sc = self.scene
        idx = np.arange(start, stop)
        r, c = np.divmod(idx, sc.shape[1])
        u = c[:, None] + 0.5 + self._pix_offsets[None, :, 0]
        v = r[:, None] + 0.5 + self._pix_offsets[None, :, 1]
        return sc.pixel_origin - self._origin + u[..., None] * sc.du + v[..., None] * sc.dv

    def _outgoing(self, w: np.ndarray, mean: bool = True) -> torch.Tensor:
        """Gout[j, q, p] (J, Q, Pc), averaged over the pixel nodes unless ``mean=False``
        ((J, Q, Pc, R))."""
        # Component-wise arithmetic on (J, Q, Pc, R) arrays: no (..., 3) temporaries.
        x = torch.as_tensor(self._x, dtype=self.dtype)[:, :, None, None, :]
        wt = torch.as_tensor(w, dtype=self.dtype)[None, None]
        dx, dy, dz = (wt[..., i] - x[..., i] for i in range(3))  # x -> w
        r2 = dx * dx + dy * dy + dz * dz
        nt = [float(v) for v in self.scene.target_normal]
        cos_w_r = (-dz).clamp_min_(0.0)  # n_w . (x - w)
        if self.form == "radiometric":
            cos_out_r = (nt[0] * dx + nt[1] * dy + nt[2] * dz).clamp_min_(0.0)
            g = cos_out_r.mul_(cos_w_r).div_(r2.square_())
        else:
            r = r2.sqrt()
            cos_w = cos_w_r / r
            ph = self.wall_phong
            rho = ph.ka + ph.kd * cos_w
            if ph.ks > 0:
                p = self.scene.camera_position - self._origin
                view = p - w  # float64, (Pc, R, 3)
                view = torch.as_tensor(
                    view / np.linalg.norm(view, axis=-1, keepdims=True), dtype=self.dtype
                )
                # mirror of u = (x - w)/r about n_w = +z is (-ux, -uy, uz)
                cos_mirror = (dx * view[..., 0] + dy * view[..., 1] - dz * view[..., 2]) / r
                rho = rho + ph.ks * _pow_clamped(cos_mirror, ph.gamma)
            g = rho * cos_w / (self.K * r2)
        if not mean:
            return g
        return g @ torch.as_tensor(self._pix_weights, dtype=self.dtype)

    def _specular_block(self, w: np.ndarray, f: np.ndarray | None = None) -> torch.Tensor:
        """The target's specular lobe (couples spot and pixel): (L, Pc, J) block, or (L, Pc)
        contracted with f. Radiometric: the wall's rho_w/pi at w and the spot radiance
        rho_w E/pi with its emission cosine; paper: D(l, x) and Ks_t as in Eq. 6."""
        sc = self.scene
        ks, gamma = self._target_lobe()
        sn = sc.target_normal
        d = self._x[:, None, None, :, :] - self._s[None, :, :, None, :]  # (J, L, S, Q, 3) s->x
        r = np.linalg.norm(d, axis=-1)
        u = -d / r[..., None]  # x -> s
        cos_in = np.maximum(u @ sn, 0.0)
        mirror = 2.0 * cos_in[..., None] * sn - u  # (J, L, S, Q, 3)
        if self.form == "radiometric":
            coef = ks * sc.wall_albedo**2 / np.pi**2 * np.maximum(d @ WALL_NORMAL, 0.0) / r
        else:
            coef = ks / self.K
        amp = coef * self._omega[None, :, :, None] * cos_in / r**2 * self._a[:, None, None, :]
        amp_t = torch.as_tensor(amp, dtype=self.dtype)
        mirror_t = torch.as_tensor(mirror, dtype=self.dtype)
        gout = self._outgoing(w, mean=False)  # (J, Q, Pc, R)
        x = torch.as_tensor(self._x, dtype=self.dtype)[:, :, None, None, :]
        v = torch.as_tensor(w, dtype=self.dtype)[None, None] - x
        v = v / v.norm(dim=-1, keepdim=True)  # (J, Q, Pc, R, 3) x -> w
        cosm = torch.einsum("jlsqk,jqprk->jlsqpr", mirror_t, v)
        lobe = _pow_clamped(cosm, gamma)
        pw = torch.as_tensor(self._pix_weights, dtype=self.dtype)
        block = torch.einsum("jlsq,jlsqpr,jqpr,r->lpj", amp_t, lobe, gout, pw)
        if f is None:
            return block
        return block @ torch.as_tensor(f, dtype=self.dtype)

    def _pixel_chunks(self, per_pixel: int) -> Iterator[tuple[int, int]]:
        n_pix = self.scene.shape[0] * self.scene.shape[1]
        step = max(1, self.chunk_elements // max(per_pixel, 1))
        for start in range(0, n_pix, step):
            yield start, min(n_pix, start + step)

    def _per_pixel(self) -> int:
        J, Q = self._x.shape[:2]
        L, S = self._omega.shape
        R = len(self._pix_weights)
        n = max(J * Q * R, L * J)
        if not self.separable:
            n = max(n, J * L * S * Q * R)
        return n

    # ------------------------------------------------------------------ the operator
    def blocks(self) -> Iterator[tuple[int, int, torch.Tensor]]:
        """Yield (start, stop, A_block) with A_block (L, stop - start, J) over flat pixels."""
        gin, relay = self._gin, None
        if self.orders:
            gin, relay = self._cells_alone()
        gin = torch.as_tensor(gin, dtype=self.dtype)  # (J, L, Q)
        for start, stop in self._pixel_chunks(self._per_pixel()):
            w = self._wall_points(start, stop)
            block = torch.bmm(gin, self._outgoing(w)).permute(1, 2, 0)  # (L, Pc, J)
            if not self.separable:
                block = block + self._specular_block(w)
            if relay is not None:  # (O, L, J) -> (L, Pc, J)
                view = self._wall.occluder_view(self._abs(w), self._pix_weights)
                block = block + torch.as_tensor(self._wall.relay(view, relay), dtype=self.dtype)
            yield start, stop, block

    def basis(self) -> torch.Tensor:
        """A as (L, H, W, J), one column per cell per spot."""
        L, H, W, J = self.shape
        out = torch.empty((L, H * W, J), dtype=self.dtype)
        peak = 0.0
        with Progress(H * W, "analytic basis", unit="px") as bar:
            for start, stop, block in self.blocks():
                out[:, start:stop] = block
                peak = _max_nan(peak, _peak(block))
                bar.update(stop - start)
        return self._checked(out.view(L, H, W, J), peak)

    def render(self, f) -> torch.Tensor:
        """y = A f as (L, H, W) without forming A; f (J,) or (rows, cols)."""
        f = np.asarray(f, dtype=np.float64).reshape(-1)
        L, H, W, J = self.shape
        if f.shape != (J,):
            raise ValueError(f"f has {f.size} values, the board has {J} cells")
        on = np.flatnonzero(f)
        y = torch.zeros((L, H * W), dtype=self.dtype)
        if on.size == 0:
            return y.view(L, H, W)
        sub = _Subset(self, on)
        gin, dE_o = self._gin[on], None
        if self.orders:
            gin, dE_o = self.lit_nodes(on, f[on])
        gin = torch.as_tensor(gin * f[on, None, None], dtype=self.dtype)  # (J', L, Q)
        for start, stop in sub._pixel_chunks(sub._per_pixel()):
            w = self._wall_points(start, stop)
            # One small product per cell, then a sum over cells in a fixed order: bitwise the
            # same for any thread count (a single GEMM over J'Q would split its reduction).
            y[:, start:stop] = torch.bmm(gin, sub._outgoing(w)).sum(0)
            if not self.separable:
                y[:, start:stop] += sub._specular_block(w, f[on])
            if dE_o is not None:
                view = self._wall.occluder_view(self._abs(w), self._pix_weights)
                y[:, start:stop] += torch.as_tensor(self._wall.relay(view, dE_o), dtype=self.dtype)
        return self._checked(y.view(L, H, W), _peak(y))

    A = render

    # ------------------------------------------------------------------ interreflection
    def _abs(self, w: np.ndarray) -> np.ndarray:
        return w + self._origin

    def exchange(self) -> WallExchange:
        """The scene's radiosity system at this transport's cell nodes (built once)."""
        if self._wall is None:
            J, Q = self._x.shape[:2]
            L = self.scene.n_spots
            kappa = self.scene.wall_albedo * self.scene.target_albedo / np.pi**2
            a = self._a.reshape(-1)
            gin = self._gin.transpose(0, 2, 1).reshape(J * Q, L)
            S = gin / (kappa * a[:, None]) if kappa > 0 else np.zeros_like(gin)
            self._wall = WallExchange(
                self.scene,
                (self._x + self._origin).reshape(-1, 3),
                a,
                S,
                self._s + self._origin,
                self._omega,
            )
        return self._wall

    @property
    def cell_nodes(self) -> int:
        """Q, the quadrature nodes per cell (node n = j Q + q)."""
        return int(self._x.shape[1])

    def nodes_of(self, cells: np.ndarray) -> np.ndarray:
        """The quadrature node indices (n = j Q + q) of ``cells``, cell by cell."""
        Q = self.cell_nodes
        return (np.asarray(cells)[:, None] * Q + np.arange(Q)).reshape(-1)

    def node_kernel(self) -> np.ndarray:
        """K (N, P) float64: a pixel's radiance per unit weight kappa a_n f_n E_c[n] of cell
        node n, G(n, p) pixel-averaged plus the relay through the occluder (every order;
        radiosity_factors.py)."""
        J, Q = self._x.shape[:2]
        ex = self.exchange()
        t64 = self if self.dtype == torch.float64 else self._as_float64()
        n_pix = self.scene.shape[0] * self.scene.shape[1]
        K = np.empty((J * Q, n_pix))
        for start, stop in self._pixel_chunks(self._per_pixel()):
            w = self._wall_points(start, stop)
            K[:, start:stop] = t64._outgoing(w).numpy().reshape(J * Q, -1)
            if ex.occluder is not None:
                view = ex.occluder_view(self._abs(w), self._pix_weights)  # (O, Pc)
                relay = ex.d_o * (ex.PT.T @ view) / ex.a[:, None]
                K[:, start:stop] += relay
        return K

    def lit_nodes(self, cells: np.ndarray, values: np.ndarray):
        """(gin (J', L, Q) of the lit ``cells`` with the interreflected light, dE_o (O, L)
        or None) for the target with ``values`` (J',) on those cells (0 elsewhere)."""
        ex = self.exchange()
        Q, nodes = self.cell_nodes, self.nodes_of(cells)
        E, dE_o = ex.cell_irradiance(nodes, np.repeat(values, Q), self.orders)
        g = ex.kappa * ex.a[nodes, None] * E  # (J'Q, L)
        return g.reshape(len(cells), Q, -1).transpose(0, 2, 1), dE_o

    def _cells_alone(self):
        """(gin (J, L, Q), relay (O, L, J) or None): every cell lit alone (value 1)."""
        parts = [self.lit_nodes(np.array([j]), np.ones(1)) for j in range(self.scene.n_cells)]
        gin = np.concatenate([p[0] for p in parts])
        relay = None if parts[0][1] is None else np.stack([p[1] for p in parts], axis=-1)
        return gin, relay

    def A_adjoint(self, y) -> torch.Tensor:
        """A^T y as (J,); y (L, H, W)."""
        L, H, W, J = self.shape
        y = torch.as_tensor(y, dtype=self.dtype).reshape(L, H * W)
        out = torch.zeros(J, dtype=self.dtype)
        for start, stop, block in self.blocks():
            out += torch.einsum("lpj,lp->j", block, y[:, start:stop])
        return out

    def singular_values(self) -> dict:
        """Singular values of A in float64 by chunked QR (no Gram matrix, which would square the
        condition number): {"all": (J,), "per_spot": (L, J)}, descending."""
        t64 = self if self.dtype == torch.float64 else self._as_float64()
        J = self.scene.n_cells
        r_spot = [np.zeros((0, J)) for _ in range(self.scene.n_spots)]
        for _, _, block in t64.blocks():
            b = block.numpy()
            for l in range(len(r_spot)):
                r_spot[l] = np.linalg.qr(np.vstack([r_spot[l], b[l]]), mode="r")
        per_spot = np.stack([np.linalg.svd(r, compute_uv=False) for r in r_spot])
        r_all = np.linalg.qr(np.vstack(r_spot), mode="r")
        return {"all": np.linalg.svd(r_all, compute_uv=False), "per_spot": per_spot}

    def with_orders(self, orders: int) -> AnalyticTransport:
        """This transport with ``transport.orders`` replaced, sharing its radiosity system (and
        every other kernel): one system serves every truncation of the series."""
        orders = _checked_orders(orders, self.form)
        self.exchange()
        clone = object.__new__(AnalyticTransport)
        clone.__dict__.update(self.__dict__)
        clone.orders = orders
        return clone

    def _as_float64(self) -> AnalyticTransport:
        clone = object.__new__(AnalyticTransport)
        clone.__dict__.update(self.__dict__)
        clone.dtype = torch.float64
        return clone

    def _checked(self, out: torch.Tensor, peak: float) -> torch.Tensor:
        """No silent overflow or underflow: the scale (laser power x albedos) must be a normal
        number of the working dtype with full precision, and ``peak`` (max |out|) finite."""
        info = torch.finfo(self.dtype)
        scale = float(self._gin.max())
        if not (np.isfinite(peak) and scale < info.max):
            raise ConfigError(
                "scene.laser.power",
                self.spot.power,
                f"the stack overflows {info.dtype}; use transport.dtype=float64",
            )
        if 0.0 < scale < info.tiny / info.eps or 0.0 < peak < info.tiny / info.eps:
            raise ConfigError(
                "scene.laser.power",
                self.spot.power,
                f"the stack underflows {info.dtype} (peak {peak:.3g}); use transport.dtype=float64",
            )
        return out

    def to_meta(self) -> dict:
        return {
            "kind": "analytic",
            "form": self.form,
            "dtype": str(self.dtype).replace("torch.", ""),
            "cell_order": self.cell_order,
            "pixel_order": self.pixel_order,
            "spot_order": self.spot_order,
            "K": self.K,
            "target_phong": vars(self.target_phong),
            "wall_phong": vars(self.wall_phong),
            "orders": self.orders,
            "omits": list(OMITS_WITH_ORDERS if self.orders else OMITS),
        } | ({"radiosity_quadrature": quadrature_meta()} if self.orders else {})


def _checked_orders(orders: int, form: str) -> int:
    """``transport.orders`` as an int, or a ConfigError naming it."""
    if orders < -1 or (orders and form != "radiometric"):
        raise ConfigError(
            "transport.orders", orders, "use 0, k >= 1 or -1 (all); only the radiometric form"
        )
    return int(orders)


# The radiosity exchange couples every cell node with every other: (N, N) float64 matrices,
# a few alive at once. 16384 nodes (64 x 64 cells at cell_order 2) is 2 GiB a matrix.
MAX_EXCHANGE_NODES = 16384


def _check_exchange_size(orders: int, nodes: int) -> None:
    """A ConfigError naming ``transport.orders`` where every order would need an exchange of
    more than MAX_EXCHANGE_NODES cell nodes (before any memory is taken)."""
    if orders and nodes > MAX_EXCHANGE_NODES:
        raise ConfigError(
            "transport.orders",
            orders,
            f"the interreflection couples all {nodes} cell nodes ({nodes**2 * 8 / 2**30:.0f} GiB "
            f"a matrix), at most {MAX_EXCHANGE_NODES}: use fewer scene.target.cells, a lower "
            "transport.cell_order, or transport.orders=0 (three bounces)",
        )


def _peak(t: torch.Tensor) -> float:
    """max |t| in one pass; NaN or inf if t holds any."""
    lo, hi = torch.aminmax(t)
    return max(-float(lo), float(hi))


def _max_nan(a: float, b: float) -> float:
    """max that keeps NaN and inf (Python's max drops a NaN second argument)."""
    return b if not np.isfinite(b) or b > a else a


class _Subset(AnalyticTransport):
    """A view of a transport restricted to some cells (used by ``render`` to skip f_j = 0)."""

    def __init__(self, parent: AnalyticTransport, cells: np.ndarray):  # noqa: D107
        self.__dict__.update(parent.__dict__)
        self._x = parent._x[cells]
        self._a = parent._a[cells]
        self._gin = parent._gin[cells]
