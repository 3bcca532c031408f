"""Writing a corpus: shards in worker processes, each shard's files streamed to disk with
done-markers, resume, and the finished manifest (:func:`generate`, :func:`finalize`)."""

from __future__ import annotations

import contextlib
import json
import logging
import os
import shutil
import sys
import tempfile
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf

from nlos_render import io
from nlos_render.config import GLYPHS, ConfigError
from nlos_render.corpus.basis import VERIFIED
from nlos_render.corpus.checksums import entry_fails, file_entry
from nlos_render.corpus.layout import (
    Layout,
    _chunk_keys,
    _shard_files,
    check_capture,
    layout_for,
    manifest_base,
)
from nlos_render.corpus.manifest import (
    DATA,
    MANIFEST,
    SHARDS,
    CorpusError,
    check_matches,
    read_manifest,
)
from nlos_render.corpus.memory import keep_freed_memory
from nlos_render.corpus.sampler import Sampler, encode, storage_scale, usable_cores
from nlos_render.corpus.seeds import SPLITS, sample_seed, split_codes
from nlos_render.corpus.shard_file import ShardStream, encoded_chunks, write_shard_file
from nlos_render.progress import Progress

log = logging.getLogger(__name__)


# --------------------------------------------------------------------------------------------
# writer
@dataclass
class Report:
    corpus_dir: Path
    written: list[int] = field(default_factory=list)
    skipped: list[int] = field(default_factory=list)
    repaired: list[int] = field(default_factory=list)
    complete: bool = False
    seconds: float = 0.0
    composition: str = ""
    basis_cached: bool | None = None


def _create(corpus_dir: Path, cfg: DictConfig, sampler: Sampler, overrides) -> None:
    """Build the skeleton (arrays, seeds, split, manifest) in a temporary directory beside
    ``corpus_dir`` and rename it into place; a concurrent job that lost the race keeps the
    winner's (identical) skeleton."""
    import zarr
    from zarr.codecs import Crc32cCodec, ZstdCodec

    layout = layout_for(cfg)
    corpus_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{corpus_dir.name}.", dir=corpus_dir.parent))
    try:
        peak = sampler.reference_peak()
        scale = storage_scale(str(cfg.corpus.dtype), peak)
        manifest = manifest_base(cfg, sampler, overrides, scale, peak)
        manifest |= {"complete": False, "shards": []}
        group = zarr.open_group(tmp / DATA, mode="w", zarr_format=3)
        S, n = layout.shard_size, layout.n
        for name, (shape, dtype) in layout.arrays(cfg).items():
            big = name.startswith("y")
            compressors = [Crc32cCodec()]
            if _zstd_level(cfg, name) is not None:
                compressors.insert(0, ZstdCodec(level=_zstd_level(cfg, name)))
            attrs = {"scale": scale, "units": "W m^-2 sr^-1 x scale"} if big else {}
            group.create_array(
                name,
                shape=(n, *shape),
                chunks=(1, *shape),
                shards=(S, *shape),
                dtype=dtype,
                compressors=compressors,
                fill_value=0,
                attributes=attrs,
            )
        seeds = np.array([sample_seed(cfg.seed, i) for i in range(n)], dtype=np.uint64)
        classes = len(GLYPHS) if cfg.target.kind == "glyph" else 0
        codes = split_codes(
            n, int(cfg.corpus.split.test), list(cfg.corpus.split.train_val), cfg.seed, classes
        )
        for name, values in (("seed", seeds), ("split", codes)):
            arr = group.create_array(
                name, shape=(n,), chunks=(n,), dtype=values.dtype, compressors=[ZstdCodec(level=1)]
            )
            arr[:] = values
        manifest["split"]["counts"] = {s: int(np.sum(codes == i)) for i, s in enumerate(SPLITS)}
        manifest["files"] = {  # written once, with the skeleton: seeds and split
            rel: file_entry(tmp / rel, str(cfg.corpus.checksum))
            for rel in (f"{DATA}/seed/c/0", f"{DATA}/split/c/0")
        }
        group.attrs.update(_attrs(manifest))
        (tmp / SHARDS).mkdir()
        io.write_json(tmp / MANIFEST, manifest)
        try:
            os.rename(tmp, corpus_dir)
        except OSError:
            if not (corpus_dir / MANIFEST).is_file():
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _zstd_level(cfg: DictConfig, name: str) -> int | None:
    """The zstd level of per-sample array ``name``'s chunks (before their crc32c), or None:
    the stacks are uncompressed unless ``corpus.compression=zstd``, the small arrays are
    always compressed."""
    return None if name.startswith("y") and cfg.corpus.compression != "zstd" else 1


def _attrs(manifest: dict) -> dict:
    return {"nlos": {k: v for k, v in manifest.items() if k != "shards"}}


