"""How much of f the stacks carry: the analytic basis's singular values against the noise, and
the best linear estimator's error, for the paper's protocol and its neighbours.

    .venv/bin/python benchmarks/bench_information.py          # ~2 min on 2 cores

For each scene: A (M, J) of the corpus config (radiance / reference peak, as the network sees
it), sigma = the rms of y - y_clean over 16 noisy samples (Poisson-Gaussian, calibrated to the
average SNR on the sensor's pixels, background-subtracted), and
- how many singular values exceed sigma, 3 sigma (components of V^T f measured better than
  1 and 1/3 of their own scale: the prior sd of a component is ~0.4);
- the linear MMSE: for the units prior (5-20 of 64 cells lit) with mean m and covariance C
  (from 2e4 drawn targets), the best affine estimator has error covariance
  (C^-1 + A^T A / sigma^2)^-1; its trace / J is the expected per-pixel MSE of nearest-upsampled
  reconstructions, reported as PSNR (dB, data range 1). The prior mean alone scores the
  trace of C / J. A nonlinear estimator (a trained network) can beat the linear bound by
  using the binary, sparse prior; the paper's 18.77 dB is an MSE of 0.0133.

Prints a markdown table; writes benchmarks/results/information.{md,json}.
"""

from __future__ import annotations

import numpy as np
from _common import quiet, table, write_results

from nlos_render.config.schema import REFERENCE_SETTINGS, THREE_BOUNCE
from nlos_render.corpus.config import compose
from nlos_render.corpus.sampler import Sampler
from nlos_render.scene.targets import make_target

# the linear (three-bounce) model's information
BASE = ["corpus=units_paper", "corpus.n=64", "corpus.split.test=16", *REFERENCE_SETTINGS]
BASE += [THREE_BOUNCE]
CASES = {
    "paper protocol, 32 px stacks from the 256 px sensor (binning 8)": [
        "scene.camera.resolution=[32,32]",
        "scene.camera.binning=8",
    ],
    "32 px sensor, no binning": ["scene.camera.resolution=[32,32]"],
    "64 px sensor, no binning": ["scene.camera.resolution=[64,64]"],
    "paper protocol, SNR 25 dB": [
        "scene.camera.resolution=[32,32]",
        "scene.camera.binning=8",
        "noise.snr_db=25",
    ],
    "paper protocol, SNR 30 dB": [
        "scene.camera.resolution=[32,32]",
        "scene.camera.binning=8",
        "noise.snr_db=30",
    ],
    "paper protocol, board 0.25 m from the wall": [
        "scene.camera.resolution=[32,32]",
        "scene.camera.binning=8",
        "scene.target.distance=0.25",
    ],
    "paper protocol, board 0.1 m from the wall": [
        "scene.camera.resolution=[32,32]",
        "scene.camera.binning=8",
        "scene.target.distance=0.1",
    ],
}


def prior(cfg, n: int = 20_000) -> tuple[np.ndarray, np.ndarray]:
    """Mean (J,) and covariance (J, J) of the corpus's random unit targets."""
    rng = np.random.default_rng(0)
    F = np.array([make_target(cfg, rng).reshape(-1) for _ in range(n)])
    return F.mean(axis=0), np.cov(F, rowvar=False)


def case(overrides: list[str]) -> dict:
    cfg = compose([*BASE, *overrides])
    s = Sampler(cfg)
    peak = s.reference_peak()
    A = np.asarray(s._cols, dtype=np.float64).T / peak
    resid = [(smp.y.astype(np.float64) - smp.y_clean) / peak for smp in map(s.sample, range(16))]
    sigma = float(np.sqrt(np.mean(np.square(resid))))
    sv = np.linalg.svd(A, compute_uv=False)
    _, C = prior(cfg)
    E = np.linalg.inv(np.linalg.inv(C) + A.T @ A / sigma**2)
    J = A.shape[1]
    return {
        "cond": float(sv[0] / sv[-1]),
        "sigma": sigma,
        "above_1": int(np.sum(sv > sigma)),
        "above_3": int(np.sum(sv > 3 * sigma)),
        "lmmse_psnr": float(-10 * np.log10(np.trace(E) / J)),
        "prior_psnr": float(-10 * np.log10(np.trace(C) / J)),
        "s_over_sigma": (sv / sigma).tolist(),
    }


def main() -> None:
    quiet()
    rows = []
    for name, overrides in CASES.items():
        r = case(overrides)
        rows.append({"scene": name} | r)
        print(name, {k: v for k, v in r.items() if k != "s_over_sigma"}, flush=True)
    md = "# What the stacks carry: singular values vs noise, linear MMSE\n\n" + table(
        rows,
        ["scene", "cond", "above_1", "above_3", "prior_psnr", "lmmse_psnr"],
        {"cond": "{:.1e}", "prior_psnr": "{:.2f}", "lmmse_psnr": "{:.2f}"},
    )
    write_results("information", md, {"rows": rows})


if __name__ == "__main__":
    main()
