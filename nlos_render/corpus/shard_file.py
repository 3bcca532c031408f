"""A corpus's stack shards written directly: one zarr v3 shard file per shard, streamed to
disk as its chunks are made, byte for byte the file zarr-python writes for the corpus's
uncompressed stack arrays (tests/test_shard_file.py compares the two).

The format (zarr v3 ``sharding_indexed``, as corpus._create declares the arrays ``y`` and
``y_clean`` when ``corpus.compression`` is not zstd): the shard's inner chunks, one per sample
(1, L, H, W), in order, each its little-endian bytes followed by their crc32c (4 bytes, little
endian); then the index, (shard size, 2) uint64 (offset, length) little endian, and its own
crc32c; a last shard's slots past the array's end are marked missing (2^64 - 1 twice). Every
chunk is written, as corpus._write_shard writes with ``array.write_empty_chunks``.

zarr's path for a 64-sample 256 px shard (210 MB) costs ~25-60 ms a sample here (its codec
pipeline copies each chunk several times). Here each sample is encoded into a small staging
buffer at its place in the file, and a writer thread hashes and writes the buffer's whole pages
while the next samples are made: two buffers of ~8 MB a file instead of the shard's 210 MB
(whose first touch cost ~1.4 s a process on this project's VMs, where a page touched for the
first time costs ~5-10 us), and the disk's time hidden behind the samples'. The file is
written with O_DIRECT where the file system allows it (else buffered), and hashed from memory
instead of read back. The small per-sample arrays (f, noise_k, params) and zstd-compressed
stacks are built whole in memory by :func:`write_shard_file`, their chunks encoded by the
numcodecs zstd codec zarr's own ZstdCodec calls: ~1 ms a shard, where zarr's write path took
~100 ms a 64-sample shard (~1.5 ms a 256 px sample).
"""

from __future__ import annotations

import errno
import math
import os
import uuid
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path

import crc32c
import numpy as np

from nlos_render.corpus.checksums import hasher

CRC_BYTES, INDEX_ENTRY = 4, 16  # a crc32c; one (offset, length) pair of uint64
MISSING = np.uint64(2**64 - 1)  # the index entry of a chunk not written
# the alignment of O_DIRECT's buffer addresses, file offsets and lengths (a page: any block
# size), and the bytes a staging buffer holds at least (a write call: 64 MiB ones cost as much
# a byte as one 210 MB call here; a few MB are enough to keep the disk streaming)
ALIGN, STAGE = 4096, 8 << 20


def _aligned(nbytes: int) -> np.ndarray:
    """A page-aligned uint8 buffer of ``nbytes`` (a multiple of ALIGN)."""
    raw = np.empty(nbytes + ALIGN, np.uint8)
    start = -raw.ctypes.data % ALIGN
    return raw[start : start + nbytes]


