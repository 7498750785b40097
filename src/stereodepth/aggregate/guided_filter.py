"""Cost-volume filtering with the guided filter (Hosni, Rhemann, Bleyer, Rother & Gelautz, "Fast cost-volume
filtering for visual correspondence and beyond", CVPR 2011 / TPAMI 2013; guided filter of He, Sun & Tang, ECCV 2010).

Each disparity slice ``p = C(., ., d)`` is filtered with the left image ``I`` as guide. In every
``(2 radius + 1)^2`` window w_k the output is an affine function of the guide, ``q = a_k . I + b_k``, with

    a_k = (Sigma_k + eps U)^-1 (mean_k(I p) - mu_k mean_k(p)),      b_k = mean_k(p) - a_k . mu_k,

(mu_k, Sigma_k: mean and covariance of the guide's colour in w_k), and ``q_i`` averages the a_k, b_k of the windows
covering pixel i. Every mean is :func:`stereodepth.filters.box_mean` (windows clipped at the border as in He et al.), so the
cost is O(N D) whatever the radius; Numba kernels fuse the products and coefficients, 16 disparities at a time. The paper's r = 9 and
eps = 0.0001 on [0, 1] intensities give the defaults radius = 9, eps = 0.0001 * 255^2 = 6.5 on the 8-bit scale.

The filter's kernel has negative lobes, so "no match" entries are not skipped as in a weighted mean: before filtering
they are set to the volume's largest real cost (a bad match, not a huge one), the output is clipped into the range
of the real input costs, and ``invalid_cost`` is written back where it was.

:func:`guided_filter_slices` is the same filter over any (H, W, S) stack of slices (no "no match" entries, no
clipping); depth from focus smooths its focus volume with it.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ..cost.volume import CostVolume, check_budget
from ..filters import box_mean
from ..errors import InvalidInputError
from ..images import as_channels
from .valid_support import check_guide, check_positive, check_volume, restore_invalid, valid_mask

#: disparities filtered at once (the working set is about (6 + 4 C) such slices)
CHUNK = 16


def _box(src: np.ndarray, radius: int) -> np.ndarray:
    """Mean over the (2 radius + 1)^2 window clipped to the image (He et al.'s normalisation), per channel."""
    side = 2 * radius + 1
    return box_mean(src, (side, side))


@njit(cache=True, parallel=True)
def _stack_products(p, guide, valid, fill, d0, out):
    # out[..., 0:k] = p (no-match entries set to ``fill``), out[..., (c+1)k:(c+2)k] = I_c p
    h, w, k = p.shape
    nch = guide.shape[2]
    for y in prange(h):
        for x in range(w):
            for i in range(k):
                v = p[y, x, i] if valid[x, d0 + i] else fill
                out[y, x, i] = v
                for c in range(nch):
                    out[y, x, (c + 1) * k + i] = guide[y, x, c] * v


@njit(cache=True, parallel=True)
def _coefficients(means, mean_i, inv, k, out):
    # a = inv(Sigma + eps U) (mean(I p) - mu mean(p)),  b = mean(p) - a . mu;  out = [b, a_1, .., a_C]
    h, w, _ = means.shape
    nch = mean_i.shape[2]
    for y in prange(h):
        cov = np.empty(nch, np.float32)
        for x in range(w):
            for i in range(k):
                mp = means[y, x, i]
                for c in range(nch):
                    cov[c] = means[y, x, (c + 1) * k + i] - mean_i[y, x, c] * mp
                b = mp
                for c in range(nch):
                    a = np.float32(0.0)
                    for j in range(nch):
                        a += inv[y, x, c, j] * cov[j]
                    out[y, x, (c + 1) * k + i] = a
                    b -= a * mean_i[y, x, c]
                out[y, x, i] = b


@njit(cache=True, parallel=True)
def _output(coef_means, guide, lo, hi, k, out, d0):
    # q = mean(b) + sum_c mean(a_c) I_c, clipped into the range of the real input costs
    h, w, _ = coef_means.shape
    nch = guide.shape[2]
    for y in prange(h):
        for x in range(w):
            for i in range(k):
                q = coef_means[y, x, i]
                for c in range(nch):
                    q += coef_means[y, x, (c + 1) * k + i] * guide[y, x, c]
                out[y, x, d0 + i] = min(max(q, lo), hi)


def _inverse_covariance(guide: np.ndarray, radius: int, eps: float) -> tuple[np.ndarray, np.ndarray]:
    """Per-pixel mean (H, W, C) and inverse regularised covariance (H, W, C, C) of the guide."""
    h, w, c = guide.shape
    products = np.concatenate([guide] + [guide[:, :, i:i + 1] * guide[:, :, j:j + 1]
                                         for i in range(c) for j in range(i, c)], axis=2)
    means = _box(products.astype(np.float32), radius).astype(np.float64)
    mean = means[:, :, :c]
    cov = np.empty((h, w, c, c))
    n = c
    for i in range(c):
        for j in range(i, c):
            cov[:, :, i, j] = cov[:, :, j, i] = means[:, :, n] - mean[:, :, i] * mean[:, :, j]
            n += 1
    cov += eps * np.eye(c)
    return np.ascontiguousarray(mean, dtype=np.float32), np.ascontiguousarray(np.linalg.inv(cov), dtype=np.float32)


def guided_filter(volume: CostVolume, left: np.ndarray, right: np.ndarray | None = None, *, radius: int = 9,
                  eps: float = 6.5) -> CostVolume:
    """Filter every disparity slice with the guided filter, the left image as guide (see the module docstring).

    Parameters:
        volume: the (H, W, D) matching-cost volume (lower = better); not modified.
        left: the reference image, the guide whose colours shape the support.
        right: unused (the filter is guided by the reference only); default None.
        radius: r, the window (2 r + 1) x (2 r + 1) of the local affine model, px. Default 9.
        eps: regulariser of the guide covariance, in squared 8-bit levels (the paper's 1e-4 on [0, 1]).
            Default 6.5.

    Returns:
        float32 :class:`~stereodepth.cost.CostVolume` of the same shape and ``d_min``.

    Raises:
        InvalidInputError: a parameter out of its range, or a guide that does not match the volume.

    References:
        K. He, J. Sun and X. Tang, "Guided image filtering", IEEE TPAMI 35(6), 2013, doi:10.1109/TPAMI.2012.213.
        A. Hosni, C. Rhemann, M. Bleyer, C. Rother and M. Gelautz, "Fast cost-volume filtering for visual
        correspondence and beyond", IEEE TPAMI 35(2), 2013.

    Example:
        >>> import numpy as np
        >>> from stereodepth.cost.volume import CostVolume
        >>> guide = np.zeros((12, 12), np.float32); guide[:, 6:] = 200      # two flat regions
        >>> cost = np.random.default_rng(0).random((12, 12, 1)).astype(np.float32)
        >>> out = guided_filter(CostVolume(cost, 0, 1.0), guide, radius=2, eps=1.0).data[:, :, 0]
        >>> bool(out[:, 1:5].std() < cost[:, 1:5, 0].std() / 2)   # smoothed inside a region
        True
    """
    check_volume(volume)
    guide = as_channels(check_guide(left, volume))
    radius = check_positive("radius", radius, integer=True)
    eps = check_positive("eps", eps)
    h, w, n = volume.shape
    nch = guide.shape[2]
    check_budget(h, w, n, 4, 1.0 + (4.0 + 2.0 * nch) * min(n, CHUNK) / n, what="guided-filter output and working set")
    valid = valid_mask(volume)
    real = volume.data[:, valid]
    lo, hi = (float(real.min()), float(real.max())) if real.size else (0.0, 0.0)
    return restore_invalid(_filter(volume.data, guide, radius, eps, valid, lo, hi), volume)


def _filter(data, guide, radius, eps, valid, lo, hi):
    # every slice of data (H, W, S) filtered, 16 at a time; entries with valid[x, s] False read as ``hi``, the output
    # clipped into [lo, hi]
    h, w, n = data.shape
    nch = guide.shape[2]
    mean_i, inv = _inverse_covariance(guide, radius, eps)
    out = np.empty((h, w, n), np.float32)
    for s in range(0, n, CHUNK):
        e = min(n, s + CHUNK)
        k = e - s
        stacked = np.empty((h, w, (1 + nch) * k), np.float32)
        _stack_products(np.ascontiguousarray(data[:, :, s:e], dtype=np.float32), guide, valid, np.float32(hi), s,
                        stacked)
        means = _box(stacked, radius)
        _coefficients(means, mean_i, inv, k, stacked)
        _output(_box(stacked, radius), guide, np.float32(lo), np.float32(hi), k, out, s)
    return out


def guided_filter_slices(slices: np.ndarray, guide: np.ndarray, *, radius: int, eps: float) -> np.ndarray:
    """He, Sun & Tang's guided filter of every slice of an (H, W, S) stack: q = mean(a) . I + mean(b) as in the
    module docstring, with no entry left out and no clipping.

    Parameters:
        slices: (H, W, S) values to filter (a focus volume, say); not modified.
        guide: (H, W) gray or (H, W, C) colour guide I, on the 8-bit scale, finite.
        radius: r, the (2 r + 1)^2 window of the local affine model, px, >= 1.
        eps: regulariser of the guide covariance, squared 8-bit levels, > 0.

    Returns:
        float32 (H, W, S).

    Raises:
        InvalidInputError: a guide of another size than the slices, or radius / eps out of range.

    References:
        K. He, J. Sun and X. Tang, "Guided image filtering", IEEE TPAMI 35(6), 2013, doi:10.1109/TPAMI.2012.213.

    Example:
        >>> import numpy as np
        >>> guide = np.zeros((12, 12), np.float32); guide[:, 6:] = 200
        >>> p = np.random.default_rng(0).random((12, 12, 2)).astype(np.float32)
        >>> q = guided_filter_slices(p, guide, radius=2, eps=1.0)
        >>> bool(q[:, 1:5, 0].std() < p[:, 1:5, 0].std() / 2)
        True
    """
    slices = np.asarray(slices)
    if slices.ndim != 3:
        raise InvalidInputError(f"slices must be an (H, W, S) array, got shape {slices.shape}")
    guide = np.asarray(guide)
    if guide.shape[:2] != slices.shape[:2] or guide.ndim not in (2, 3):
        raise InvalidInputError(f"the guide must be (H, W) or (H, W, C) with the slices' H, W = {slices.shape[:2]}, "
                                f"got shape {guide.shape}")
    if not np.isfinite(guide).all():
        raise InvalidInputError("the guide contains NaN or infinite values")
    guide = as_channels(np.ascontiguousarray(guide, dtype=np.float32))
    radius = check_positive("radius", radius, integer=True)
    eps = check_positive("eps", eps)
    valid = np.ones(slices.shape[1:], np.bool_)
    return _filter(slices, guide, radius, eps, valid, -np.inf, np.inf)