def _marker(corpus_dir: Path, shard: int) -> Path:
    return corpus_dir / SHARDS / f"{shard:06d}.json"


def _check_shard(corpus_dir: Path, shard: int) -> str | None:
    """None if shard ``shard``'s marker exists and every file matches it; else why not."""
    try:
        marker = json.loads(_marker(corpus_dir, shard).read_text())
    except (OSError, ValueError):
        return "no done-marker"
    for rel, want in marker["files"].items():
        why = entry_fails(corpus_dir / rel, want)
        if why is not None:
            return f"{rel} {why}"
    return None


def generate(
    cfg: DictConfig,
    corpus_dir: Path | str,
    overrides=(),
    shards: list[int] | None = None,
    progress=None,
) -> Report:
    """Generate (or resume) the corpus of a validated generate config into ``corpus_dir``.

    ``shards``: the shards this call writes (default: ``corpus.job``'s, or all). Done shards are
    skipped (verified by sha256 if ``corpus.verify``); a done shard that fails its checksum
    stops the run with a CorpusError unless ``corpus.repair``. The manifest gets its per-shard
    checksums and ``complete: true`` as soon as every shard is done."""
    import zarr

    t0 = time.perf_counter()
    corpus_dir = Path(corpus_dir)
    layout = layout_for(cfg)
    if (corpus_dir / MANIFEST).exists():
        check_matches(corpus_dir, cfg)
    if shards is None:
        shards = _job_shards(cfg, layout)
    keep_freed_memory()  # the calibration's 256 stacks reuse each other's pages (-0.8 s here)
    sampler = Sampler(cfg)
    if not (corpus_dir / MANIFEST).exists():
        _create(corpus_dir, cfg, sampler, overrides)
        check_matches(corpus_dir, cfg)
    started = read_manifest(corpus_dir)["composition"]
    ours = sampler.basis_info
    for what, theirs, mine in (
        ("basis", started.get("basis_sha256"), ours.get("sha256")),
        (
            "basis factors",
            started.get("factors", {}).get("sha256"),
            ours.get("factors", {}).get("sha256"),
        ),
    ):
        if theirs != mine:
            raise CorpusError(
                f"{corpus_dir}: the {what} of this process (sha256 {mine}) is not the one the "
                f"corpus was started with ({theirs}); share corpus.basis_cache between jobs"
            )
    report = Report(corpus_dir, composition=sampler.compose)
    report.basis_cached = sampler.basis_info.get("cached")
    group = zarr.open_group(corpus_dir / DATA, mode="r+")
    scale = float(group["y"].attrs["scale"])
    with Progress(
        len(shards), "nlos-generate: shards", bool(cfg.get("progress", True)), "shard"
    ) as bar:
        pending = []
        for s in shards:
            if _marker(corpus_dir, s).exists():
                why = _check_shard(corpus_dir, s) if cfg.corpus.verify else None
                if why is None:
                    report.skipped.append(s)
                    bar.update(1)
                    continue
                if not cfg.corpus.repair:
                    raise CorpusError(
                        f"{corpus_dir}: shard {s} is done but {why}; nothing was overwritten: "
                        "rerun with corpus.repair=true to regenerate it"
                    )
                report.repaired.append(s)
                _marker(corpus_dir, s).unlink()
            pending.append(s)

        def done(s: int) -> None:
            report.written.append(s)
            elapsed = time.perf_counter() - t0
            bar.update(1, samples_per_s=len(report.written) * layout.shard_size / elapsed)
            if progress is not None:
                progress(s)

        workers = min(int(cfg.corpus.get("workers", 1)) or usable_cores(), len(pending))
        if workers <= 1:
            keys = _chunk_keys(group, layout, cfg)
            for s in pending:
                _write_shard(keys, corpus_dir, cfg, layout, sampler, s, scale)
                done(s)
        else:
            _write_shards_in_pool(cfg, corpus_dir, scale, pending, workers, done, sampler, group)
        report.written.sort()
    report.complete = finalize(corpus_dir, cfg, layout)
    report.seconds = time.perf_counter() - t0
    return report


_WORKER: dict = {}  # a pool worker's sampler and the shard files' chunk keys


def _worker_init(
    cfg: dict, corpus_dir: str, scale: float, parent: int, once=None, verified=None
) -> None:
    """A spawned shard worker: its own Sampler (the basis memory-mapped from the cache the
    parent filled; ``once``: the parent's corpus exposure, whose background capture the worker
    draws again and checks against the manifest's), the arrays' chunk keys, and one torch
    thread where it renders (the workers share the cores; from the basis it never imports
    torch)."""
    import zarr

    _die_with_parent(parent)
    keep_freed_memory()  # each shard's buffers reuse the last shard's pages
    VERIFIED.update(verified or {})  # the cache files the parent hashed
    c = OmegaConf.create(cfg)
    sampler = Sampler(c, once=once)
    check_capture(sampler, Path(corpus_dir))
    if "torch" in sys.modules and not c.transport.get("threads"):
        sys.modules["torch"].set_num_threads(1)
    _set_worker(c, corpus_dir, sampler, zarr.open_group(Path(corpus_dir) / DATA, mode="r"), scale)


