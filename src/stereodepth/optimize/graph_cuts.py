"""Graph cuts: alpha-expansion and alpha-beta swap (Boykov, Veksler & Zabih 2001) on PyMaxflow.

Both minimise the first-order :class:`~stereodepth.optimize.energy.Energy` by a sequence of binary moves, each
solved exactly as a minimum s-t cut (Boykov & Kolmogorov 2004 max-flow, wrapped by PyMaxflow):

* **alpha-expansion**: every pixel keeps its label or switches to alpha. The binary pairwise term
  E(0,0)=V(f_p,f_q), E(0,1)=V(f_p,a), E(1,0)=V(a,f_q), E(1,1)=0 is submodular when V is a metric, and
  the graph follows Kolmogorov & Zabih (2004). The local optimum is within a factor 2 max V / min V of the global
  one (2 for Potts).
* **alpha-beta swap**: pixels labelled alpha or beta choose between the two; only needs a semi-metric
  (quadratic, truncated quadratic).

A move is kept only if it lowers the energy, so the energy never increases. A cycle visits every label (every pair
for swap) in increasing order; the optimisation stops after ``cycles`` cycles or when a cycle changes nothing.
PyMaxflow is imported when a move is made: install it with ``pip install stereodepth[graphcut]``.
"""

from __future__ import annotations

import numpy as np

from ..cost.volume import CostVolume, check_budget
from ..errors import InvalidInputError, StereoDepthError
from .energy import FIRST_ORDER_MODELS, METRIC_MODELS, Energy, SmoothnessModel, smoothness_cost
from .solution import Solution


def _maxflow():
    try:
        import maxflow
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise StereoDepthError(
            "graph cuts need PyMaxflow, which is not installed; run `pip install stereodepth[graphcut]` "
            "(or `pip install PyMaxflow`), or pick another optimizer such as belief_propagation") from exc
    return maxflow


def _binary_cut(n_nodes: int, e0: np.ndarray, e1: np.ndarray, src: np.ndarray, dst: np.ndarray,
                cap: np.ndarray, rcap: np.ndarray) -> np.ndarray:
    """Minimise sum_i e_i(x_i) + sum_k [cap_k if x_src=0, x_dst=1] + [rcap_k if x_src=1, x_dst=0]; returns x (bool)."""
    maxflow = _maxflow()
    g = maxflow.Graph[float](n_nodes, max(1, src.size))
    nodes = g.add_nodes(n_nodes)
    if src.size:
        g.add_edges(nodes[src], nodes[dst], cap, rcap)
    low = np.minimum(e0, e1)
    # A node in the sink segment (x = 1) cuts its source edge, so the source capacity is the cost of x = 1.
    g.add_grid_tedges(nodes, e1 - low, e0 - low)
    g.maxflow()
    return np.asarray(g.get_grid_segments(nodes), bool)


