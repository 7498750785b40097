"""Census transform matching cost (Zabih & Woodfill 1994).

Each pixel gets a bit string with one bit per neighbour q of a (w x h) window around p (centre excluded):

    bit(p, q) = 1 if I(q) < I(p) else 0,

and the cost of matching left pixel (x, y) with right pixel (x - d, y) is the Hamming distance between the two
codes, ``popcount(code_L(x, y) XOR code_R(x - d, y))``. The transform depends only on the order of intensities, so
the cost is unchanged by any strictly increasing change of either image's intensities.

Windows are up to 9 x 7 (62 bits, held in one uint64). Image borders replicate the edge pixels. Colour images are
transformed per channel and the Hamming distances summed. Disparities whose right pixel leaves the image get
``invalid_cost`` = the number of bits times the channels, the largest possible distance.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ..errors import InvalidInputError
from ..filters import check_window
from ..images import as_channels, validate_disparity_range, validate_pair
from ..scratch import scratch
from .bits import popcount64
from .volume import CostVolume, check_budget

MAX_BITS = 64


@njit(parallel=True, cache=True)
def _census_codes(padded, win_h, win_w):
    # ``padded`` has win_h // 2 rows and win_w // 2 columns of edge replication on each side; the loop over x is
    # innermost so that the compare-and-shift vectorises across a row. The bits are shifted into two uint32 halves
    # (8 lanes per AVX2 vector where uint64 codes take 4): the first n_bits - 32 into the high one, the last 32 (or
    # all of them) into the low one, joined once at the end: code = high << n_low | low, the same bits in order.
    h = padded.shape[0] - 2 * (win_h // 2)
    w = padded.shape[1] - 2 * (win_w // 2)
    ry, rx = win_h // 2, win_w // 2
    n_bits = win_h * win_w - 1
    n_low = min(32, n_bits)
    one = np.uint32(1)
    codes = np.empty((h, w), np.uint64)
    for y in prange(h):
        centre = padded[y + ry, rx:rx + w]
        halves = np.zeros((2, w), np.uint32)  # high, low
        k = 0
        for dy in range(win_h):
            row = padded[y + dy]
            for dx in range(win_w):
                if dy == ry and dx == rx:
                    continue
                half = halves[0] if k < n_bits - n_low else halves[1]
                for x in range(w):
                    bit = one if row[x + dx] < centre[x] else np.uint32(0)
                    half[x] = (half[x] << one) | bit
                k += 1
        row_codes = codes[y]
        for x in range(w):
            row_codes[x] = (np.uint64(halves[0, x]) << np.uint64(n_low)) | np.uint64(halves[1, x])
    return codes


@njit(parallel=True, cache=True)
def _hamming_volume_gray(codes_l, codes_r, d_min, n_disp, invalid, out):
    # The right row is reversed once so that the disparities of a pixel read it forwards (a loop that vectorises).
    h, w = codes_l.shape
    for y in prange(h):
        cl = codes_l[y]
        reversed_r = codes_r[y][::-1].copy()
        row = out[y]
        for x in range(w):
            i_lo = min(n_disp, max(0, x - d_min - w + 1))
            i_hi = max(i_lo, min(n_disp, x - d_min + 1))
            o = row[x]
            code = cl[x]
            base = w - 1 - x + d_min  # reversed_r[base + i] = codes_r[y, x - d_min - i]
            for i in range(i_lo):
                o[i] = invalid
            # slices, so that the loop indexes from 0: Numba's negative-index wraparound would otherwise turn the
            # vector loads and stores into gathers and scatters
            seg = reversed_r[base + i_lo:base + i_hi]
            dst = o[i_lo:i_hi]
            for j in range(i_hi - i_lo):
                dst[j] = np.uint8(popcount64(code ^ seg[j]))
            for i in range(i_hi, n_disp):
                o[i] = invalid
    return out


@njit(parallel=True, cache=True)
def _hamming_volume(codes_l, codes_r, d_min, n_disp, invalid, out):
    h, w, n_ch = codes_l.shape
    for y in prange(h):
        for x in range(w):
            # slice i is valid where 0 <= x - d_min - i < w
            i_lo = max(0, x - d_min - w + 1)
            i_hi = min(n_disp, x - d_min + 1)
            for i in range(0, min(i_lo, n_disp)):
                out[y, x, i] = invalid
            for i in range(i_lo, i_hi):
                s = np.uint64(0)
                xr = np.uint64(x - d_min - i)  # >= 0 here; unsigned skips Numba's negative-index wraparound
                for c in range(n_ch):
                    s += popcount64(codes_l[y, x, c] ^ codes_r[y, xr, c])
                out[y, x, i] = s
            for i in range(max(i_hi, 0), n_disp):
                out[y, x, i] = invalid
    return out


def census_transform(image: np.ndarray, window: tuple[int, int] = (9, 7)) -> np.ndarray:
    """Census codes of an image: uint64 (H, W) for gray, (H, W, C) for colour.

    ``window`` is (width, height), both odd, with width * height - 1 <= 64 bits.

    Parameters:
        image: (H, W) or (H, W, C) image; any monotonic intensity scale (census sees only the ordering).
        window: (width, height), odd sides, at most 64 bits (width * height - 1). Default (9, 7).

    Returns:
        uint64 codes, one bit per neighbour: 1 where the neighbour is darker than the centre.

    Raises:
        InvalidInputError: a bad window.

    References:
        R. Zabih and J. Woodfill, "Non-parametric local transforms for computing visual correspondence", ECCV 1994,
        doi:10.1007/BFb0028345.
    """
    win_w, win_h = _check_window(window)
    chans = as_channels(image)
    codes = np.empty(chans.shape, np.uint64)
    for c in range(chans.shape[2]):
        padded = np.pad(chans[:, :, c], ((win_h // 2, win_h // 2), (win_w // 2, win_w // 2)), mode="edge")
        codes[:, :, c] = _census_codes(padded, win_h, win_w)
    return codes[:, :, 0] if image.ndim == 2 else codes


def census(left: np.ndarray, right: np.ndarray, max_disparity: int, min_disparity: int = 0,
           *, window: tuple[int, int] = (9, 7), memory_budget: int | None = None) -> CostVolume:
    """Census cost volume: C(x, y, d) = Hamming(census_L(x, y), census_R(x - d, y)), summed over channels.

    Returns a uint8 volume when the largest distance fits in 8 bits, else uint16.

    Parameters:
        left, right: the rectified pair, same shape, gray or colour, on the 8-bit scale (see
            :mod:`stereodepth.images`); left is the reference.
        max_disparity, min_disparity: the inclusive integer disparity range searched, px; ``min_disparity`` default 0.
        window: census window (width, height), odd sides, at most 64 bits (width * height - 1). Default (9, 7).
        memory_budget: bytes the volume and its working copies may take (default 4 GiB); checked before allocating.

    Returns:
        uint8 :class:`~stereodepth.cost.CostVolume` (H, W, D) of Hamming distances in bits (uint16 when colour
        channels push the largest distance past 255); ``invalid_cost`` = the largest distance.

    Raises:
        InvalidInputError: a bad pair, disparity range or parameter value.
        MemoryBudgetError: the volume would exceed ``memory_budget``.

    References:
        R. Zabih and J. Woodfill, "Non-parametric local transforms for computing visual correspondence", ECCV 1994,
        doi:10.1007/BFb0028345.

    Example:
        >>> from stereodepth.cost.census import census
        >>> import numpy as np
        >>> rng = np.random.default_rng(0); right = rng.integers(0, 255, (20, 30)).astype(np.uint8)
        >>> left = np.roll(right, 3, axis=1)
        >>> int(census(left, right, 8).data[10, 20].argmin())
        3
    """
    validate_pair(left, right)
    max_disparity, min_disparity = validate_disparity_range(max_disparity, min_disparity, left.shape[1])
    win_w, win_h = _check_window(window)
    n_ch = 1 if left.ndim == 2 else min(left.shape[2], 3)
    n_bits = win_w * win_h - 1
    invalid = n_bits * n_ch
    dtype = np.uint8 if invalid <= 255 else np.uint16
    h, w = left.shape[:2]
    n_disp = max_disparity - min_disparity + 1
    check_budget(h, w, n_disp, np.dtype(dtype).itemsize, 1.0, memory_budget)
    cl = census_transform(left, (win_w, win_h))
    cr = census_transform(right, (win_w, win_h))
    out = scratch("cost_volume", (h, w, n_disp), dtype)
    if cl.ndim == 2:
        _hamming_volume_gray(cl, cr, min_disparity, n_disp, dtype(invalid), out)
    else:
        _hamming_volume(_as3(cl), _as3(cr), min_disparity, n_disp, dtype(invalid), out)
    return CostVolume(out, min_disparity, float(invalid))


def _as3(codes: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(codes[:, :, None] if codes.ndim == 2 else codes)


def _check_window(window) -> tuple[int, int]:
    win_w, win_h = check_window(window)
    if win_w * win_h - 1 > MAX_BITS:
        raise InvalidInputError(
            f"census window {win_w}x{win_h} needs {win_w * win_h - 1} bits; at most {MAX_BITS} fit (e.g. 9x7)")
    return win_w, win_h
