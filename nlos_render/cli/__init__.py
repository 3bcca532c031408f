"""Command-line apps (Hydra). Shared here: checking a config before anything is written, and
failing with one line and nothing left on disk."""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

from hydra.experimental.callback import Callback
from omegaconf import DictConfig

from nlos_render.config import CONF_DIR, ConfigError  # noqa: F401  (CONF_DIR re-exported)


def remove_hydra_only_dir(run_dir: str | Path) -> None:
    """Remove ``run_dir`` if it holds nothing but Hydra's own files (``.hydra/``, logs)."""
    path = Path(run_dir)
    if path.is_dir() and all(p.name == ".hydra" or p.suffix == ".log" for p in path.iterdir()):
        shutil.rmtree(path, ignore_errors=True)


def fail(app: str, err: Exception, run_dir: str | Path | None = None, other: str = "error"):
    """``<app>: invalid config: <err>`` (``<app>: <other>: <err>`` for errors that are not a
    ConfigError) on stderr and exit 2, removing a Hydra-only ``run_dir``."""
    if run_dir is not None:
        remove_hydra_only_dir(run_dir)
    kind = "invalid config" if isinstance(err, ConfigError) else other
    print(f"{app}: {kind}: {err}", file=sys.stderr)
    raise SystemExit(2)


class ValidatingCallback(Callback):
    """Checks the composed config before anything is written: at run start (a single run's
    directory does not exist yet) and, in a multirun, per job, whose values are known only
    then (the job directory Hydra just made, holding only its own files, is removed on
    failure). Subclasses set ``app`` and implement ``check``; ``errors`` are reported as one
    line (``other`` names those that are not a ConfigError)."""

    app = "nlos"
    other = "error"
    errors: tuple[type[Exception], ...] = (ConfigError,)

    def check(self, task: DictConfig, config: DictConfig, run_dir: str) -> None:
        """Raise one of ``errors`` if ``task`` (the config without ``hydra``) is unusable."""
        raise NotImplementedError

    def _checked(self, config: DictConfig, run_dir: str, remove: str | None) -> None:
        from nlos_render.config import without_hydra

        try:
            self.check(without_hydra(config), config, run_dir)
        except self.errors as err:
            fail(self.app, err, remove, self.other)

    def on_run_start(self, config: DictConfig, **kwargs) -> None:
        self._checked(config, str(config.hydra.run.dir), None)

    def on_job_start(self, config: DictConfig, **kwargs) -> None:
        if config.hydra.mode.name == "MULTIRUN":
            out = config.hydra.runtime.output_dir
            self._checked(config, out, out)
