"""The Bayes reference: the posterior of a binary unit target f given a stack y, by parallel
tempering, vectorised over targets, independent chain groups and temperatures.

Model (the corpus's own): f in {0, v}^J with n lit cells, n ~ U{n_min..n_max} and the lit
cells uniformly placed (``target=units``), so log p(f) = -log C(J, n) - log(n_max - n_min + 1)
inside the range and -inf outside; y = A f + e with e ~ N(0, diag(var)). The energy

    E(f) = 1/2 (y - A f)^T W (y - A f) - 1/2 y^T W y = 1/2 f^T G f - h^T f,
    G = A^T W A (J, J),  h = A^T W y (J,),  W = diag(1 / var),

depends on y only through h (the sufficient statistic), and U(f) = E(f) - log p(f) is the
negative log posterior up to a constant (nats). Tempered chains sample p(f) exp(-beta E(f)):
the prior keeps full strength at every beta, so the hottest chain samples the prior.

Moves (all with symmetric proposals, accepted by Metropolis): flip one cell; exchange the
values of a cell and a neighbour (4-neighbourhood); exchange two cells anywhere; and, every
``block_every`` sweeps, exact heat-bath resampling of a block of block^2 cells (all
2^(block^2) configurations at once, prior included), alternately a square of the board and
a random cell with the block^2 - 1 cells most correlated with it under G (the choice of cells
does not depend on the state, so both are Gibbs updates). Replica exchange between
neighbouring temperatures every ``exchange_every`` moves and after each sweep (even and odd
pairs alternately); during burn-in
each target's ladder adapts (gaps whose swaps succeed more often than average widen).

Convergence is measured, not assumed: the ``groups`` independent ladders start apart, the
even ones from prior draws and (``init="mixed"``) the odd ones from the linear-MMSE
estimate's top cells (a data-driven start that knows nothing of the truth). The split R-hat
(Gelman et al., BDA3 Sec. 11.4) over the cold chains of all groups, of the energy and of
every cell's indicator, is reported per target (its maximum; inf where chains sit still in
different states). Where the truth is known, the result says whether a state more probable
than the truth was found (U lower by more than ``tol`` nats) and how far it is (Hamming
distance in cells).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

DTYPE = torch.float64


@dataclass(frozen=True)
class UnitsPrior:
    """n ~ U{n_min..n_max} lit cells of value ``value`` among ``rows x cols``, uniformly placed."""

    rows: int
    cols: int
    n_min: int
    n_max: int
    value: float = 1.0

    @property
    def cells(self) -> int:
        return self.rows * self.cols

    def log_prior(self, n: torch.Tensor) -> torch.Tensor:
        """log p(f) of a target with n lit cells (any shape of integer n), -inf outside."""
        J = self.cells
        lg = torch.lgamma
        nf = n.to(DTYPE)
        log_binom = lg(torch.tensor(J + 1.0, dtype=DTYPE)) - lg(nf + 1) - lg(J - nf + 1)
        lp = -log_binom - math.log(self.n_max - self.n_min + 1)
        inside = (n >= self.n_min) & (n <= self.n_max)
        return torch.where(inside, lp, torch.full_like(lp, -math.inf))

    def count_table(self) -> np.ndarray:
        """(J + 1,) float64: log p(f) of a target with n = 0..J lit cells (-inf outside)."""
        return self.log_prior(torch.arange(self.cells + 1)).numpy()

    def draw(self, shape: tuple[int, ...], gen: torch.Generator) -> torch.Tensor:
        """(*shape, J) float64 in {0, 1}: independent prior draws (lit indicators)."""
        J, count = self.cells, int(np.prod(shape))
        n = torch.randint(self.n_min, self.n_max + 1, (count,), generator=gen)
        order = torch.rand(count, J, generator=gen).argsort(dim=1)
        f = (order < n[:, None]).to(DTYPE)
        return f.reshape(*shape, J)


def prior_moments(prior: UnitsPrior) -> tuple[np.ndarray, np.ndarray]:
    """Exact mean (J,) and covariance (J, J) of f under the units prior (f units)."""
    J, v = prior.cells, prior.value
    n = np.arange(prior.n_min, prior.n_max + 1, dtype=np.float64)
    e1 = np.mean(n / J)  # P(f_i lit)
    e2 = np.mean(n * (n - 1) / (J * (J - 1)))  # P(f_i and f_j lit), i != j
    second = np.full((J, J), e2)
    np.fill_diagonal(second, e1)
    mean = np.full(J, e1)
    return v * mean, v * v * (second - np.outer(mean, mean))


@dataclass
class GaussianPosterior:
    """The posterior of T targets: G (T, J, J) and h (T, J) in lit-indicator units (a lit cell
    = 1; the cell value v is folded in: G = v^2 A^T W A, h = v A^T W y)."""

    G: torch.Tensor
    h: torch.Tensor
    prior: UnitsPrior

    @classmethod
    def from_stacks(cls, A, y, var, prior: UnitsPrior) -> GaussianPosterior:
        """A (M, J), y (T, M), var (T, M) or (M,) per-pixel noise variance (units of y^2)."""
        A = torch.as_tensor(np.asarray(A), dtype=DTYPE)
        y = torch.as_tensor(np.asarray(y), dtype=DTYPE).reshape(-1, A.shape[0])
        w = 1.0 / torch.as_tensor(np.asarray(var), dtype=DTYPE).reshape(-1, A.shape[0])
        if not torch.all(torch.isfinite(w) & (w > 0)):
            raise ValueError("var: every per-pixel variance must be finite and > 0")
        v = float(prior.value)
        G = v * v * torch.einsum("mi,tm,mj->tij", A, w.expand(len(y), -1), A)
        h = v * (y * w) @ A
        return cls(0.5 * (G + G.transpose(1, 2)), h, prior)

    @property
    def targets(self) -> int:
        return self.h.shape[0]

    def energy(self, f: torch.Tensor) -> torch.Tensor:
        """E(f) = 1/2 f^T G f - h^T f for f (T, ..., J) lit indicators -> (T, ...)."""
        T, J = self.targets, self.prior.cells
        flat = f.reshape(T, -1, J).to(DTYPE)
        e = 0.5 * torch.einsum("tci,tij,tcj->tc", flat, self.G, flat) - (
            flat * self.h[:, None]
        ).sum(-1)
        return e.reshape(f.shape[:-1])

    def neg_log_posterior(self, f: torch.Tensor) -> torch.Tensor:
        """U(f) = E(f) - log p(f), nats up to a constant per target."""
        return self.energy(f) - self.prior.log_prior(f.sum(-1).round().long())


@dataclass
class PosteriorResult:
    """Per target (T): the posterior mean (T, J) of the lit indicators (times the cell value:
    f units), the most probable state found (T, J) and its U; then what the engine can say
    of its own convergence: parallel tempering the split R-hat (T,) and the ladder's swap
    acceptance (K - 1,), the lattice search whether each search finished (``certified``:
    the MAP exact, the mean over every state within its spread)."""

    mean: np.ndarray
    map: np.ndarray
    map_u: np.ndarray
    rhat: np.ndarray | None = None
    swap_acceptance: np.ndarray | None = None
    move_acceptance: float | None = None
    sweeps: int = 0
    burn: int = 0
    betas: np.ndarray | None = None  # (T, K) the ladders used after burn-in
    certified: np.ndarray | None = None  # (T,) bool
    states: np.ndarray | None = None  # (T,) states the lattice search kept
    better_than_truth: np.ndarray | None = None  # (T,) bool
    better_distance: np.ndarray | None = None  # (T,) cells (0 where none better)
    truth_u: np.ndarray | None = None

    def compare_truth(self, post: GaussianPosterior, truth, tol: float) -> None:
        """Fill the better-than-truth fields: a state found more probable than ``truth``
        (T, J) lit indicators by more than ``tol`` nats, and its distance (cells)."""
        T, J = post.targets, post.prior.cells
        t = torch.as_tensor(np.asarray(truth), dtype=DTYPE).reshape(T, J)
        tu = post.neg_log_posterior(t[:, None])[:, 0].numpy()
        self.truth_u = tu
        self.better_than_truth = self.map_u < tu - tol
        dist = (self.map / post.prior.value > 0.5).astype(np.float64) != t.numpy()
        self.better_distance = np.where(self.better_than_truth, dist.sum(1), 0)

    def diagnostics(self) -> dict:
        """The engine's convergence numbers (JSON-ready) and the better-than-truth rate."""
        out = {}
        if self.rhat is not None:
            out |= {
                "rhat_max": float(np.max(self.rhat)),
                "rhat_median": float(np.median(self.rhat)),
                "converged_rate": float(np.mean(self.rhat < 1.05)),
                "swap_acceptance_min": float(np.min(self.swap_acceptance)),
                "move_acceptance": float(self.move_acceptance),
            }
        if self.certified is not None:
            out |= {
                "certified_rate": float(np.mean(self.certified)),
                "states_mean": float(np.mean(self.states)),
            }
        if self.better_than_truth is not None:
            out["better_than_truth_rate"] = float(np.mean(self.better_than_truth))
            bt = self.better_than_truth
            dist = self.better_distance[bt]
            out["better_distance_mean"] = float(np.mean(dist) if bt.any() else 0)
        return out


