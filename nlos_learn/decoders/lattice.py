"""Exact MAP and near-MAP states of a binary target by lattice decoding (``method=lattice``).

For lit indicators f in {0, 1}^J, f_i^2 = f_i, so adding lam/2 (|f|^2 - 1^T f) leaves the
energy of every binary state unchanged:

    E(f) = 1/2 f^T G f - h^T f = 1/2 (f - c)^T G' (f - c) - 1/2 c^T G' c,
    G' = G + lam I,  c = G'^-1 (h + lam/2),

and raises every other integer vector by lam/2 per unit of sum f_i (f_i - 1) >= lam per
off-binary entry. With R0 the Cholesky factor (G' = R0^T R0), E is half the squared distance
from R0 f to the point R0 c: the binary MAP is a closest-vector problem on the lattice
{R0 z : z in Z^J} (the low-density subset-sum embedding of Lagarias and Odlyzko, and the
sphere decoder of MIMO detection). We LLL-reduce the basis (Lenstra, Lenstra and Lovasz
1982, delta = 0.99) and enumerate lattice points by depth-first Schnorr-Euchner search
(Schnorr and Euchner 1994) over the reduced basis, pruning partial distances against the
best binary state's negative log posterior U = E - log p(n): branch and bound that is exact
when it finishes within its node budget (``complete``). The prior's range of log p over the
admissible counts bounds what it can change, so it enters the bound as its maximum.

Units: G and h in nats (as :class:`nlos_learn.bayes.posterior.GaussianPosterior`), lam in nats.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def lll_reduce(B: np.ndarray, delta: float = 0.99) -> tuple[np.ndarray, np.ndarray]:
    """LLL reduction of the basis columns of B (m, n) float64 (full column rank).
    -> (B T, T): the reduced basis (m, n) and the unimodular T (n, n) int64."""
    m, n = B.shape
    b = B.T.copy()  # rows: basis vectors (contiguous)
    Tt = np.eye(n, dtype=np.int64)  # rows: coefficients, T^T
    bs = np.zeros((n, m))  # Gram-Schmidt vectors b*_j, valid for j < k
    Bn = np.zeros(n)  # |b*_j|^2
    mu = np.zeros((n, n))
    k, swaps = 0, 0
    while k < n:
        # Gram-Schmidt coefficients of b_k against b*_0..b*_{k-1}
        for j in range(k):
            mu[k, j] = np.dot(b[k], bs[j]) / Bn[j]
        # size reduction: |mu_kj| <= 1/2
        for j in range(k - 1, -1, -1):
            q = np.round(mu[k, j])
            if q != 0.0:
                b[k] -= q * b[j]
                Tt[k] -= np.int64(q) * Tt[j]
                for i in range(j):
                    mu[k, i] -= q * mu[j, i]
                mu[k, j] -= q
        v = b[k].copy()
        for j in range(k):
            v -= mu[k, j] * bs[j]
        bs[k] = v
        Bn[k] = np.dot(v, v)
        if k > 0 and Bn[k] < (delta - mu[k, k - 1] ** 2) * Bn[k - 1]:
            tmp = b[k].copy()
            b[k] = b[k - 1]
            b[k - 1] = tmp
            tmp_t = Tt[k].copy()
            Tt[k] = Tt[k - 1]
            Tt[k - 1] = tmp_t
            k -= 1
            swaps += 1
            if swaps > 100 * n * n:  # cannot happen in exact arithmetic; guards float loops
                break
        else:
            k += 1
    return b.T.copy(), Tt.T.copy()


@njit(cache=True, nogil=True)
def _search(R, tq, T, lp_tab, lp_max, U_best, spread, max_states, max_nodes, closest):
    """Schnorr-Euchner enumeration of lattice points z by |R z - tq|^2 (R (n, n) upper
    triangular, positive diagonal), zig-zag around each level's centre, depth first.

    ``closest``: the closest point (the radius shrinks at every leaf); states[0] = z.
    Otherwise: branch and bound for binary f = T z with an admissible count, keeping those
    whose U = |R z - tq|^2 / 2 - lp_tab[sum f] is within ``spread`` nats of the best found,
    pruned against the best U so far (``U_best`` at the start: an incumbent's, or inf).
    -> (states (S, n) int64, their U (S,) (closest: the squared distance), kept count,
    nodes visited, complete)."""
    n = R.shape[0]
    states = np.zeros((max_states, n), dtype=np.int64)
    Us = np.full(max_states, np.inf)
    kept = 0
    d2_best = np.inf
    z = np.zeros(n, dtype=np.int64)
    step = np.zeros(n, dtype=np.int64)
    c = np.zeros(n)
    part = np.zeros(n + 1)  # part[k] = squared distance of levels k..n-1
    f = np.zeros(n, dtype=np.int64)
    k = n - 1
    c[k] = tq[k] / R[k, k]
    z[k] = np.int64(np.round(c[k]))
    step[k] = 1 if c[k] >= z[k] else -1
    nodes = 0
    while True:
        nodes += 1
        if nodes > max_nodes:
            return states, Us, kept, nodes, False
        d = R[k, k] * (z[k] - c[k])
        lk = part[k + 1] + d * d
        if lk < d2_best if closest else 0.5 * lk - lp_max < U_best + spread:
            if k > 0:
                part[k] = lk
                k -= 1
                s = tq[k]
                for j in range(k + 1, n):
                    s -= R[k, j] * z[j]
                c[k] = s / R[k, k]
                z[k] = np.int64(np.round(c[k]))
                step[k] = 1 if c[k] >= z[k] else -1
                continue
            if closest:
                d2_best = lk
                states[0] = z
                Us[0] = lk
                kept = 1
            else:  # keep the leaf if f = T z is an admissible binary state
                binary = True
                cnt = 0
                for i in range(n):
                    s_i = 0
                    for j in range(n):
                        s_i += T[i, j] * z[j]
                    f[i] = s_i
                    if s_i != 0 and s_i != 1:
                        binary = False
                        break
                    cnt += s_i
                if binary and lp_tab[cnt] > -np.inf:
                    U = 0.5 * lk - lp_tab[cnt]
                    U_best = min(U_best, U)
                    if U <= U_best + spread:
                        slot = kept  # when full, replace the worst kept state
                        if kept == max_states:
                            slot = np.argmax(Us)
                            if Us[slot] <= U:
                                slot = -1
                        else:
                            kept += 1
                        if slot >= 0:
                            Us[slot] = U
                            states[slot] = f
        else:
            # this and every later sibling at level k are too far: go up
            k += 1
            if k == n:
                return states, Us, kept, nodes, True
        # next sibling at level k, zig-zag around its centre
        z[k] += step[k]
        step[k] = -step[k] - (1 if step[k] > 0 else -1)


@dataclass
class LatticeResult:
    """One target: the MAP state (J,) 0/1, its U (nats, up to the target's constant), the
    states within ``spread`` nats of it (S, J) with their U (S,), the posterior mean over
    them (J,), and whether the search finished (the MAP then exact, the list complete)."""

    map: np.ndarray
    U: float
    states: np.ndarray
    Us: np.ndarray
    mean: np.ndarray
    complete: bool
    nodes: int


def lattice_map(
    G: np.ndarray,
    h: np.ndarray,
    log_prior: np.ndarray,
    lam: float = 30.0,
    spread: float = 0.0,
    max_states: int = 256,
    max_nodes: int = 2_000_000,
    reduce=None,
) -> LatticeResult:
    """The MAP (and, with ``spread`` > 0, every state within ``spread`` nats of it) of
    U(f) = 1/2 f^T G f - h^T f - log_prior[sum f] over f in {0, 1}^J.

    G (J, J), h (J,) in nats; log_prior (J + 1,) log p of a count (-inf: inadmissible);
    lam (nats) the off-binary penalty of the embedding (any lam > 0 is exact; it trades the
    LLL basis's conditioning against how many off-binary points the search visits);
    ``reduce``: B -> (B T, T), the basis reduction (None: :func:`lll_reduce`; e.g.
    :func:`nlos_learn.decoders.reduction.fplll_reduce`)."""
    G = np.asarray(G, dtype=np.float64)
    J = G.shape[0]
    h = np.asarray(h, dtype=np.float64)
    lp = np.asarray(log_prior, dtype=np.float64)
    if lp.shape != (J + 1,):
        raise ValueError(f"log_prior: needs shape ({J + 1},), got {lp.shape}")
    if not lam > 0:
        raise ValueError(f"lam: must be > 0, got {lam}")
    # any lam > 0 is exact: raised where G is so large (clean stacks: tiny noise scales)
    # that lam would vanish in its rounding and leave G' numerically singular
    lam = max(lam, 1e-10 * float(np.trace(G)) / J)
    Gp = 0.5 * (G + G.T) + lam * np.eye(J)
    R0 = np.linalg.cholesky(Gp).T  # G' = R0^T R0
    c = np.linalg.solve(Gp, h + 0.5 * lam)
    B, T = (reduce or lll_reduce)(R0)
    Q, R = np.linalg.qr(B)
    sign = np.sign(np.diag(R))
    Q, R = Q * sign, R * sign[:, None]
    tq = Q.T @ (R0 @ c)
    lp_max = float(np.max(lp))
    # an incumbent: the closest lattice point if it is an admissible binary state, else that
    # point clipped to {0, 1} with its count moved into the prior's range by its centres
    zc, _, kc, nodes, _ = _search(R, tq, T, lp, lp_max, math.inf, 0.0, 1, max_nodes, True)
    inc = np.clip(T @ zc[0] if kc else np.round(c), 0, 1).astype(np.float64)
    inc = _descend(_admissible(inc, c, lp), G, h, lp)
    U_inc = 0.5 * float(np.sum((R0 @ (inc - c)) ** 2)) - lp[int(inc.sum())]
    states, Us, kept, more, complete = _search(
        R, tq, T, lp, lp_max, U_inc, float(spread), int(max_states), int(max_nodes), False
    )
    states = np.concatenate([inc[None], states[:kept].astype(np.float64)])
    Us = np.concatenate([[U_inc], Us[:kept]])
    states, first = np.unique(states, axis=0, return_index=True)
    Us = Us[first]
    order = np.argsort(Us, kind="stable")
    states, Us = states[order], Us[order]
    keep = Us <= Us[0] + spread
    states, Us = states[keep], Us[keep]
    w = np.exp(-(Us - Us[0]))
    mean = (w[:, None] * states).sum(0) / w.sum()
    return LatticeResult(
        states[0], float(Us[0]), states, Us, mean, bool(complete), int(nodes + more)
    )


def _admissible(f: np.ndarray, c: np.ndarray, lp: np.ndarray) -> np.ndarray:
    """f (J,) 0/1 with its count moved into the admissible range (lp > -inf): lights the
    unlit cells of highest centre c, or unlights the lit ones of lowest, one at a time."""
    f = f.copy()
    ok = np.flatnonzero(np.isfinite(lp))
    n = int(f.sum())
    target = int(np.clip(n, ok.min(), ok.max()))
    order = np.argsort(-c, kind="stable")
    while n < target:
        i = next(i for i in order if f[i] == 0)
        f[i], n = 1.0, n + 1
    while n > target:
        i = next(i for i in order[::-1] if f[i] == 1)
        f[i], n = 0.0, n - 1
    return f


def _descend(f: np.ndarray, G: np.ndarray, h: np.ndarray, lp: np.ndarray) -> np.ndarray:
    """Best-improvement single flips on U(f) = 1/2 f^T G f - h^T f - lp[sum f] until none
    lowers it (a better incumbent prunes more)."""
    f = f.copy()
    r = G @ f - h
    diag = np.diag(G)
    n = int(f.sum())
    pad = np.concatenate([[-np.inf], lp, [-np.inf]])  # lp of n - 1 .. n + 1 without bounds
    for _ in range(4 * len(f)):
        d = 1.0 - 2.0 * f
        dU = d * r + 0.5 * diag - (pad[n + 1 + d.astype(np.int64)] - pad[n + 1])
        i = int(np.argmin(dU))
        if not dU[i] < -1e-9:
            break
        f[i] += d[i]
        r += d[i] * G[:, i]
        n += int(d[i])
    return f


class LatticeSearch:
    """The lattice engine of the Bayes reference, a drop-in for
    :class:`nlos_learn.bayes.tempering.ParallelTempering`: per target the exact MAP and the
    posterior mean over every state within ``spread`` nats of it (weights exp(-dU); states
    further out weigh < exp(-spread) each), ``certified`` where the search finished within
    ``max_nodes`` per phase."""

    def __init__(
        self,
        lam: float = 15.0,
        spread: float = 12.0,
        max_states: int = 4096,
        max_nodes: int = 20_000_000,
        tol: float = 1e-6,
    ):
        self.lam, self.spread, self.tol = float(lam), float(spread), float(tol)
        self.max_states, self.max_nodes = int(max_states), int(max_nodes)

    def run(self, post, truth=None, progress=None):
        """post: :class:`~nlos_learn.bayes.posterior.GaussianPosterior` of T targets; ``truth``
        (T, J) lit indicators (optional); ``progress(done, total)`` after each target."""
        import torch

        from nlos_learn.bayes.posterior import PosteriorResult

        prior, T = post.prior, post.targets
        lp = prior.count_table()
        G, h = post.G.numpy(), post.h.numpy()

        def one(t):
            return lattice_map(
                G[t], h[t], lp, self.lam, self.spread, self.max_states, self.max_nodes
            )

        # the searches release the GIL: one thread per torch thread, targets in order
        results = []
        with ThreadPoolExecutor(max(1, torch.get_num_threads())) as pool:
            for t, r in enumerate(pool.map(one, range(T))):
                results.append(r)
                if progress is not None:
                    progress(t + 1, T)
        mean = [r.mean for r in results]
        maps = [r.map for r in results]
        certified = [r.complete for r in results]
        states = [len(r.states) for r in results]
        v = float(prior.value)
        f = torch.as_tensor(np.stack(maps))
        res = PosteriorResult(
            mean=v * np.stack(mean),
            map=v * f.numpy(),
            map_u=post.neg_log_posterior(f[:, None])[:, 0].numpy(),
            certified=np.array(certified),
            states=np.array(states),
        )
        if truth is not None:
            res.compare_truth(post, truth, self.tol)
        return res
