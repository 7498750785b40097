"""The disparity "bilateral filter" of MC-CNN's post-processing (Žbontar & LeCun, JMLR 2016, section 3.3.6).

Each disparity becomes the Gaussian-weighted mean of the neighbours whose disparity is within ``threshold`` of it,

    D'(p) = sum_q g(p - q) [|D(q) - D(p)| < t] D(q) / sum_q g(p - q) [|D(q) - D(p)| < t],
    g(u) = exp(-|u|^2 / (2 sigma^2)),  |q - p|_inf <= ceil(3 sigma),

so a surface is smoothed (the sub-pixel fit's steps and noise averaged out) while a depth edge, a jump larger than
``t``, is kept. NaN pixels stay NaN and take no part in their neighbours' means.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ..errors import InvalidInputError


@njit(cache=True, parallel=True)
def _filter(disp, kernel, radius, threshold, out):
    # its own pixel and window scans, like interpolate._occlusions and plane_fill._weighted_median (why:
    # consistency.py, above right_match)
    h, w = disp.shape
    for y in prange(h):
        for x in range(w):
            c = disp[y, x]
            if np.isnan(c):
                out[y, x] = c
                continue
            s = 0.0
            n = 0.0
            for yy in range(max(0, y - radius), min(h, y + radius + 1)):
                for xx in range(max(0, x - radius), min(w, x + radius + 1)):
                    v = disp[yy, xx]
                    if abs(v - c) < threshold:  # False for NaN
                        k = kernel[yy - y + radius, xx - x + radius]
                        s += k * v
                        n += k
            out[y, x] = s / n


def bilateral_disparity_filter(disparity: np.ndarray, *, sigma: float = 1.67, threshold: float = 2.0
                               ) -> np.ndarray:
    """The thresholded Gaussian mean of the module docstring, as a new float32 map.

    Parameters:
        disparity: (H, W) disparities, NaN = invalid.
        sigma: the Gaussian's standard deviation, px (> 0); the window is (2 ceil(3 sigma) + 1)^2. Default 1.67,
            the paper's value for MC-CNN-accurate on Middlebury.
        threshold: neighbours whose disparity differs by ``threshold`` px or more are left out (> 0). Default 2.

    Raises:
        InvalidInputError: a map that is not 2-D, or a sigma or threshold that is not positive.
    """
    d = np.asarray(disparity)
    if d.ndim != 2:
        raise InvalidInputError(f"bilateral filter needs an (H, W) disparity map, got shape {d.shape}")
    if not (sigma > 0 and math.isfinite(sigma)) or not (threshold > 0):
        raise InvalidInputError(f"bilateral filter needs sigma > 0 and threshold > 0, got {sigma}, {threshold}")
    radius = int(math.ceil(3 * sigma))
    u = np.arange(-radius, radius + 1, dtype=np.float64)
    kernel = np.exp(-(u[:, None] ** 2 + u[None, :] ** 2) / (2 * sigma * sigma))
    d = np.ascontiguousarray(d, np.float32)
    out = np.empty_like(d)
    _filter(d, kernel, radius, float(threshold), out)
    return out