def sharp_mean(mean: np.ndarray, value: float, threshold: float = 0.5) -> np.ndarray:
    """The posterior mean (..., J) (f units: value x P(lit)) with every cell whose posterior
    probability of being lit is below ``threshold`` set dark. At 0.5 its support is the
    marginal MAP's (the Bayes estimate under Hamming loss) and its values the mean's: sharper
    than the mean where SSIM looks (a dark background), its expected squared error raised
    only by the dimmed cells' v^2 p^2 each (benchmarks/results/decoders.md measures both)."""
    mean = np.asarray(mean, dtype=np.float64)
    return np.where(mean >= threshold * value, mean, 0.0)


def block_configs(nb: int) -> torch.Tensor:
    """(2^nb, nb) float64: every 0/1 configuration of nb cells, row c the bits of c."""
    return ((torch.arange(2**nb)[:, None] >> torch.arange(nb)) & 1).to(DTYPE)


def config_code(fB: torch.Tensor) -> torch.Tensor:
    """The row of :func:`block_configs` that each (..., nb) 0/1 block equals (long)."""
    return (fB * (2 ** torch.arange(fB.shape[-1]))).sum(-1).long()


def square_offsets(b: int, cols: int) -> torch.Tensor:
    """(b^2,) flat offsets of a b x b square of a board ``cols`` cells wide from its corner."""
    return (torch.arange(b)[:, None] * cols + torch.arange(b)[None, :]).reshape(-1)


