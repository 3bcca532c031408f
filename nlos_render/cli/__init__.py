"""Command-line apps (Hydra). Shared here: failing with one line and nothing left on disk."""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

from nlos_render.config import CONF_DIR  # noqa: F401  (re-exported for the apps)


def remove_hydra_only_dir(run_dir: str | Path) -> None:
    """Remove ``run_dir`` if it holds nothing but Hydra's own files (``.hydra/``, logs)."""
    path = Path(run_dir)
    if path.is_dir() and all(p.name == ".hydra" or p.suffix == ".log" for p in path.iterdir()):
        shutil.rmtree(path, ignore_errors=True)


def fail(app: str, kind: str, err: Exception, run_dir: str | Path | None = None) -> None:
    """``<app>: <kind>: <err>`` on stderr and exit 2, removing a Hydra-only ``run_dir``."""
    if run_dir is not None:
        remove_hydra_only_dir(run_dir)
    print(f"{app}: {kind}: {err}", file=sys.stderr)
    raise SystemExit(2)
