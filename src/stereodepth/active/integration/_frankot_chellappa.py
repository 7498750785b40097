"""Frankot-Chellappa integration: the least-squares integrable surface in the Fourier domain.

With gradients ``p = z_u``, ``q = z_v`` and their DFTs ``P, Q``, the surface is
``Z(w_u, w_v) = -j (w_u P + w_v Q) / (w_u^2 + w_v^2)`` (``Z(0, 0) = 0``), ``z = IDFT(Z)``; ``w = 2 pi k / N``
taken as the spectral derivative. The gradient field is mirrored to 2H x 2W first (Neumann-like boundary),
and pixels without a normal get zero gradient, so the method integrates the whole rectangle and ignores the mask.

Reference: R. T. Frankot and R. Chellappa, "A method for enforcing integrability in shape from shading
algorithms", IEEE TPAMI 10(4), 1988, doi:10.1109/34.3909.
"""

from __future__ import annotations

import numpy as np

from ...geometry.normals import check_normals, to_gradients


def _gradients(normals, K):
    a_u, b_u, a_v, b_v = to_gradients(normals, K)
    with np.errstate(invalid="ignore", divide="ignore"):
        p, q = -b_u / a_u, -b_v / a_v
    ok = np.isfinite(p) & np.isfinite(q)
    return np.where(ok, p, 0.0), np.where(ok, q, 0.0)


def integrate_gradients(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """The Frankot-Chellappa surface of the gradient field (p = dz/du along columns, q = dz/dv along rows)."""
    H, W = p.shape
    # even extension: p is odd in u under the mirror, q is odd in v
    pe = np.block([[p, -p[:, ::-1]], [p[::-1, :], -p[::-1, ::-1]]])
    qe = np.block([[q, q[:, ::-1]], [-q[::-1, :], -q[::-1, ::-1]]])
    wu = 2 * np.pi * np.fft.fftfreq(2 * W)[None, :]
    wv = 2 * np.pi * np.fft.fftfreq(2 * H)[:, None]
    P, Q = np.fft.fft2(pe), np.fft.fft2(qe)
    den = wu ** 2 + wv ** 2
    den[0, 0] = 1.0
    Z = (-1j * wu * P - 1j * wv * Q) / den
    Z[0, 0] = 0.0
    return np.real(np.fft.ifft2(Z))[:H, :W]


def frankot_chellappa(normals, mask=None, K=None) -> np.ndarray:
    """Depth (H, W) float32 from a normal map by Frankot-Chellappa; NaN outside ``mask`` (default: where the
    normals are finite). Orthographic without ``K`` (pixel units, up to an offset), perspective with ``K`` (up to
    a scale)."""
    n = check_normals(normals)
    m = np.isfinite(n).all(axis=2) if mask is None else np.asarray(mask, dtype=bool) & np.isfinite(n).all(axis=2)
    p, q = _gradients(np.where(m[..., None], n, np.nan), K)
    z = integrate_gradients(p, q)
    if K is not None:
        z = np.exp(z - np.median(z[m]))
    return np.where(m, z, np.nan).astype(np.float32)
