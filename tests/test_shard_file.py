"""corpus/shard_file.py against zarr-python: the shard files written directly are byte for
byte those zarr writes for the same values (full and partial shards, an all-zero chunk, float16
and float32), and a corpus's stack shards are the files zarr writes for what it reads back."""

from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

import numpy as np
import pytest
import zarr
from test_corpus import small
from zarr.codecs import Crc32cCodec

from nlos_render.corpus import shard_file
from nlos_render.corpus.checksums import ALGORITHMS
from nlos_render.corpus.config import compose
from nlos_render.corpus.manifest import DATA
from nlos_render.corpus.reader import Corpus
from nlos_render.corpus.shard_file import ShardStream
from nlos_render.corpus.writer import generate


def zarr_shard_files(where: Path, values: np.ndarray, shard: int, metadata=None) -> list[bytes]:
    """The shard files zarr writes for ``values`` (n, *shape), every chunk written: into an
    array declared as corpus._create declares an uncompressed stack, or by ``metadata`` (a
    zarr.json to copy)."""
    n, shape = values.shape[0], values.shape[1:]
    if metadata is None:
        zarr.open_group(where, mode="w", zarr_format=3).create_array(
            "y",
            shape=values.shape,
            chunks=(1, *shape),
            shards=(shard, *shape),
            dtype=values.dtype,
            compressors=[Crc32cCodec()],
            fill_value=0,
        )
    else:
        (where / "y").mkdir(parents=True)
        shutil.copy(metadata, where / "y" / "zarr.json")
    with zarr.config.set({"array.write_empty_chunks": True}):
        arr = zarr.open_array(where / "y", mode="r+")
        arr[:] = values
    keys = [arr.metadata.encode_chunk_key((s, *[0] * len(shape))) for s in range(-(-n // shard))]
    return [(where / "y" / key).read_bytes() for key in keys]


def stream_file(path: Path, values: np.ndarray, slots: int, **kw) -> dict:
    """The shard file of ``values`` (count, *shape) written by a ShardStream, chunk by chunk."""
    with ShardStream(path, len(values), values.shape[1:], values.dtype.name, slots, **kw) as out:
        for v in values:
            out.slot()[...] = v
            out.commit()
        return out.close()


@pytest.mark.parametrize("dtype", ["float16", "float32"])
@pytest.mark.parametrize("stage", [shard_file.STAGE, 1])
@pytest.mark.parametrize("checksum", ALGORITHMS)
def test_shard_stream_writes_zarrs_bytes(tmp_path, monkeypatch, dtype, stage, checksum):
    """Full and partial shards; staged whole (the default stage) and a chunk a write (each
    write's part page carried to the other buffer); the checksum of the file's bytes."""
    from blake3 import blake3

    digest = {"sha256": hashlib.sha256, "blake3": blake3}[checksum]
    monkeypatch.setattr(shard_file, "STAGE", stage)
    rng = np.random.default_rng(0)
    values = rng.normal(0, 100, (7, 3, 41, 53)).astype(dtype)  # chunks of 13 or 26 kB
    values[1] = 0  # a chunk of fill values: written all the same
    values[2, 0, 0, 0] = -0.0
    want = zarr_shard_files(tmp_path / "zarr", values, 4)
    for s, lo in enumerate((0, 4)):
        path = tmp_path / "direct" / str(s)
        info = stream_file(path, values[lo : lo + 4], slots=4, checksum=checksum)
        assert path.read_bytes() == want[s]  # the second shard holds 3 of its 4 samples
        assert info == {checksum: digest(want[s]).hexdigest(), "bytes": len(want[s])}
        assert not list(path.parent.glob("*.partial"))


GLYPHS = ["corpus=glyphs", "scene.camera.resolution=[16,16]", "scene.scan.grid=[3,3]"]


@pytest.mark.parametrize(
    "extra",
    [
        ["corpus.store_clean=true"],  # float16 stacks, y and y_clean; units params
        ["corpus.compression=zstd", "corpus.dtype=float32"],  # zstd stacks
        GLYPHS,  # glyph params (uint8, float32, (2,) float32)
    ],
)
def test_corpus_shards_are_zarrs(tmp_path, extra):
    """Every per-sample array's shard files (the stacks streamed, the small arrays built in
    memory; a last shard part full) against zarr rewriting what it reads back, with the
    corpus's own array metadata."""
    over = [*extra, "corpus.n=10", "corpus.shard_size=4", "corpus.split.test=2"]
    cache = f"corpus.basis_cache={tmp_path / 'basis'}"
    generate(compose([*over, cache]) if extra is GLYPHS else small(tmp_path, *over), tmp_path / "c")
    corpus = Corpus(tmp_path / "c", check="checksum")  # the recorded checksums hold
    names = [n for n in corpus.manifest["arrays"] if n not in ("seed", "split")]
    assert {"y", "f", "noise_k"} <= set(names) and any(n.startswith("params/") for n in names)
    for name in names:
        meta = tmp_path / "c" / DATA / name / "zarr.json"
        values = corpus.read_array(name)
        want = zarr_shard_files(tmp_path / f"zarr_{name}", values, 4, meta)
        for s in range(3):
            key = "/".join(["c", str(s)] + ["0"] * (values.ndim - 1))
            assert (tmp_path / "c" / DATA / name / key).read_bytes() == want[s], (name, s)


def test_buffered_and_refused_direct_writes_give_the_same_file(tmp_path, monkeypatch):
    """The buffered write, and O_DIRECT refused by the file system (EINVAL at open, or at the
    first write), leave the same file as O_DIRECT, and no temporary."""
    import errno
    import fcntl
    import os

    monkeypatch.setattr(shard_file, "STAGE", 1)  # several writes a file
    values = np.random.default_rng(1).normal(0, 10, (3, 40, 70)).astype("float16")
    want = stream_file(tmp_path / "direct", values, 4)
    assert stream_file(tmp_path / "buffered", values, 4, direct=False) == want
    real_open, real_write = os.open, os.pwrite

    def refuse_open(path, flags, *a):
        if flags & getattr(os, "O_DIRECT", 0):
            raise OSError(errno.EINVAL, "O_DIRECT refused")
        return real_open(path, flags, *a)

    def refuse_write(fd, data, offset):
        if fcntl.fcntl(fd, fcntl.F_GETFL) & getattr(os, "O_DIRECT", 0):
            raise OSError(errno.EINVAL, "O_DIRECT refused")
        return real_write(fd, data, offset)

    for name, patch in (("open", refuse_open), ("pwrite", refuse_write)):
        with monkeypatch.context() as m:
            m.setattr(os, name, patch)
            assert stream_file(tmp_path / name, values, 4) == want
    for name in ("direct", "buffered", "open", "pwrite"):
        assert (tmp_path / name).read_bytes() == (tmp_path / "direct").read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["buffered", "direct", "open", "pwrite"]
    with pytest.raises(ValueError, match="do not fit"):
        ShardStream(tmp_path / "x", 5, (2,), "float16", slots=4)


def test_a_failed_shard_leaves_no_file(tmp_path, monkeypatch):
    """A write that fails past the first (ENOSPC), a sample that raises, and a stream closed
    short of its chunks leave neither the file nor its temporary."""
    import errno
    import os

    monkeypatch.setattr(shard_file, "STAGE", 1)
    values = np.ones((3, 40, 70), "float16")
    real_write = os.pwrite

    def disk_full(fd, data, offset):
        if offset > 0:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_write(fd, data, offset)

    with monkeypatch.context() as m:
        m.setattr(os, "pwrite", disk_full)
        with pytest.raises(OSError, match="No space"):
            stream_file(tmp_path / "full", values, 4)
    with pytest.raises(RuntimeError, match="a sample failed"):
        with ShardStream(tmp_path / "raised", 3, values.shape[1:], "float16") as out:
            out.slot()[...] = 1
            out.commit()
            raise RuntimeError("a sample failed")
    with ShardStream(tmp_path / "short", 3, values.shape[1:], "float16") as out:
        out.slot()[...] = 1
        out.commit()
        with pytest.raises(ValueError, match="1 of the shard's 3 chunks"):
            out.close()
    assert list(tmp_path.iterdir()) == []
