"""Numerical baselines on the analytic transport: y = A f + noise, A (M, J) with M = L H W.

All work in float64 (cond(A) reaches ~1e12 for the paper scene). Each solver is built once
from A and then maps a stack y (M,) or (L, H, W) to f (J,):

- :class:`Tikhonov`: argmin |A f - y|^2 + lam |f|^2, lam = ``rel_lambda`` x s_max^2, by the SVD
  (f = V diag(s / (s^2 + lam)) U^T y; no normal equations, which would square cond(A)).
- :class:`TruncatedSVD`: the pseudo-inverse on the singular values s_i > ``rtol`` s_max (or the
  ``k`` largest).
- :class:`FISTA`: argmin 0.5 |A f - y|^2 + mu |f|_1 over the box [0, 1] (``mu`` = ``rel_mu`` x
  |A^T y|_inf), step 1 / s_max^2, Beck & Teboulle's momentum; the prox of mu |.|_1 plus the box
  is clip(v - mu / s_max^2, 0, 1). Monotone variant (MFISTA) by default.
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


class FISTA:
    """l1 + box [0, 1] prior by (M)FISTA; ``history`` holds the objective per iteration."""

    def __init__(self, A, rel_mu: float = 1e-4, iterations: int = 2000, monotone: bool = True):
        self.A = np.asarray(A, dtype=np.float64)
        self.step = 1.0 / np.linalg.norm(self.A, 2) ** 2  # 1 / Lipschitz constant of the gradient
        self.rel_mu, self.iterations, self.monotone = float(rel_mu), int(iterations), monotone
        self.history: list[float] = []

    def objective(self, f: np.ndarray, y: np.ndarray, mu: float) -> float:
        r = self.A @ f - y
        return 0.5 * float(r @ r) + mu * float(np.abs(f).sum())

    def __call__(self, y) -> np.ndarray:
        y = np.asarray(y, dtype=np.float64).reshape(-1)
        A, step = self.A, self.step
        mu = self.rel_mu * float(np.abs(A.T @ y).max())
        f = np.zeros(A.shape[1])  # x_{k-1}
        z, t = f.copy(), 1.0  # the extrapolated point y_k and t_k
        obj_f = self.objective(f, y, mu)
        self.history = [obj_f]
        for _ in range(self.iterations):
            u = np.clip(z - step * (A.T @ (A @ z - y)) - step * mu, 0.0, 1.0)  # prox step
            obj_u = self.objective(u, y, mu)
            t_next = 0.5 * (1 + np.sqrt(1 + 4 * t * t))
            f_prev = f
            if not self.monotone or obj_u <= obj_f:
                f, obj_f = u, obj_u
            # FISTA: z = f + (t-1)/t' (f - f_prev); MFISTA adds t/t' (u - f) (0 when f = u)
            z = f + (t / t_next) * (u - f) + ((t - 1) / t_next) * (f - f_prev)
            t = t_next
            self.history.append(obj_f)
        return f
