"""Hierarchical mutual information (HMI), the matching cost of Hirschmueller's semi-global matching
("Stereo processing by semiglobal matching and mutual information", TPAMI 2008).

Given a disparity map D, the pairs of intensities ``(i, k) = (I_L(p), I_R(p - D(p)))`` over the matched pixels give
a joint histogram with probabilities ``P(i, k)`` and marginals ``P_L(i)``, ``P_R(k)`` (the marginals are taken from
the joint histogram, so occluded and unmatched pixels are left out of all three). With a Gaussian ``g``::

    h_LR(i, k) = -log(P(i, k) (*) g) (*) g         h_L(i) = -log(P_L(i) (*) g) (*) g      (same for h_R)
    C_MI(i, k) = h_LR(i, k) - h_L(i) - h_R(k)      (= -mi(i, k))

Hirschmueller's per-pixel terms carry a factor 1/n (n = number of matched pixels) so that their sum over the image
is the entropy; here it is left out, and the table is shifted to a minimum of 0 and multiplied by ``scale`` so that
costs are in "nats x scale" (default 16: a typical table spans 0 .. ~250, about the span of 8-bit absolute
differences, so SGM penalties tuned for AD fit it roughly). The cost volume is ``C(p, d) = C_MI(I_L(p), I_R(p - d))``
(per colour channel, summed).

MI needs a disparity map. HMI starts at 1/16 resolution (``levels=5``) from a random map, runs
``coarse_iterations`` rounds of (table -> volume -> new map) there, then one round at each finer level, and the
last table, built from the half-resolution map, gives the full-resolution volume. Each round's map is the
winner-take-all of the volume aggregated over a ``window`` = (width, height) box, with a left-right consistency check
(tolerance 1) so that only reliable pixels enter the next histogram (Hirschmueller uses SGM itself here; a box
window keeps this cost self-contained and fast). Intensities are quantised to ``bins`` levels over [0, 255].
"""

from __future__ import annotations

import cv2
import numpy as np
from numba import njit, prange
from scipy import ndimage

from ..errors import InvalidInputError
from ..filters import box_mean
from ..images import as_channels, validate_disparity_range, validate_pair
from .out_of_view import fill_out_of_view, in_view
from .volume import CostVolume, check_budget

_FLOOR = 1e-7  # probability floor before the log: an empty bin costs -log(1e-7) ~ 16 nats


def quantise(channels: np.ndarray, bins: int) -> np.ndarray:
    """(H, W, C) int32 bin indices 0 .. bins-1 of float intensities on [0, 255]."""
    q = np.rint(np.clip(channels, 0.0, 255.0) * ((bins - 1) / 255.0))
    return np.ascontiguousarray(q.astype(np.int32))


@njit(cache=True)
def _joint_histogram(ql, qr, disparity, bins):
    h, w = ql.shape
    hist = np.zeros((bins, bins), np.float64)
    for y in range(h):
        for x in range(w):
            d = disparity[y, x]
            if not np.isfinite(d):
                continue
            xr = x - int(np.rint(d))
            if xr < 0 or xr >= w:
                continue
            hist[ql[y, x], qr[y, xr]] += 1.0
    return hist


def mi_table(left_bins: np.ndarray, right_bins: np.ndarray, disparity: np.ndarray, *, bins: int = 256,
             sigma: float = 1.0) -> np.ndarray:
    """The (bins, bins) float64 table ``C_MI(i, k) = h_LR - h_L - h_R`` of one channel (see the module docstring).

    ``left_bins``/``right_bins`` are (H, W) int bin indices, ``disparity`` (H, W) float with NaN for unmatched
    pixels. The table is not shifted or scaled. With no matched pixel at all the table is 0 (no information).
    """
    hist = _joint_histogram(np.ascontiguousarray(left_bins, dtype=np.int32),
                            np.ascontiguousarray(right_bins, dtype=np.int32),
                            np.ascontiguousarray(disparity, dtype=np.float32), int(bins))
    n = hist.sum()
    if n == 0:
        return np.zeros((bins, bins))
    p = hist / n
    smooth = (lambda a: ndimage.gaussian_filter(a, sigma, mode="constant")) if sigma > 0 else (lambda a: a)
    h_lr = smooth(-np.log(np.maximum(smooth(p), _FLOOR)))
    h_l = smooth(-np.log(np.maximum(smooth(p.sum(axis=1)), _FLOOR)))
    h_r = smooth(-np.log(np.maximum(smooth(p.sum(axis=0)), _FLOOR)))
    return h_lr - h_l[:, None] - h_r[None, :]


