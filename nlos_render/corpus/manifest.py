"""A corpus's manifest on disk: its format, reading it, and checking it against a config.

Light on imports (no torch, no zarr) so that ``nlos-generate`` refuses a mismatching corpus
before it loads anything heavy.
"""

from __future__ import annotations

import json
from pathlib import Path

from omegaconf import DictConfig

from nlos_render.corpus.config import config_hash, identity

FORMAT, FORMAT_VERSION = "nlos-corpus", 1
DATA, MANIFEST, SHARDS = "data.zarr", "manifest.json", "shards"  # inside a corpus directory
MARKERS = "[0-9]*.json"  # done-markers in SHARDS (not the dot-named temporaries of a write)


class CorpusError(ValueError):
    """A corpus on disk is missing, corrupt, incomplete or does not match; one-line message."""


def read_manifest(corpus_dir: Path | str) -> dict:
    path = Path(corpus_dir) / MANIFEST
    if not path.is_file():
        raise CorpusError(f"{corpus_dir}: no {MANIFEST}: not a corpus (or not created yet)")
    try:
        m = json.loads(path.read_text())
    except (OSError, ValueError) as err:
        raise CorpusError(f"{path}: unreadable manifest ({err})") from None
    if m.get("format") != FORMAT or m.get("format_version") != FORMAT_VERSION:
        raise CorpusError(
            f"{path}: written as {m.get('format')} v{m.get('format_version')}, this version "
            f"reads {FORMAT} v{FORMAT_VERSION}: regenerate it or use a matching nlos"
        )
    return m


def check_matches(corpus_dir: Path, cfg: DictConfig) -> dict:
    """The manifest of an existing corpus, if it was written from this config (hash)."""
    m = read_manifest(corpus_dir)
    want = config_hash(cfg)
    if m.get("config_hash") != want:
        ours, theirs = identity(cfg), m.get("config", {})
        diff = _first_difference(theirs, ours)
        raise CorpusError(
            f"{corpus_dir}: holds a corpus of another config ({diff}); nothing was overwritten: "
            "choose another hydra.run.dir or delete it"
        )
    return m


def _first_difference(a, b, prefix: str = "") -> str:
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            key = f"{prefix}.{k}" if prefix else str(k)
            if k not in b:
                continue  # an execution key of theirs
            if k not in a:
                return f"{key} missing in the corpus"
            d = _first_difference(a[k], b[k], key)
            if d:
                return d
        return ""
    return "" if a == b else f"{prefix}: corpus has {a!r}, config has {b!r}"