def _edges(shape: tuple[int, int], energy: Energy) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Flat indices (p, q) of every grid edge and its weight lambda * w_pq (float64)."""
    h, w = shape
    idx = np.arange(h * w).reshape(h, w)
    p = np.concatenate([idx[:, :-1].ravel(), idx[:-1, :].ravel()])
    q = np.concatenate([idx[:, 1:].ravel(), idx[1:, :].ravel()])
    wt = np.concatenate([energy.lambda_h.ravel(), energy.lambda_v.ravel()]).astype(np.float64)
    return p, q, wt


def expansion_move(energy: Energy, labels: np.ndarray, alpha: int) -> np.ndarray:
    """The best alpha-expansion of the slice indices ``labels`` (H, W): the exact minimum of E over all labellings
    in which every pixel keeps its label or takes ``alpha``."""
    if energy.smoothness not in METRIC_MODELS:
        raise InvalidInputError(
            f"alpha-expansion needs a metric smoothness model {METRIC_MODELS}, got {energy.smoothness!r}; "
            f"use alpha_beta_swap for it")
    h, w, n = energy.volume.shape
    p, q, wt = _edges((h, w), energy)
    lab = labels.ravel().astype(np.int64)
    s, t = energy.smoothness, energy.truncation
    a = wt * smoothness_cost(s, lab[p] - lab[q], t)
    b = wt * smoothness_cost(s, lab[p] - alpha, t)
    c = wt * smoothness_cost(s, alpha - lab[q], t)
    data = energy.volume.data.reshape(h * w, n)
    e0 = data[np.arange(h * w), lab].astype(np.float64)
    e1 = data[:, alpha].astype(np.float64)
    # E(xp, xq) = A + (C - A) xp - C xq + (B + C - A)(1 - xp) xq   with D = V(alpha, alpha) = 0
    e1 += np.bincount(p, c - a, h * w) - np.bincount(q, c, h * w)
    x = _binary_cut(h * w, e0, e1, p, q, np.maximum(b + c - a, 0.0), np.zeros_like(a))
    return np.where(x, alpha, lab).reshape(h, w)


def expansion_moves(energy: Energy, labels: np.ndarray, *, cycles: int = 2) -> tuple[np.ndarray, list[float]]:
    """alpha-expansion from initial slice indices ``labels``; returns the final labels and the energy after each
    accepted move (the first entry is the initial energy)."""
    n = energy.volume.shape[2]
    lab = labels.astype(np.int64).copy()
    history = [energy.evaluate_labels(lab)]
    for _ in range(cycles):
        changed = False
        for alpha in range(n):
            trial = expansion_move(energy, lab, alpha)
            if np.array_equal(trial, lab):
                continue
            e = energy.evaluate_labels(trial)
            if e < history[-1]:
                lab = trial
                history.append(e)
                changed = True
        if not changed:
            break
    return lab, history


def swap_moves(energy: Energy, labels: np.ndarray, *, cycles: int = 2) -> tuple[np.ndarray, list[float]]:
    """alpha-beta swap from initial slice indices ``labels``; returns the final labels and the energy history."""
    if energy.smoothness not in FIRST_ORDER_MODELS:
        raise InvalidInputError(
            f"alpha-beta swap takes a first-order smoothness model {FIRST_ORDER_MODELS}, got {energy.smoothness!r}")
    h, w, n = energy.volume.shape
    data = energy.volume.data.reshape(h * w, n).astype(np.float64)
    lab = labels.ravel().astype(np.int64).copy()
    # Neighbour index and weight of every pixel in the four directions (-1 / 0 at the border).
    idx = np.arange(h * w).reshape(h, w)
    nbr = np.full((4, h, w), -1, np.int64)
    nwt = np.zeros((4, h, w))
    lh, lv = energy.lambda_h, energy.lambda_v
    nbr[0, :, 1:], nwt[0, :, 1:] = idx[:, :-1], lh          # left
    nbr[1, :, :-1], nwt[1, :, :-1] = idx[:, 1:], lh         # right
    nbr[2, 1:, :], nwt[2, 1:, :] = idx[:-1, :], lv          # up
    nbr[3, :-1, :], nwt[3, :-1, :] = idx[1:, :], lv         # down
    nbr, nwt = nbr.reshape(4, -1), nwt.reshape(4, -1)
    local = np.full(h * w, -1, np.int64)
    history = [energy.evaluate_labels(lab.reshape(h, w))]
    s = energy.smoothness
    for _ in range(cycles):
        changed = False
        for alpha in range(n):
            for beta in range(alpha + 1, n):
                members = np.flatnonzero((lab == alpha) | (lab == beta))
                if members.size == 0:
                    continue
                local[members] = np.arange(members.size)
                e0 = data[members, alpha].copy()
                e1 = data[members, beta].copy()
                src, dst, cap = [], [], []
                v_ab = smoothness_cost(s, alpha - beta, energy.truncation)
                for k in range(4):
                    nb = nbr[k, members]
                    wk = nwt[k, members]
                    has = nb >= 0
                    nl = np.where(has, lab[np.maximum(nb, 0)], -1)
                    inside = has & ((nl == alpha) | (nl == beta))
                    out = has & ~inside
                    e0[out] += wk[out] * smoothness_cost(s, alpha - nl[out], energy.truncation)
                    e1[out] += wk[out] * smoothness_cost(s, beta - nl[out], energy.truncation)
                    if k in (1, 3):  # each inner edge once
                        src.append(local[members[inside]])
                        dst.append(local[nb[inside]])
                        cap.append(wk[inside] * v_ab)
                src_a, dst_a, cap_a = np.concatenate(src), np.concatenate(dst), np.concatenate(cap)
                x = _binary_cut(members.size, e0, e1, src_a, dst_a, cap_a, cap_a)
                local[members] = -1
                trial = lab.copy()
                trial[members] = np.where(x, beta, alpha)
                if np.array_equal(trial, lab):
                    continue
                e = energy.evaluate_labels(trial.reshape(h, w))
                if e < history[-1]:
                    lab = trial
                    history.append(e)
                    changed = True
        if not changed:
            break
    return lab.reshape(h, w), history


def _check_cycles(cycles: int) -> int:
    if isinstance(cycles, bool) or int(cycles) != cycles or cycles < 1:
        raise InvalidInputError(f"cycles must be an integer >= 1, got {cycles!r}")
    return int(cycles)


def _initial_labels(energy: Energy) -> np.ndarray:
    """Winner-take-all start: the best data cost per pixel (lowest disparity on ties)."""
    return np.argmin(energy.volume.data, axis=2)


def _solve(moves, volume, left, smoothness, smoothness_weight, truncation, edge_threshold, edge_weight, cycles,
           memory_budget) -> Solution:
    # the energy, the winner-take-all start, then ``moves`` (expansion_moves or swap_moves) to a local minimum
    cycles = _check_cycles(cycles)
    check_budget(*volume.shape, 8, 1.0, memory_budget, "graph cuts' data term")
    energy = Energy.build(volume, left, smoothness, smoothness_weight, truncation, edge_threshold, edge_weight)
    labels, history = moves(energy, _initial_labels(energy), cycles=cycles)
    return Solution(energy.disparity(labels), None, history[-1])


# alpha_beta_swap repeats this signature on purpose: the two moves are interchangeable optimizers of one energy, and
# each public stage function lists its own typed keyword-only parameters (the registry reads them from it)
def alpha_expansion(volume: CostVolume, left: np.ndarray | None = None, *,
                    smoothness: SmoothnessModel = "truncated_linear",
                    smoothness_weight: float = 10.0, truncation: float = 4.0, edge_threshold: float = 12.0,
                    edge_weight: float = 0.3, cycles: int = 2,
                    memory_budget: int | None = None) -> Solution:
    """alpha-expansion graph cuts from the winner-take-all labelling, minimising
    ``E(D) = sum_p C(p, d_p) + sum_(p,q) lambda w_pq s(d_p - d_q)``.

    Each move lets every pixel keep its label or switch to alpha (one max-flow per alpha and cycle); the result is
    within a known factor of the global minimum for metric models.

    Parameters:
        volume: the (H, W, D) matching-cost volume, the data term C (lower = better); not modified.
        left: the reference image (8-bit scale) for the edge weights; None gives every pair weight 1.
        smoothness: a metric model: "potts", "linear" or "truncated_linear". Default "truncated_linear".
        smoothness_weight: lambda, the weight of the smoothness term, in the volume's cost units. Default 10.
        truncation: T of the truncated models, in disparity steps (squared steps for "truncated_quadratic"). Default 4.
        edge_threshold: the intensity step between 4-neighbours of ``left`` above which a pair counts as an edge,
            8-bit levels. Default 12.
        edge_weight: multiplier of lambda across an edge (< 1: jumps are cheaper there). Default 0.3.
        cycles: passes over all labels. Default 2.
        memory_budget: bytes the float64 copy of the data term may take (default 4 GiB).

    Returns:
        :class:`~stereodepth.optimize.Solution` with float32 integer disparities, ``volume=None`` (the sub-pixel step
        of the pipeline then fits the matching cost) and the energy E(D) reached.

    Raises:
        InvalidInputError: a model the move cannot take, or a parameter out of its range.
        StereoDepthError: PyMaxflow is missing (``pip install stereodepth[graphcut]``).
        MemoryBudgetError: the float64 data term would exceed ``memory_budget``.

    References:
        Y. Boykov, O. Veksler and R. Zabih, "Fast approximate energy minimization via graph cuts", IEEE TPAMI
        23(11), 2001, doi:10.1109/34.969114.
    """
    return _solve(expansion_moves, volume, left, smoothness, smoothness_weight, truncation, edge_threshold,
                  edge_weight, cycles, memory_budget)


# alpha_expansion's signature, on purpose: the two moves are interchangeable optimizers of one energy (and the
# registry reads each one's parameters from its own signature)
def alpha_beta_swap(volume: CostVolume, left: np.ndarray | None = None, *,
                    smoothness: SmoothnessModel = "truncated_linear",
                    smoothness_weight: float = 10.0, truncation: float = 4.0, edge_threshold: float = 12.0,
                    edge_weight: float = 0.3, cycles: int = 2,
                    memory_budget: int | None = None) -> Solution:
    """alpha-beta swap graph cuts from the winner-take-all labelling, minimising
    ``E(D) = sum_p C(p, d_p) + sum_(p,q) lambda w_pq s(d_p - d_q)``.

    Each move lets the pixels labelled alpha or beta exchange labels (one max-flow per pair and cycle); it takes any
    first-order model, including the semi-metrics "quadratic" and "truncated_quadratic".

    Parameters:
        smoothness: any first-order model s (see :mod:`stereodepth.optimize.energy`). Default "truncated_linear".
        cycles: passes over all label pairs. Default 2.
        volume, left, smoothness_weight, truncation, edge_threshold, edge_weight, memory_budget: as in
            :func:`alpha_expansion`.

    Returns, Raises, References: as :func:`alpha_expansion`.
    """
    return _solve(swap_moves, volume, left, smoothness, smoothness_weight, truncation, edge_threshold,
                  edge_weight, cycles, memory_budget)
