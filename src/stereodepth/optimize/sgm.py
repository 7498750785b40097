"""Semi-global matching (Hirschmüller, "Stereo processing by semiglobal matching and mutual information",
TPAMI 2008).

For each path direction r the cost is aggregated along the line that reaches p from p - r:

    L_r(p, d) = C(p, d) + min(L_r(p-r, d),
                              L_r(p-r, d-1) + P1,
                              L_r(p-r, d+1) + P1,
                              min_k L_r(p-r, k) + P2) - min_k L_r(p-r, k)

and the smoothed volume is S(p, d) = sum_r L_r(p, d). Subtracting the previous minimum keeps
L_r <= C_max + P2, so every value is bounded: path costs are int16 and their sum uint16, exact for integer costs
with C_max + P2 <= 8191 (other volumes are scaled into that range first).

P2 can follow the intensity step along the path, so that depth edges may sit on image edges (``p2_mode``):

- "constant": P2 everywhere;
- "inverse": Hirschmüller's P2(p) = clamp(P2 / |I(p) - I(p-r)|, P1, P2);
- "edge": P2 / edge_divisor where |I(p) - I(p-r)| > edge_threshold, else P2 (a step rule as in the SGM of
  Zbontar & LeCun's MC-CNN, JMLR 2016).

Paths: 4 (horizontal and vertical), 8 (plus the diagonals) or 16 (plus the knight moves (1, 2), (2, 1), ...).
Half the paths are swept in one pass over the rows, top to bottom: those that come from above and the one from the
left neighbour; the other half (from below and from the right) in a second pass, bottom to top. So the volume is
read twice, as in OpenCV's full-DP mode. A row is done one path at a time over all its pixels, with the pixel's
disparities padded to a multiple of 8 lanes (see _sweep). On one thread the second pass adds into the first one's
sums and takes each finished row's winners while it is in cache. On two threads (:func:`sweep_threads`; by default
when Numba runs on more than one) the passes run at once, each starting at its own end of the image and writing its
sums until the middle row, then going on over the other half, adding into the rows the other pass has done and
taking their winners: one sum volume, no extra pass, and the same integers either way. The two threads are Numba's
when it runs on more than one, else two plain Python threads (the kernels release the GIL).
"""

from __future__ import annotations

import threading
from collections import namedtuple
from contextlib import contextmanager
from contextvars import ContextVar
from typing import Literal

import numba
import numpy as np
from numba import njit, prange

from ..cost.volume import CostVolume, check_budget
from ..errors import InvalidInputError
from ..images import to_gray
from ..scratch import scratch
from .solution import Solution
from .wta import Winners, row_winners

# (dy, dx): the path reaches p from p - (dy, dx), dy > 0. The downward sweep takes these and (0, 1); the upward sweep
# runs the same code with the signs flipped, which turns them into their negatives.
_VERTICAL = {
    4: [(1, 0)],
    8: [(1, 1), (1, 0), (1, -1)],
    16: [(1, 1), (1, 0), (1, -1), (1, 2), (2, 1), (2, -1), (1, -2)],
}
_LANES = 8  # path lanes are padded to a multiple of this: LLVM's vector loops then leave no scalar tail
_SENTINEL = 16383  # "no such disparity" in the path buffers; + P1 still fits int16
_MARGIN = 2  # columns on each side of a ring row: the paths' previous pixels x - dx, |dx| <= 2
_MAX_PATH_COST = 8191  # C_max + P2 after scaling: keeps int16 path costs and the uint16 sum of up to 8 paths exact


@njit(cache=True, inline="always")
def _step(c, prev, lcur, a, p1, lim, mp, n, first):
    # One path step at one pixel over the n (padded) lanes, in 16-bit lanes: every result is cast back to its type
    # so that LLVM keeps i16 vectors. ``first``: the pixel's first path stores its costs in ``a``, the others add.
    m = np.int16(_SENTINEL)
    if first:
        for d in range(n):
            t = np.int16(min(prev[d], prev[d + 2]) + p1)
            t = min(min(prev[d + 1], t), lim)
            v = np.int16(np.int16(t - mp) + c[d])
            lcur[d + 1] = v
            a[d] = np.uint16(v)
            m = min(m, v)
    else:
        for d in range(n):
            t = np.int16(min(prev[d], prev[d + 2]) + p1)
            t = min(min(prev[d + 1], t), lim)
            v = np.int16(np.int16(t - mp) + c[d])
            lcur[d + 1] = v
            a[d] = np.uint16(a[d] + v)
            m = min(m, v)
    return m