@njit(cache=True, parallel=True)
def _table_volume(ql, qr, tables, d_min, n_disp):
    # the cells in view; fill_out_of_view writes the others (why the loop is
    # not shared: cost/out_of_view.py)
    h, w, nch = ql.shape
    out = np.empty((h, w, n_disp), np.float32)
    for y in prange(h):
        for x in range(w):
            lo, hi = in_view(x, w, d_min, n_disp)
            for i in range(lo, hi):
                xr = x - (d_min + i)
                s = np.float32(0.0)
                for c in range(nch):
                    s += tables[c, ql[y, x, c], qr[y, xr, c]]
                out[y, x, i] = s
    return out


@njit(cache=True, parallel=True)
def _wta_left_right(cost, d_min, tolerance):
    h, w, n = cost.shape
    out = np.full((h, w), np.nan, np.float32)
    for y in prange(h):
        right_best = np.empty(w, np.int64)
        for xr in range(w):
            best, arg = np.inf, -1
            for i in range(n):
                x = xr + d_min + i
                if 0 <= x < w and cost[y, x, i] < best:
                    best, arg = cost[y, x, i], i
            right_best[xr] = arg
        for x in range(w):
            best, arg = np.inf, -1
            for i in range(n):
                xr = x - d_min - i
                if 0 <= xr < w and cost[y, x, i] < best:
                    best, arg = cost[y, x, i], i
            if arg < 0:
                continue
            xr = x - d_min - arg
            if right_best[xr] >= 0 and abs(right_best[xr] - arg) <= tolerance:
                out[y, x] = d_min + arg
    return out


def mi_volume(left_channels: np.ndarray, right_channels: np.ndarray, disparity: np.ndarray, max_disparity: int,
              min_disparity: int, *, bins: int = 256, sigma: float = 1.0, scale: float = 16.0,
              memory_budget: int | None = None) -> CostVolume:
    """MI cost volume of (H, W, C) float images for one given disparity map (one HMI round, no hierarchy)."""
    ql, qr = quantise(left_channels, bins), quantise(right_channels, bins)
    tables = np.empty((ql.shape[2], bins, bins), np.float32)
    for c in range(ql.shape[2]):
        t = mi_table(ql[:, :, c], qr[:, :, c], disparity, bins=bins, sigma=sigma)
        tables[c] = (t - t.min()) * scale
    h, w, _ = ql.shape
    n_disp = max_disparity - min_disparity + 1
    check_budget(h, w, n_disp, 4, 2.0, memory_budget, "mutual-information cost volume")
    invalid = float(tables.reshape(tables.shape[0], -1).max(axis=1).astype(np.float64).sum())
    data = _table_volume(ql, qr, tables, int(min_disparity), n_disp)
    fill_out_of_view(data, int(min_disparity), np.float32(invalid))
    return CostVolume(data, int(min_disparity), max(invalid, float(data.max())))


def _resize(channels: np.ndarray, width: int, height: int) -> np.ndarray:
    out = cv2.resize(channels, (width, height), interpolation=cv2.INTER_AREA)
    return out[:, :, None] if out.ndim == 2 else out


def _upsample_disparity(disparity: np.ndarray, width: int, height: int) -> np.ndarray:
    factor = width / disparity.shape[1]
    return cv2.resize(disparity, (width, height), interpolation=cv2.INTER_NEAREST) * np.float32(factor)


