"""NaN-aware median filter of a disparity map.

Each valid pixel takes the median of the valid disparities in the (size x size) window around it (for an even
count, the mean of the two middle values); invalid (NaN) pixels stay invalid, so the filter removes isolated
outliers and smooths noise without inventing values in holes.

The 3 x 3 and 5 x 5 windows run as comparator networks that vectorise along a row: Paeth's 19-exchange
median of 9, and Batcher's odd-even merge sorter (Knuth, TAOCP 5.3.4) pruned to the two middle values of 25.
Other sizes sort each window (insertion sort). The 5 x 5 network's comparators are LLVM's minnum/maxnum
(``cost.bits.fmin32`` and ``fmax32``: one vminps/vmaxps per 8 lanes; its wires never hold a NaN): the plain ``min`` of
a value loaded from the wire it is stored back to becomes a masked store, which AVX2 CPUs such as AMD's Zen run
microcoded, 5x slower.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ..cost.bits import fmax32, fmin32
from ..errors import InvalidInputError




@njit(cache=True, inline="always")
def insert_sorted(buf, n, value):
    """Insert ``value`` into the ascending ``buf[:n]`` (insertion sort step); returns the new count n + 1."""
    j = n
    while j > 0 and buf[j - 1] > value:
        buf[j] = buf[j - 1]
        j -= 1
    buf[j] = value
    return n + 1


@njit(cache=True, inline="always")
def _sort2(a, b):
    return min(a, b), max(a, b)


@njit(cache=True, inline="always")
def _median9(a0, a1, a2, a3, a4, a5, a6, a7, a8):
    # Paeth's 19-exchange median-of-9 network on scalars: branch-free, so the loop over x vectorises
    a1, a2 = _sort2(a1, a2)
    a4, a5 = _sort2(a4, a5)
    a7, a8 = _sort2(a7, a8)
    a0, a1 = _sort2(a0, a1)
    a3, a4 = _sort2(a3, a4)
    a6, a7 = _sort2(a6, a7)
    a1, a2 = _sort2(a1, a2)
    a4, a5 = _sort2(a4, a5)
    a7, a8 = _sort2(a7, a8)
    a0, a3 = _sort2(a0, a3)
    a5, a8 = _sort2(a5, a8)
    a4, a7 = _sort2(a4, a7)
    a3, a6 = _sort2(a3, a6)
    a1, a4 = _sort2(a1, a4)
    a2, a5 = _sort2(a2, a5)
    a4, a7 = _sort2(a4, a7)
    a4, a2 = _sort2(a4, a2)
    a6, a4 = _sort2(a6, a4)
    a4, a2 = _sort2(a4, a2)
    return a4


@njit(cache=True)
def _median_slow(disp, y, x, radius, buf):
    # the median of the valid values of the (clipped) window, by insertion sort
    h, w = disp.shape
    n = 0
    for yy in range(max(0, y - radius), min(h, y + radius + 1)):
        for xx in range(max(0, x - radius), min(w, x + radius + 1)):
            v = disp[yy, xx]
            if not np.isnan(v):
                n = insert_sorted(buf, n, v)
    return buf[n // 2] if n % 2 == 1 else np.float32(0.5) * (buf[n // 2 - 1] + buf[n // 2])


@njit(parallel=True, cache=True)
def _median3(disp, out):
    # Interior rows in two passes: the network for every x (vectorised), with a flag where the window holds a NaN
    # (a NaN anywhere makes the window's sum NaN); then those pixels, and the border, take the slow path.
    h, w = disp.shape
    for y in prange(h):
        buf = np.empty(9, np.float32)
        o = out[y]
        if 0 < y < h - 1 and w > 2:
            r0, r1, r2 = disp[y - 1], disp[y], disp[y + 1]
            bad = np.empty(w, np.bool_)
            for x in range(1, w - 1):
                a0, a1, a2 = r0[x - 1], r0[x], r0[x + 1]
                a3, a4, a5 = r1[x - 1], r1[x], r1[x + 1]
                a6, a7, a8 = r2[x - 1], r2[x], r2[x + 1]
                total = a0 + a1 + a2 + a3 + a4 + a5 + a6 + a7 + a8
                bad[x] = total != total
                o[x] = _median9(a0, a1, a2, a3, a4, a5, a6, a7, a8)
            bad[0] = True
            bad[w - 1] = True
            for x in range(w):
                if bad[x]:
                    o[x] = np.nan if np.isnan(r1[x]) else _median_slow(disp, y, x, 1, buf)
        else:
            for x in range(w):
                o[x] = np.nan if np.isnan(disp[y, x]) else _median_slow(disp, y, x, 1, buf)


def _batcher_pairs(n: int) -> list[tuple[int, int]]:
    # Batcher's odd-even merge sort on n = 2^k wires (Knuth, TAOCP vol. 3, 5.3.4): comparator (i, j), i < j,
    # puts the smaller value on wire i
    pairs = []
    p = 1
    while p < n:
        k = p
        while k >= 1:
            for j in range(k % p, n - k, 2 * k):
                for i in range(min(k, n - j - k)):
                    if (i + j) // (2 * p) == (i + j + k) // (2 * p):
                        pairs.append((i + j, i + j + k))
            k //= 2
        p *= 2
    return pairs


def _median_network(n_in: int, n_wires: int = 32) -> np.ndarray:
    """Comparators that leave the sorted values n_in // 2 - 1 and n_in // 2 of ``n_in`` inputs on those wires:
    Batcher's sorter on ``n_wires``, the inputs past ``n_in`` held at +inf (comparators whose larger wire is still
    +inf do nothing and go), then pruned back from the two wires. For 25 inputs: checked on all 2^25 0-1 inputs
    (the 0-1 principle) when it was written, and against numpy's median in the tests."""
    at_inf = set(range(n_in, n_wires))
    kept = []
    for i, j in _batcher_pairs(n_wires):
        if j in at_inf:
            continue
        if i in at_inf:  # the +inf moves up to j, the value down to i
            at_inf.discard(i)
            at_inf.add(j)
        kept.append((i, j))
    needed = {n_in // 2 - 1, n_in // 2}
    pruned = []
    for i, j in reversed(kept):
        if i in needed or j in needed:
            pruned.append((i, j))
            needed |= {i, j}
    return np.array(pruned[::-1], np.int64)


_MEDIAN25 = _median_network(25)


@njit(cache=True)
def _take_medians5(disp, y, lower, upper, n_nan, buf, o):
    # the median of each interior pixel from the network's wires 11 and 12 (branch-free, so that it vectorises);
    # the border from the slow path
    w = disp.shape[1]
    centre = disp[y]
    for x in range(2, w - 2):
        mid = upper[x] if n_nan[x] % 2 == 0 else np.float32(0.5) * (lower[x] + upper[x])
        o[x] = np.float32(np.nan) if np.isnan(centre[x]) else mid
    for x in (0, 1, w - 2, w - 1):
        o[x] = np.nan if np.isnan(centre[x]) else _median_slow(disp, y, x, 2, buf)


@njit(parallel=True, cache=True)
def _median5(disp, network, out):
    # Interior pixels of the interior rows, all through the median network: the 25 shifted copies of the row are its
    # wires and each comparator is a min/max along the row (vectorised). A window's NaNs enter as +inf and -inf in
    # turn, the first one +inf: with k of them the valid values' median lies on wire 12 (k even) or halfway between
    # wires 11 and 12 (k odd, an even count of valid values). The border takes the sorted slow path, in a second,
    # serial loop (inside the parallel one it slowed the whole kernel down 3x).
    h, w = disp.shape
    n_inner = max(0, h - 4) if w > 4 else 0
    for i in prange(n_inner):
        y = i + 2
        wires = np.empty((32, w), np.float32)
        n_nan = np.zeros(w, np.int32)
        k = 0
        for dy in range(-2, 3):
            row = disp[y + dy]
            for dx in range(-2, 3):
                wire = wires[k]
                for x in range(2, w - 2):
                    v = row[x + dx]
                    bad = np.isnan(v)
                    wire[x] = (np.inf if n_nan[x] % 2 == 0 else -np.inf) if bad else v
                    n_nan[x] += bad
                k += 1
        wires[25:] = np.inf
        for c in range(network.shape[0]):
            a = wires[network[c, 0]]
            b = wires[network[c, 1]]
            for x in range(2, w - 2):
                p = a[x]
                q = b[x]
                a[x] = fmin32(p, q)
                b[x] = fmax32(p, q)
        _take_medians5(disp, y, wires[11], wires[12], n_nan, np.empty(25, np.float32), out[y])
    buf = np.empty(25, np.float32)
    for y in range(h):
        if n_inner and 2 <= y < h - 2:
            continue
        for x in range(w):
            out[y, x] = np.nan if np.isnan(disp[y, x]) else _median_slow(disp, y, x, 2, buf)


@njit(parallel=True, cache=True)
def _median(disp, radius, out):
    h, w = disp.shape
    n_max = (2 * radius + 1) ** 2
    for y in prange(h):
        buf = np.empty(n_max, np.float32)
        for x in range(w):
            out[y, x] = np.nan if np.isnan(disp[y, x]) else _median_slow(disp, y, x, radius, buf)


def median_filter(disparity: np.ndarray, *, size: int = 3) -> np.ndarray:
    """NaN-aware median over a (size x size) window, size odd >= 1. Returns a new float32 array.

    Parameters:
        disparity: (H, W) float disparity map, NaN = invalid; not modified.
        size: side of the square window, odd, px (as ``scipy.ndimage.median_filter``). Default 3.

    Returns:
        float32 (H, W) copy: each valid pixel the median of the valid values in its window; invalid pixels stay NaN.

    Raises:
        InvalidInputError: a map of the wrong shape or dtype, or a bad parameter.
    """
    if not isinstance(size, (int, np.integer)) or size < 1 or size % 2 == 0:
        raise InvalidInputError(f"median window size must be an odd integer >= 1, got {size!r}")
    out = np.empty(disparity.shape, np.float32)
    src = np.ascontiguousarray(disparity, np.float32)
    if size == 3:
        _median3(src, out)
    elif size == 5:
        _median5(src, _MEDIAN25, out)
    else:
        _median(src, int(size) // 2, out)
    return out