@njit(cache=True, inline="always")
def _start(c, lcur, a, n, first):
    m = np.int16(_SENTINEL)
    if first:
        for d in range(n):
            v = c[d]
            lcur[d + 1] = v
            a[d] = np.uint16(v)
            m = min(m, v)
    else:
        for d in range(n):
            v = c[d]
            lcur[d + 1] = v
            a[d] = np.uint16(a[d] + v)
            m = min(m, v)
    return m


@njit(cache=True, inline="always")
def _copy(src, dst, n):
    # dst[:n] = src[:n] in whole vectors: the lanes past the last multiple of _LANES are copied again by a last
    # chunk that overlaps the one before (a copy may repeat a lane; LLVM's scalar tail would cost more)
    if n < _LANES:
        for d in range(n):
            dst[d] = src[d]
        return
    body = n - n % _LANES
    for d in range(body):
        dst[d] = src[d]
    for d in range(n - _LANES, n):
        dst[d] = src[d]


#: How P2 follows the reference image (see the module docstring).
P2Mode = Literal["constant", "inverse", "edge"]
_P2_MODES = {"constant": 0, "inverse": 1, "edge": 2}


#: The kernels' penalties, typed once: P1 and P2 (int16, in the integer cost units), the P2 mode's code
#: (:data:`_P2_MODES`), and the edge rule's threshold and divisor (float64).
Penalties = namedtuple("Penalties", "p1 p2 mode edge_threshold edge_divisor")


@njit(cache=True, inline="always")
def _penalty(guide, y, x, py, px, pen):
    p2 = pen.p2
    if pen.mode == 0:
        return p2
    step = abs(guide[y, x] - guide[py, px])
    if pen.mode == 1:
        if step > 1.0:
            return np.int16(max(float(pen.p1), float(p2) / step))
    elif step > pen.edge_threshold:
        return np.int16(max(float(pen.p1), float(p2) / pen.edge_divisor))
    return p2


@njit(cache=True, nogil=True)
def _sweep(cost, guide, dirs, pen, acc, sign, i0, i1, add_from, lbuf, mbuf, d_min, best_idx, best_cost, right_idx):
    # Steps i0 <= i < i1 of one sweep. sign = +1: rows top to bottom (row y = i), the paths come from p - (dy, dx)
    # and from the left neighbour; sign = -1: rows bottom to top (y = h - 1 - i), from p + (dy, dx) and from the
    # right neighbour. A row is done one path at a time over all its pixels (the buffers one path touches stay in
    # L2; all paths at each pixel in turn thrash it). The vertical paths' previous pixels lie on rows already done,
    # kept in lbuf/mbuf, a ring of 3 rows indexed by the step count, which carries the sweep from one call to the
    # next. Each pixel's costs and path sums have n_pad >= n_disp lanes (a multiple of _LANES, so that LLVM's
    # vector loops leave no scalar tail): the extra cost lanes hold _SENTINEL, so their path costs stay >= _SENTINEL,
    # above every real one, and change neither a real lane nor a minimum. Steps before add_from write
    # acc[y] = the sweep's sum; from add_from on, the other sweep has done the row: acc[y] += the sum (the row's sums
    # start from acc's) and the finished row's winners are taken while it is in cache.
    h, w, n_disp = cost.shape
    n_pad = (n_disp + _LANES - 1) // _LANES * _LANES
    n_dirs = dirs.shape[0]
    pad = _MARGIN
    sentinel = np.int16(_SENTINEL)
    hbuf = np.full((2, n_pad + 2), sentinel, np.int16)
    cb = np.full((w, n_pad), sentinel, np.int16)
    srow = np.empty((w, n_pad), np.uint16)
    for i in range(i0, i1):
        y = i if sign > 0 else h - 1 - i
        add = i >= add_from
        cur = i % 3
        for x in range(w):
            _copy(cost[y, x], cb[x], n_disp)
            if add:
                _copy(acc[y, x], srow[x], n_disp)  # the lanes past n_disp are never read back
        hm = np.int16(0)
        for j in range(w):
            x = j if sign > 0 else w - 1 - j
            hcur = hbuf[j & 1]
            if j == 0:
                hm = _start(cb[x], hcur, srow[x], n_pad, not add)
            else:
                pen2 = _penalty(guide, y, x, y, x - sign, pen)
                hm = _step(cb[x], hbuf[1 - (j & 1)], hcur, srow[x], pen.p1, np.int16(hm + pen2), hm, n_pad, not add)
        for k in range(n_dirs):
            dy = dirs[k, 0]
            dx = dirs[k, 1] * sign
            py = y - dy * sign
            ring = (i - dy) % 3
            for x in range(w):
                px = x - dx
                lcur = lbuf[k, cur, x + pad]
                if i < dy or px < 0 or px >= w:
                    m = _start(cb[x], lcur, srow[x], n_pad, False)
                else:
                    mp = mbuf[k, ring, px + pad]
                    pen2 = _penalty(guide, y, x, py, px, pen)
                    m = _step(cb[x], lbuf[k, ring, px + pad], lcur, srow[x], pen.p1, np.int16(mp + pen2), mp, n_pad,
                              False)
                mbuf[k, cur, x + pad] = m
        for x in range(w):
            _copy(srow[x], acc[y, x], n_disp)
        if add:
            row_winners(acc[y], d_min, best_idx[y], best_cost[y], best_cost[y], right_idx[y], with_second=False)