def mutual_information(left: np.ndarray, right: np.ndarray, max_disparity: int, min_disparity: int = 0, *,
                       levels: int = 5, coarse_iterations: int = 3, window: int | tuple[int, int] = (5, 5),
                       bins: int = 256, sigma: float = 1.0, scale: float = 16.0, seed: int = 0,
                       memory_budget: int | None = None) -> CostVolume:
    """Hierarchical mutual-information cost volume (Hirschmueller 2008), float32; see the module docstring.

    ``C(p, d) = scale * (C_MI(I_L(p), I_R(p - d)) - min C_MI)``, ``C_MI = h_LR - h_L - h_R`` (summed over channels).

    Parameters:
        left, right: the rectified pair (same shape; gray or colour, on the 8-bit scale).
        max_disparity, min_disparity: the inclusive integer disparity range (px); min default 0.
        levels: pyramid levels; the coarsest is 1 / 2**(levels - 1) of the input (capped so that it keeps at
            least 16 pixels a side). ``levels=1`` computes MI once from a random map at full size. Default 5.
        coarse_iterations: rounds at the coarsest level (each later level runs one). Default 3.
        window: (width, height) box of the internal winner-take-all that makes each round's map, odd sides, px;
            an int is a square, 1 means no aggregation. Default (5, 5).
        bins: intensity levels of the joint histogram over [0, 255]. Default 256.
        sigma: Gaussian smoothing of the histogram and entropy tables, in bins. Default 1.
        scale: multiplies the (shifted) table, so costs are in nats x scale. Default 16.
        seed: seeds the random initial map. Default 0.
        memory_budget: bytes allowed for the full-size volume and its working copy (default 4 GiB).

    Returns:
        float32 :class:`~stereodepth.cost.CostVolume` (H, W, D); lower = better.

    Raises:
        InvalidInputError: a bad pair, range, window, or a parameter out of its range.
        MemoryBudgetError: the full-size volume would exceed ``memory_budget``.

    References:
        H. Hirschmüller, "Stereo processing by semiglobal matching and mutual information", IEEE TPAMI 30(2),
        2008, doi:10.1109/TPAMI.2007.1166.

    Example:
        >>> import numpy as np
        >>> rng = np.random.default_rng(1)
        >>> right = rng.integers(0, 256, (64, 96)).astype(np.uint8)
        >>> left = np.roll(right, 5, axis=1)          # disparity 5 everywhere (left band aside)
        >>> vol = mutual_information(255 - left, right, 12, levels=1)  # one round, from a random map
        >>> float((vol.data[:, 20:].argmin(axis=2) == 5).mean()) > 0.8   # MI sees through the inversion
        True
    """
    validate_pair(left, right)
    max_disparity, min_disparity = validate_disparity_range(max_disparity, min_disparity, left.shape[1])
    sides = (window, window) if np.ndim(window) == 0 else tuple(window)
    for name, value, lo in (("levels", levels, 1), ("coarse_iterations", coarse_iterations, 1),
                            ("bins", bins, 2), *(("window", side, 1) for side in sides)):
        if isinstance(value, bool) or not float(value).is_integer() or int(value) < lo:
            raise InvalidInputError(f"{name} must be an integer >= {lo}, got {value!r}")
    if len(sides) != 2 or any(int(side) % 2 == 0 for side in sides):
        raise InvalidInputError(f"window must be odd (width, height), got {window!r}")
    if not float(sigma) >= 0 or not float(scale) > 0:
        raise InvalidInputError(f"sigma must be >= 0 and scale > 0, got sigma={sigma!r}, scale={scale!r}")
    levels, bins = int(levels), int(bins)
    window = (int(sides[0]), int(sides[1]))
    cl, cr = as_channels(left), as_channels(right)
    h, w = cl.shape[:2]
    n_levels = 1
    while n_levels < levels and min(h, w) / 2 ** n_levels >= 16:
        n_levels += 1
    rng = np.random.default_rng(int(seed))

    disparity = None
    for level in range(n_levels - 1, -1, -1):
        f = 2 ** level
        lw, lh = max(1, round(w / f)), max(1, round(h / f))
        lo, hi = int(np.floor(min_disparity / f)), int(np.ceil(max_disparity / f))
        hi = max(hi, lo + 1)
        hi = min(hi, lo + lw - 1)
        lcl = cl if f == 1 else _resize(cl, lw, lh)
        lcr = cr if f == 1 else _resize(cr, lw, lh)
        if disparity is None:
            disparity = rng.integers(lo, hi + 1, size=(lh, lw)).astype(np.float32)
        else:
            disparity = _upsample_disparity(disparity, lw, lh)
        if level == 0:
            return mi_volume(cl, cr, disparity, max_disparity, min_disparity, bins=bins, sigma=float(sigma),
                             scale=float(scale), memory_budget=memory_budget)
        rounds = int(coarse_iterations) if level == n_levels - 1 else 1
        for _ in range(rounds):
            vol = mi_volume(lcl, lcr, disparity, hi, lo, bins=bins, sigma=float(sigma), scale=float(scale))
            disparity = _wta_left_right(box_mean(vol.data, window) if window != (1, 1) else vol.data, lo, 1)
    raise AssertionError("unreachable")
