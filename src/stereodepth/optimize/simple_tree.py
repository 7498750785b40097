"""Simple-tree dynamic programming (Bleyer & Gelautz 2008).

Every pixel p gets its own tree approximating the 4-neighbour grid, and DP solves the energy exactly on it:

* the *horizontal tree* of p is p's row plus every column hanging from a pixel of that row; its min-marginal at
  p is a row DP whose unary at each row pixel q is the column min-marginal at q:
      Mh = rows(columns(C));
* the *vertical tree* is the transpose (p's column plus every row through it). Bleyer & Gelautz feed the
  horizontal result into it as a data-term update,
      C'(p, d) = C(p, d) + coupling * (Mh(p, d) - min_d Mh(p, d)),   Mv = columns(rows(C')),
  and each pixel takes argmin_d Mv(p, d).

All four sweeps of each tree are chain DPs (:mod:`~stereodepth.optimize.chain_dp`), so the whole method costs
eight scanline passes. The smoothness is any first-order model of the Energy, or ``second_order`` (slanted surfaces
free, see :mod:`stereodepth.optimize.energy`).
"""

from __future__ import annotations

import numpy as np

from ..cost.volume import CostVolume, check_budget
from ..errors import InvalidInputError
from .chain_dp import column_marginals, columns_second_order, rows_first_order, rows_second_order
from .energy import Energy, SmoothnessModel
from .solution import Solution


def _tree(unary: np.ndarray, energy: Energy, rows_first: bool) -> np.ndarray:
    """Min-marginals of the vertical tree (rows first, then columns) or of the horizontal one (columns first)."""
    if energy.smoothness == "second_order":
        t, s = energy.truncation, energy.max_slope
        rows = lambda u: rows_second_order(u, energy.lambda_h, t, s)  # noqa: E731
        cols = lambda u: columns_second_order(u, energy.lambda_v, t, s)  # noqa: E731
    else:
        code, t = energy.code, energy.truncation
        rows = lambda u: rows_first_order(u, energy.lambda_h, code, t)  # noqa: E731
        cols = lambda u: column_marginals(u, energy.lambda_v, code, t)  # noqa: E731
    return cols(rows(unary)) if rows_first else rows(cols(unary))


def simple_tree_marginals(energy: Energy, coupling: float) -> np.ndarray:
    """The vertical-tree min-marginals Mv (H, W, D) float32 after the horizontal-tree data update."""
    data = energy.float_data()
    horizontal = _tree(data, energy, rows_first=False)
    update = data + np.float32(coupling) * (horizontal - horizontal.min(axis=2, keepdims=True))
    return _tree(np.ascontiguousarray(update, np.float32), energy, rows_first=True)


def simple_tree(volume: CostVolume, left: np.ndarray | None = None, *, smoothness: SmoothnessModel = "truncated_linear",
                smoothness_weight: float = 10.0, truncation: float = 4.0, edge_threshold: float = 12.0,
                edge_weight: float = 0.3, max_slope: int = 1, coupling: float = 0.05,
                memory_budget: int | None = None) -> Solution:
    """Simple-tree DP stereo (Bleyer & Gelautz 2008) on the grid energy of ``volume``:
    exact min-marginals on a horizontal then a vertical tree through every pixel, the second tree's data term coupled to
    the first tree's result.

    Parameters:
        volume: the (H, W, D) matching-cost volume, the data term C (lower = better); not modified.
        left: the reference image (8-bit scale) for the edge weights; None gives every pair weight 1.
        smoothness: a first-order model or "second_order" (see :mod:`stereodepth.optimize.energy`). Default
            "truncated_linear".
        smoothness_weight, truncation, edge_threshold, edge_weight: the grid energy's terms, as in
            :func:`stereodepth.optimize.belief_propagation.belief_propagation` (defaults 10, 4, 12, 0.3).
        max_slope: S of the second-order model, disparity steps per pixel. Default 1.
        coupling: the weight of the horizontal tree's result in the vertical tree's data term (0: the vertical tree
            alone). Default 0.05.
        memory_budget: bytes allowed for the working volumes (about 6 float32 volumes, 8 for second order).

    Returns:
        :class:`~stereodepth.optimize.Solution` with the argmin disparity, the vertical-tree min-marginals as
        ``volume`` (shifted to a zero minimum per pixel; ``invalid_cost`` is their maximum) and the grid energy E(D)
        of the result.

    Raises:
        InvalidInputError: a parameter out of its range.
        MemoryBudgetError: the working volumes would exceed ``memory_budget``.

    References:
        M. Bleyer and M. Gelautz, "Simple but effective tree structures for dynamic programming-based stereo
        matching", VISAPP 2008.
    """
    if not np.isfinite(coupling) or coupling < 0:
        raise InvalidInputError(f"coupling must be a finite number >= 0, got {coupling!r}")
    copies = 8.0 if smoothness == "second_order" else 6.0
    check_budget(*volume.shape, 4, copies, memory_budget, "simple tree's working volumes")
    energy = Energy.build(volume, left, smoothness, smoothness_weight, truncation, edge_threshold, edge_weight,
                          max_slope)
    marginals = simple_tree_marginals(energy, float(coupling))
    labels = np.argmin(marginals, axis=2)
    marginals -= marginals.min(axis=2, keepdims=True)
    post = CostVolume(np.ascontiguousarray(marginals, np.float32), volume.d_min, float(marginals.max()))
    return Solution(energy.disparity(labels), post, energy.evaluate_labels(labels))