def _ring(w: int, n_dirs: int, n_disp: int):
    """A sweep's ring of the vertical paths' last 3 rows: path costs (lanes -1 and n_pad stay the sentinel) and
    their minima, with :data:`_MARGIN` columns on each side."""
    n_pad = (n_disp + _LANES - 1) // _LANES * _LANES
    cols = w + 2 * _MARGIN
    return np.full((n_dirs, 3, cols, n_pad + 2), _SENTINEL, np.int16), np.zeros((n_dirs, 3, cols), np.int16)


@njit(parallel=True, cache=True)
def _halves_at_once(cost, guide, dirs, pen, acc, m, phase, down_l, down_m, up_l, up_m, d_min, best_idx, best_cost,
                    right_idx):
    # one phase of the two-thread schedule (see _sweeps) on Numba's threads, for callers that run Numba on two or
    # more: its OpenMP workers are the ones the other parallel kernels of a match keep spinning
    h = cost.shape[0]
    for k in prange(2):
        if k == 0:
            i0, i1 = (0, m) if phase == 0 else (m, h)
            _sweep(cost, guide, dirs, pen, acc, 1, i0, i1, m, down_l, down_m, d_min, best_idx, best_cost, right_idx)
        else:
            i0, i1 = (0, h - m) if phase == 0 else (h - m, h)
            _sweep(cost, guide, dirs, pen, acc, -1, i0, i1, h - m, up_l, up_m, d_min, best_idx, best_cost,
                   right_idx)


def _in_two_threads(first, second) -> None:
    # first() on a helper thread while second() runs here; both kernels release the GIL
    error = []

    def run():
        try:
            first()
        except BaseException as exc:  # noqa: BLE001 - re-raised below, in the caller's thread
            error.append(exc)

    helper = threading.Thread(target=run, daemon=True)
    helper.start()
    try:
        second()
    finally:
        helper.join()
    if error:
        raise error[0]


#: Threads of SGM's two sweeps in this context (None: two when Numba runs on more than one thread, else one).
_SWEEP_THREADS: ContextVar[int | None] = ContextVar("sgm_sweep_threads", default=None)


@contextmanager
def sweep_threads(n: int | None):
    """Run SGM's two sweeps on ``n`` threads (1 or 2; None = the default rule) in this context, whatever Numba's
    thread count: the video loop keeps Numba on one thread and gives SGM the second core."""
    token = _SWEEP_THREADS.set(n)
    try:
        yield
    finally:
        _SWEEP_THREADS.reset(token)


