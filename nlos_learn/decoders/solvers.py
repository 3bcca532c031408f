"""Numerical baselines on the analytic transport: y = A f + noise, A (M, J) with M = L H W.

All work in float64 (cond(A) reaches ~1e12 for the paper scene). Each solver is built once
from A and then maps a stack y (M,) or (L, H, W) to f (J,):

- :class:`Tikhonov`: argmin |A f - y|^2 + lam |f|^2, lam = ``rel_lambda`` x s_max^2, by the SVD
  (f = V diag(s / (s^2 + lam)) U^T y; no normal equations, which would square cond(A)).
- :class:`TruncatedSVD`: the pseudo-inverse on the singular values s_i > ``rtol`` s_max (or the
  ``k`` largest).
- :class:`FISTA`: argmin 0.5 |A f - y|^2 + mu R(f) over the box [0, 1] (``mu`` = ``rel_mu`` x
  |A^T y|_inf), step 1 / s_max^2, Beck & Teboulle's momentum. ``prior="l1"``: R = |f|_1, whose
  prox plus the box is clip(v - mu / s_max^2, 0, 1); ``prior="tv"``: R = the isotropic total
  variation of f on its (rows, cols) cell grid, prox by :func:`tv_prox`. Monotone variant
  (MFISTA) by default.
- :class:`JanssonVanCittert`: Jansson's bounded relaxation of the Van Cittert iteration on the
  normal equations.

The TV prox is hand-written (FGP, below): deepinv 0.5 has one, but it requires torchvision and
imports it at import time, and torchvision from the registry fails beside this project's torch
wheel (DESIGN.md).
"""

from __future__ import annotations

import numpy as np
import torch


def as_matrix(basis) -> np.ndarray:
    """A basis (L, H, W, J) (torch or numpy) -> A (L H W, J) float64."""
    a = basis.numpy() if isinstance(basis, torch.Tensor) else np.asarray(basis)
    return np.ascontiguousarray(a.reshape(-1, a.shape[-1]), dtype=np.float64)


class _SVDSolver:
    def __init__(self, A):
        self.A = np.asarray(A, dtype=np.float64)
        self.U, self.s, self.Vt = np.linalg.svd(self.A, full_matrices=False)

    def filter(self) -> np.ndarray:
        """Filter factors phi_i, f = V diag(phi / s) U^T y."""
        raise NotImplementedError

    def __call__(self, y) -> np.ndarray:
        y = np.asarray(y, dtype=np.float64).reshape(-1)
        phi = self.filter()
        coef = np.divide(phi * (self.U.T @ y), self.s, out=np.zeros_like(self.s), where=phi > 0)
        return self.Vt.T @ coef


class Tikhonov(_SVDSolver):
    """Regularised least squares; ``rel_lambda`` relative to s_max^2."""

    def __init__(self, A, rel_lambda: float = 1e-6):
        super().__init__(A)
        if not rel_lambda >= 0:
            raise ValueError(f"rel_lambda={rel_lambda}: must be >= 0")
        self.lam = float(rel_lambda) * self.s[0] ** 2

    def filter(self) -> np.ndarray:
        return self.s**2 / (self.s**2 + self.lam)


class TruncatedSVD(_SVDSolver):
    """Keeps the ``k`` largest singular values, or (k None) those above ``rtol`` x s_max."""

    def __init__(self, A, rtol: float = 1e-6, k: int | None = None):
        super().__init__(A)
        self.k = int(np.sum(self.s > rtol * self.s[0])) if k is None else int(k)
        if not 1 <= self.k <= len(self.s):
            raise ValueError(f"k={self.k}: must lie in [1, {len(self.s)}]")

    def filter(self) -> np.ndarray:
        phi = np.zeros_like(self.s)
        phi[: self.k] = 1.0
        return phi


