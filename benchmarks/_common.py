"""Shared by the benchmark scripts: where results go, markdown tables, quiet logging."""

from __future__ import annotations

import logging
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"


def table(rows: list[dict], cols: list[str], fmt: dict) -> str:
    """A markdown table of ``rows`` (dicts) with columns ``cols``; ``fmt`` maps a column to a
    format string (default ``{}``)."""
    head = "| " + " | ".join(cols) + " |\n|" + "---|" * len(cols) + "\n"

    def cell(c, v):  # text (a reason, "-") as it is, numbers by the column's format
        return v if isinstance(v, str) else fmt.get(c, "{}").format(v)

    body = "".join("| " + " | ".join(cell(c, r[c]) for c in cols) + " |\n" for r in rows)
    return head + body


def quiet() -> None:
    """Scene warnings (e.g. a target visible from the camera) are expected in benchmarks."""
    logging.getLogger("nlos_render").setLevel(logging.ERROR)