def _set_worker(cfg: DictConfig, corpus_dir, sampler: Sampler, group, scale: float) -> None:
    """What :func:`_worker_shard` writes shards with: in a spawned worker its own, in the
    parent of forked workers the parent's (they inherit it)."""
    layout = layout_for(cfg)
    keys = _chunk_keys(group, layout, cfg)
    _WORKER.update(
        cfg=cfg, corpus_dir=Path(corpus_dir), layout=layout, sampler=sampler, keys=keys, scale=scale
    )


def _die_with_parent(parent: int) -> None:
    """SIGKILL this process when its parent (pid ``parent``) dies, so a killed nlos-generate
    leaves no worker finishing queued shards behind a resumed run's back (Linux: the parent
    death signal, armed here, plus a check that the parent did not die while this worker
    was starting; elsewhere the check only)."""
    import ctypes
    import signal
    import sys

    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG
    if os.getppid() != parent:
        os._exit(1)


def _worker_shard(s: int) -> int:
    w = _WORKER
    _write_shard(w["keys"], w["corpus_dir"], w["cfg"], w["layout"], w["sampler"], s, w["scale"])
    return s


def start_method(cfg: DictConfig, sampler: Sampler) -> str:
    """How ``corpus.workers`` processes start (``corpus.start_method``): "fork" (a copy of
    this process: its sampler, calibrated exposure and imports, in ~10 ms) or "spawn" (a
    fresh interpreter that imports and builds its own sampler, ~2 s at 256 px). ``auto``
    forks where the platform has fork (Linux) and the sampler composes from the basis (a
    forked worker then runs numpy and compiled kernels only); a rendering worker would call
    Dr.Jit and torch, whose thread pools do not survive a fork, so it spawns. Raises
    ConfigError where ``fork`` is asked for and unsafe or unavailable."""
    import multiprocessing

    want = str(cfg.corpus.get("start_method", "auto"))
    can = sys.platform.startswith("linux") and "fork" in multiprocessing.get_all_start_methods()
    safe = sampler.compose == "basis"
    if want == "fork" and not (can and safe):
        why = "this platform has no safe fork" if not can else "a rendering sampler's threads"
        raise ConfigError("corpus.start_method", want, f"cannot fork here ({why}): use spawn")
    if want == "auto":
        return "fork" if can and safe else "spawn"
    return want


