"""The sparse least-squares system shared by Poisson and bilateral normal integration.

Unknowns: ``z`` at the masked pixels (depth for orthographic, ``log z`` for perspective). For each pixel and each
of the four one-sided differences ``D_u^+ z = z(u+1) - z(u)``, ``D_u^- z = z(u) - z(u-1)`` (and in v) whose
neighbour is in the mask, the normal gives the residual ``a D z + b`` (see
:func:`stereodepth.geometry.normals.to_gradients`). Stacked: ``r = A z - c`` with
``A = [diag(a_u) D_u^+; diag(a_u) D_u^-; diag(a_v) D_v^+; diag(a_v) D_v^-]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import spsolve

from ...errors import InvalidInputError
from ...geometry.normals import check_normals, to_gradients


@dataclass
class NormalSystem:
    """Rows ``A`` (4P x P, CSR), right side ``c`` (4P,), the mask and pixel count."""

    A: sp.csr_matrix
    c: np.ndarray
    mask: np.ndarray
    count: int

    def solve(self, weights: np.ndarray) -> np.ndarray:
        """Minimise ``sum w r^2``: the normal equations ``A^T W A z = A^T W c`` by a sparse LU (SuperLU).

        A tiny ridge (1e-9 of the mean diagonal) pins the free offset of each connected component."""
        AtW = self.A.T.multiply(weights).tocsr()
        M = (AtW @ self.A).tocsc()
        ridge = 1e-9 * max(float(M.diagonal().mean()), 1e-12)
        M = M + ridge * sp.eye(self.count, format="csc")
        return spsolve(M, AtW @ self.c)


def _mask_of(n: np.ndarray, mask) -> np.ndarray:
    finite = np.isfinite(n).all(axis=2)
    if mask is None:
        return finite
    m = np.asarray(mask)
    if m.ndim == 3:
        m = m[..., 0]
    if m.shape != n.shape[:2]:
        raise InvalidInputError(f"mask has shape {m.shape}, the normal map is {n.shape[:2]}")
    m = m.astype(bool)
    if (m & ~finite).any():
        raise InvalidInputError(f"{int((m & ~finite).sum())} masked pixels have no (NaN) normal; narrow the mask")
    return m


def build_system(normals, mask=None, K=None, form: str = "gradient", max_slope: float = 1000.0) -> NormalSystem:
    """Assemble :class:`NormalSystem` for the masked pixels of ``normals`` (camera frame; ``K`` for perspective).

    ``form``: "gradient" (residual ``s (D z - p)``, default) or "multiplied" (``a D z + b``, as bilateral
    normal integration's paper writes it). ``max_slope``: largest depth slope a normal may imply in the gradient
    form, in pixel units (default 1000: only grazing normals are clipped)."""
    if form not in ("gradient", "multiplied"):
        raise InvalidInputError(f"form must be 'gradient' or 'multiplied', got {form!r}")
    n = check_normals(normals)
    m = _mask_of(n, mask)
    P = int(m.sum())
    if P < 2:
        raise InvalidInputError(f"the mask holds {P} pixel(s); integration needs at least 2")
    if not (max_slope > 0):
        raise InvalidInputError(f"max_slope must be positive, got {max_slope}")
    a_u, b_u, a_v, b_v = to_gradients(np.where(m[..., None], n, 0.0), K)
    scale = 1.0 if K is None else float(np.asarray(K, dtype=np.float64)[0, 0])

    def gradient_form(a, b):
        with np.errstate(invalid="ignore", divide="ignore"):
            slope = np.nan_to_num(b / a, nan=0.0, posinf=max_slope / scale, neginf=-max_slope / scale)
        return np.full_like(a, scale), scale * np.clip(slope, -max_slope / scale, max_slope / scale)

    if form == "gradient":
        a_u, b_u = gradient_form(a_u, b_u)
        a_v, b_v = gradient_form(a_v, b_v)
    idx = np.full(m.shape, -1, dtype=np.int64)
    idx[m] = np.arange(P)
    rows, cols, vals, rhs = [], [], [], np.zeros(4 * P)
    H, W = m.shape
    for block, (a, b, dv, du, sign) in enumerate(((a_u, b_u, 0, 1, 1), (a_u, b_u, 0, -1, -1),
                                                  (a_v, b_v, 1, 0, 1), (a_v, b_v, -1, 0, -1))):
        nb = np.full(m.shape, -1, dtype=np.int64)
        ys = slice(max(dv, 0), H + min(dv, 0))
        yd = slice(max(-dv, 0), H + min(-dv, 0))
        xs = slice(max(du, 0), W + min(du, 0))
        xd = slice(max(-du, 0), W + min(-du, 0))
        nb[yd, xd] = idx[ys, xs]
        ok = m & (nb >= 0)
        i, j = idx[ok], nb[ok]
        r = block * P + i
        # forward: a (z_j - z_i); backward: a (z_i - z_j)
        av = a[ok]
        rows += [r, r]
        cols += [j, i]
        vals += [sign * av, -sign * av]
        rhs[r] = -b[ok]
    A = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(4 * P, P))
    return NormalSystem(A=A, c=rhs, mask=m, count=P)


def to_depth(system: NormalSystem, x: np.ndarray, perspective: bool) -> np.ndarray:
    """Unknowns back to an (H, W) float32 map (NaN outside the mask); ``exp`` for perspective (scale up to 1)."""
    z = np.full(system.mask.shape, np.nan)
    z[system.mask] = np.exp(x - np.median(x)) if perspective else x
    return z.astype(np.float32)
