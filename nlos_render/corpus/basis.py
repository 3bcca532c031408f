"""The basis A of a corpus, (J, L*H*W) float32, and its factors, cached on disk and checked
by the sha256 and blake3 of a sidecar JSON."""

from __future__ import annotations

import json
import logging
import os
import time
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf

from nlos_render import io
from nlos_render.corpus.checksums import file_digest
from nlos_render.corpus.config import transport_key
from nlos_render.transport.basis_factors import BasisFactors, factorise

log = logging.getLogger(__name__)


# --------------------------------------------------------------------------------------------
# the basis, cached on disk
def basis_columns(
    cfg: DictConfig, cache_dir: str | Path | None = None, transport=None
) -> tuple[np.ndarray, dict]:
    """A as (J, L*H*W) float32 (column j = the stack of cell j alone, flattened L, H, W),
    memory-mapped from ``<cache>/<transport_key>.npy``; computed once and written atomically,
    with its sha256 and blake3 in ``<key>.json`` (checked on every load; a bad file is
    recomputed).

    ``transport``: the config's analytic transport when the caller has one (its radiosity
    system is then built once). Returns (columns, info) with info {"key", "path", "sha256",
    "cached": bool, "seconds"}."""
    key = transport_key(cfg)
    cache = Path(os.path.expanduser(str(cache_dir or cfg.corpus.basis_cache)))
    path, side = cache / f"{key}.npy", cache / f"{key}.json"
    t0 = time.perf_counter()
    digest = _cached_digest(path, side)
    cached = digest is not None
    if not cached:
        if cfg.transport.kind == "mitsuba":  # targeted estimator, one pass per cell
            from nlos_render.mitsuba.transport import MitsubaTransport

            transport = MitsubaTransport.from_config(cfg)
            A = np.asarray(transport.basis())  # (L, H, W, J), the config's seed
        else:
            from nlos_render.transport.analytic import AnalyticTransport

            transport = transport or AnalyticTransport.from_config(cfg)
            A = transport.basis().numpy()  # (L, H, W, J)
        cols = np.ascontiguousarray(A.reshape(-1, A.shape[-1]).T, dtype=np.float32)
        with io.atomic_path(path) as tmp:
            with open(tmp, "wb") as fh:
                np.save(fh, cols)
            meta = {
                "shape": [int(v) for v in A.shape],
                "layout": "(J, L*H*W)",
                "scene": OmegaConf.to_container(cfg.scene, resolve=True),
                "transport": transport.to_meta(),
            }
            digest = _cache_sidecar(tmp, side, meta)  # before the .npy lands: it has its digests
            cols = np.load(tmp, mmap_mode="r")  # this very file, whoever renames last
    else:
        cols = np.load(path, mmap_mode="r")
    info = {
        "key": key,
        "path": str(path),
        "sha256": digest,
        "cached": cached,
        "seconds": time.perf_counter() - t0,
    }
    return cols, info


def cached_factors(cols: np.ndarray, info: dict, L: int, tol: float) -> tuple[BasisFactors, dict]:
    """The :class:`BasisFactors` of a cached basis (``info`` from :func:`basis_columns`) within
    ``tol``, cached beside it as ``<key>.factors-<tol>.npz`` (sha256 and blake3 in its ``.json``,
    checked on every load). Returns (factors, info) with info {"sha256", "cached", "seconds",
    rank, tol, max_error, shape}."""
    path = Path(info["path"]).with_suffix(f".factors-{tol:g}.npz")
    side = path.with_suffix(".json")
    t0 = time.perf_counter()
    digest = _cached_digest(path, side, basis_sha256=info["sha256"])
    cached = digest is not None
    if cached:
        with np.load(path) as z:
            factors = BasisFactors(z["U"], z["V"], float(tol), float(z["max_error"]))
    else:
        factors = factorise(cols, L, tol)
        with io.atomic_path(path) as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, U=factors.U, V=factors.V, max_error=factors.max_error)
            digest = _cache_sidecar(tmp, side, {"basis_sha256": info["sha256"]} | factors.meta())
    meta = {"sha256": digest, "cached": cached, "seconds": time.perf_counter() - t0}
    return factors, meta | factors.meta()


# digests of cache files this process (or the parent that started it) has read, by (path,
# size, mtime_ns, inode, algorithm): a shard worker or a DataLoader worker does not hash the
# 420 MB basis again; a file rewritten (a new inode on rename) or touched is hashed anew
VERIFIED: dict[tuple, str] = {}


def _verified(path: Path, algorithm: str) -> str:
    st = path.stat()
    key = (str(path.resolve()), st.st_size, st.st_mtime_ns, st.st_ino, algorithm)
    if key not in VERIFIED:
        VERIFIED[key] = file_digest(path, algorithm)
    return VERIFIED[key]


def _cache_sidecar(path: Path, side: Path, meta: dict) -> str:
    """Write the sidecar ``side`` of the cache file ``path``: ``meta`` with the file's sha256
    (what manifests record, returned) and blake3 (what loads check: ~0.1 s for the 420 MB
    basis, not ~0.5)."""
    digest = file_digest(path)
    io.write_json(side, {"sha256": digest, "blake3": file_digest(path, "blake3")} | meta)
    return digest


def _cached_digest(path: Path, side: Path, **expect) -> str | None:
    """The sha256 of a cached file if it matches its sidecar (by the sidecar's blake3, else
    its sha256, the blake3 then added) and the sidecar holds the values ``expect`` (e.g. the
    basis a factorisation is of), else None."""
    try:
        sidecar = json.loads(side.read_text())
        want = sidecar["sha256"]
    except (OSError, ValueError, KeyError):
        return None
    if any(sidecar.get(key) != value for key, value in expect.items()):
        return None
    algorithm = "blake3" if "blake3" in sidecar else "sha256"
    if not path.is_file() or _verified(path, algorithm) != sidecar[algorithm]:
        log.warning("basis cache %s does not match its checksum: recomputing it", path)
        return None
    if algorithm == "sha256":  # a sidecar of before blake3: checked the slow way once
        try:
            io.write_json(side, sidecar | {"blake3": _verified(path, "blake3")})
        except OSError:  # a read-only cache stays as it is, checked by its sha256
            pass
    return want
