"""Reusable scratch arrays for the big buffers of one match (the cost volume, SGM's path sums).

A fresh large array comes from mmap, and the first touch of each of its pages costs a page fault and the kernel
zeroing it: about 4 GB/s on the development machine, against 14 GB/s for a plain copy. For a quarter-size
Middlebury pair that was about 0.03 s of the 0.3 s a match takes, paid again on every call. The pool keeps one
buffer per tag and hands it out again once nothing but the pool refers to it (its reference count says so), so an
array a caller still holds, or any view of it, is never reused. Contents are undefined, as with ``np.empty``.
The pool holds at most :data:`POOL_BYTES` in all; other requests get a plain new array. :func:`release` empties it.
"""

from __future__ import annotations

import sys
import threading

import numpy as np

#: The most memory the pool keeps between calls, in bytes (a quarter-size Middlebury match needs about 130 MB).
POOL_BYTES = 512 << 20

_lock = threading.Lock()
_pool: dict[str, np.ndarray] = {}


def _count_free_refs() -> int:
    # The reference count a buffer nobody else holds shows, measured in the same code shape as in scratch():
    # the dict entry, the local name and (on most Pythons) getrefcount's argument. Measured rather than assumed,
    # since interpreters differ in which of these they count.
    pool = {"probe": np.empty(1, np.uint8)}
    buf = pool.get("probe")
    return sys.getrefcount(buf)


_FREE_REFS = _count_free_refs()


def scratch(tag: str, shape: tuple[int, ...], dtype) -> np.ndarray:
    """An uninitialised C-contiguous array of ``shape`` and ``dtype``, reusing the pool's buffer for ``tag`` when
    it is free and large enough."""
    dtype = np.dtype(dtype)
    shape = tuple(int(s) for s in shape)
    nbytes = int(np.prod(shape, dtype=np.int64)) * dtype.itemsize
    with _lock:
        buf = _pool.get(tag)
        if buf is not None and sys.getrefcount(buf) == _FREE_REFS and buf.nbytes >= nbytes:
            return buf[:nbytes].view(dtype).reshape(shape)
        if buf is not None and sys.getrefcount(buf) == _FREE_REFS:
            del _pool[tag]  # free but too small: let it go before allocating the larger one
        buf = None
        held = sum(b.nbytes for b in _pool.values())
        if held + nbytes > POOL_BYTES or tag in _pool:
            return np.empty(shape, dtype)  # over the cap, or the pooled buffer is still in use
        buf = np.empty(nbytes, np.uint8)
        _pool[tag] = buf
        return buf.view(dtype).reshape(shape)


def release() -> None:
    """Drop every pooled buffer (arrays handed out stay valid: they keep their memory alive)."""
    with _lock:
        _pool.clear()
