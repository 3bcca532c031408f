"""The closed form's quadrature: how far a model's stacks sit from the light a camera sees.

A binned stack pixel's value is the mean of its binning^2 sensor pixels, and a path-traced set
(or a real camera) takes that mean; the analytic transport integrates each pixel, cell and spot
by Gauss-Legendre rules of ``transport.pixel_order``^2, ``cell_order``^2 and ``spot_order``
nodes (a binned camera's default pixel order 2, ``pixel_order_for``). The recorded benchmark
results pin a binned pixel's centre (``REFERENCE_SETTINGS``: ``transport.pixel_order=1``), and
their decoders assume it. Per preset scene, 8 test targets at the paper's protocol (32 px,
every order) under each rule against a fine reference rule: the mean relative error of the
total light and the chi2 of the stack's error against the protocol's camera noise (as
``transport=auto`` judges a model error: the sum over the stack of error^2 / variance), the
error a decoder under that rule carries on the light a camera (or a set made at
``CLOSED_ORDERS``) sends.

    .venv/bin/python benchmarks/bench_quadrature.py      # ~3 min

Writes benchmarks/results/quadrature.{md,json}.
"""

from __future__ import annotations

import time

import numpy as np
from _common import quiet, table, write_results
from bench_path_traced import SCENES, set_config

from nlos_learn.bayes.bound import test_indices
from nlos_render.corpus.sampler import Sampler
from nlos_render.mitsuba.transport import CLOSED_ORDERS
from nlos_render.transport.analytic import AnalyticTransport, pixel_order_for
from nlos_render.transport.auto import inverse_noise_variance

REFERENCE = (6, 6, 16)  # (cell, pixel, spot) orders
VARIANTS = [(2, 2, 12), (3, 2, 8), (2, 3, 8), CLOSED_ORDERS]  # beside the recorded and default
TARGETS = 8
COLUMNS = ["scene", "rule", "use", "total_error", "chi2"]
FMT = {"total_error": "{:+.1e}", "chi2": "{:.2g}"}


def stacks(cfg, F, rule) -> list[np.ndarray]:
    """Every-order stacks (L, H, W) float64 of the targets F at the quadrature ``rule``."""
    cell, pixel, spot = rule
    model = AnalyticTransport.from_config(
        cfg, dtype="float64", cell_order=cell, pixel_order=pixel, spot_order=spot
    )
    return [model.render(f).numpy() for f in F]


def use(rule, recorded, default) -> str:
    """Where nlos uses a rule."""
    names = {
        recorded: "recorded results (a binned pixel's centre)",
        default: "default",
        CLOSED_ORDERS: "path-traced sets' closed part (CLOSED_ORDERS)",
    }
    return names.get(tuple(rule), "")


def scene_rows(label: str) -> list[dict]:
    """The rows of one scene: each rule against REFERENCE."""
    cfg = set_config(label)
    truth = Sampler(cfg)
    F = [truth.target_of(int(i))[1] for i in test_indices(cfg, TARGETS)]
    ref = stacks(cfg, F, REFERENCE)
    inv_var = [inverse_noise_variance(cfg, cfg, truth.scene, truth.spot, r) for r in ref]
    # the set's config is the recorded results' (REFERENCE_SETTINGS pins the pixel's centre);
    # the default rule differs from it in the pixel order only
    t = cfg.transport
    recorded = (t.cell_order, t.pixel_order, t.spot_order)
    default = (t.cell_order, pixel_order_for(cfg), t.spot_order)
    rows = []
    for rule in [recorded, default, *VARIANTS]:
        pairs = list(zip(stacks(cfg, F, rule), ref, inv_var, strict=True))
        rows.append(
            {
                "scene": label,
                "rule": "cell {}, pixel {}, spot {}".format(*rule),
                "use": use(rule, recorded, default),
                "total_error": float(np.mean([y.sum() / r.sum() - 1 for y, r, _ in pairs])),
                "chi2": float(np.mean([np.sum((y - r) ** 2 * w) for y, r, w in pairs])),
            }
        )
        print(rows[-1], flush=True)
    return rows


def main() -> None:
    quiet()
    t0 = time.perf_counter()
    rows = [row for label in SCENES for row in scene_rows(label)]
    md = (
        "# The closed form's quadrature against the camera's light\n\n"
        f"{TARGETS} test targets per preset scene (paper protocol, 32 px stacks of 8 x 8 "
        "binned pixels, every order), each quadrature rule (Gauss-Legendre orders: cell^2 "
        "nodes a cell, pixel^2 a stack pixel, spot nodes a spot) against cell {}, pixel {}, "
        "spot {}: the mean relative error of the total light and the chi2 of the stack's "
        "error against the protocol's camera noise (a stack's sum of error^2 / variance; "
        "`transport.noise_tolerance` is 0.01); `use`: where nlos uses the rule;"
        " `benchmarks/bench_quadrature.py`.\n\n".format(*REFERENCE)
        + table(rows, COLUMNS, FMT)
        + f"\nBenchmark wall time {time.perf_counter() - t0:.0f} s (2 cores).\n"
    )
    write_results("quadrature", md, {"rows": rows, "reference": list(REFERENCE)})


if __name__ == "__main__":
    main()
