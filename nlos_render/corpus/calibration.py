"""The spread a user's calibration leaves (config group ``calibration``), drawn per sample so
that learned models can be trained robust to it.

Each sample draws its own offsets, uniform in [-s, s] for each spread s, from its seed
(``default_rng([sample_seed, 5])``): the board's distance (m), yaw and pitch (degrees), the
laser's power (a fraction: the stack's gain) and the spot's width (a fraction of the
wavelength, which the diffraction spot's width is proportional to). The sample's stack is the
scene with those offsets, composed by the second-order expansion in the offsets from bases at
the nominal scene, at +-s of each offset and at the corners of each pair of geometry offsets
(all cached like any basis), times the gain. It leaves the third-order terms, measured in
``tests/test_calibration_spread.py`` against the closed form of the offset scene. The offsets
are stored with the sample (``params/calibration``: distance, yaw, pitch, gain, spot_width).
"""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, open_dict

from nlos_render.corpus.basis import basis_columns
from nlos_render.corpus.config import CALIBRATION_OFFSETS as OFFSETS
from nlos_render.corpus.config import spread_of
from nlos_render.corpus.seeds import STREAM_CALIBRATION
from nlos_render.pipeline import rng_for

SHAPED = ("distance", "yaw", "pitch", "spot_width")  # the offsets that change the basis


def draw(cfg: DictConfig, seed: int) -> dict[str, float]:
    """The offsets of the sample with ``seed``: every name of OFFSETS, 0 where no spread."""
    spread = spread_of(cfg)
    u = rng_for(seed, STREAM_CALIBRATION).uniform(-1.0, 1.0, size=len(OFFSETS))
    return {k: float(spread.get(k, 0.0) * v) for k, v in zip(OFFSETS, u, strict=True)}


def perturbed(cfg: DictConfig, offsets: dict[str, float]) -> DictConfig:
    """A copy of ``cfg`` whose scene carries the shape offsets (distance, yaw, pitch, spot
    width; the gain is not a scene value) and no calibration spread."""
    out = copy.deepcopy(cfg)
    with open_dict(out):
        t, laser = out.scene.target, out.scene.laser
        t.distance = float(t.distance) + offsets.get("distance", 0.0)
        t.yaw = float(t.yaw) + offsets.get("yaw", 0.0)
        t.pitch = float(t.pitch) + offsets.get("pitch", 0.0)
        laser.wavelength = float(laser.wavelength) * (1.0 + offsets.get("spot_width", 0.0))
        if out.get("calibration") is not None:
            for k in OFFSETS:
                out.calibration[k] = 0.0
    return out


class SpreadBases:
    """The bases that compose a stack with calibration offsets: A at the nominal scene, D1, D2
    (first and second differences over +-s) for each shape offset with spread s, and the mixed
    second differences Dab of each pair of geometry offsets (bases at the four corners +-sa,
    +-sb), each (J, L*H*W) float32: 1 + 2 n + 4 n (n - 1) / 2 bases for n offsets (21 for the
    ``user`` spread). ``stack(f, offsets)`` (L*H*W,) float32."""

    def __init__(self, cfg: DictConfig, columns, cache: str | Path | None):
        self.spread = spread_of(cfg)
        self.A = np.asarray(columns)
        self.terms: list[tuple[str, float, np.ndarray, np.ndarray]] = []
        self.keys = []
        for name in SHAPED:
            s = self.spread.get(name)
            if not s:
                continue
            plus, info_p = basis_columns(perturbed(cfg, {name: s}), cache)
            minus, info_m = basis_columns(perturbed(cfg, {name: -s}), cache)
            plus, minus = np.asarray(plus, np.float64), np.asarray(minus, np.float64)
            d1 = ((plus - minus) / (2 * s)).astype(np.float32)
            d2 = ((plus - 2 * self.A + minus) / (s * s)).astype(np.float32)
            self.terms.append((name, s, d1, d2))
            self.keys += [info_p["key"], info_m["key"]]
        # the mixed second differences of the geometry offsets (the spot width's are < 1e-6)
        self.cross: list[tuple[str, str, np.ndarray]] = []
        geometry = [t for t in self.terms if t[0] != "spot_width"]
        for i, (a, sa, _, _) in enumerate(geometry):
            for b, sb, _, _ in geometry[i + 1 :]:
                corners = {}
                for ea in (1, -1):
                    for eb in (1, -1):
                        cols, info = basis_columns(perturbed(cfg, {a: ea * sa, b: eb * sb}), cache)
                        corners[ea, eb] = np.asarray(cols, np.float64)
                        self.keys.append(info["key"])
                mixed = corners[1, 1] - corners[1, -1] - corners[-1, 1] + corners[-1, -1]
                self.cross.append((a, b, (mixed / (4 * sa * sb)).astype(np.float32)))

    def stack(self, flat: np.ndarray, offsets: dict[str, float]) -> np.ndarray:
        """sum over lit cells j (index order) of f_j (A_j + sum_k (dk D1_kj + dk^2/2 D2_kj) +
        sum_{a<b} da db Dab_j), times (1 + gain offset): (L*H*W,) float32. Elementwise
        float32 in a fixed order (no BLAS): the same bytes on any CPU, as the basis sum's."""
        y = np.zeros(self.A.shape[1], dtype=np.float32)
        tmp = np.empty_like(y)
        coef = [
            (np.float32(offsets[name]), np.float32(0.5 * offsets[name] ** 2), d1, d2)
            for name, _, d1, d2 in self.terms
        ]
        mixed = [(np.float32(offsets[a] * offsets[b]), dab) for a, b, dab in self.cross]
        for j in np.flatnonzero(flat):
            v = np.float32(flat[j])
            y += self.A[j] if v == 1 else v * self.A[j]
            for c1, c2, d1, d2 in coef:
                y += np.multiply(d1[j], v * c1, out=tmp)
                y += np.multiply(d2[j], v * c2, out=tmp)
            for c, dab in mixed:
                y += np.multiply(dab[j], v * c, out=tmp)
        y *= np.float32(1.0 + offsets.get("gain", 0.0))
        return y

    def meta(self) -> dict:
        return {"spread": self.spread, "bases": self.keys, "form": "quadratic per offset"}