def _sweeps(cost, guide, dirs, pen, acc, d_min, win, threads: int) -> None:
    """Both sweeps into acc (S) and S's winners into win. One thread: down, then up, adding. Two: rows y < m are
    first swept down and rows y >= m up at the same time, each writing its sums; then, at the same time again, the
    downward sweep goes on over rows >= m and the upward one over rows < m, each adding into the rows the other one
    has done and taking their winners. Every S(p, d) is the same sum of the same path costs (exact in uint16).
    The two threads are Numba's when it runs on two or more (a match's other kernels keep those busy-waiting), else
    two plain threads (the video loop keeps Numba on one)."""
    h, w, n_disp = cost.shape
    down, up = _ring(w, dirs.shape[0], n_disp), _ring(w, dirs.shape[0], n_disp)
    out = (d_min, win.index, win.cost, win.right_index)

    def part(sign, ring, i0, i1, add_from):
        return lambda: _sweep(cost, guide, dirs, pen, acc, sign, i0, i1, add_from, *ring, *out)

    if threads < 2 or h < 2:
        part(1, down, 0, h, h)()
        part(-1, up, 0, h, 0)()
        return
    m = h // 2
    if numba.get_num_threads() >= 2:
        for phase in (0, 1):
            _halves_at_once(cost, guide, dirs, pen, acc, m, phase, *down, *up, *out)
        return
    _in_two_threads(part(1, down, 0, m, m), part(-1, up, 0, h - m, h - m))
    _in_two_threads(part(1, down, m, h, m), part(-1, up, h - m, h, h - m))


