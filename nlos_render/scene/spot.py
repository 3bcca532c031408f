"""The laser spot's irradiance footprint on the wall.

``diffraction``: a collimated Gaussian beam (1/e^2 waist radius ``w0`` at the scanner, wavelength
``lam``) clipped by the scanner's circular aperture (radius ``a``) and propagated a distance ``z``
with the Fresnel (paraxial) diffraction integral, written as a Hankel transform::

    U(rho) = (k / z) * | int_0^a exp(-r^2/w0^2) exp(i k r^2 / 2z) J0(k r rho / z) r dr |
    I(rho) = I0 * U(rho)^2,   I0 = 2 P / (pi w0^2)          [W m^-2, in the beam's cross-section]

For a >> w0 this is exactly the Gaussian beam w(z) = w0 sqrt(1 + (z/zR)^2); for a << w0 it is the
Fresnel/Airy pattern of the aperture; in between it is both, rings included. The power through
the aperture is T P with T = 1 - exp(-2 a^2 / w0^2), and propagation conserves it.
On the wall the cross-section is stretched by 1/cos(theta) along the plane of incidence and the
irradiance is E(s) = I(rho(s)) cos(theta), so that it integrates to T P over the wall.
``point``: a delta of power T P at the spot centre (the cheap model).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
from scipy.special import j0, j1

from nlos_render.scene.geometry import WALL_NORMAL
from nlos_render.transport.quadrature import gauss_legendre

# Gauss-Legendre nodes per radian of the Fresnel integrand's phase (2 resolves it to <1e-6).
NODES_PER_RADIAN = 2.0 / np.pi
_NODES: dict[tuple, SpotNodes] = {}  # SpotProfile.nodes by the profile's values, spot, order


@dataclass(frozen=True)
class SpotNodes:
    """Quadrature of one spot: ``points`` (S, 3) on the wall, ``weights`` (S,) in W."""

    points: np.ndarray
    weights: np.ndarray


@dataclass(frozen=True)
class SpotProfile:
    kind: str  # "diffraction" | "point"
    power: float  # W
    wavelength: float  # m
    waist_radius: float  # m (1/e^2)
    aperture_radius: float  # m
    laser_position: np.ndarray  # (3,)
    window: float = 3.0  # quadrature window half-width in units of radius(z)

    @classmethod
    def from_config(cls, laser_cfg) -> SpotProfile:
        return cls(
            kind=str(laser_cfg.profile),
            power=float(laser_cfg.power),
            wavelength=float(laser_cfg.wavelength),
            waist_radius=float(laser_cfg.waist_radius),
            aperture_radius=0.5 * float(laser_cfg.aperture_diameter),
            laser_position=np.array([float(v) for v in laser_cfg.position]),
            window=float(laser_cfg.spot_window),
        )

    # ---------------------------------------------------------------- beam cross-section
    @property
    def transmission(self) -> float:
        """Fraction of the laser power passing the aperture."""
        return float(-np.expm1(-2.0 * (self.aperture_radius / self.waist_radius) ** 2))

    def radius(self, z: float) -> float:
        """Effective 1/e^2 radius at range z (m): Gaussian radius and Airy core in quadrature."""
        w0, lam, a = self.waist_radius, self.wavelength, self.aperture_radius
        z_r = np.pi * w0**2 / lam
        gauss = w0 * np.sqrt(1.0 + (z / z_r) ** 2)
        airy = 0.82 * lam * z / (2.0 * a)  # 1/e^2 radius of the Airy core
        return float(np.sqrt(gauss**2 + airy**2))

    def halo_radius(self, z: float) -> float:
        """Beyond this distance from the axis (m) the edge-diffraction asymptote is used."""
        return max(8.0 * self.radius(z), 20.0 * self.aperture_radius)

    def beam_intensity(self, rho: np.ndarray, z: float) -> np.ndarray:
        """I(rho) in W m^-2 across the beam at range z; rho (...,) in m.

        Within :meth:`halo_radius` the Fresnel integral is evaluated (tabulated finely enough
        to resolve the rings when many points are asked for); beyond it, the aperture-edge
        term of its asymptotic expansion (integration by parts; relative error O(a / rho)):
        I0 exp(-2 a^2/w0^2) a^2 J1(k a rho / z)^2 / rho^2, the halo of a clipped beam.
        """
        rho = np.asarray(rho, dtype=np.float64)
        flat = rho.reshape(-1)
        out = np.empty(flat.shape)
        far = flat > self.halo_radius(z)
        out[far] = self._edge_halo(flat[far], z)
        near = flat[~far]
        ring = self.wavelength * z / (2.0 * self.aperture_radius)
        step = min(self.radius(z), ring) / 100.0  # linear interpolation error ~1e-5
        lo, hi = float(near.min(initial=0.0)), float(near.max(initial=0.0))
        n_table = int(np.ceil((hi - lo) / step)) + 2
        if 4 * n_table < near.size:
            table = np.linspace(lo, hi + step, n_table)
            out[~far] = np.interp(near, table, self._fresnel(table, z))
        else:
            out[~far] = self._fresnel(near, z)
        return out.reshape(rho.shape)

    def _i0(self) -> float:
        return 2.0 * self.power / (np.pi * self.waist_radius**2)

    def _edge_halo(self, rho: np.ndarray, z: float) -> np.ndarray:
        a, w0 = self.aperture_radius, self.waist_radius
        k = 2.0 * np.pi / self.wavelength
        edge = np.exp(-2.0 * (a / w0) ** 2) * a**2
        return self._i0() * edge * j1(k * a * rho / z) ** 2 / rho**2

    def _fresnel(self, rho: np.ndarray, z: float) -> np.ndarray:
        """The Fresnel-Hankel integral by Gauss-Legendre, (N,) -> (N,) W m^-2."""
        k = 2.0 * np.pi / self.wavelength
        a, w0 = self.aperture_radius, self.waist_radius
        r_max = min(a, 6.0 * w0)  # beyond 6 w0 the field is below exp(-36)
        rho_max = float(np.max(rho, initial=0.0))
        phase = k * r_max**2 / (2.0 * z) + k * r_max * rho_max / z
        n = int(min(20000, 64 + 2.0 * NODES_PER_RADIAN * phase))
        n = 32 * -(-n // 32)  # round up: few distinct rules, each cached
        x, wq = gauss_legendre(n)
        r = 0.5 * r_max * (x + 1.0)
        wr = 0.5 * r_max * wq * r * np.exp(-((r / w0) ** 2)) * np.exp(1j * k * r**2 / (2.0 * z))
        out = np.empty(rho.shape)
        step = max(1, 4_000_000 // n)
        for i in range(0, rho.size, step):
            field = j0((k / z) * np.outer(rho[i : i + step], r)) @ wr
            out[i : i + step] = (k / z) ** 2 * np.abs(field) ** 2
        return self._i0() * out

    # ---------------------------------------------------------------- on the wall
    def _frame(self, spot: np.ndarray):
        """Beam direction d (3,), its range z, and transverse axes b1 (in the plane of
        incidence), b2 (along the wall)."""
        d = spot - self.laser_position
        z = float(np.linalg.norm(d))
        d = d / z
        b2 = np.cross(d, WALL_NORMAL)
        if np.linalg.norm(b2) < 1e-12:
            b2 = np.array([0.0, 1.0, 0.0])
        b2 /= np.linalg.norm(b2)
        b1 = np.cross(b2, d)
        return d, z, b1, b2

    def irradiance(self, spot: np.ndarray, points: np.ndarray) -> np.ndarray:
        """E (N,) in W m^-2 on the wall at ``points`` (N, 3) for the spot centred at ``spot``."""
        if self.kind == "point":
            return np.zeros(len(points))
        d, z, _, _ = self._frame(spot)
        delta = points - spot
        along = delta @ d
        rho = np.sqrt(np.maximum((delta * delta).sum(-1) - along**2, 0.0))
        cos_theta = abs(d @ WALL_NORMAL)
        return self.beam_intensity(rho, z) * cos_theta

    def nodes(self, spot: np.ndarray, order: int) -> SpotNodes:
        """Quadrature nodes on the wall: ``order`` radii times ``2 * order`` angles in the
        beam's cross-section, projected along the beam onto the wall. The radii are
        Gauss-Legendre nodes in the encircled power (not in the radius), so every order carries
        exactly the power inside the window; the weights are W. Read-only arrays, cached by
        the profile's values, the spot and the order (a scene moved board by board, as
        self-calibration builds them, keeps its spots: the Fresnel integral is done once)."""
        spot = np.asarray(spot, dtype=np.float64)
        values = (getattr(self, field.name) for field in fields(self))  # every field: a new
        # one cannot be left out of the key
        key = (
            *(tuple(np.ravel(v).tolist()) if isinstance(v, np.ndarray) else v for v in values),
            tuple(float(v) for v in spot),
            int(order),
        )
        hit = _NODES.get(key)
        if hit is None:
            hit = self._nodes(spot, order)
            for a in (hit.points, hit.weights):
                a.setflags(write=False)
            if len(_NODES) >= 4096:  # a long sweep over lasers: start again
                _NODES.clear()
            _NODES[key] = hit
        return hit

    def _nodes(self, spot: np.ndarray, order: int) -> SpotNodes:
        if self.kind == "point":
            return SpotNodes(spot[None, :].copy(), np.array([self.power * self.transmission]))
        d, z, b1, b2 = self._frame(spot)
        rho_max = self.window * self.radius(z)
        table = np.linspace(0.0, rho_max, 1025)
        density = 2.0 * np.pi * table * self.beam_intensity(table, z)
        encircled = np.concatenate(
            [[0.0], np.cumsum(0.5 * (density[1:] + density[:-1]) * np.diff(table))]
        )
        x, wq = gauss_legendre(order)
        total = encircled[-1]
        rho = np.interp(0.5 * (x + 1.0) * total, encircled, table)
        w_rho = 0.5 * total * wq
        n_phi = 2 * order
        phi = (np.arange(n_phi) + 0.5) * (2.0 * np.pi / n_phi)
        q = (
            rho[:, None, None] * np.cos(phi)[None, :, None] * b1
            + rho[:, None, None] * np.sin(phi)[None, :, None] * b2
        ).reshape(-1, 3)
        t = -(q @ WALL_NORMAL) / (d @ WALL_NORMAL)  # slide along the beam onto the wall
        points = spot + q + t[:, None] * d
        weights = np.repeat(w_rho, n_phi) / n_phi
        return SpotNodes(points, weights)

    def to_meta(self, spots: np.ndarray, order: int) -> dict:
        """meta.json's laser.profile: parameters, per-spot range/radius, a radial table."""
        ranges = np.linalg.norm(spots - self.laser_position, axis=1)
        z_mid = float(np.median(ranges))
        rho = np.linspace(0.0, self.window * self.radius(z_mid), 129)
        meta = {
            "kind": self.kind,
            "wavelength": self.wavelength,
            "waist_radius": self.waist_radius,
            "aperture_radius": self.aperture_radius,
            "transmission": self.transmission,
            "range": ranges.tolist(),
            "radius_1e2": [self.radius(float(z)) for z in ranges],
            "window_radii": self.window,
            "quadrature": "point"
            if self.kind == "point"
            else f"{order} radial x {2 * order} angular",
        }
        if self.kind != "point":
            captured = [float(self.nodes(s, order).weights.sum()) for s in spots]
            meta["power_in_window"] = [c / (self.power * self.transmission) for c in captured]
            meta["radial_profile_at_median_range"] = {
                "range": z_mid,
                "rho": rho.tolist(),
                "intensity": self.beam_intensity(rho, z_mid).tolist(),
            }
        return meta
