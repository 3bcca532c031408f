"""Stacks with every wall <-> board order (``transport.orders=-1``) at the speed of the
factored basis (``corpus.factor_tol``).

With interreflection a stack is no longer A f, but it is still linear in the cells' nodes'
outgoing radiance: for the N = J Q cell quadrature nodes n (transport.interreflection)::

    y[l, p] = sum_n w[n, l] K[n, p],   w = kappa a_n f_n E_c[n, l],   K = G(n, p) + R[n, p]

with E_c the lit nodes' irradiance (one small solve per target) and K the node -> pixel
kernel, relay through the occluder included (f-independent). K (N, P) is factored once like a
basis (:func:`basis_factors.factorise`, each node a "cell" of one image): K ~= U V, so a
stack is c V with c[l] = sum_n w[n, l] U[n] and :func:`basis_factors.combine`, the same
kernels and cost as the three-bounce corpus's factors.
"""

from __future__ import annotations

import numpy as np

from nlos_render.transport.basis_factors import combine, factorise


class RadiosityFactors:
    """The factors of a radiosity transport (an ``AnalyticTransport`` with ``orders=-1``) within
    ``tol`` x the node kernel's peak; the interface of :class:`BasisFactors` (``coefficients``,
    ``stack``, ``V``, ``rank``, ``meta``)."""

    def __init__(self, transport, tol: float):
        if transport.orders != -1:
            raise ValueError("RadiosityFactors needs transport.orders=-1 (every order)")
        self.transport = transport
        self.exchange = transport.exchange()
        K = transport.node_kernel()  # (N, P) float64
        self.peak = float(np.abs(K).max())
        self._scale = self.peak if self.peak > 0 else 1.0  # K / peak keeps float32 normal
        base = factorise(np.ascontiguousarray(K / self._scale, np.float32), 1, float(tol))
        self.U = np.ascontiguousarray(base.U[:, 0, :], dtype=np.float64) * self._scale  # (N, r)
        self.V = base.V  # (r, P) float32
        self.tol, self.max_error = float(tol), base.max_error
        self.Q = transport.cell_nodes

    @property
    def rank(self) -> int:
        return int(self.V.shape[0])

    def coefficients(self, flat: np.ndarray) -> np.ndarray:
        """c (L, r) float32 of cell values ``flat`` (J,): y_clean[l] = sum_k c[l, k] V[k]."""
        flat = np.asarray(flat, dtype=np.float64).reshape(-1)
        on = np.flatnonzero(flat)
        L = self.transport.scene.n_spots
        if on.size == 0:
            return np.zeros((L, self.rank), dtype=np.float32)
        g, _ = self.transport.lit_nodes(on, flat[on])  # (J', L, Q) kappa a E
        nodes = self.transport.nodes_of(on)
        w = (g * flat[on, None, None]).transpose(0, 2, 1).reshape(len(nodes), L)
        return (w.T @ self.U[nodes]).astype(np.float32)

    def tangent(self, flat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(c (L, r), dc (J, L, r)) float64: the coefficients of cell values ``flat`` (J,),
        any real values, and their exact derivative by each cell's value."""
        flat = np.asarray(flat, dtype=np.float64).reshape(-1)
        Q, kappa, a = self.Q, self.exchange.kappa, self.exchange.a
        f_nodes = np.repeat(flat, Q)
        E, dE = self.exchange.tangent(f_nodes, Q)  # (N, L), (N, J, L)
        w = kappa * (a * f_nodes)[:, None] * E  # (N, L)
        c = w.T @ self.U  # (L, r)
        J, L = flat.size, E.shape[1]
        own = (kappa * a[:, None] * E).reshape(J, Q, L)  # the cell's own nodes: d(f_n)/d(f_j)
        dc = np.einsum("jql,jqk->jlk", own, self.U.reshape(J, Q, -1))
        dc += np.einsum("njl,nk->jlk", kappa * (a * f_nodes)[:, None, None] * dE, self.U)
        return c, dc

    def stack(self, flat: np.ndarray) -> np.ndarray:
        """y_clean (L, P) float32 of cell values ``flat`` (J,)."""
        c = self.coefficients(flat)
        out = np.empty((c.shape[0], self.V.shape[1]), dtype=np.float32)
        combine(c, self.V, out)
        return out

    def meta(self) -> dict:
        return {
            "kind": "radiosity",
            "rank": self.rank,
            "tol": self.tol,
            "max_error": self.max_error,
            "shape": {"U": list(self.U.shape), "V": [self.rank, int(self.V.shape[1])]},
        }
