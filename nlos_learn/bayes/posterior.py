"""The Bayes reference's model: the units prior, the Gaussian posterior of a binary unit target
f given a stack y (its energy and sufficient statistic), the result record and block helpers.


Model (the corpus's own): f in {0, v}^J with n lit cells, n ~ U{n_min..n_max} and the lit
cells uniformly placed (``target=units``), so log p(f) = -log C(J, n) - log(n_max - n_min + 1)
inside the range and -inf outside; y = A f + e with e ~ N(0, diag(var)). The energy

    E(f) = 1/2 (y - A f)^T W (y - A f) - 1/2 y^T W y = 1/2 f^T G f - h^T f,
    G = A^T W A (J, J),  h = A^T W y (J,),  W = diag(1 / var),

depends on y only through h (the sufficient statistic), and U(f) = E(f) - log p(f) is the
negative log posterior up to a constant (nats). Tempered chains sample p(f) exp(-beta E(f)):
the prior keeps full strength at every beta, so the hottest chain samples the prior.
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
