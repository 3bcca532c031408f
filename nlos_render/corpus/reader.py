"""Reading a corpus (:class:`Corpus`) and recomputing one sample from its manifest alone
(:func:`regenerate`)."""

from __future__ import annotations

import logging
import os
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from nlos_render.corpus.checksums import entry_fails
from nlos_render.corpus.manifest import (
    DATA,
    MARKERS,
    SHARDS,
    CorpusError,
    read_manifest,
)
from nlos_render.corpus.sampler import Sampler, encode
from nlos_render.corpus.seeds import SPLITS

log = logging.getLogger(__name__)


# --------------------------------------------------------------------------------------------
# reader
class Corpus:
    """A complete corpus on disk, opened lazily (the zarr group opens on first read, once per
    process, so it is safe to share across DataLoader workers)."""

    def __init__(self, corpus_dir: Path | str, check: str = "size"):
        """``check``: "size" (every shard file present with its recorded size), "checksum"
        (and its recorded checksum, sha256 or blake3; "sha256" is its older name), or
        "none"."""
        self.dir = Path(corpus_dir)
        self.manifest = read_manifest(self.dir)
        if not self.manifest.get("complete"):
            done = len(list((self.dir / SHARDS).glob(MARKERS)))
            raise CorpusError(
                f"{self.dir}: incomplete ({done} of {self.manifest['n_shards']} shards done): "
                "rerun the same nlos-generate command to finish it"
            )
        if check not in ("size", "checksum", "sha256", "none"):
            raise CorpusError(f"check={check!r}: choose one of ['size', 'checksum', 'none']")
        if check != "none":
            self.verify(digest=check in ("checksum", "sha256"))
        self._group = None
        self._pid = None

    def __len__(self) -> int:
        return int(self.manifest["n"])

    def __getstate__(self):  # a worker opens its own store
        return self.__dict__ | {"_group": None, "_pid": None}

    @property
    def scale(self) -> float:
        return float(self.manifest["normalisation"]["scale"])

    @property
    def group(self):
        if self._group is None or self._pid != os.getpid():
            import zarr

            self._group = zarr.open_group(self.dir / DATA, mode="r")
            self._pid = os.getpid()
        return self._group

    def verify(self, digest: bool = True) -> None:
        """Raise CorpusError naming the first shard file that is missing, truncated or (with
        ``digest``: its recorded checksum) altered."""
        skeleton = {"shard": "seed/split", "files": self.manifest["files"]}
        for shard in [skeleton, *self.manifest["shards"]]:
            for rel, want in shard["files"].items():
                why = entry_fails(self.dir / rel, want, digest)
                if why is not None:
                    raise CorpusError(f"{self.dir}: shard {shard['shard']}: {rel} {why}")

    def indices(self, split: str | None = None) -> np.ndarray:
        """Sample indices of ``split`` ("train", "val", "test") or all."""
        if split is None:
            return np.arange(len(self))
        if split not in SPLITS:
            raise CorpusError(f"split={split!r}: choose one of {list(SPLITS)}")
        return np.flatnonzero(self.read_array("split") == SPLITS.index(split))

    def read_array(self, name: str, index=slice(None)) -> np.ndarray:
        try:
            return np.asarray(self.group[name][index])
        except Exception as err:  # zarr raises many kinds on a damaged shard
            raise CorpusError(
                f"{self.dir}: cannot read {name}[{index}] ({type(err).__name__}: {err}); "
                "check it with Corpus(path, check='sha256')"
            ) from None

    def stack(self, i: int, clean: bool = False) -> np.ndarray:
        """(L, H, W) float32 radiance of sample i (the stored value / scale)."""
        stored = self.read_array("y_clean" if clean else "y", int(i))
        return stored.astype(np.float32) / np.float32(self.scale)

    def target(self, i: int) -> np.ndarray:
        return self.read_array("f", int(i))


def regenerate(corpus_dir: Path | str, index: int, basis_cache: str | None = None) -> dict:
    """Sample ``index`` of a corpus recomputed from its manifest alone, encoded exactly as
    stored: {"f", "y", "y_clean", "noise_k", "params"} (y, y_clean in the stored dtype)."""
    m = read_manifest(corpus_dir)
    cfg = OmegaConf.create(m["config"])
    sampler = Sampler(cfg, basis_cache)
    s = sampler.sample(int(index))
    dtype, scale = m["arrays"]["y"]["dtype"], m["normalisation"]["scale"]
    return {
        "f": s.f,
        "y": encode(s.y, dtype, scale),
        "y_clean": encode(s.y_clean, dtype, scale),
        "noise_k": s.noise_k,
        "params": s.params,
    }
