"""Shared by the benchmark scripts: where results go, markdown tables, quiet logging."""

from __future__ import annotations

import logging
from pathlib import Path

from nlos_render.config.schema import REFERENCE_SETTINGS, THREE_BOUNCE

RESULTS = Path(__file__).resolve().parent / "results"
# the paper's protocol at CPU size (25 spots, a 256 px sensor read out 8x8-binned into 32 px
# stacks) under the noise and the light (three bounces) the recorded decoder results were
# measured with (REFERENCE_SETTINGS, THREE_BOUNCE; a later transport.orders=-1 overrides it)
CPU_STACKS = ["scene.camera.resolution=[32,32]", "scene.camera.binning=8"]
PROTOCOL = ["corpus=units_paper", *CPU_STACKS, *REFERENCE_SETTINGS, THREE_BOUNCE]


def table(rows: list[dict], cols: list[str], fmt: dict) -> str:
    """A markdown table of ``rows`` (dicts) with columns ``cols``; ``fmt`` maps a column to a
    format string (default ``{}``)."""
    head = "| " + " | ".join(cols) + " |\n|" + "---|" * len(cols) + "\n"

    def cell(c, v):  # text (a reason, "-") as it is, numbers by the column's format
        return v if isinstance(v, str) else fmt.get(c, "{}").format(v)

    body = "".join("| " + " | ".join(cell(c, r.get(c, "")) for c in cols) + " |\n" for r in rows)
    return head + body


def write_results(stem: str, md: str, data: dict) -> None:
    """results/<stem>.json (``data`` plus the package versions and the git commit) and
    results/<stem>.md (written to a temporary name, then renamed), then the markdown printed."""
    from nlos_render import io

    io.write_json(
        RESULTS / f"{stem}.json", data | {"versions": io.versions(), "git": io.git_state()}
    )
    with io.atomic_path(RESULTS / f"{stem}.md") as tmp:
        tmp.write_text(md)
    print(md)


def quiet() -> None:
    """Scene warnings (e.g. a target visible from the camera) are expected in benchmarks."""
    logging.getLogger("nlos_render").setLevel(logging.ERROR)