def _integer_costs(volume: CostVolume, paths: int, p1: float, p2: float):
    """The volume's costs as uint16, with P1 and P2 in the same units, scaled if needed to keep sums exact."""
    limit = min(_MAX_PATH_COST, 65535 // (paths // 2) // 2)
    cmax = float(volume.invalid_cost)
    data = volume.data
    integral = np.issubdtype(data.dtype, np.integer) and float(p1).is_integer() and float(p2).is_integer()
    if integral and cmax + p2 <= limit and data.dtype.itemsize <= 2:
        return data, int(p1), int(p2), 1.0
    scale = limit / (cmax + p2)
    if integral and scale >= 1.0:
        return data.astype(np.uint16), int(p1), int(p2), 1.0
    # fmin: a NaN cost becomes cmax, the invalid cost (the rule of cost.volume.nan_as_invalid), never 0
    q = np.rint(np.fmin(data.astype(np.float32), np.float32(cmax)) * np.float32(scale)).astype(np.uint16)
    return q, int(round(p1 * scale)), int(round(p2 * scale)), scale


def aggregate_paths(volume: CostVolume, left: np.ndarray | None = None, *, paths: int = 8, p1: float = 10.0,
                    p2: float = 120.0, p2_mode: P2Mode = "constant", edge_threshold: float = 15.0,
                    edge_divisor: float = 4.0, memory_budget: int | None = None) -> CostVolume:
    """The SGM-smoothed volume S(p, d) = sum over ``paths`` directions r of L_r(p, d), as uint16.

    Integer volumes whose C_max + P2 is small enough are aggregated exactly; others (float costs, wide ranges) are
    first scaled to fit 16 bits, C' = round(C * s), with P1 and P2 scaled alike, so S is in units of 1/s.
    ``left`` (the reference image) is needed only when ``p2_mode`` is not "constant".

    Parameters:
        volume: the (H, W, D) matching-cost volume (lower = better); not modified.
        left, paths, p1, p2, p2_mode, edge_threshold, edge_divisor, memory_budget: as in
            :func:`semi_global_matching`.

    Returns:
        uint16 :class:`~stereodepth.cost.CostVolume` S in units of 1/s (s = 1 for integer volumes that fit).

    Raises:
        InvalidInputError, MemoryBudgetError: as in :func:`semi_global_matching`.

    References:
        H. Hirschmüller, "Stereo processing by semiglobal matching and mutual information", IEEE TPAMI 30(2),
        2008, doi:10.1109/TPAMI.2007.1166.
    """
    return _aggregate(volume, left, paths, p1, p2, p2_mode, edge_threshold, edge_divisor, memory_budget)[0]


def _aggregate(volume, left, paths, p1, p2, p2_mode, edge_threshold, edge_divisor, memory_budget):
    # S and its winners, computed in the same final pass over the rows
    if paths not in _VERTICAL:
        raise InvalidInputError(f"SGM supports 4, 8 or 16 paths, got {paths}")
    if not (0 <= p1 <= p2):
        raise InvalidInputError(f"SGM penalties need 0 <= P1 <= P2, got P1={p1}, P2={p2}")
    if p2_mode not in _P2_MODES:
        raise InvalidInputError(f"unknown p2_mode {p2_mode!r}; choose one of {', '.join(_P2_MODES)}")
    if not edge_divisor >= 1:
        raise InvalidInputError(f"edge_divisor must be >= 1, got {edge_divisor}")
    h, w, n_disp = volume.shape
    check_budget(h, w, n_disp, 2, 2.5, memory_budget, "SGM path-cost volume")
    cost, ip1, ip2, scale = _integer_costs(volume, paths, p1, p2)
    cost = np.ascontiguousarray(cost)
    if p2_mode != "constant":
        if left is None:
            raise InvalidInputError(f"p2_mode={p2_mode!r} needs the reference image (left)")
        guide = to_gray(left)
    else:
        guide = np.zeros((h, w), np.float32)
    dirs = np.array(_VERTICAL[paths], np.int64)
    pen = Penalties(np.int16(ip1), np.int16(ip2), _P2_MODES[p2_mode], float(edge_threshold), float(edge_divisor))
    win = Winners(np.empty((h, w), np.int32), np.empty((h, w), np.float32), None, np.empty((h, w), np.int32))
    acc = scratch("sgm_path_sum", (h, w, n_disp), np.uint16)
    threads = _SWEEP_THREADS.get()
    if threads is None:
        threads = min(2, numba.get_num_threads())
    _sweeps(cost, guide, dirs, pen, acc, volume.d_min, win, threads)
    smoothed = CostVolume(acc, volume.d_min, float(paths * (volume.invalid_cost * scale + ip2)))
    return smoothed, win


def semi_global_matching(volume: CostVolume, left: np.ndarray | None = None, *, paths: int = 8, p1: float = 10.0,
                         p2: float = 120.0, p2_mode: P2Mode = "constant", edge_threshold: float = 15.0,
                         edge_divisor: float = 4.0, memory_budget: int | None = None) -> Solution:
    """SGM: aggregate along ``paths`` directions, then take the winner of S per pixel.

    Returns a Solution whose ``volume`` is S, for sub-pixel fitting and the left-right check.

    Parameters:
        volume: the (H, W, D) matching-cost volume (lower = better); not modified.
        left: the reference image (gray or colour, on the 8-bit scale); needed only when ``p2_mode`` is not
            "constant".
        paths: number of path directions, 4, 8 or 16. Default 8.
        p1: penalty of a one-step disparity change along a path, in the volume's cost units. Default 10.
        p2: penalty of a larger jump, same units, >= p1. Default 120.
        p2_mode: "constant" (P2 everywhere), "inverse" (P2 / |I(p) - I(p - r)| where that step exceeds 1 level,
            at least P1) or "edge" (P2 / ``edge_divisor``, at least P1, where the step exceeds ``edge_threshold``).
            Default "constant".
        edge_threshold: the intensity step between neighbours along the path above which "edge" divides P2, 8-bit
            levels. Default 15.
        edge_divisor: what "edge" divides P2 by at an edge, >= 1. Default 4.
        memory_budget: bytes the path-cost volumes may take (default 4 GiB); checked before allocating.

    Returns:
        :class:`~stereodepth.optimize.Solution` with float32 integer disparities and ``volume`` = S (uint16),
        for sub-pixel fitting and the left-right check.

    Raises:
        InvalidInputError: a bad number of paths, P1 > P2, an unknown ``p2_mode``, or "inverse"/"edge" without
            ``left``.
        MemoryBudgetError: the path-cost volumes would exceed ``memory_budget``.

    References:
        H. Hirschmüller, "Stereo processing by semiglobal matching and mutual information", IEEE TPAMI 30(2),
        2008, doi:10.1109/TPAMI.2007.1166.
    """
    smoothed, win = _aggregate(volume, left, paths, p1, p2, p2_mode, edge_threshold, edge_divisor, memory_budget)
    disparity = (win.index + volume.d_min).astype(np.float32)
    return Solution(disparity, smoothed, None, win)
