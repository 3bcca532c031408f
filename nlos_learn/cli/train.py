"""``nlos-train``: train (or resume) a reconstruction model (Hydra app; ``-m`` sweeps).

The run directory ``outputs/train/<name>/<overrides>`` is a function of the command line (less
execution keys such as ``train.epochs``), so the same command resumes from
``checkpoints/last.pt``. Values are validated before Hydra writes anything (a callback); a bad
value, or data that do not fit the model, prints one line and exits 2.
"""

from __future__ import annotations

from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from nlos_learn.config import CONF_DIR, register_train_configs, validate_train
from nlos_render.cli import ValidatingCallback, fail
from nlos_render.config import ConfigError, without_hydra

OmegaConf.register_new_resolver("nlos_dirname", lambda s: s or "default", replace=True)


class ValidateTrain(ValidatingCallback):
    """Validate the composed training config before anything is written."""

    app = "nlos-train"

    def check(self, task: DictConfig, config: DictConfig, run_dir: str) -> None:
        validate_train(task)


@hydra.main(version_base="1.3", config_path=CONF_DIR, config_name="train")
def app(cfg: DictConfig) -> None:
    from nlos_learn.train import train
    from nlos_render.corpus.manifest import CorpusError
    from nlos_render.corpus.memory import keep_freed_memory
    from nlos_render.progress import configure

    keep_freed_memory()  # batches reuse freed pages: no page faults per 256 px batch
    outdir = Path(HydraConfig.get().runtime.output_dir)
    task = without_hydra(cfg)
    configure(task.progress)
    try:
        result = train(task, outdir)
    except (ConfigError, CorpusError, ValueError) as err:
        fail("nlos-train", err, str(outdir))
    info, hist = result["data"], result["history"]
    print(
        f"nlos-train: {task.name}: {task.model.name} on {info.spots} spots x "
        f"{info.size[0]}x{info.size[1]} px -> {info.cells[0]}x{info.cells[1]} cells ({info.source})"
    )
    for e in hist:
        val = (
            f", val loss {e['val_loss']:.4f}, val SSIM {e['val_ssim']:.4f}"
            if "val_ssim" in e
            else ""
        )
        print(
            f"  epoch {e['epoch']}: lr {e['lr']:.3g}, train loss {e['train_loss']:.4f}{val}, "
            f"{e['seconds']:.1f} s"
        )
    if result["stopped_early"]:
        print(f"  stopped early (train.patience={task.train.patience})")
    print(f"  run: {outdir} (checkpoints/best.pt, checkpoints/last.pt, history.json)")


def main() -> None:
    register_train_configs()
    app()


if __name__ == "__main__":
    main()
