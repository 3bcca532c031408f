"""Gauss-Legendre rules, cached (large orders are used by the spot's Fresnel integral)."""

from __future__ import annotations

import functools

import numpy as np
from scipy.special import roots_legendre


@functools.lru_cache(maxsize=128)
def _rule(order: int) -> tuple[np.ndarray, np.ndarray]:
    x, w = roots_legendre(order)
    x.setflags(write=False)
    w.setflags(write=False)
    return x, w


def gauss_legendre(order: int) -> tuple[np.ndarray, np.ndarray]:
    """Nodes and weights on [-1, 1] (read-only arrays)."""
    return _rule(int(order))


def gauss_square(order: int) -> tuple[np.ndarray, np.ndarray]:
    """Tensor rule on [-1/2, 1/2]^2: offsets (order^2, 2), weights (order^2,) summing to 1."""
    x, w = gauss_legendre(order)
    x, w = 0.5 * x, 0.5 * w
    xx, yy = np.meshgrid(x, x, indexing="ij")
    return np.stack([xx.ravel(), yy.ravel()], axis=1), np.outer(w, w).ravel()
