"""Deterministic descent on the negative log posterior U: single flips and exact block moves
(:func:`local_search`), restarted from kicked copies (:func:`iterated_local_search`)."""

from __future__ import annotations

import math

import torch

from nlos_learn.bayes.posterior import (
    GaussianPosterior,
    block_configs,
    config_code,
    residual,
    square_offsets,
)

DTYPE = torch.float64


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
