"""Parallel tempering over the units posterior, vectorised over targets, independent chain
groups and temperatures (see :mod:`nlos_learn.bayes.posterior` for the model).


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

import torch

from nlos_learn.bayes.posterior import (
    GaussianPosterior,
    PosteriorResult,
    UnitsPrior,
    block_configs,
    config_code,
    prior_moments,
    residual,
    split_rhat,
    square_offsets,
)

DTYPE = torch.float64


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
