"""Fit the polynomials of ``noise.sampler=vector``'s normals (nlos_render/camera/vector_capture.py)
and print them as the module's literals.

|z| = sqrt(2) x g(w) with x = 1 - q, q the two-sided tail probability of |z| and
w = -ln(q (2 - q)) = -ln(1 - x^2), i.e. g(w) = erfinv(x) / x; g is fitted by least squares
on Chebyshev nodes as a polynomial in w - 2.5 on [0, 5] (CENTRAL) and in sqrt(w) - 3 on
[sqrt(5), sqrt(w_max)] (TAIL), w_max = -ln(2^-32 (2 - 2^-32)) the smallest q of a word; and
ln(1 + t) / t on [sqrt(1/2) - 1, sqrt(2) - 1] (LOG: ln m = t P(t), t = m - 1).

    .venv/bin/python scripts/fit_normal_quantile.py
"""

from __future__ import annotations

import numpy as np
from numpy.polynomial import Polynomial
from scipy import special

DEGREE = 9  # each polynomial has DEGREE + 1 coefficients (the module's Horner step)
W_SPLIT = 5.0
W_MAX = -np.log(2.0**-32 * (2.0 - 2.0**-32))


def fit(f, lo: float, hi: float, center: float, degree: int = DEGREE) -> np.ndarray:
    """Coefficients (lowest first) of the least-squares polynomial in t - center to f(t) on
    4000 Chebyshev nodes of [lo, hi]."""
    t = np.cos(np.linspace(0.0, np.pi, 4000)) * (hi - lo) / 2 + (hi + lo) / 2
    domain = [lo - center, hi - center]
    return Polynomial.fit(t - center, f(t), degree, domain=domain, window=domain).coef


def g(w: np.ndarray) -> np.ndarray:
    """erfinv(x) / x at x = sqrt(1 - e^-w) (sqrt(pi) / 2 at w = 0)."""
    x = np.sqrt(-np.expm1(-w))
    ratio = special.erfinv(x) / np.where(x == 0, 1.0, x)
    return np.where(w < 1e-12, np.sqrt(np.pi) / 2, ratio)


def log_ratio(t: np.ndarray) -> np.ndarray:
    """ln(1 + t) / t (1 at t = 0)."""
    return np.where(np.abs(t) < 1e-12, 1.0, np.log1p(t) / np.where(t == 0, 1.0, t))


def polynomials() -> dict[str, np.ndarray]:
    """The three fits, lowest coefficient first: CENTRAL and LOG with 9, TAIL with 10."""
    return {
        "CENTRAL": fit(g, 0.0, W_SPLIT, 2.5, DEGREE - 1),
        "TAIL": fit(lambda s: g(s * s), np.sqrt(W_SPLIT), np.sqrt(W_MAX) + 0.01, 3.0),
        "LOG": fit(log_ratio, np.sqrt(0.5) - 1.0, np.sqrt(2.0) - 1.0, 0.0, DEGREE - 1),
    }


if __name__ == "__main__":
    for name, coef in polynomials().items():
        print(f"{name} = ({', '.join(repr(float(c)) for c in coef)})")
