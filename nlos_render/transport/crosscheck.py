"""Statistical agreement of a Monte Carlo stack with a closed form.

Given K independent renders (different seeds) the per-pixel mean has standard error
se = std / sqrt(K). Three checks, each able to fail:
- per pixel: |mean - reference| / se below the two-sided Bonferroni bound for ``alpha`` over all
  L x H x W pixels, from Student's t with K - 1 degrees of freedom (se is itself estimated);
- pooled: per render the sum over all pixels of (render - reference), t-tested over the K
  renders (catches a small global bias that no single pixel shows; correlations between
  pixels and spots are accounted for because the spread is measured across renders);
- NMSE: sum (mean - reference)^2 / sum reference^2 below ``nmse_factor`` times the Monte Carlo
  expectation sum se^2 / sum reference^2.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.stats import t


@dataclass(frozen=True)
class Agreement:
    max_abs_z: float
    z_bound: float
    pooled_z: float
    pooled_bound: float
    nmse: float
    nmse_expected: float
    nmse_factor: float

    @property
    def passed(self) -> bool:
        return (
            self.max_abs_z < self.z_bound
            and abs(self.pooled_z) < self.pooled_bound
            and self.nmse < self.nmse_factor * self.nmse_expected
        )

    def __str__(self) -> str:
        return (
            f"max|z| {self.max_abs_z:.2f} (bound {self.z_bound:.2f}), pooled z "
            f"{self.pooled_z:.2f} (bound {self.pooled_bound:.2f}), NMSE {self.nmse:.3g} "
            f"(MC expectation {self.nmse_expected:.3g}, bound x{self.nmse_factor:g})"
        )


def agreement(
    samples: np.ndarray, reference: np.ndarray, alpha: float = 1e-3, nmse_factor: float = 2.0
) -> Agreement:
    """samples (K, L, H, W) independent renders; reference (L, H, W)."""
    samples = np.asarray(samples, dtype=np.float64)
    reference = np.asarray(reference, dtype=np.float64)
    k = samples.shape[0]
    mean = samples.mean(axis=0)
    se = samples.std(axis=0, ddof=1) / np.sqrt(k)
    diff = mean - reference
    ok = se > 0
    z = np.abs(diff[ok]) / se[ok]
    n = int(ok.sum())
    total_var = float(np.sum(se**2))
    sref2 = float(np.sum(reference**2))
    return _result(samples, reference, z, n, diff, total_var, sref2, alpha, nmse_factor)


def paired_agreement(
    a: np.ndarray, b: np.ndarray, alpha: float = 1e-3, nmse_factor: float = 2.0
) -> Agreement:
    """Two Monte Carlo estimators of the same stack: a, b (K, L, H, W), K independent renders
    each (render k of a independent of render k of b). The tests of :func:`agreement` on the
    K differences a_k - b_k (expected 0), the NMSE normalised by mean(b)^2."""
    d = np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64)
    k = d.shape[0]
    se = d.std(axis=0, ddof=1) / np.sqrt(k)
    diff = d.mean(axis=0)
    ok = se > 0
    z = np.abs(diff[ok]) / se[ok]
    sref2 = float(np.sum(np.asarray(b, dtype=np.float64).mean(axis=0) ** 2))
    zero = np.zeros(d.shape[1:])
    return _result(d, zero, z, int(ok.sum()), diff, float(np.sum(se**2)), sref2, alpha, nmse_factor)


def _result(samples, reference, z, n, diff, total_var, sref2, alpha, nmse_factor) -> Agreement:
    k = samples.shape[0]
    return Agreement(
        max_abs_z=float(z.max(initial=0.0)),
        z_bound=float(t.isf(alpha / (2 * max(n, 1)), df=k - 1)),
        pooled_z=_t_statistic((samples - reference).reshape(k, -1).sum(axis=1)),
        pooled_bound=float(t.isf(alpha / 2, df=k - 1)),
        nmse=float(np.sum(diff**2) / sref2),
        nmse_expected=total_var / sref2,
        nmse_factor=nmse_factor,
    )


def _t_statistic(values: np.ndarray) -> float:
    """One-sample t statistic of ``values`` (K,) against zero."""
    sd = values.std(ddof=1)
    return float(values.mean() / (sd / np.sqrt(len(values)))) if sd > 0 else 0.0
