"""The occluder's quadrature in the radiosity model: how far its stacks move with the rule.

The board's shadow edge crosses the occluder's nodes (its wall-facing side sees the wall past
the board), so the light the occluder relays converges slowly in the number of nodes
(``OCCLUDER_NODES``^2 Gauss-Legendre nodes), and in how a node's visibility is taken: the
part of its patch outside the board's shadow, exactly (``Occluder.hidden``, the default), or
the mean over ``OCCLUDER_SUB``^2 sample points of the patch (the rule before). Per preset
scene, 8 test targets at the paper's protocol (32 px, every order) rendered with each rule
against a fine reference rule (64^2 nodes, exact shadows):
the mean relative error of the total light, that of the interreflection (every order beyond
three bounces), its chi2 against the protocol's camera noise (as ``transport=auto`` judges a
model error: the sum over the stack of error^2 / variance; ``transport.noise_tolerance`` 0.01),
and the model's build time (one process, 2 threads).

    .venv/bin/python benchmarks/bench_occluder_quadrature.py      # ~6 min

Writes benchmarks/results/occluder_quadrature.{md,json} and occluder_quadrature.png.
"""

from __future__ import annotations

import contextlib
import time
from unittest import mock

import numpy as np
from _common import RESULTS, quiet, table, write_results
from bench_path_traced import SCENES, set_config

import nlos_render.transport.interreflection as ir
from nlos_learn.bayes.bound import test_indices
from nlos_render import io
from nlos_render.corpus.sampler import Sampler
from nlos_render.transport.analytic import AnalyticTransport
from nlos_render.transport.auto import inverse_noise_variance

# (nodes a side, visibility points a side; 0: the board's shadow on each patch exact)
REFERENCE = (64, 0)
RULES = [(12, 2), (24, 8), (12, 0), (16, 0), (24, 0), (32, 0), (48, 0)]  # and the default


def rules_order(rule) -> tuple:
    """Sampled rules first, then exact ones by nodes."""
    return (rule[1] == 0, rule[0], -rule[1])


TARGETS = 8
COLUMNS = ["scene", "rule", "default", "total_error", "interreflection_error", "chi2", "build_s"]
FMT = {
    "total_error": "{:+.1e}",
    "interreflection_error": "{:+.2e}",
    "chi2": "{:.2g}",
    "build_s": "{:.1f}",
}


def stacks(truth: Sampler, F, rule) -> tuple[list, float]:
    """(every-order stacks (L, H, W) float64 of the targets F under the occluder rule (n, sub;
    sub 0: exact shadows), the model's build seconds)."""
    with contextlib.ExitStack() as rules:
        rules.enter_context(mock.patch.object(ir, "occluder_nodes", lambda _: rule[0]))
        if rule[1]:  # the patch's sample points, no exact shadow
            rules.enter_context(mock.patch.object(ir, "OCCLUDER_SUB", rule[1]))
            rules.enter_context(mock.patch.object(ir.Occluder, "hidden", lambda *_: None))
        t0 = time.perf_counter()
        full = AnalyticTransport.from_config(truth.cfg, truth.scene, dtype="float64", orders=-1)
        Y = [full.render(f).numpy() for f in F[:1]]
        seconds = time.perf_counter() - t0
        Y += [full.render(f).numpy() for f in F[1:]]
    return Y, seconds


def name(rule) -> str:
    """A rule in words."""
    n, sub = rule
    return f"{n}^2 nodes, " + (f"{sub}^2 points a patch" if sub else "exact shadows")


def scene_rows(label: str) -> list[dict]:
    """The rows of one scene: each rule against REFERENCE."""
    cfg = set_config(label)
    truth = Sampler(cfg)
    F = [truth.target_of(int(i))[1] for i in test_indices(cfg, TARGETS)]
    ref, _ = stacks(truth, F, REFERENCE)
    three_bounce = AnalyticTransport.from_config(truth.cfg, truth.scene, dtype="float64", orders=0)
    three = [three_bounce.render(f).numpy() for f in F]
    inv_var = [inverse_noise_variance(cfg, cfg, truth.scene, truth.spot, r) for r in ref]
    rows, default = [], (ir.occluder_nodes(truth.scene), 0)
    for rule in sorted(set(RULES) | {default}, key=rules_order):
        Y, sec = stacks(truth, F, rule)
        pairs = list(zip(Y, ref, three, inv_var, strict=True))
        inter = [(y - t).sum() / (r - t).sum() - 1 for y, r, t, _ in pairs]
        total = [y.sum() / r.sum() - 1 for y, r, _, _ in pairs]
        chi2 = [np.sum((y - r) ** 2 * w) for y, r, _, w in pairs]
        rows.append(
            {
                "scene": label,
                "rule": name(rule),
                "default": "yes" if rule == default else "",
                "total_error": float(np.mean(total)),
                "interreflection_error": float(np.mean(inter)),
                "chi2": float(np.mean(chi2)),
                "build_s": sec,
            }
        )
        print(rows[-1], flush=True)
    return rows


def plot(rows: list[dict], path) -> None:
    """chi2 against the nodes a side with exact shadows, a line per scene; the rule before."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5))
    for label in SCENES:
        mine = [r for r in rows if r["scene"] == label and r["rule"].endswith("shadows")]
        n = [int(r["rule"].split("^")[0]) for r in mine]
        ax.loglog(n, [max(r["chi2"], 1e-8) for r in mine], "o-", label=f"{label}, exact shadows")
        old = [r for r in rows if r["scene"] == label and r["rule"] == name(RULES[0])]
        ax.loglog([RULES[0][0]], [old[0]["chi2"]], "x", ms=9, color=ax.lines[-1].get_color())
    ax.axhline(0.01, color="k", lw=0.8, ls="--", label="noise_tolerance")
    ax.set_xlabel(f"occluder nodes a side (x: {name(RULES[0])}, the rule before)")
    ax.set_ylabel(f"chi2 vs {name(REFERENCE)}")
    ax.legend(fontsize=8)
    fig.tight_layout()
    with io.atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120, format="png")


def main() -> None:
    quiet()
    t0 = time.perf_counter()
    rows = [row for label in SCENES for row in scene_rows(label)]
    md = (
        "# The occluder's quadrature in the radiosity model\n\n"
        f"{TARGETS} test targets per preset scene (paper protocol, 32 px, every order), each "
        f"rule against {name(REFERENCE)} (a node's visibility the part of its patch outside "
        "the board's shadow, exactly; or the mean over the patch's sample points): "
        "the mean relative error of the total light and of the interreflection (every order "
        "beyond three bounces), the chi2 of the stack's error against the protocol's camera "
        "noise (`transport.noise_tolerance` is 0.01), the every-order model's build seconds "
        "(2 threads); `default`: the rule nlos uses, its nodes from the board's distance to the "
        "occluder (`nlos_render/transport/interreflection.py`: `occluder_nodes`);"
        " `benchmarks/bench_occluder_quadrature.py`.\n\n"
        + table(rows, COLUMNS, FMT)
        + f"\nBenchmark wall time {time.perf_counter() - t0:.0f} s (2 cores).\n"
    )
    plot(rows, RESULTS / "occluder_quadrature.png")
    write_results("occluder_quadrature", md, {"rows": rows, "reference": list(REFERENCE)})


if __name__ == "__main__":
    main()
