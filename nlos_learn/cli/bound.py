"""``nlos-bound``: the linear and Bayes bounds of a scene (:mod:`nlos_learn.bayes.bound`); writes
``bound.json`` (the numbers, the resolved config, provenance) and ``bound.png`` (per-target
posterior-mean and MAP SSIM, the whitened singular values) to the run directory. ``-m``
sweeps; each point has its own directory and ``outputs/bound/sweep/summary.json`` collects
them. A bad value prints one line and exits 2."""

from __future__ import annotations

from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

# nlos-generate's resolvers (run directory names) are registered on import
import nlos_render.cli.generate  # noqa: F401,E402
from nlos_learn.config import register_bound_configs, validate_bound
from nlos_render.cli import ValidatingCallback, fail
from nlos_render.config import CONF_DIR, ConfigError, without_hydra
from nlos_render.progress import configure

SHOWN = (
    "cond",
    "above_noise",
    "lmmse_psnr",
    "posterior_ssim",
    "posterior_psnr",
    "posterior_dataset_psnr",
    "map_ssim",
    "exact_rate",
    "better_than_truth_rate",
    "certified_rate",  # lattice engine: searches finished (the MAP exact)
    "exact_upper",  # transport.orders=-1: 1 - better_than_truth_rate
    "rhat_max",  # tempering engine: split R-hat over chain groups
    "converged_rate",
    "seconds_per_target",
)


def shown(r: dict) -> dict:
    """The headline keys of a result (an engine reports only its own convergence keys)."""
    return {k: r[k] for k in SHOWN if k in r}


def convergence(r: dict) -> str:
    """One line on how far the engine's numbers can be trusted."""
    if r.get("engine") == "pair_terms":
        return (
            f"no certificate under interreflection: a state more probable than the truth "
            f"found for {r['better_than_truth_rate']:.0%} (the MAP exact for at most "
            f"{r['exact_upper']:.0%})"
        )
    if "certified_rate" in r:
        return (
            f"lattice search finished (MAP exact) for {r['certified_rate']:.0%}, "
            f"{r['states_mean']:.1f} states per target within the spread"
        )
    return (
        f"R-hat max {r['rhat_max']:.3f} (< 1.05 for {r['converged_rate']:.0%}), "
        f"swap acceptance >= {r['swap_acceptance_min']:.2f}"
    )


class ValidateBound(ValidatingCallback):
    app = "nlos-bound"

    def check(self, task: DictConfig, config: DictConfig, run_dir: str) -> None:
        validate_bound(task)


def run(task: DictConfig, out_dir: Path, overrides=()) -> dict:
    """Measure, then write bound.json and bound.png into ``out_dir`` (atomically)."""
    from nlos_learn.bayes.bound import measure
    from nlos_learn.bayes.pair_bound import measure_pair_terms
    from nlos_render import io

    pair_terms = task.transport.get("orders", 0)  # every wall <-> board order: not A f
    result = measure_pair_terms(task) if pair_terms else measure(task)
    record = shown(result) | result
    record |= {
        "overrides": list(overrides),
        "config": OmegaConf.to_container(task, resolve=True),
        "versions": io.versions(),
        "git": io.git_state(),
    }
    io.write_json(out_dir / "bound.json", record)
    io.write_png(out_dir / "bound.png", figure(result, " ".join(overrides) or "default"))
    return record


def figure(r: dict, title: str):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.4), constrained_layout=True)
    pt = r["per_target"]
    a.scatter(pt["n_lit"], pt["posterior_ssim"], s=12, label="posterior mean")
    a.scatter(pt["n_lit"], pt["map_ssim"], s=12, marker="x", label="MAP")
    a.axhline(0.9193, color="k", lw=0.8, ls="--", label="paper 0.9193")
    a.set_xlabel("lit cells")
    a.set_ylabel(f"SSIM at {r['metric_size'][0]} px")
    a.legend(fontsize=7)
    sv = r["whitened_singular_values"]
    b.semilogy(range(1, len(sv) + 1), sv, ".-")
    b.axhline(1.0, color="k", lw=0.8)
    b.set_xlabel("component")
    b.set_ylabel("whitened singular value")
    fig.suptitle(
        f"{title}: posterior SSIM {r['posterior_ssim']:.3f}, {r['posterior_psnr']:.2f} dB; "
        f"MAP SSIM {r['map_ssim']:.3f}; {convergence(r)}",
        fontsize=8,
    )
    return fig


class SweepSummary(Callback):
    """After a multirun: ``<sweep dir>/summary.json``, one row per point."""

    def on_multirun_end(self, config: DictConfig, **kwargs) -> None:
        import json

        from nlos_render import io

        sweep = Path(config.hydra.sweep.dir)
        rows = []
        for path in sorted(sweep.glob("*/bound.json")):
            r = json.loads(path.read_text())
            rows.append({"point": path.parent.name, "overrides": r["overrides"]} | shown(r))
        io.write_json(sweep / "summary.json", {"rows": rows})


@hydra.main(version_base="1.3", config_path=CONF_DIR, config_name="bound")
def app(cfg: DictConfig) -> None:
    hc = HydraConfig.get()
    task = without_hydra(cfg)
    configure(task.progress)
    out_dir = Path(task.bound.out_dir or hc.runtime.output_dir)
    try:
        r = run(task, out_dir, overrides=list(hc.overrides.task))
    except ConfigError as err:
        fail("nlos-bound", err)
    print(f"nlos-bound: {r['targets']} test targets, {' '.join(r['overrides']) or 'default'}")
    print(
        f"  linear: cond {r['cond']:.2e}, {r['above_noise']} of "
        f"{len(r['whitened_singular_values'])} components above the noise, "
        f"LMMSE {r['lmmse_psnr']:.2f} dB"
    )
    print(
        f"  posterior mean: SSIM {r['posterior_ssim']:.4f}, PSNR {r['posterior_psnr']:.2f} dB "
        f"(dataset {r['posterior_dataset_psnr']:.2f} dB); MAP: SSIM {r['map_ssim']:.4f}, "
        f"exact {r['exact_rate']:.0%}, "
        f"more probable than the truth {r['better_than_truth_rate']:.0%}"
    )
    print(f"  convergence: {convergence(r)}; {r['seconds_per_target']:.2f} s/target")
    print(f"  outputs: {out_dir} (bound.json, bound.png)")


def main() -> None:
    register_bound_configs()
    app()


if __name__ == "__main__":
    main()