class ShardStream:
    """The shard file at ``path`` written as its chunks are made, atomically (a temporary name
    beside it, as zarr's local store names its own, renamed by :meth:`close`): ``count`` chunks
    of ``shape`` and ``dtype``, in order; ``slots``: the shard size (>= count: the last shard's);
    ``direct``: with O_DIRECT where the file system takes it; ``checksum``: the file's
    (nlos_render/corpus/checksums.py).

    For each chunk, :meth:`slot` gives the (shape) array to fill and :meth:`commit` adds its
    crc32c; :meth:`close` adds the index and returns {checksum, "bytes"} of the file. As a
    context manager it removes the temporary file if it is left before :meth:`close`."""

    def __init__(
        self,
        path: Path,
        count: int,
        shape: tuple[int, ...],
        dtype: str,
        slots: int | None = None,
        direct: bool = True,
        checksum: str = "sha256",
    ):
        self.count, self.slots = int(count), int(count if slots is None else slots)
        if self.slots < self.count:
            raise ValueError(f"{count} chunks do not fit a shard of {slots}")
        self.path, self.shape = Path(path), tuple(shape)
        self.dtype = np.dtype(dtype).newbyteorder("<")
        self.chunk_bytes = math.prod(shape) * self.dtype.itemsize
        self.stride = self.chunk_bytes + CRC_BYTES
        self._tail = self.slots * INDEX_ENTRY + CRC_BYTES  # the index and its crc32c
        # a buffer holds a page carried over, then chunks; room for the index at the end
        need = max(STAGE, ALIGN + self.stride + self._tail)
        self._buffers = [_aligned(-(-need // ALIGN) * ALIGN) for _ in range(2)]
        self._pending: list[Future | None] = [None, None]  # each buffer's write in flight
        self._cur, self._used, self._offset = 0, 0, 0  # buffer, its bytes, its file offset
        self._written = 0  # chunks committed
        self._checksum, self._hash = checksum, hasher(checksum)
        self._pool = ThreadPoolExecutor(1, thread_name_prefix="shard-writer")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._tmp = self.path.with_name(f"{self.path.name}.{uuid.uuid4().hex}.partial")
        self._fd, self._direct = _open(self._tmp, direct)
        self._closed = False

    def __enter__(self) -> ShardStream:
        return self

    def __exit__(self, *exc) -> None:
        if not self._closed:
            self.abort()

    def slot(self) -> np.ndarray:
        """The next chunk's values to fill: (shape) of dtype, a view of its place in the
        file's bytes (C-contiguous)."""
        if self._written >= self.count:
            raise ValueError(f"the shard's {self.count} chunks are all written")
        buf, at = self._buffers[self._cur], self._used
        return buf[at : at + self.chunk_bytes].view(self.dtype).reshape(self.shape)

    def commit(self) -> None:
        """The chunk just filled is done: its crc32c follows it; a full buffer goes to the
        writer thread."""
        buf, at = self._buffers[self._cur], self._used
        _append_crc(buf, at, at + self.chunk_bytes)
        self._used += self.stride
        self._written += 1
        if self._used + self.stride + self._tail > buf.size:
            self._flush()

    def close(self) -> dict:
        """The index after the chunks, the file's last page written and cut to its size, the
        file renamed into place. Returns {checksum: hex digest, "bytes"} of the file."""
        if self._written != self.count:
            raise ValueError(f"{self._written} of the shard's {self.count} chunks are written")
        buf, at = self._buffers[self._cur], self._used
        tail = _index([self.stride] * self.count, self.slots)
        buf[at : at + len(tail)] = np.frombuffer(tail, np.uint8)
        self._used = at + len(tail)
        size = self._offset + self._used
        self._submit(self._cur, self._used, last=True)
        for future in self._pending:  # every write's error, if one failed
            if future is not None:
                future.result()
        try:
            os.ftruncate(self._fd, size)  # O_DIRECT wrote the last page whole
            os.close(self._fd)
            self._fd = None
            os.replace(self._tmp, self.path)
        finally:
            self.abort()
        return {self._checksum: self._hash.hexdigest(), "bytes": size}

    def abort(self) -> None:
        """Stop: the writes in flight waited for, the temporary file removed (if not renamed
        into place by :meth:`close`)."""
        self._closed = True
        self._pool.shutdown(wait=True)
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None
        self._tmp.unlink(missing_ok=True)

    def _flush(self) -> None:
        """The current buffer's whole pages to the writer; the bytes after them (a chunk's
        part page) carried to the other buffer, which becomes the current one."""
        cur, used = self._cur, self._used
        pages = used // ALIGN * ALIGN
        self._submit(cur, pages)
        other = 1 - cur
        if self._pending[other] is not None:
            self._pending[other].result()  # its last write is done: it can be refilled
        self._buffers[other][: used - pages] = self._buffers[cur][pages:used]
        self._cur, self._used, self._offset = other, used - pages, self._offset + pages

    def _submit(self, which: int, nbytes: int, last: bool = False) -> Future:
        """Hash and write the first ``nbytes`` of buffer ``which`` at the current file offset
        in the writer thread (the last write: its page padded with zeros)."""
        buf = self._buffers[which]
        whole = -(-nbytes // ALIGN) * ALIGN
        if last:
            buf[nbytes:whole] = 0
        future = self._pool.submit(self._write, buf, nbytes, whole, self._offset)
        self._pending[which] = future
        return future

    def _write(self, buf: np.ndarray, nbytes: int, whole: int, offset: int) -> None:
        """In the writer thread: the file's bytes [offset, offset + nbytes) are buf[:nbytes]
        (hashlib and the writes release the GIL)."""
        self._hash.update(buf[:nbytes])
        try:
            _write_all(self._fd, buf[:whole] if self._direct else buf[:nbytes], offset)
        except OSError as err:  # O_DIRECT refused at the first write: buffered from there
            if not (self._direct and offset == 0 and err.errno == errno.EINVAL):
                raise
            os.close(self._fd)
            self._fd, self._direct = _open(self._tmp, direct=False)
            _write_all(self._fd, buf[:nbytes], offset)


def encoded_chunks(values: np.ndarray, dtype: str, zstd_level: int | None) -> list[bytes]:
    """The inner chunks of ``values`` (count, *shape), one per sample, as zarr's codecs encode
    them before their crc32c: little-endian ``dtype`` bytes, then zstd at ``zstd_level`` (no
    checksum) unless None, by the numcodecs codec zarr's ZstdCodec calls."""
    raw = np.ascontiguousarray(values, dtype=np.dtype(dtype).newbyteorder("<"))
    chunks = [raw[k].tobytes() for k in range(len(raw))]
    if zstd_level is None:
        return chunks
    from numcodecs import Zstd

    codec = Zstd.from_config({"level": zstd_level, "checksum": False})
    return [bytes(codec.encode(c)) for c in chunks]


def write_shard_file(path: Path, chunks: list[bytes], slots: int, checksum: str) -> dict:
    """The shard file of encoded ``chunks`` (:func:`encoded_chunks`) in ``slots`` slots, each
    chunk followed by its crc32c, then the index and its crc32c, written atomically (small
    arrays: built in memory, one buffered write). Returns {checksum: hex digest, "bytes"}."""
    if len(chunks) > slots:
        raise ValueError(f"{len(chunks)} chunks do not fit a shard of {slots}")
    parts = [part for chunk in chunks for part in (chunk, _crc(chunk))]
    data = b"".join([*parts, _index([len(c) + CRC_BYTES for c in chunks], slots)])
    h = hasher(checksum)
    h.update(data)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.name}.{uuid.uuid4().hex}.partial")
    try:
        tmp.write_bytes(data)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return {checksum: h.hexdigest(), "bytes": len(data)}


def _crc(data) -> bytes:
    """The crc32c of ``data``, little endian (zarr's crc32c codec)."""
    return crc32c.crc32c(data).to_bytes(CRC_BYTES, "little")


def _append_crc(buf: np.ndarray, lo: int, hi: int) -> None:
    """buf[hi : hi + 4] = the crc32c of buf[lo:hi]."""
    buf[hi : hi + CRC_BYTES] = np.frombuffer(_crc(buf[lo:hi]), np.uint8)


def _index(lengths: list[int], slots: int) -> bytes:
    """The shard index of chunks of ``lengths`` bytes each (crc32c included), in order from
    the file's start, in ``slots`` slots (those past them missing), then its own crc32c."""
    index = np.full((slots, 2), MISSING, "<u8")
    n = len(lengths)
    index[:n, 1] = lengths
    index[:n, 0] = np.cumsum([0, *lengths[:-1]]) if n else []
    table = index.tobytes()
    return table + _crc(table)


def _open(path: Path, direct: bool) -> tuple[int, bool]:
    """(fd, direct) of ``path`` opened for writing (created, emptied): with O_DIRECT if
    ``direct`` and the file system takes it at the open."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_TRUNC
    flag = getattr(os, "O_DIRECT", 0) if direct else 0
    if flag:
        try:
            return os.open(path, flags | flag, 0o666), True
        except OSError as err:
            if err.errno != errno.EINVAL:
                raise
    return os.open(path, flags, 0o666), False


def _write_all(fd: int, data: np.ndarray, offset: int) -> None:
    """``data`` written at file offset ``offset``."""
    view = memoryview(data)
    done = 0
    while done < len(view):
        done += os.pwrite(fd, view[done:], offset + done)
