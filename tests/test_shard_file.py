"""nlos_render/shard_file.py against zarr-python: the shard files written directly are byte for
byte those zarr writes for the same values (full and partial shards, an all-zero chunk, float16
and float32), and a corpus's stack shards are the files zarr writes for what it reads back."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import zarr
from test_corpus import small
from zarr.codecs import Crc32cCodec

from nlos_render.corpus import DATA, Corpus, generate
from nlos_render.shard_file import ShardBuffer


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


@pytest.mark.parametrize("dtype", ["float16", "float32"])
def test_shard_buffer_writes_zarrs_bytes(tmp_path, dtype):
    rng = np.random.default_rng(0)
    values = rng.normal(0, 100, (7, 2, 3, 5)).astype(dtype)
    values[1] = 0  # a chunk of fill values: written all the same
    values[2, 0, 0, 0] = -0.0
    want = zarr_shard_files(tmp_path / "zarr", values, 4)
    for s, lo in enumerate((0, 4)):
        part = values[lo : lo + 4]  # the second shard holds 3 of its 4 samples
        buffer = ShardBuffer(len(part), part.shape[1:], dtype, slots=4)
        buffer.array[:] = part
        path = tmp_path / "direct" / str(s)
        info = buffer.write(path)
        assert path.read_bytes() == want[s]
        assert info["bytes"] == len(want[s]) and not list(path.parent.glob("*.partial"))


def test_corpus_stack_shards_are_zarrs(tmp_path):
    """A corpus (float16, y and y_clean, a last shard part full) against zarr rewriting the
    stacks it reads back, with the corpus's own array metadata."""
    over = ["corpus.n=10", "corpus.split.test=2", "corpus.store_clean=true"]
    generate(small(tmp_path, *over), tmp_path / "c")
    corpus = Corpus(tmp_path / "c", check="sha256")  # the recorded checksums hold
    for name in ("y", "y_clean"):
        meta = tmp_path / "c" / DATA / name / "zarr.json"
        want = zarr_shard_files(tmp_path / f"zarr_{name}", corpus.read_array(name), 4, meta)
        for s in range(3):
            got = (tmp_path / "c" / DATA / name / "c" / str(s) / "0" / "0" / "0").read_bytes()
            assert got == want[s]


def test_buffered_and_refused_direct_writes_give_the_same_file(tmp_path, monkeypatch):
    """The buffered write, and O_DIRECT refused by the file system (EINVAL at open, or at the
    first write), leave the same file as O_DIRECT, and no temporary."""
    import errno
    import os

    values = np.random.default_rng(1).normal(0, 10, (3, 4, 7)).astype("float16")
    buffer = ShardBuffer(3, (4, 7), "float16", slots=4)
    buffer.array[:] = values
    want = buffer.write(tmp_path / "direct")
    assert buffer.write(tmp_path / "buffered", direct=False) == want
    real_open, real_write = os.open, os.write

    def refuse_open(path, flags, *a):
        if flags & getattr(os, "O_DIRECT", 0):
            raise OSError(errno.EINVAL, "O_DIRECT refused")
        return real_open(path, flags, *a)

    def refuse_write(fd, data):
        if len(data) % 4096 == 0:  # the direct write's whole pages (the file: 248 bytes)
            raise OSError(errno.EINVAL, "O_DIRECT refused")
        return real_write(fd, data)

    for name, patch in (("open", refuse_open), ("write", refuse_write)):
        with monkeypatch.context() as m:
            m.setattr(os, name, patch)
            assert buffer.write(tmp_path / name) == want
    for name in ("direct", "buffered", "open", "write"):
        assert (tmp_path / name).read_bytes() == (tmp_path / "direct").read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["buffered", "direct", "open", "write"]
    with pytest.raises(ValueError, match="do not fit"):
        ShardBuffer(5, (2,), "float16", slots=4)
