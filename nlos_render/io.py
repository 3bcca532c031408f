"""Writing outputs atomically: EXR stacks, JSON, PNG pictures, provenance.

Every writer writes to a temporary name in the destination directory and renames it into place,
so an interrupted run never leaves a half-written file under the final name.
"""

from __future__ import annotations

import contextlib
import json
import os
import platform
import subprocess
import tempfile
from collections.abc import Iterator
from importlib import metadata
from pathlib import Path

import numpy as np


@contextlib.contextmanager
def atomic_path(path: Path | str) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it to ``path`` if the block succeeds."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(
        prefix=f".{path.name}.", suffix=".tmp" + path.suffix, dir=path.parent
    )
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
    try:
        yield Path(tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def channel_names(n: int) -> list[str]:
    """``l00`` ... for n spots (wider when n > 100)."""
    width = max(2, len(str(n - 1)))
    return [f"l{i:0{width}d}" for i in range(n)]


def write_stack_exr(path: Path | str, stack: np.ndarray) -> None:
    """(L, H, W) stack -> EXR with one float32 channel per spot, named by :func:`channel_names`."""
    import OpenEXR

    stack = np.asarray(stack, dtype=np.float32)
    names = channel_names(len(stack))
    channels = {n: np.ascontiguousarray(img) for n, img in zip(names, stack, strict=True)}
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with atomic_path(path) as tmp:
        with OpenEXR.File(header, channels) as f:
            f.write(str(tmp))


def read_stack_exr(path: Path | str) -> tuple[list[str], np.ndarray]:
    """EXR -> (channel names sorted, (L, H, W) float32)."""
    import OpenEXR

    with OpenEXR.File(str(path), separate_channels=True) as f:
        channels = f.channels()
        names = sorted(channels)
        return names, np.stack([channels[n].pixels for n in names]).astype(np.float32)


def write_json(path: Path | str, obj) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(obj, indent=1, default=_json_default) + "\n")


def _json_default(obj):
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"not JSON serialisable: {type(obj)}")


def versions() -> dict:
    """Versions of Python and the packages that determine the output."""
    out = {"python": platform.python_version()}
    for name in (
        "nlos",
        "numpy",
        "scipy",
        "torch",
        "mitsuba",
        "drjit",
        "hydra-core",
        "omegaconf",
        "shapely",
        "matplotlib",
        "OpenEXR",
    ):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def git_state(where: Path | str | None = None) -> dict:
    """{"commit": sha or None, "dirty": bool or None} of the repository holding the package."""
    where = Path(where or Path(__file__).resolve().parent)

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", *args], cwd=where, capture_output=True, text=True, timeout=10, check=True
        ).stdout.strip()

    try:
        return {
            "commit": git("rev-parse", "HEAD"),
            "dirty": bool(git("status", "--porcelain", "--untracked-files=no")),
        }
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}


def write_png(path: Path | str, fig) -> None:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=fig.dpi)


def contact_sheet(stack: np.ndarray, spot_grid: np.ndarray, title: str, unit: str):
    """A figure of the L images laid out where their spots are on the wall (as seen from the
    camera), on one shared colour scale so relative brightness reads across spots."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows, cols = (int(v) + 1 for v in spot_grid.max(axis=0))
    _, h, w = stack.shape
    gap = max(2, h // 32)
    mosaic = np.full((rows * (h + gap) - gap, cols * (w + gap) - gap), np.nan)
    for img, (r, c) in zip(stack, spot_grid, strict=True):
        mosaic[r * (h + gap) : r * (h + gap) + h, c * (w + gap) : c * (w + gap) + w] = img
    fig, ax = plt.subplots(
        figsize=(1.9 * cols + 1.5, 1.9 * rows + 0.5), dpi=110, constrained_layout=True
    )
    image = ax.imshow(mosaic, cmap="inferno", interpolation="antialiased")
    for l, (r, c) in enumerate(spot_grid):
        ax.text(
            c * (w + gap) + 0.03 * w,
            r * (h + gap) + 0.12 * h,
            f"l{l:02d}  max {stack[l].max():.3g}",
            color="white",
            fontsize=7,
        )
    ax.set_axis_off()
    ax.set_title(title, fontsize=10)
    fig.colorbar(image, ax=ax, shrink=0.7, label=unit)
    return fig


def target_figure(f: np.ndarray, title: str):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(3.6, 3.6), dpi=100, constrained_layout=True)
    ax.imshow(f, cmap="gray", vmin=0.0, vmax=1.0, interpolation="nearest")
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("cell column (camera view, +x right)", fontsize=7)
    ax.set_ylabel("cell row (top = +y)", fontsize=7)
    return fig
