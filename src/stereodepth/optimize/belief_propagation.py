"""Min-sum loopy belief propagation on the 4-neighbour grid (Felzenszwalb & Huttenlocher 2006).

Minimises the first-order :class:`~stereodepth.optimize.energy.Energy`. The message from p to a neighbour q is

    m_pq(d) = min_d' ( C(p, d') + sum_(r in N(p) \\ q) m_rp(d') + lambda w_pq s(d - d') ),   then minus its minimum,

and the belief of p is b_p(d) = C(p, d) + sum_r m_rp(d); each pixel takes argmin_d b_p(d). Felzenszwalb &
Huttenlocher's three speed-ups are all here:

* O(D) message updates by distance transforms (:mod:`~stereodepth.optimize.min_convolution`) for Potts, linear,
  truncated linear and the quadratic models;
* the bipartite (checkerboard) schedule: pixels with x + y even send at even iterations, odd ones at odd
  iterations, in place, so one set of messages serves both halves;
* coarse to fine: level l + 1 groups 2x2 blocks of level l, its data term is the sum over the block and its
  edge weight the sum of the fine edges between the two blocks (the energy of block-constant labellings); the
  messages of each level start from those of its parent block.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit, prange

from ..cost.volume import CostVolume, check_budget
from ..errors import InvalidInputError
from .energy import FIRST_ORDER_MODELS, Energy, SmoothnessModel
from .min_convolution import min_convolve
from .solution import Solution


#: The four message volumes (H, W, D) float32, each named by where its messages come from.
Messages = namedtuple("Messages", "from_left from_right from_up from_down")
#: The schedule's parameters: the smoothness model's code (:attr:`Energy.code`), its truncation, the iterations.
Schedule = namedtuple("Schedule", "model truncation iterations")


@njit(cache=True, parallel=True)
def _bp_iterations(data, lam_h, lam_v, messages, schedule):
    from_left, from_right, from_up, from_down = messages
    model, truncation = schedule.model, schedule.truncation
    h, w, n = data.shape
    iterations = schedule.iterations
    for t in range(iterations):
        parity = t % 2
        for y in prange(h):
            total = np.empty(n)
            hbuf = np.empty(n)
            out = np.empty(n)
            v = np.empty(n, np.int64)
            z = np.empty(n + 1)
            for x in range((y + parity) % 2, w, 2):
                for d in range(n):
                    total[d] = (data[y, x, d] + from_left[y, x, d] + from_right[y, x, d] + from_up[y, x, d]
                                + from_down[y, x, d])
                for direction in range(4):
                    if direction == 0:
                        if x + 1 >= w:
                            continue
                        incoming = from_right
                        wt = lam_h[y, x]
                    elif direction == 1:
                        if x == 0:
                            continue
                        incoming = from_left
                        wt = lam_h[y, x - 1]
                    elif direction == 2:
                        if y + 1 >= h:
                            continue
                        incoming = from_down
                        wt = lam_v[y, x]
                    else:
                        if y == 0:
                            continue
                        incoming = from_up
                        wt = lam_v[y - 1, x]
                    for d in range(n):
                        hbuf[d] = total[d] - incoming[y, x, d]
                    min_convolve(hbuf, out, model, wt, truncation, v, z)
                    lo = out[0]
                    for d in range(1, n):
                        if out[d] < lo:
                            lo = out[d]
                    if direction == 0:
                        target = from_left[y, x + 1]
                    elif direction == 1:
                        target = from_right[y, x - 1]
                    elif direction == 2:
                        target = from_up[y + 1, x]
                    else:
                        target = from_down[y - 1, x]
                    for d in range(n):
                        target[d] = out[d] - lo


def _coarsen(data: np.ndarray, lam_h: np.ndarray, lam_v: np.ndarray):
    """Data and edge weights of the 2x2-block level above."""
    h, w, n = data.shape
    hc, wc = (h + 1) // 2, (w + 1) // 2
    pad = np.zeros((2 * hc, 2 * wc, n), np.float32)
    pad[:h, :w] = data
    coarse = pad.reshape(hc, 2, wc, 2, n).sum(axis=(1, 3), dtype=np.float32)
    # Horizontal edges between blocks bx and bx+1 cross fine edges at column 2 bx + 1 of the rows in the block.
    eh = np.zeros((2 * hc, w - 1), np.float32)
    eh[:h] = lam_h
    ch = eh[:, 1::2][:, :wc - 1].reshape(hc, 2, wc - 1).sum(axis=1) if wc > 1 else np.zeros((hc, 0), np.float32)
    ev = np.zeros((h - 1, 2 * wc), np.float32)
    ev[:, :w] = lam_v
    cv = ev[1::2][:hc - 1].reshape(hc - 1, wc, 2).sum(axis=2) if hc > 1 else np.zeros((0, wc), np.float32)
    return np.ascontiguousarray(coarse), np.ascontiguousarray(ch, np.float32), np.ascontiguousarray(cv, np.float32)


def _upsample(messages: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    h, w = shape
    return np.ascontiguousarray(messages.repeat(2, axis=0).repeat(2, axis=1)[:h, :w])


def bp_beliefs(energy: Energy, *, iterations: int = 5, levels: int = 4) -> np.ndarray:
    """Run multi-scale checkerboard BP on a first-order energy and return the beliefs (H, W, D) float32."""
    if energy.smoothness not in FIRST_ORDER_MODELS:
        raise InvalidInputError(
            f"belief propagation takes a first-order smoothness model {FIRST_ORDER_MODELS}, got "
            f"{energy.smoothness!r}; for second-order smoothness use the simple_tree optimizer")
    pyramid = [(energy.float_data(), energy.lambda_h, energy.lambda_v)]
    for _ in range(levels - 1):
        data, lh, lv = pyramid[-1]
        if min(data.shape[0], data.shape[1]) < 4:
            break
        pyramid.append(_coarsen(data, lh, lv))
    messages = None
    for data, lh, lv in reversed(pyramid):
        h, w, n = data.shape
        if messages is None:
            messages = [np.zeros((h, w, n), np.float32) for _ in range(4)]
        else:
            messages = [_upsample(m, (h, w)) for m in messages]
        schedule = Schedule(model=energy.code, truncation=float(energy.truncation), iterations=int(iterations))
        _bp_iterations(data, lh, lv, Messages(*messages), schedule)
    data = pyramid[0][0]
    return data + messages[0] + messages[1] + messages[2] + messages[3]


def belief_propagation(volume: CostVolume, left: np.ndarray | None = None, *,
                       smoothness: SmoothnessModel = "truncated_linear",
                       smoothness_weight: float = 10.0, truncation: float = 4.0, edge_threshold: float = 12.0,
                       edge_weight: float = 0.3, iterations: int = 5, levels: int = 4,
                       memory_budget: int | None = None) -> Solution:
    """Min-sum loopy belief propagation on the grid energy
    ``E(D) = sum_p C(p, d_p) + sum_(p,q) lambda w_pq s(d_p - d_q)``, in the style of Felzenszwalb & Huttenlocher
    (checkerboard updates, coarse-to-fine message initialisation, distance transforms for linear-time messages).

    Parameters:
        volume: the (H, W, D) matching-cost volume, the data term C (lower = better); not modified.
        left: the reference image (8-bit scale) for the edge weights; None gives every pair weight 1.
        smoothness: a first-order smoothness model s (see :mod:`stereodepth.optimize.energy`). Default
            "truncated_linear".
        smoothness_weight: lambda, the weight of the smoothness term, in the volume's cost units. Default 10.
        truncation: T of the truncated models, in disparity steps (squared steps for "truncated_quadratic"). Default 4.
        edge_threshold: the intensity step between 4-neighbours of ``left`` above which a pair counts as an edge,
            8-bit levels. Default 12.
        edge_weight: multiplier of lambda across an edge (< 1: jumps are cheaper there). Default 0.3.
        iterations: message passes per level (each pass updates half the pixels, checkerboard order). Default 5.
        levels: pyramid levels (1 = single scale). Default 4.
        memory_budget: bytes allowed for the float32 data, messages and beliefs (about 7.5 volumes; default 4 GiB).

    Returns:
        :class:`~stereodepth.optimize.Solution` with the argmin disparity, the final beliefs as ``volume`` (lower =
        better; every disparity carries a belief, ``invalid_cost`` is their maximum) and the energy E(D) reached.

    Raises:
        InvalidInputError: "second_order", or a parameter out of its range.
        MemoryBudgetError: the working arrays would exceed ``memory_budget``.

    References:
        P. F. Felzenszwalb and D. P. Huttenlocher, "Efficient belief propagation for early vision", IJCV 70(1),
        2006.
    """
    for name, value in (("iterations", iterations), ("levels", levels)):
        if isinstance(value, bool) or int(value) != value or value < 1:
            raise InvalidInputError(f"{name} must be an integer >= 1, got {value!r}")
    check_budget(*volume.shape, 4, 7.5, memory_budget, "belief propagation's messages")
    energy = Energy.build(volume, left, smoothness, smoothness_weight, truncation, edge_threshold, edge_weight)
    beliefs = bp_beliefs(energy, iterations=int(iterations), levels=int(levels))
    labels = np.argmin(beliefs, axis=2)
    beliefs -= beliefs.min(axis=2, keepdims=True)
    post = CostVolume(beliefs, volume.d_min, float(beliefs.max()))
    return Solution(energy.disparity(labels), post, energy.evaluate_labels(labels))