def _write_shards_in_pool(
    cfg, corpus_dir: Path, scale: float, shards, workers: int, done, sampler, group
) -> None:
    """``shards`` written by ``workers`` processes (:func:`start_method`); ``done(s)`` in the
    parent as each finishes (any order). Every sample's bytes depend only on the config and
    its index, and each shard has its own files, so the corpus is the single process's, byte
    for byte. An exception (a failed shard, or ``done`` raising) cancels the shards not yet
    started."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    method = start_method(cfg, sampler)
    if method == "fork":  # the workers inherit this process's sampler and chunk keys
        _set_worker(cfg, corpus_dir, sampler, group, scale)
        init, args = _die_with_parent, (os.getpid(),)
    else:
        init, args = _worker_init, (OmegaConf.to_container(cfg, resolve=True), str(corpus_dir))
        args += (scale, os.getpid(), sampler.exposure, dict(VERIFIED))
    pool = ProcessPoolExecutor(
        workers, multiprocessing.get_context(method), initializer=init, initargs=args
    )
    try:
        futures = [pool.submit(_worker_shard, s) for s in shards]
        for fut in as_completed(futures):
            done(fut.result())
    except BaseException:
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    finally:
        _WORKER.clear()
    pool.shutdown(wait=True)


def _job_shards(cfg: DictConfig, layout: Layout) -> list[int]:
    c = cfg.corpus
    if c.job is None:
        return list(range(layout.n_shards))
    lo = int(c.job) * int(c.shards_per_job)
    return list(range(lo, min(layout.n_shards, lo + int(c.shards_per_job))))


def _write_shard(keys, corpus_dir, cfg, layout: Layout, sampler: Sampler, s: int, scale) -> None:
    """Shard ``s``'s files and done-marker (``keys``: :func:`_chunk_keys`)."""
    idx = layout.samples(s)
    # per-sample transport (a Mitsuba render each): a shard takes minutes, so its samples get
    # their own progress (basis-composed samples take milliseconds: the shard bar suffices)
    per_sample = sampler.compose != "basis" and bool(cfg.get("progress", True))
    dtype = str(cfg.corpus.dtype)
    stacks = ["y", "y_clean"] if cfg.corpus.store_clean else ["y"]
    rels = dict(zip(layout.arrays(cfg), _shard_files(keys, layout, cfg, s), strict=True))
    paths = {name: corpus_dir / rel for name, rel in rels.items()}
    for path in paths.values():
        for stale in path.parent.glob(f"{path.name}.*.partial"):  # a killed write's temporary
            stale.unlink(missing_ok=True)
    with contextlib.ExitStack() as open_files:
        # each uncompressed stack encoded where its shard file's bytes are staged, and
        # streamed to disk as the samples are made (nlos_render/corpus/shard_file.py); zstd stacks
        # are held in memory and written with the small arrays below
        direct = {
            name: open_files.enter_context(
                ShardStream(
                    paths[name],
                    len(idx),
                    layout.stack,
                    dtype,
                    layout.shard_size,
                    checksum=str(cfg.corpus.checksum),
                )
            )
            for name in stacks
            if _zstd_level(cfg, name) is None
        }
        data = {
            name: np.empty((len(idx), *layout.stack), dtype)
            for name in stacks
            if name not in direct
        }
        data |= {"f": np.empty((len(idx), *layout.cells), dtype=np.float32), "noise_k": []}
        params = [name for name in layout.arrays(cfg) if name.startswith("params/")]
        data |= {name: [] for name in params}
        by_image = sampler.by_image and stacks == ["y"]
        one_pass = sampler.one_pass and stacks == ["y"]
        with Progress(len(idx), f"nlos-generate: shard {s}", per_sample, "sample") as bar:
            for k, i in enumerate(idx):
                out = {
                    name: direct[name].slot() if name in direct else data[name][k]
                    for name in stacks
                }
                if one_pass:  # the same bytes, composed, captured and encoded tile by tile
                    f, p = sampler.stored(i, scale, out["y"])
                    noise_k = sampler.once[0].k
                elif by_image:  # the same bytes, each image encoded while in cache
                    f, p, images = sampler.noisy_images(i)
                    if isinstance(images, np.ndarray):  # the whole stack at once
                        encode(images, dtype, scale, out=out["y"])
                    else:
                        for l, y in enumerate(images):
                            encode(y, dtype, scale, out=out["y"][l])
                    noise_k = sampler.once[0].k
                else:
                    x = sampler.sample(i)
                    for name in stacks:
                        encode(getattr(x, name), dtype, scale, out=out[name])
                    f, p, noise_k = x.f, x.params, x.noise_k
                for stream in direct.values():
                    stream.commit()
                data["f"][k] = f
                data["noise_k"].append(float(noise_k))
                for name in params:
                    data[name].append(p[name.split("/", 1)[1]])
                bar.update(1)
        # the other arrays' shard files built in memory, as zarr writes them with
        # array.write_empty_chunks (every chunk, so a missing file always means a missing
        # shard; ~1 ms instead of ~100 ms a 256 px shard through zarr's codec pipeline)
        arrays = layout.arrays(cfg)
        files = {
            rels[name]: direct[name].close()
            if name in direct
            else write_shard_file(
                path,
                encoded_chunks(data[name], arrays[name][1], _zstd_level(cfg, name)),
                layout.shard_size,
                str(cfg.corpus.checksum),
            )
            for name, path in paths.items()
        }
    io.write_json(
        _marker(corpus_dir, s),
        {"shard": s, "samples": [idx.start, idx.stop], "files": files},
    )


def finalize(corpus_dir: Path, cfg: DictConfig, layout: Layout | None = None) -> bool:
    """If every shard has its done-marker: write the manifest with all shard checksums and
    ``complete: true`` (atomically) and mirror it in the zarr root attributes. Returns done."""
    import zarr

    layout = layout or layout_for(cfg)
    markers = [_marker(corpus_dir, s) for s in range(layout.n_shards)]
    if not all(p.exists() for p in markers):
        return False
    manifest = read_manifest(corpus_dir)
    if manifest.get("complete"):
        return True
    manifest["shards"] = [json.loads(p.read_text()) for p in markers]
    manifest["complete"] = True
    manifest["completed_at"] = datetime.now(timezone.utc).isoformat(timespec="seconds")
    manifest["total_bytes"] = sum(
        f["bytes"] for sh in manifest["shards"] for f in sh["files"].values()
    )
    group = zarr.open_group(corpus_dir / DATA, mode="r+")
    group.attrs.update(_attrs(manifest))
    io.write_json(corpus_dir / MANIFEST, manifest)
    return True