def residual(post: GaussianPosterior, f: torch.Tensor) -> torch.Tensor:
    """r = G f - h for states f (T, ..., J) of their targets -> same shape."""
    T, J = post.targets, post.prior.cells
    flat = f.reshape(T, -1, J)
    return (torch.einsum("tcj,tij->tci", flat, post.G) - post.h[:, None]).reshape(f.shape)


def split_rhat(trace: torch.Tensor) -> torch.Tensor:
    """Split R-hat of traces (..., chains, S) -> (...): each chain halved; 1 where every
    sequence is constant and equal, inf where they are constant but differ."""
    S = trace.shape[-1] // 2
    seq = torch.cat([trace[..., :S], trace[..., S : 2 * S]], dim=-2).to(DTYPE)
    means, W = seq.mean(-1), seq.var(-1, unbiased=True).mean(-1)
    B_over_n = means.var(-1, unbiased=True)
    var_plus = (S - 1) / S * W + B_over_n
    r = torch.sqrt(var_plus / W)
    r = torch.where(W > 0, r, torch.where(B_over_n > 0, torch.full_like(r, math.inf), 1.0))
    return r


class ParallelTempering:
    """Parallel tempering over T targets x ``groups`` ladders x ``temperatures`` chains.

    ``beta_min``: the hottest inverse temperature (the ladder is geometric up to 1);
    ``sweeps``: each of J single-cell or pair moves per chain, after ``burn`` of them the cold
    chains are recorded (the posterior mean averages them over every group)."""

    def __init__(
        self,
        sweeps: int = 600,
        burn: int = 200,
        temperatures: int = 32,
        beta_min: float = 1e-6,
        groups: int = 4,
        block: int = 3,
        block_every: int = 2,
        seed: int = 0,
        tol: float = 1e-6,
        chunk: int = 16384,
        adapt_every: int = 25,
        adapt_rate: float = 1.0,
        init: str = "mixed",
        exchange_every: int = 2,
    ):
        if not 0 <= burn < sweeps:
            raise ValueError(f"burn={burn}: must lie in [0, sweeps={sweeps})")
        if temperatures < 1 or groups < 2:
            raise ValueError("needs temperatures >= 1 and groups >= 2 (R-hat compares groups)")
        self.sweeps, self.burn, self.K, self.groups = int(sweeps), int(burn), temperatures, groups
        self.beta_min = float(beta_min)
        self.block, self.block_every, self.seed, self.tol = block, block_every, seed, tol
        self.chunk, self.adapt_every, self.adapt_rate = chunk, int(adapt_every), float(adapt_rate)
        if init not in ("prior", "mixed"):
            raise ValueError(f"init={init!r}: choose 'prior' or 'mixed'")
        self.init = init
        # a replica diffuses along the ladder by +-1 per accepted swap: K^2 / acceptance
        # attempts per round trip (~2500 at K = 32), so exchanges run every few moves (board
        # 0.1 m from the wall, 20 targets, 800 sweeps: exact MAP 60% with exchanges every 2
        # moves, 45% every 8; 16 temperatures instead of 32: 40%)
        self.exchange_every = int(exchange_every)

    def linear_start(self, post: GaussianPosterior) -> torch.Tensor:
        """(T, J) lit indicators: the linear-MMSE estimate's top n cells, n its rounded sum
        clipped to the prior's range (a data-driven start; nothing of the truth)."""
        p = post.prior
        unit = UnitsPrior(p.rows, p.cols, p.n_min, p.n_max, 1.0)
        mu, C = (torch.as_tensor(v, dtype=DTYPE) for v in prior_moments(unit))
        Ci = torch.linalg.inv(C)
        est = torch.linalg.solve(Ci + post.G, (Ci @ mu)[None] + post.h)  # (T, J)
        n = est.sum(1).round().clamp(p.n_min, p.n_max).long()
        rank = est.argsort(dim=1, descending=True).argsort(dim=1)
        return (rank < n[:, None]).to(DTYPE)

    def ladder(self, gaps: torch.Tensor) -> torch.Tensor:
        """(T, K) inverse temperatures from (T, K - 1) positive log-gaps (rescaled so that the
        ladder runs from beta_min to 1)."""
        T = gaps.shape[0]
        if self.K == 1:
            return torch.ones(T, 1, dtype=DTYPE)
        g = gaps * (-math.log(self.beta_min) / gaps.sum(1, keepdim=True))
        logb = math.log(self.beta_min) + torch.cat([torch.zeros(T, 1, dtype=DTYPE), g.cumsum(1)], 1)
        logb[:, -1] = 0.0
        return logb.exp()

    # ------------------------------------------------------------------ moves
    def _pair_step(self, post, st, gen):
        """One flip / neighbour exchange / exchange move on every chain."""
        f, r, tid, beta = st["f"], st["r"], st["tid"], st["beta"]
        N, J = f.shape
        rows, cols = post.prior.rows, post.prior.cols
        ar = torch.arange(N)
        kind = torch.randint(0, 3, (N,), generator=gen)
        i = torch.randint(0, J, (N,), generator=gen)
        d = torch.randint(0, 4, (N,), generator=gen)
        ri, ci = i // cols, i % cols
        rn = ri + torch.tensor([-1, 1, 0, 0])[d]
        cn = ci + torch.tensor([0, 0, -1, 1])[d]
        in_grid = (rn >= 0) & (rn < rows) & (cn >= 0) & (cn < cols)
        k_nb = (rn.clamp(0, rows - 1) * cols + cn.clamp(0, cols - 1)).long()
        k_any = torch.randint(0, J, (N,), generator=gen)
        k = torch.where(kind == 1, k_nb, k_any)
        fi, fk = f[ar, i], f[ar, k]
        pair = kind > 0
        valid = torch.where(kind == 1, in_grid, torch.ones_like(in_grid)) & (~pair | (fi != fk))
        di = torch.where(pair, fk - fi, 1 - 2 * fi)
        dk = torch.where(pair, fi - fk, torch.zeros_like(fi))
        Gii = post.G[tid, i, i]
        Gkk = post.G[tid, k, k]
        Gik = post.G[tid, i, k]
        dE = di * r[ar, i] + dk * r[ar, k] + 0.5 * di * di * Gii + 0.5 * dk * dk * Gkk
        dE = dE + di * dk * Gik
        n_new = st["n"] + (di + dk).round().long()
        dlp = post.prior.log_prior(n_new) - st["lp"]
        log_a = -beta * dE + dlp
        u = torch.rand(N, generator=gen, dtype=DTYPE)
        acc = valid & (torch.log(u) < log_a)
        a = acc.to(DTYPE)
        di, dk = di * a, dk * a
        f[ar, i] += di
        f[ar, k] += dk
        r += di[:, None] * post.G[tid, i] + dk[:, None] * post.G[tid, k]
        st["E"] += dE * a
        st["lp"] = torch.where(acc, st["lp"] + dlp, st["lp"])
        st["n"] = torch.where(acc, n_new, st["n"])
        return int(acc.sum()), int(valid.sum())

    def _configs(self, b: int) -> tuple[torch.Tensor, torch.Tensor]:
        B = block_configs(b * b)  # (2^nb, nb)
        P = (B[:, :, None] * B[:, None, :]).reshape(len(B), -1)  # (2^nb, nb^2)
        return B, P

    def _block_step(self, post, st, gen, B, P):
        """Exact heat-bath resampling of a random block of every chain (in chunks)."""
        f, r, tid, beta = st["f"], st["r"], st["tid"], st["beta"]
        N, J = f.shape
        rows, cols, b = post.prior.rows, post.prior.cols, self.block
        if st["sweep"] % (2 * self.block_every) == 0:  # a square of the board
            r0 = torch.randint(0, rows - b + 1, (N,), generator=gen)
            c0 = torch.randint(0, cols - b + 1, (N,), generator=gen)
            idx = (r0 * cols + c0)[:, None] + square_offsets(b, cols)  # (N, b^2)
        else:  # a random cell and the b^2 - 1 cells most correlated with it under G
            idx = st["coupled"][tid, torch.randint(0, J, (N,), generator=gen)]
        count = B.sum(1)  # (2^nb,)
        for s in range(0, N, self.chunk):
            sl = slice(s, min(N, s + self.chunk))
            t, ix = tid[sl], idx[sl]
            fB = torch.gather(f[sl], 1, ix)
            Grows = post.G[t[:, None], ix]  # (n, nb, J)
            GBB = torch.gather(Grows, 2, ix[:, None, :].expand(-1, ix.shape[1], -1))
            uB = torch.gather(r[sl], 1, ix) - torch.einsum("nab,nb->na", GBB, fB)
            E_cfg = 0.5 * GBB.reshape(len(t), -1) @ P.T + uB @ B.T  # (n, 2^nb)
            n_rest = st["n"][sl] - fB.sum(1).round().long()
            lp = post.prior.log_prior(n_rest[:, None] + count.long()[None, :])
            logw = -beta[sl, None] * E_cfg + lp
            g = -torch.log(-torch.log(torch.rand(logw.shape, generator=gen, dtype=DTYPE)))
            pick = torch.argmax(logw + g, dim=1)
            new = B[pick]  # (n, nb)
            delta = new - fB
            f[sl] = f[sl].scatter(1, ix, new)
            r[sl] += torch.einsum("nb,nbj->nj", delta, Grows)
            E_old = torch.gather(E_cfg, 1, config_code(fB)[:, None])
            st["E"][sl] += E_cfg[torch.arange(len(t)), pick] - E_old[:, 0]
            st["n"][sl] = n_rest + new.sum(1).round().long()
            st["lp"][sl] = lp[torch.arange(len(t)), pick]

    def _exchange(self, st, parity: int, T: int, accepted, tried):
        """Swap states between temperatures (k, k + 1), k of the given parity; ``accepted``,
        ``tried`` (T, K - 1) count per target."""
        K, C = self.K, self.groups
        if K < 2:
            return
        shape = (T * C, K)
        E = st["E"].view(shape)
        lo = torch.arange(parity, K - 1, 2)
        if len(lo) == 0:
            return
        hi = lo + 1
        b = st["betas"].repeat_interleave(C, 0)  # (T C, K)
        log_a = (b[:, lo] - b[:, hi]) * (E[:, lo] - E[:, hi])
        u = torch.rand(log_a.shape, generator=st["gen"], dtype=DTYPE)
        acc = torch.log(u) < log_a  # (TG, pairs)
        accepted[:, lo] += acc.view(T, C, -1).sum(1).to(DTYPE)
        tried[:, lo] += C
        for key in ("f", "r", "E", "lp", "n"):
            v = st[key].view(*shape, *st[key].shape[1:])
            a, c = v[:, lo].clone(), v[:, hi].clone()
            m = acc.view(*acc.shape, *([1] * (v.dim() - 2)))
            v[:, lo] = torch.where(m, c, a)
            v[:, hi] = torch.where(m, a, c)

    # ------------------------------------------------------------------ run
    @torch.no_grad()
    def run(self, post: GaussianPosterior, truth=None, progress=None) -> PosteriorResult:
        """Sample; ``truth`` (T, J) lit indicators (optional) for the better-than-truth rate;
        ``progress(done, total)`` is called after each sweep."""
        gen = torch.Generator().manual_seed(int(self.seed))
        T, J, C, K = post.targets, post.prior.cells, self.groups, self.K
        N = T * C * K
        f = post.prior.draw((N,), gen)
        if self.init == "mixed":  # odd groups start from the linear estimate, even from the prior
            view = f.view(T, C, K, J)
            view[:, 1::2] = self.linear_start(post)[:, None, None]
        tid = torch.arange(T).repeat_interleave(C * K)
        kid = torch.arange(K).repeat(T * C)
        gaps = torch.ones(T, max(K - 1, 1), dtype=DTYPE)
        betas = self.ladder(gaps)
        beta = betas[tid, kid]
        r = residual(post, f.view(T, C * K, J)).reshape(N, J)
        E = 0.5 * (f * (r - post.h[tid])).sum(1)
        n = f.sum(1).round().long()
        st = {"f": f, "r": r, "E": E, "n": n, "lp": post.prior.log_prior(n), "tid": tid}
        st["beta"], st["gen"], st["betas"] = beta, gen, betas
        B, P = self._configs(self.block) if self.block else (None, None)
        if self.block:
            d = torch.diagonal(post.G, dim1=1, dim2=2).clamp_min(1e-300).sqrt()
            corr = (post.G / (d[:, :, None] * d[:, None, :])).abs()
            corr = corr + 2.0 * torch.eye(J, dtype=DTYPE)  # the cell itself first
            st["coupled"] = corr.topk(self.block**2, dim=2).indices  # (T, J, b^2)
        kept = self.sweeps - self.burn
        mean = torch.zeros(T, J, dtype=DTYPE)
        e_trace = torch.empty(T, C, kept, dtype=DTYPE)
        f_trace = torch.empty(T, C, kept, J, dtype=torch.bool)
        best_u = torch.full((T,), math.inf, dtype=DTYPE)
        best_f = torch.zeros(T, J, dtype=DTYPE)
        sw_acc = torch.zeros(T, max(K - 1, 1), dtype=DTYPE)
        sw_try = torch.zeros(T, max(K - 1, 1), dtype=DTYPE)
        moves = [0, 0]
        for sweep in range(self.sweeps):
            for step in range(J):
                a, v = self._pair_step(post, st, gen)
                moves[0] += a
                moves[1] += v
                if (step + 1) % self.exchange_every == 0 and step + 1 < J:
                    self._exchange(st, (step // self.exchange_every) % 2, T, sw_acc, sw_try)
            st["sweep"] = sweep
            if self.block and sweep % self.block_every == 0:
                self._block_step(post, st, gen, B, P)
            # exact energies from the exact residual (no drift of the running sums)
            st["r"] = residual(post, st["f"].view(T, C * K, J)).reshape(N, J)
            st["E"] = 0.5 * (st["f"] * (st["r"] - post.h[tid])).sum(1)
            self._exchange(st, sweep % 2, T, sw_acc, sw_try)
            if sweep < self.burn and K > 2 and (sweep + 1) % self.adapt_every == 0:
                # burn-in only: widen the gaps whose swaps succeed more often than the
                # target's average, narrow the others (the sampling stage is a fixed chain)
                a = sw_acc / sw_try.clamp_min(1)
                gaps = gaps * torch.exp(self.adapt_rate * (a - a.mean(1, keepdim=True)))
                st["betas"] = betas = self.ladder(gaps)
                st["beta"] = betas[tid, kid]
                sw_acc.zero_()
                sw_try.zero_()
            U = (st["E"] - st["lp"]).view(T, C * K)
            u_min, at = U.min(1)
            better = u_min < best_u
            best_u = torch.where(better, u_min, best_u)
            fv = st["f"].view(T, C * K, J)
            best_f[better] = fv[better, at[better]]
            if sweep >= self.burn:
                cold = st["f"].view(T, C, K, J)[:, :, K - 1]
                mean += cold.sum(1)
                e_trace[:, :, sweep - self.burn] = st["E"].view(T, C, K)[:, :, K - 1]
                f_trace[:, :, sweep - self.burn] = cold > 0.5
            if progress is not None:
                progress(sweep + 1, self.sweeps)
        mean /= C * kept
        rh_e = split_rhat(e_trace)
        rh_f = split_rhat(f_trace.permute(0, 3, 1, 2).to(DTYPE))  # (T, J)
        rhat = torch.maximum(rh_e, rh_f.max(1).values)
        v = float(post.prior.value)
        res = PosteriorResult(
            mean=(v * mean).numpy(),
            map=(v * best_f).numpy(),
            map_u=best_u.numpy(),
            rhat=rhat.numpy(),
            swap_acceptance=(sw_acc / sw_try.clamp_min(1)).mean(0).numpy(),
            betas=betas.numpy(),
            move_acceptance=moves[0] / max(moves[1], 1),
            sweeps=self.sweeps,
            burn=self.burn,
        )
        if truth is not None:
            res.compare_truth(post, truth, self.tol)
        return res


@torch.no_grad()
def iterated_local_search(
    post: GaussianPosterior,
    starts: torch.Tensor,
    rounds: int = 6,
    copies: int = 8,
    kick: int = 3,
    seed: int = 0,
) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`local_search` from ``starts`` (T, S, J), then ``rounds`` times: ``copies``
    copies of the best state so far with ``kick`` random cells flipped each, searched again,
    the best kept. -> (best state (T, J), its U (T,))."""
    gen = torch.Generator().manual_seed(int(seed))
    best, U = local_search(post, starts)
    T, J = best.shape
    for _ in range(rounds):
        trial = best[:, None].repeat(1, copies, 1)
        cells = torch.rand(T, copies, J, generator=gen).argsort(-1)[..., :kick]
        trial.scatter_(2, cells, 1 - trial.gather(2, cells))
        f, u = local_search(post, trial)
        better = u < U
        best, U = torch.where(better[:, None], f, best), torch.where(better, u, U)
    return best, U


@torch.no_grad()
def local_search(
    post: GaussianPosterior, starts: torch.Tensor, max_iters: int = 500, blocks: bool = True
) -> tuple[torch.Tensor, torch.Tensor]:
    """Steepest descent on U(f) from each of S starts per target: the best single flip or
    lit-unlit exchange (all J + J^2 of them, in closed form from r = G f - h) until none lowers
    U, then (``blocks``) the best configuration of every 2x2 square of the board, and again
    until neither helps. starts (T, S, J) lit indicators -> (best state (T, J), its U (T,)).
    A deterministic MAP finder: it stops in a local minimum, which is why it keeps the best
    of several starts (and why the sampler, not it, is the reference)."""
    T, S, J = starts.shape
    f = starts.to(DTYPE).clone()
    G, prior = post.G, post.prior
    diag = torch.diagonal(G, dim1=1, dim2=2)  # (T, J)
    eye = torch.eye(J, dtype=torch.bool)
    off = square_offsets(2, prior.cols)
    squares = [
        r * prior.cols + c + off for r in range(prior.rows - 1) for c in range(prior.cols - 1)
    ]
    B = block_configs(4)  # (16, 4)
    for _ in range(max_iters):
        moved = _descend(f, post, diag, eye, max_iters)
        if not blocks:
            break
        improved = torch.zeros(T, S, dtype=torch.bool)
        r = residual(post, f)  # kept current below as the squares change f
        for idx in squares:  # best of the 16 configurations of each 2x2 square
            fB = f[..., idx]
            GBB = G[:, idx][:, :, idx]  # (T, 4, 4)
            uB = r[..., idx] - torch.einsum("tab,tsb->tsa", GBB, fB)
            E_cfg = 0.5 * torch.einsum("ka,tab,kb->tk", B, GBB, B)[:, None] + uB @ B.T
            n_rest = f.sum(-1).round().long() - fB.sum(-1).round().long()
            lp = prior.log_prior(n_rest[..., None] + B.sum(1).long())
            U_cfg = E_cfg - lp  # (T, S, 16)
            cur = config_code(fB)
            best = U_cfg.argmin(-1)
            gain = (
                U_cfg.gather(-1, cur[..., None])[..., 0] - U_cfg.gather(-1, best[..., None])[..., 0]
            )
            take = gain > 1e-9
            new = torch.where(take[..., None], B[best], fB)
            r += torch.einsum("tsb,tbj->tsj", new - fB, G[:, idx])
            f[..., idx] = new
            improved |= take
        if not (moved or improved.any()):
            break
    U = post.neg_log_posterior(f)  # (T, S)
    at = U.argmin(1)
    return f[torch.arange(T), at], U[torch.arange(T), at]


def _descend(f, post, diag, eye, max_iters) -> bool:
    """Best-improvement flips and exchanges on f (T, S, J) in place; True if any move."""
    G, prior = post.G, post.prior
    moved = False
    for _ in range(max_iters):
        r = residual(post, f)
        n = f.sum(-1).round().long()
        lp = prior.log_prior(n)
        d = 1 - 2 * f
        dU_flip = (
            d * r + 0.5 * diag[:, None] - (prior.log_prior(n[..., None] + d.long()) - lp[..., None])
        )
        # exchange lit i -> unlit k: -r_i + r_k + G_ii / 2 + G_kk / 2 - G_ik
        ex = (
            -r[..., :, None]
            + r[..., None, :]
            + 0.5 * diag[:, None, :, None]
            + 0.5 * diag[:, None, None, :]
            - G[:, None]
        )
        ok = (f[..., :, None] > 0.5) & (f[..., None, :] < 0.5) & ~eye
        ex = torch.where(ok, ex, torch.full_like(ex, math.inf))
        T, S, J = f.shape
        best_ex, at_ex = ex.reshape(T, S, -1).min(-1)
        best_fl, at_fl = dU_flip.min(-1)
        use_ex = best_ex < best_fl
        gain = torch.minimum(best_ex, best_fl)
        go = gain < -1e-9
        if not go.any():
            break
        moved = True
        i, k = at_ex // J, at_ex % J
        ts = go & ~use_ex
        te = go & use_ex
        tt, ss = torch.nonzero(ts, as_tuple=True)
        f[tt, ss, at_fl[ts]] = 1 - f[tt, ss, at_fl[ts]]
        tt, ss = torch.nonzero(te, as_tuple=True)
        f[tt, ss, i[te]] = 0.0
        f[tt, ss, k[te]] = 1.0
    return moved
