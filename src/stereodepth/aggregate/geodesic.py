"""Geodesic support weights (Hosni, Bleyer, Gelautz & Rhemann, "Local stereo matching using geodesic support
weights", ICIP 2009).

The weight of q in the window around p falls with the geodesic distance between them,

    w(p, q) = exp( -D(p, q) / gamma ),     D(p, q) = min over 8-connected paths P from p to q inside the window of
                                                      sum of |I(a) - I(b)| over the steps (a, b) of P,

with |.| the Euclidean colour distance in CIE L*a*b* (CIE units). A pixel is well supported when a path of similar
colour joins it to p, so the support follows connected segments rather than colour alone (Yoon & Kweon's weight
lets a far pixel of the right colour in a different object contribute). D is computed per window by raster-scan
distance transforms: a forward and a backward sweep over the window, repeated ``iterations`` times (the paper uses
3). By default the weights come from the reference (left) image only, as in the paper; ``both_views=True``
multiplies in the right image's weights as Yoon & Kweon do. The paper's 41 x 41 window at full size becomes
radius 8 (17 x 17) here for quarter/half-size images.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ..cost.volume import CostVolume
from .adaptive_weights import lab_features
from .support_window import aggregate_with_weights
from .valid_support import check_guide, check_positive, check_volume

# neighbour steps (dy, dx) visited by the forward sweep; the backward sweep uses their opposites
_FWD = np.array([[0, -1], [-1, -1], [-1, 0], [-1, 1]], np.int64)


@njit(cache=True, parallel=True)
def _edge_lengths(lab):
    """E[y, x, s]: colour distance from (y, x) to its neighbour (y, x) + _FWD[s] (inf outside the image)."""
    h, w, nch = lab.shape
    out = np.full((h, w, 4), np.inf, np.float32)
    for y in prange(h):
        for x in range(w):
            for s in range(4):
                ny, nx = y + _FWD[s, 0], x + _FWD[s, 1]
                if 0 <= ny < h and 0 <= nx < w:
                    e = np.float32(0.0)
                    for c in range(nch):
                        t = lab[y, x, c] - lab[ny, nx, c]
                        e += t * t
                    out[y, x, s] = np.sqrt(e)
    return out


@njit(cache=True)
def _window_distances(edges, y, x, radius, iterations, dist):
    h, w, _ = edges.shape
    side = 2 * radius + 1
    dist[:, :] = np.inf
    dist[radius, radius] = 0.0
    for _ in range(iterations):
        for u in range(side):  # forward sweep: neighbours left, up-left, up, up-right
            yy = y + u - radius
            if yy < 0 or yy >= h:
                continue
            for v in range(side):
                xx = x + v - radius
                if xx < 0 or xx >= w:
                    continue
                best = dist[u, v]
                for s in range(4):
                    nu, nv = u + _FWD[s, 0], v + _FWD[s, 1]
                    if 0 <= nu < side and 0 <= nv < side:
                        cand = dist[nu, nv] + edges[yy, xx, s]
                        if cand < best:
                            best = cand
                dist[u, v] = best
        for u in range(side - 1, -1, -1):  # backward sweep: the opposite neighbours
            yy = y + u - radius
            if yy < 0 or yy >= h:
                continue
            for v in range(side - 1, -1, -1):
                xx = x + v - radius
                if xx < 0 or xx >= w:
                    continue
                best = dist[u, v]
                for s in range(4):
                    nu, nv = u - _FWD[s, 0], v - _FWD[s, 1]
                    if 0 <= nu < side and 0 <= nv < side:
                        # the step from the neighbour n back to (u, v) is n's forward edge s
                        cand = dist[nu, nv] + edges[yy - _FWD[s, 0], xx - _FWD[s, 1], s]
                        if cand < best:
                            best = cand
                dist[u, v] = best


@njit(cache=True, parallel=True)
def _weights(edges, y0, y1, radius, gamma, iterations, transpose, ones):
    h, w, _ = edges.shape
    side = 2 * radius + 1
    n_off = side * side
    rows = y1 - y0
    out = np.zeros((rows, n_off, w) if transpose else (rows, w, n_off), np.float32)
    for j in prange(rows):
        y = y0 + j
        dist = np.empty((side, side), np.float32)
        for x in range(w):
            if not ones:
                _window_distances(edges, y, x, radius, iterations, dist)
            for k in range(n_off):
                u, v = k // side, k % side
                if y + u - radius < 0 or y + u - radius >= h or x + v - radius < 0 or x + v - radius >= w:
                    continue
                wt = np.float32(1.0) if ones else np.exp(-dist[u, v] / gamma)
                if transpose:
                    out[j, k, w - 1 - x] = wt
                else:
                    out[j, x, k] = wt
    return out


def geodesic(volume: CostVolume, left: np.ndarray, right: np.ndarray | None = None, *, radius: int = 8,
             gamma: float = 10.0, iterations: int = 3, both_views: bool = False) -> CostVolume:
    """Geodesic-support-weight aggregation (see the module docstring).

    Parameters:
        volume: the (H, W, D) matching-cost volume (lower = better); not modified.
        left: the reference image, the guide whose colours shape the support.
        right: the right image, used only with ``both_views=True``; default None.
        radius: r, the support window (2 r + 1) x (2 r + 1), px. Default 8.
        gamma: falloff of the weight with the geodesic distance, CIE L*a*b* units. Default 10.
        iterations: forward + backward distance-transform sweeps per window. Default 3.
        both_views: multiply in the right view's weights (Yoon & Kweon's symmetric rule). Default False.

    Returns:
        float32 :class:`~stereodepth.cost.CostVolume` of the same shape and ``d_min``.

    Raises:
        InvalidInputError: a parameter out of its range, or a guide that does not match the volume.

    References:
        A. Hosni, M. Bleyer, M. Gelautz and C. Rhemann, "Local stereo matching using geodesic support weights",
        ICIP 2009.

    Example:
        >>> import numpy as np
        >>> from stereodepth.cost.volume import CostVolume
        >>> img = np.full((15, 15), 100, np.float32); img[:, 7] = 250     # a bright line splits the window
        >>> cost = np.zeros((15, 15, 1), np.float32); cost[:, 8:] = 10.0  # right of the line: other cost
        >>> out = geodesic(CostVolume(cost, 0, 20.0), img, radius=4, gamma=5.0).data[:, :, 0]
        >>> bool(out[7, 5] < 0.01)            # the same colour behind the line is cut off by the geodesic
        True
    """
    check_volume(volume)
    edges_l = _edge_lengths(lab_features(check_guide(left, volume)))
    edges_r = _edge_lengths(lab_features(check_guide(right, volume, "right image"))) if both_views else edges_l
    radius = check_positive("radius", radius, integer=True)
    gamma = check_positive("gamma", gamma)
    iterations = check_positive("iterations", iterations, integer=True)

    def block(y0, y1):
        return (_weights(edges_l, y0, y1, radius, np.float32(gamma), iterations, transpose=False, ones=False),
                _weights(edges_r, y0, y1, radius, np.float32(gamma), iterations, transpose=True,
                         ones=not both_views))

    return aggregate_with_weights(volume, block, radius)
