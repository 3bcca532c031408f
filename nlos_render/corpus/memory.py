"""Process memory: keep freed memory for reuse instead of mapping fresh pages.

On this project's VMs a page touched for the first time costs ~5-10 us (the host backs it),
~1.5 s for a 210 MB shard buffer; glibc returns large freed blocks to the system, so without
this every shard and every 256 px batch pays those faults again.
"""

from __future__ import annotations


def keep_freed_memory(limit: int = 1 << 30) -> bool:
    """Serve allocations up to ``limit`` bytes (a C int) from the heap and keep up to as much
    freed memory for reuse (glibc ``mallopt``: M_MMAP_THRESHOLD, M_TRIM_THRESHOLD),
    process-wide: a 256 px batch's tensors (79 MB at batch 4) then reuse the last batch's
    pages instead of mapping and zeroing fresh ones (~40 ms of page faults a batch here). The
    memory returns to the system when the process exits. Returns whether it applied (False
    off glibc)."""
    import ctypes

    try:
        libc = ctypes.CDLL("libc.so.6")
        m_trim_threshold, m_mmap_threshold = -1, -3
        return bool(libc.mallopt(m_mmap_threshold, limit) and libc.mallopt(m_trim_threshold, limit))
    except (OSError, AttributeError):
        return False