def _grad(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Forward differences of x (m, n), zero across the far edges (Neumann): (m, n) each."""
    dr, dc = np.zeros_like(x), np.zeros_like(x)
    dr[:-1] = x[:-1] - x[1:]
    dc[:, :-1] = x[:, :-1] - x[:, 1:]
    return dr, dc


def _div(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """The adjoint of :func:`_grad`: L(p, q) with <L(p, q), x> = <(p, q), _grad(x)>."""
    x = p + q  # p's last row and q's last column are zero (no neighbour there)
    x[1:] -= p[:-1]
    x[:, 1:] -= q[:, :-1]
    return x


def total_variation(x: np.ndarray) -> float:
    """Isotropic TV of x (m, n): sum_ij sqrt((x_ij - x_i+1,j)^2 + (x_ij - x_i,j+1)^2), a missing
    neighbour contributing 0 (Beck & Teboulle 2009's TV_I)."""
    dr, dc = _grad(x)
    return float(np.sqrt(dr * dr + dc * dc).sum())


def tv_prox(v: np.ndarray, lam: float, iterations: int = 50, dual=None):
    """argmin_x 0.5 |x - v|^2 + lam TV(x) over the box [0, 1], v (m, n), by FGP (Beck & Teboulle
    2009, "Fast gradient-based algorithms for constrained total variation image denoising"):
    accelerated projected gradient on the dual (p, q), |(p_ij, q_ij)| <= 1, step 1 / (8 lam).
    Returns (x, dual); pass ``dual`` back to warm-start the next call."""
    if lam <= 0:
        return np.clip(v, 0.0, 1.0), dual
    zero = np.zeros_like(v)
    p, q = (zero, zero.copy()) if dual is None else dual
    r, s, t = p, q, 1.0
    for _ in range(iterations):
        dr, dc = _grad(np.clip(v - lam * _div(r, s), 0.0, 1.0))
        pn, qn = r + dr / (8 * lam), s + dc / (8 * lam)  # _grad keeps the far edges at 0
        scale = np.maximum(1.0, np.sqrt(pn * pn + qn * qn))
        pn, qn = pn / scale, qn / scale
        t_next = 0.5 * (1 + np.sqrt(1 + 4 * t * t))
        r = pn + ((t - 1) / t_next) * (pn - p)
        s = qn + ((t - 1) / t_next) * (qn - q)
        p, q, t = pn, qn, t_next
    return np.clip(v - lam * _div(p, q), 0.0, 1.0), (p, q)


PRIORS = ("l1", "tv")


class FISTA:
    """l1 or TV prior + box [0, 1] by (M)FISTA; ``history`` holds the objective per iteration.
    ``cells`` (rows, cols): the grid f (J,) lies on, row-major (needed by ``prior="tv"``);
    ``tv_iterations``: FGP iterations per prox (warm-started from the previous prox's dual)."""

    def __init__(
        self,
        A,
        rel_mu: float = 1e-4,
        iterations: int = 2000,
        monotone: bool = True,
        prior: str = "l1",
        cells: tuple[int, int] | None = None,
        tv_iterations: int = 50,
    ):
        self.A = np.asarray(A, dtype=np.float64)
        self.AtA = self.A.T @ self.A  # (J, J): an iteration costs J^2, not M J
        self.step = 1.0 / np.linalg.norm(self.A, 2) ** 2  # 1 / Lipschitz constant of the gradient
        self.rel_mu, self.iterations, self.monotone = float(rel_mu), int(iterations), monotone
        if prior not in PRIORS:
            raise ValueError(f"prior={prior!r}: choose one of {list(PRIORS)}")
        if prior == "tv" and (cells is None or int(np.prod(cells)) != self.A.shape[1]):
            raise ValueError(f"cells={cells}: prior='tv' needs the (rows, cols) grid of f")
        self.prior, self.cells, self.tv_iterations = prior, cells, int(tv_iterations)
        self.history: list[float] = []

    def regulariser(self, f: np.ndarray) -> float:
        if self.prior == "l1":
            return float(np.abs(f).sum())
        return total_variation(f.reshape(self.cells))

    def objective(self, f: np.ndarray, y: np.ndarray, mu: float) -> float:
        r = self.A @ f - y
        return 0.5 * float(r @ r) + mu * self.regulariser(f)

    def _objective(self, f, Aty, yy: float, mu: float) -> float:
        """:meth:`objective` from A^T y and |y|^2 (J^2 operations)."""
        data = 0.5 * (float(f @ self.AtA @ f) - 2.0 * float(f @ Aty) + yy)
        return data + mu * self.regulariser(f)

    def prox(self, v: np.ndarray, lam: float) -> np.ndarray:
        """argmin_u 0.5 |u - v|^2 + lam R(u) over the box."""
        if self.prior == "l1":
            return np.clip(v - lam, 0.0, 1.0)
        u, self._dual = tv_prox(v.reshape(self.cells), lam, self.tv_iterations, self._dual)
        return u.reshape(-1)

    def __call__(self, y) -> np.ndarray:
        y = np.asarray(y, dtype=np.float64).reshape(-1)
        step, Aty, yy = self.step, self.A.T @ y, float(y @ y)
        mu = self.rel_mu * float(np.abs(Aty).max())
        f = np.zeros(self.A.shape[1])  # x_{k-1}
        z, t = f.copy(), 1.0  # the extrapolated point y_k and t_k
        obj_f = self._objective(f, Aty, yy, mu)
        self.history, self._dual = [obj_f], None
        for _ in range(self.iterations):
            u = self.prox(z - step * (self.AtA @ z - Aty), step * mu)  # prox-gradient step
            obj_u = self._objective(u, Aty, yy, mu)
            t_next = 0.5 * (1 + np.sqrt(1 + 4 * t * t))
            f_prev = f
            if not self.monotone or obj_u <= obj_f:
                f, obj_f = u, obj_u
            # FISTA: z = f + (t-1)/t' (f - f_prev); MFISTA adds t/t' (u - f) (0 when f = u)
            z = f + (t / t_next) * (u - f) + ((t - 1) / t_next) * (f - f_prev)
            t = t_next
            self.history.append(obj_f)
        return f


class JanssonVanCittert:
    """Jansson's constrained Van Cittert iteration on the normal equations, from f = 1/2:

        f <- clip(f + r(f) (A^T y - A^T A f), 0, 1),   r(f) = r0 (1 - 2 |f - 1/2|),

    the bounded relaxation (largest at 1/2, zero at the bounds 0 and 1), elementwise;
    r0 = ``relaxation`` / s_max^2 with 0 < relaxation <= 2 (r0 <= 2 / s_max^2: the linear part,
    Landweber's iteration, converges). A cell that lands exactly on a bound stays there.
    ``history`` holds 0.5 |A f - y|^2 per iteration."""

    def __init__(self, A, iterations: int = 2000, relaxation: float = 1.0):
        A = np.asarray(A, dtype=np.float64)
        if not 0 < relaxation <= 2:
            raise ValueError(f"relaxation={relaxation}: must lie in (0, 2]")
        self.A, self.AtA = A, A.T @ A
        self.r0 = float(relaxation) / np.linalg.norm(A, 2) ** 2
        self.iterations = int(iterations)
        self.history: list[float] = []

    def __call__(self, y) -> np.ndarray:
        y = np.asarray(y, dtype=np.float64).reshape(-1)
        Aty, yy = self.A.T @ y, float(y @ y)
        f = np.full(self.A.shape[1], 0.5)
        self.history = []
        for _ in range(self.iterations):
            g = Aty - self.AtA @ f  # -gradient of 0.5 |A f - y|^2
            f = np.clip(f + self.r0 * (1 - 2 * np.abs(f - 0.5)) * g, 0.0, 1.0)
            self.history.append(0.5 * (float(f @ self.AtA @ f) - 2 * float(f @ Aty) + yy))
        return f
