"""``nlos-eval``: SSIM / PSNR / FPS of a trained run or a numerical baseline on a split of the
run's data; writes ``metrics.csv`` (per sample), ``summary.json`` (means, FPS setup,
provenance) and ``figure.png`` to ``<run_dir>/eval/<split>-<method>`` (or ``out_dir``).
A bad value prints one line and exits 2."""

from __future__ import annotations

import hydra
from omegaconf import DictConfig

from nlos_learn.config import CONF_DIR, register_train_configs, validate_eval
from nlos_render.cli import ValidatingCallback, fail
from nlos_render.config import ConfigError, without_hydra


class ValidateEval(ValidatingCallback):
    """Validate the composed evaluation config before anything is written."""

    app = "nlos-eval"

    def check(self, task: DictConfig, config: DictConfig, run_dir: str) -> None:
        validate_eval(task)


@hydra.main(version_base="1.3", config_path=CONF_DIR, config_name="eval")
def app(cfg: DictConfig) -> None:
    from nlos_learn.evaluate import evaluate
    from nlos_render.corpus.manifest import CorpusError
    from nlos_render.progress import configure

    configure(cfg.progress)
    try:
        s = evaluate(without_hydra(cfg))
    except (ConfigError, CorpusError, ValueError) as err:
        fail("nlos-eval", err)
    psnr = f"{s['psnr_mean']:.2f} +- {s['psnr_std']:.2f} dB (dataset {s['dataset_psnr']:.2f} dB)"
    fs = s["fps_setup"]
    where = f"the targets of {s['config']['targets']}" if s["config"]["targets"] else s["split"]
    print(f"nlos-eval: {s['method']} on {where} ({s['n']} samples, {s['data']})")
    at = "x".join(str(v) for v in s["metric_size"])
    print(f"  SSIM {s['ssim_mean']:.4f} +- {s['ssim_std']:.4f}, PSNR {psnr} (at {at} px)")
    print(f"  exact recoveries {s['exact_rate']:.1%} of the targets")
    print(
        f"  {s['fps']:.1f} FPS (batch 1, {fs['device']}, {fs['threads']} threads, "
        f"after {fs['warmup']} warm-up)"
    )
    if "certified_rate" in s and "pair_terms" in s:  # a search finished on a linearisation
        print(
            f"  search finished for {s['certified_rate']:.1%} (the MAP of the pair terms "
            "linearised at the estimate: not a certificate under every order)"
        )
    elif "certified_rate" in s:  # the lattice decoder / engine: how many MAPs are proven
        print(f"  MAP certified (search finished) for {s['certified_rate']:.1%}")
    if s.get("engine") == "pair_terms":  # method=posterior under every order
        print(
            f"  no certificate under every order: a state more probable than the truth found "
            f"for {s['better_than_truth_rate']:.1%} (the MAP exact for at most "
            f"{s['exact_upper']:.1%})"
        )
    if "decodes_per_second" in s:
        print(f"  {s['decodes_per_second']:.1f} decodes/s over every stack decoded")
    for key, (assumed, actual) in s["mismatch"].items():
        print(f"  mismatch: {key} assumed {assumed!r}, the data's {actual!r}")
    print(f"  outputs: {s['out_dir']} (metrics.csv, summary.json, figure.png)")


def main() -> None:
    import sys

    from nlos_learn.assumption import assume_overrides

    register_train_configs()
    sys.argv[1:] = assume_overrides(sys.argv[1:])  # assume.<key>=v adds to an empty node
    app()


if __name__ == "__main__":
    main()
