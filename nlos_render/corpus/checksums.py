"""A corpus's file checksums: each file's entry in its shard's done-marker and the manifest is
{"<algorithm>": hex digest, "bytes": size}, the algorithm ``corpus.checksum``'s:

- ``blake3`` (the default): what ``b3sum`` prints; ~4x faster here (5.6 against 1.3 GB/s on
  one core, with SHA-NI), ~1.8 ms less a 256 px float16 sample, where the shard's hash is the
  largest cost after the sample itself (nlos_render/corpus/shard_file.py);
- ``sha256``: what ``sha256sum`` prints.

Both are cryptographic: either detects any change to a file. A corpus resumed with another
``corpus.checksum`` keeps its done shards' entries; every entry names its own algorithm.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

ALGORITHMS = ("sha256", "blake3")
BLOCK = 1 << 24  # bytes a read when a file is hashed from disk


def hasher(algorithm: str):
    """A new hash object of ``algorithm`` (``update`` releases the GIL for large buffers)."""
    if algorithm == "sha256":
        return hashlib.sha256()
    if algorithm == "blake3":
        from blake3 import blake3

        return blake3()
    raise ValueError(f"checksum {algorithm!r}: choose one of {list(ALGORITHMS)}")


def file_digest(path: Path, algorithm: str = "sha256") -> str:
    """The hex digest of the file at ``path``."""
    h = hasher(algorithm)
    with open(path, "rb") as fh:
        while block := fh.read(BLOCK):
            h.update(block)
    return h.hexdigest()


def file_entry(path: Path, algorithm: str) -> dict:
    """{algorithm: hex digest, "bytes": size} of the file at ``path``."""
    return {algorithm: file_digest(path, algorithm), "bytes": Path(path).stat().st_size}


def algorithm_of(entry: dict) -> str:
    """The algorithm of a file's entry (the one of ALGORITHMS it holds)."""
    found = [a for a in ALGORITHMS if a in entry]
    if len(found) != 1:
        raise ValueError(f"a file entry holds no one checksum of {list(ALGORITHMS)}: {entry}")
    return found[0]


def entry_fails(path: Path, entry: dict, digest: bool = True) -> str | None:
    """Why the file at ``path`` is not the one its ``entry`` records ("is missing", its size,
    or, with ``digest``, "fails its <algorithm>"), or None."""
    path = Path(path)
    if not path.is_file():
        return "is missing"
    size = path.stat().st_size
    if size != entry["bytes"]:
        return f"is truncated or altered ({size} bytes, its record says {entry['bytes']})"
    algorithm = algorithm_of(entry)
    if digest and file_digest(path, algorithm) != entry[algorithm]:
        return f"fails its {algorithm} (corrupt)"
    return None
