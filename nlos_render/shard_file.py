"""A corpus's stack shards written directly: one zarr v3 shard file per shard, made in memory
and written in one pass, byte for byte the file zarr-python writes for the corpus's
uncompressed stack arrays (tests/test_shard_file.py compares the two).

The format (zarr v3 ``sharding_indexed``, as corpus._create declares the arrays ``y`` and
``y_clean`` when ``corpus.compression`` is not zstd): the shard's inner chunks, one per sample
(1, L, H, W), in order, each its little-endian bytes followed by their crc32c (4 bytes, little
endian); then the index, (shard size, 2) uint64 (offset, length) little endian, and its own
crc32c; a last shard's slots past the array's end are marked missing (2^64 - 1 twice). Every
chunk is written, as corpus._write_shard writes with ``array.write_empty_chunks``.

zarr's path for a 64-sample 256 px shard (210 MB) costs ~25-60 ms a sample here (its codec
pipeline copies each chunk several times); this one writes the stacks where the samples are
encoded, and hashes the file from memory instead of reading it back. The file is written with
O_DIRECT where the file system allows it (else buffered): the bytes go from this buffer to the
disk, ~0.15 s for 210 MB here, where buffered writes into fresh page-cache pages took 0.06 to
1.9 s (on this project's VMs a page touched for the first time costs ~5-10 us).
"""

from __future__ import annotations

import errno
import hashlib
import math
import os
import uuid
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import crc32c
import numpy as np

CRC_BYTES, INDEX_ENTRY = 4, 16  # a crc32c; one (offset, length) pair of uint64
MISSING = np.uint64(2**64 - 1)  # the index entry of a chunk not written
# bytes a write call: one buffered call of a whole 210 MB shard took ~1.5 s here, 64 MiB ones
# ~0.15 s; and the alignment of O_DIRECT's buffer address and lengths (a page: any block size)
WRITE_BLOCK, ALIGN = 64 << 20, 4096


class ShardBuffer:
    """A shard file in memory: :attr:`array` (count, *shape) of ``dtype``, a strided view of
    the chunks' slots in the file's bytes, to be filled; :meth:`write` adds the checksums and
    the index and writes the file. ``slots``: the shard size (>= count: the last shard's)."""

    def __init__(self, count: int, shape: tuple[int, ...], dtype: str, slots: int | None = None):
        self.count, self.slots = int(count), int(count if slots is None else slots)
        if self.slots < self.count:
            raise ValueError(f"{count} chunks do not fit a shard of {slots}")
        self.dtype = np.dtype(dtype).newbyteorder("<")
        self.chunk_bytes = math.prod(shape) * self.dtype.itemsize
        self.stride = self.chunk_bytes + CRC_BYTES
        size = self.count * self.stride + self.slots * INDEX_ENTRY + CRC_BYTES
        padded = -(-size // ALIGN) * ALIGN  # O_DIRECT writes whole blocks; the file is cut
        raw = np.empty(padded + ALIGN, np.uint8)
        start = -raw.ctypes.data % ALIGN
        self._padded = raw[start : start + padded]
        self._padded[size:] = 0
        self.bytes = self._padded[:size]
        inner = self.bytes[: self.chunk_bytes].view(self.dtype).reshape(shape).strides
        self.array = np.ndarray(
            (self.count, *shape), self.dtype, self.bytes, 0, (self.stride, *inner)
        )

    def _seal(self) -> None:
        """The chunks' crc32c and the index with its own."""
        buf, n = self.bytes, self.count
        for k in range(n):
            _append_crc(buf, k * self.stride, k * self.stride + self.chunk_bytes)
        start = n * self.stride
        index = np.full((self.slots, 2), MISSING, "<u8")
        index[:n, 0] = np.arange(n, dtype=np.uint64) * self.stride
        index[:n, 1] = self.stride
        end = start + self.slots * INDEX_ENTRY
        buf[start:end] = index.reshape(-1).view(np.uint8)
        _append_crc(buf, start, end)

    def write(self, path: Path, direct: bool = True) -> dict:
        """Write the shard file at ``path`` atomically (a temporary name beside it, as zarr's
        local store names its own, then a rename); ``direct``: with O_DIRECT where the file
        system takes it. Returns {"sha256", "bytes"} of the file."""
        self._seal()
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f"{path.name}.{uuid.uuid4().hex}.partial")
        # the file hashed from memory while it is written (hashlib and the writes release the
        # GIL: the write waits on the disk, ~0.15 s of a shard's ~0.3 s for both)
        with ThreadPoolExecutor(1) as pool:
            digest = pool.submit(lambda: hashlib.sha256(self.bytes).hexdigest())
            try:
                if not (direct and _write_direct(tmp, self._padded, self.bytes.size)):
                    _write_buffered(tmp, self.bytes)
                os.replace(tmp, path)
            finally:
                tmp.unlink(missing_ok=True)
            return {"sha256": digest.result(), "bytes": int(self.bytes.size)}


def _append_crc(buf: np.ndarray, lo: int, hi: int) -> None:
    """buf[hi : hi + 4] = the crc32c of buf[lo:hi], little endian (zarr's crc32c codec)."""
    crc = crc32c.crc32c(buf[lo:hi])
    buf[hi : hi + CRC_BYTES] = np.frombuffer(crc.to_bytes(CRC_BYTES, "little"), np.uint8)


def _write_blocks(fd: int, data: np.ndarray) -> None:
    view = memoryview(data)
    done = 0
    while done < len(view):
        done += os.write(fd, view[done : done + WRITE_BLOCK])


def _write_buffered(path: Path, data: np.ndarray) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o666)
    try:
        _write_blocks(fd, data)
    finally:
        os.close(fd)


def _write_direct(path: Path, padded: np.ndarray, size: int) -> bool:
    """``padded`` (page-aligned, whole pages) written with O_DIRECT and the file cut to
    ``size`` bytes; False where the file system refuses O_DIRECT (at the open or the first
    write: the buffered write that follows truncates what was written)."""
    flag = getattr(os, "O_DIRECT", 0)
    if not flag:
        return False
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | flag, 0o666)
    except OSError as err:
        if err.errno != errno.EINVAL:
            raise
        return False
    try:
        _write_blocks(fd, padded)
        os.ftruncate(fd, size)
        return True
    except OSError as err:
        if err.errno != errno.EINVAL:
            raise
        return False
    finally:
        os.close(fd)
