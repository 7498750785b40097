"""The image pyramid of coarse-to-fine PatchMatch Stereo
(:func:`stereodepth.optimize.patchmatch_stereo.patchmatch_planes` with ``levels`` > 1; the schedule of Xu & Tao's ACMM, "Multi-scale geometric consistency guided multi-view stereo",
CVPR 2019, on a rectified pair).

A level halves the image by 2 x 2 box averaging (an odd last row or column is repeated first), so coarse pixel
(i, j) covers the fine pixels 2i, 2i + 1 and 2j, 2j + 1. With pixel centres at integer coordinates, the coarse
centre x_c sits at the fine coordinate x_f = 2 x_c + 1/2, and a disparity, a difference of x coordinates, doubles.
So the coarse plane d_c = a x_c + b y_c + c describes, at the fine coordinates of the same points,

    d_f = 2 d_c((x_f - 1/2) / 2, (y_f - 1/2) / 2) = a x_f + b y_f + 2 c - (a + b) / 2,

the same slopes (a, b) and a new offset (:func:`upsample_planes`). Both views' planes carry up the same way.
"""

from __future__ import annotations

import numpy as np


def halve_image(image: np.ndarray) -> np.ndarray:
    """float32 2 x 2 box average of ``image`` ((H, W) or (H, W, C), any dtype on the working scale), of size
    ((H + 1) // 2, (W + 1) // 2): an odd last row or column is repeated before averaging."""
    f = np.asarray(image, dtype=np.float32)
    h, w = f.shape[:2]
    pad = [(0, h % 2), (0, w % 2)] + [(0, 0)] * (f.ndim - 2)
    if h % 2 or w % 2:
        f = np.pad(f, pad, mode="edge")
    s = f[0::2, 0::2] + f[1::2, 0::2] + f[0::2, 1::2] + f[1::2, 1::2]
    return np.ascontiguousarray(s * np.float32(0.25))


def upsample_planes(planes: np.ndarray, shape: tuple[int, int], d_lo: float, d_hi: float) -> np.ndarray:
    """(H, W, 3) float64 planes of the fine grid ``shape`` = (H, W) from the coarse (H', W', 3) ``planes``
    (H' = (H + 1) // 2, W' = (W + 1) // 2): each fine pixel takes the plane of the coarse pixel that covers it,
    carried to fine coordinates by the formula above. A carried plane whose disparity at the fine pixel leaves
    [d_lo, d_hi] becomes the fronto-parallel plane of the clipped disparity."""
    h, w = shape
    ys, xs = np.arange(h) // 2, np.arange(w) // 2
    p = planes[ys[:, None], xs[None, :]].astype(np.float64)
    a, b = p[:, :, 0], p[:, :, 1]
    c = 2.0 * p[:, :, 2] - 0.5 * (a + b)
    y, x = np.mgrid[0:h, 0:w]
    d = a * x + b * y + c
    out = np.stack([a, b, c], -1)
    bad = (d < d_lo) | (d > d_hi)
    if bad.any():
        out[bad] = np.stack([np.zeros(bad.sum()), np.zeros(bad.sum()), np.clip(d[bad], d_lo, d_hi)], -1)
    return np.ascontiguousarray(out)


def level_window(radius: int, stride: int, level: int) -> tuple[int, int]:
    """(radius, stride) of the window at ``level`` (0 = full size, k = scale 2^-k) covering about the same scene
    area as (``radius``, ``stride``) at full size: both divided by 2^k, at least 1."""
    f = 2 ** level
    return max(1, int(round(radius / f))), max(1, stride // f)
