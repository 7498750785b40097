"""Adaptive support weights (Yoon & Kweon, "Adaptive support-weight approach for correspondence search",
TPAMI 2006).

Each pixel q of the window around p gets the weight

    w(p, q) = exp( -( dE(p, q) / gamma_c + |p - q| / gamma_p ) ),

with dE the Euclidean colour distance in CIE L*a*b* (CIE units, L* in [0, 100]) and |p - q| the Euclidean distance in
pixels. Weights are taken in both views and multiplied (see :mod:`stereodepth.aggregate.support_window`):

    C'(p, d) = sum_q w(p, q) w(p - d, q - d) C(q, d) / sum_q w(p, q) w(p - d, q - d).

The paper's gamma_c = 5, gamma_p = 17.5 and 35 x 35 windows are for full-size images; the defaults here
(radius 8 = 17 x 17, gamma_p = 8.75) suit half- and quarter-size Middlebury images at a practical speed.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ..cost.colour_space import convert_colour
from ..cost.volume import CostVolume
from .support_window import aggregate_with_weights
from .valid_support import check_guide, check_positive, check_volume

# fast-math without the no-NaN / no-inf assumptions (distances start at inf)
_FAST = {"nsz", "arcp", "contract", "afn", "reassoc"}

_LIGHTNESS = np.float32(100.0 / 255.0)


def lab_features(image: np.ndarray) -> np.ndarray:
    """(H, W, 3) float32 CIE L*a*b* in CIE units of a float32 image on the 8-bit scale (gray: R = G = B)."""
    lab = convert_colour(np.clip(image, 0, 255).astype(np.float32), "lab")  # floats are on [0, 255]
    lab[:, :, 0] *= _LIGHTNESS
    return np.ascontiguousarray(lab)


@njit(cache=True, parallel=True, fastmath=_FAST)
def _weights(lab, y0, y1, radius, gamma_c, gamma_p, transpose):
    h, w, nch = lab.shape
    side = 2 * radius + 1
    n_off = side * side
    rows = y1 - y0
    out = np.zeros((rows, n_off, w) if transpose else (rows, w, n_off), np.float32)
    inv_c = np.float32(1.0 / gamma_c)
    spatial = np.empty(n_off, np.float32)
    for k in range(n_off):
        dy, dx = k // side - radius, k % side - radius
        spatial[k] = np.sqrt(dy * dy + dx * dx) / gamma_p
    for j in prange(rows):
        y = y0 + j
        for x in range(w):
            for k in range(n_off):
                yy = y + k // side - radius
                xx = x + k % side - radius
                if yy < 0 or yy >= h or xx < 0 or xx >= w:
                    continue
                s = np.float32(0.0)
                for c in range(nch):
                    t = lab[y, x, c] - lab[yy, xx, c]
                    s += t * t
                v = np.exp(-(np.sqrt(s) * inv_c + spatial[k]))
                if transpose:
                    out[j, k, w - 1 - x] = v
                else:
                    out[j, x, k] = v
    return out


def adaptive_weights(volume: CostVolume, left: np.ndarray, right: np.ndarray, *, radius: int = 8,
                     gamma_c: float = 5.0, gamma_p: float = 8.75) -> CostVolume:
    """Yoon & Kweon's adaptive-support-weight aggregation (see the module docstring).

    Parameters:
        volume: the (H, W, D) matching-cost volume (lower = better); not modified.
        left: the reference image, the guide whose colours shape the support.
        right: the right image, for the weights of the matched window (p - d).
        radius: r, the support window (2 r + 1) x (2 r + 1), px. Default 8.
        gamma_c: colour falloff, CIE L*a*b* units. Default 5.
        gamma_p: spatial falloff, px. Default 8.75.

    Returns:
        float32 :class:`~stereodepth.cost.CostVolume` of the same shape and ``d_min``.

    Raises:
        InvalidInputError: a parameter out of its range, or a guide that does not match the volume.

    References:
        K.-J. Yoon and I. S. Kweon, "Adaptive support-weight approach for correspondence search", IEEE TPAMI 28(4),
        2006, doi:10.1109/TPAMI.2006.70.

    Example:
        >>> import numpy as np
        >>> from stereodepth.cost.volume import CostVolume
        >>> img = np.zeros((12, 16), np.float32); img[:, 8:] = 200        # two flat regions, an edge at x = 8
        >>> cost = np.zeros((12, 16, 1), np.float32); cost[:, 8:] = 10.0
        >>> out = adaptive_weights(CostVolume(cost, 0, 20.0), img, img, radius=3).data[:, :, 0]
        >>> bool(out[6, 7] < 0.01 and out[6, 8] > 9.99)                   # the edge is not blurred
        True
    """
    check_volume(volume)
    lab_l = lab_features(check_guide(left, volume))
    lab_r = lab_features(check_guide(right, volume, "right image"))
    radius = check_positive("radius", radius, integer=True)
    gamma_c, gamma_p = check_positive("gamma_c", gamma_c), check_positive("gamma_p", gamma_p)

    def block(y0, y1):
        return (_weights(lab_l, y0, y1, radius, gamma_c, gamma_p, transpose=False),
                _weights(lab_r, y0, y1, radius, gamma_c, gamma_p, transpose=True))

    return aggregate_with_weights(volume, block, radius)
