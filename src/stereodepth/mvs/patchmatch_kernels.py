"""Numba kernels of multi-view PatchMatch's passes (see mvs/patchmatch.py for the method and its references;
the cost of one plane is in mvs/patchmatch_cost.py).

Each pass takes the view's :class:`~stereodepth.mvs.patchmatch_cost.CostData` ``d`` and
:class:`~stereodepth.mvs.patchmatch_cost.CostConfig` ``c``, the state (``depth``, ``normal``, ``cost``) and, for
the red-black passes, ``changed``: the pass at which each pixel's plane last changed. A pixel skips a neighbour's
plane that has not changed since its own previous pass: it judged that very plane then, against a best cost no
lower than today's, so it would reject it again (or already holds it). The result is the same as trying it.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit, prange

from .patchmatch_cost import INVALID, photometric_of_last, plane_cost

#: ``changed`` of a pixel whose plane has not changed in this run
UNCHANGED = -10


class PassConfig(NamedTuple):
    """The settings of one red-black pass: the random ``seed``, the inverse depth range, the ``iteration``
    (keys the random numbers), the perturbation's relative size ``perturb``, ``converged`` (a neighbour's plane
    within this relative depth and 1 - cos of the normal angle of the pixel's own is not tried) and ``trials``:
    4 = a fresh plane, a perturbed depth, a perturbed normal and both; 2 = the fresh plane and both."""
    seed: int
    inv_near: float
    inv_far: float
    iteration: int
    perturb: float
    converged: float
    trials: int


@njit(cache=True, inline="always")
def _rand(seed, y, x, k):
    """A uniform number in [0, 1) from a counter (splitmix64): the same inputs give the same number."""
    z = np.uint64(seed) * np.uint64(0x9E3779B97F4A7C15) + np.uint64(y) * np.uint64(0xBF58476D1CE4E5B9) \
        + np.uint64(x) * np.uint64(0x94D049BB133111EB) + np.uint64(k) * np.uint64(0x2545F4914F6CDD1D)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    z = z ^ (z >> np.uint64(31))
    return float(z >> np.uint64(11)) / 9007199254740992.0


@njit(cache=True, inline="always")
def _plane_along_ray(z, n0, n1, n2, x, y, xx, yy, Kri):
    """The z-depth at pixel (xx, yy) of the plane with z-depth z and normal n at pixel (x, y); -1 if the ray
    misses it."""
    r0 = Kri[0, 0] * x + Kri[0, 1] * y + Kri[0, 2]
    r1 = Kri[1, 1] * y + Kri[1, 2]
    dist = -z * (n0 * r0 + n1 * r1 + n2)
    q0 = Kri[0, 0] * xx + Kri[0, 1] * yy + Kri[0, 2]
    q1 = Kri[1, 1] * yy + Kri[1, 2]
    nq = n0 * q0 + n1 * q1 + n2
    if nq >= -1e-6:
        return -1.0
    return -dist / nq


@njit(cache=True, inline="always")
def _store(depth, normal, cost, y, x, z, n0, n1, n2, c):
    depth[y, x] = z
    normal[y, x, 0] = n0
    normal[y, x, 1] = n1
    normal[y, x, 2] = n2
    cost[y, x] = c


@njit(cache=True, inline="always")
def _random_normal(seed, y, x, k, r0, r1, r2):
    """A random unit normal facing the camera along the ray (r0, r1, r2) (at most ~80 degrees off it)."""
    for attempt in range(16):
        u = 2.0 * _rand(seed, y, x, k + 3 * attempt) - 1.0
        phi = 2.0 * np.pi * _rand(seed, y, x, k + 3 * attempt + 1)
        s = np.sqrt(1 - u * u)
        n0, n1, n2 = s * np.cos(phi), s * np.sin(phi), u
        nr = (n0 * r0 + n1 * r1 + n2 * r2) / np.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
        if nr > 0:
            n0, n1, n2, nr = -n0, -n1, -n2, -nr
        if nr < -0.17:
            return n0, n1, n2
    return 0.0, 0.0, -1.0


@njit(parallel=True, cache=True)
def initialise(seed, inv_near, inv_far, Kri, depth, normal):
    """Random planes: inverse depth uniform in [1/far, 1/near], normals facing the camera."""
    h, w = depth.shape
    for y in prange(h):
        for x in range(w):
            r0 = Kri[0, 0] * x + Kri[0, 1] * y + Kri[0, 2]
            r1 = Kri[1, 1] * y + Kri[1, 2]
            inv = inv_far + (inv_near - inv_far) * _rand(seed, y, x, 0)
            depth[y, x] = 1.0 / inv
            n0, n1, n2 = _random_normal(seed, y, x, 1, r0, r1, 1.0)
            normal[y, x, 0] = n0
            normal[y, x, 1] = n1
            normal[y, x, 2] = n2


@njit(parallel=True, cache=True)
def initial_costs(depth, normal, cost, photo, d, c):
    """Every pixel's cost under its plane; with ``c.geo`` also its photometric cost in ``photo``."""
    h, w = depth.shape
    n_src = d.A.shape[0]
    for y in prange(h):
        scratch = np.empty(2 * n_src)
        for x in range(w):
            cost[y, x] = plane_cost(y, x, depth[y, x], normal[y, x, 0], normal[y, x, 1], normal[y, x, 2], d, c,
                                    scratch)
            if c.geo:
                photo[y, x] = photometric_of_last(scratch, n_src, c.best_k)


@njit(parallel=True, cache=True)
def red_black_pass(colour, t, depth, normal, cost, photo, changed, evals, d, c, p, offsets):
    """Update the pixels of one checkerboard colour ((x + y) % 2 == colour) in pass ``t`` of this run: try the
    planes of the neighbours at ``offsets`` (all of the other colour, so none changes during the pass) that
    changed in pass t - 1 (all of them in passes 0 and 1), then random perturbations of the best plane (relative
    size ``perturb``) and one fresh random plane (:class:`PassConfig` ``p``); keep the cheapest, and mark it in
    ``changed`` if it is new.
    With ``c.geo``, ``photo`` follows the photometric cost of the kept plane. ``evals[y]`` counts the planes
    judged on row y."""
    h, w = depth.shape
    n_src = d.A.shape[0]
    Kri = d.Kri
    seed, inv_near, inv_far, perturb, converged = p.seed, p.inv_near, p.inv_far, p.perturb, p.converged
    for y in prange(h):
        scratch = np.empty(2 * n_src)
        n_eval = 0
        for x in range((y + colour) % 2, w, 2):
            r0 = Kri[0, 0] * x + Kri[0, 1] * y + Kri[0, 2]
            r1 = Kri[1, 1] * y + Kri[1, 2]
            bz = depth[y, x]
            b0, b1, b2 = normal[y, x, 0], normal[y, x, 1], normal[y, x, 2]
            bc = cost[y, x]
            bp = photo[y, x]
            new = False
            # the same bounds-checked walk over (dy, dx) as shifted_cost's, but this one brings a neighbour's plane
            # here and that one moves the window: a shared walker would take the step as a function argument,
            # which Numba does not cache (cost/out_of_view.py)
            for o in range(offsets.shape[0]):
                yy = y + offsets[o, 0]
                xx = x + offsets[o, 1]
                if yy < 0 or yy >= h or xx < 0 or xx >= w:
                    continue
                if t >= 2 and changed[yy, xx] < t - 1:
                    continue  # judged in this pixel's previous pass, and the best cost has not risen since
                n0, n1, n2 = normal[yy, xx, 0], normal[yy, xx, 1], normal[yy, xx, 2]
                z = _plane_along_ray(depth[yy, xx], n0, n1, n2, xx, yy, x, y, Kri)  # along this pixel's ray
                if z <= 0:
                    continue
                if abs(z - bz) <= converged * bz and n0 * b0 + n1 * b1 + n2 * b2 >= 1.0 - converged:
                    continue  # (nearly) the plane this pixel already holds (common once neighbours agree)
                cz = plane_cost(y, x, z, n0, n1, n2, d, c, scratch)
                n_eval += 1
                if cz < bc:
                    bc, bz, b0, b1, b2, new = cz, z, n0, n1, n2, True
                    if c.geo:
                        bp = photometric_of_last(scratch, n_src, c.best_k)
            key = 16 + 64 * p.iteration + 32 * colour
            span = (inv_near - inv_far) * perturb
            for trial in range(4):
                if p.trials == 2 and (trial == 1 or trial == 2):
                    continue
                z, n0, n1, n2 = bz, b0, b1, b2
                if trial == 0:  # a fresh random plane
                    z = 1.0 / (inv_far + (inv_near - inv_far) * _rand(seed, y, x, key))
                    n0, n1, n2 = _random_normal(seed, y, x, key + 1, r0, r1, 1.0)
                if trial == 1 or trial == 3:  # perturb the depth (in inverse depth)
                    inv = 1.0 / bz + span * (2 * _rand(seed, y, x, key + 60 + trial) - 1)
                    inv = min(max(inv, inv_far), inv_near)
                    z = 1.0 / inv
                if trial == 2 or trial == 3:  # perturb the normal
                    p0, p1, p2 = _random_normal(seed, y, x, key + 70 + 8 * trial, r0, r1, 1.0)
                    n0, n1, n2 = b0 + perturb * p0, b1 + perturb * p1, b2 + perturb * p2
                    norm = np.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
                    n0, n1, n2 = n0 / norm, n1 / norm, n2 / norm
                cz = plane_cost(y, x, z, n0, n1, n2, d, c, scratch)
                n_eval += 1
                if cz < bc:  # as after propagation above: an inline helper would return and unpack six locals
                    bc, bz, b0, b1, b2, new = cz, z, n0, n1, n2, True
                    if c.geo:
                        bp = photometric_of_last(scratch, n_src, c.best_k)
            _store(depth, normal, cost, y, x, bz, b0, b1, b2, bc)
            photo[y, x] = bp
            if new:
                changed[y, x] = t
        evals[y] += n_eval


@njit(cache=True)
def shifted_cost(y, x, z, n0, n1, n2, shifts, d, c, scratch):
    """The least cost of the plane (z, n) of pixel (x, y) over the windows centred at (x, y) + ``shifts`` (each
    still holding the pixel): a shiftable window (Bobick & Intille, IJCV 1999) lets a pixel beside a crease or
    an occluding edge be judged on the side of its window that lies on its own surface."""
    h, w = d.ref.shape
    best = INVALID
    for o in range(shifts.shape[0]):  # the walk red_black_pass also writes out: see the reason there
        yy = y + shifts[o, 0]
        xx = x + shifts[o, 1]
        if yy < 0 or yy >= h or xx < 0 or xx >= w:
            continue
        zq = z if yy == y and xx == x else _plane_along_ray(z, n0, n1, n2, x, y, xx, yy, d.Kri)
        if zq <= 0:
            continue
        best = min(best, plane_cost(yy, xx, zq, n0, n1, n2, d, c, scratch))
    return best


@njit(parallel=True, cache=True)
def shifted_window_pass(depth0, normal0, depth, normal, cost, moved, shifts, agree, d, c, offsets):
    """Every pixel where the planes of its neighbours at ``offsets`` (read from ``depth0``/``normal0``) disagree
    with its own (some predicts its depth more than ``agree`` relative away) keeps, of its own plane and theirs,
    the one with the least :func:`shifted_cost`, and is flagged in ``moved``; elsewhere the plane stays."""
    h, w = depth0.shape
    n_off = offsets.shape[0]
    for y in prange(h):
        scratch = np.empty(2 * d.A.shape[0])
        cand = np.empty(n_off)
        for x in range(w):
            bz = depth0[y, x]
            b0, b1, b2 = normal0[y, x, 0], normal0[y, x, 1], normal0[y, x, 2]
            _store(depth, normal, cost, y, x, bz, b0, b1, b2, cost[y, x])
            moved[y, x] = 0
            spread = 0.0
            for o in range(n_off):
                yy = y + offsets[o, 0]
                xx = x + offsets[o, 1]
                cand[o] = -1.0
                if yy < 0 or yy >= h or xx < 0 or xx >= w:
                    continue
                z = _plane_along_ray(depth0[yy, xx], normal0[yy, xx, 0], normal0[yy, xx, 1], normal0[yy, xx, 2],
                                     xx, yy, x, y, d.Kri)
                cand[o] = z
                spread = max(spread, abs(z - bz) / bz) if z > 0 else 1.0
            if spread <= agree:
                continue
            moved[y, x] = 1
            bc = shifted_cost(y, x, bz, b0, b1, b2, shifts, d, c, scratch)
            for o in range(n_off):
                z = cand[o]
                if z <= 0:
                    continue
                yy = y + offsets[o, 0]
                xx = x + offsets[o, 1]
                n0, n1, n2 = normal0[yy, xx, 0], normal0[yy, xx, 1], normal0[yy, xx, 2]
                cz = shifted_cost(y, x, z, n0, n1, n2, shifts, d, c, scratch)
                if cz < bc:
                    bc, bz, b0, b1, b2 = cz, z, n0, n1, n2
            _store(depth, normal, cost, y, x, bz, b0, b1, b2, bc)


@njit(parallel=True, cache=True)
def final_costs(depth, normal, cost, moved, shifts, d, c):
    """Every pixel's cost under its plane: :func:`shifted_cost` where ``moved``, the centred window elsewhere."""
    h, w = depth.shape
    centre = shifts[:1]
    for y in prange(h):
        scratch = np.empty(2 * d.A.shape[0])
        for x in range(w):
            cost[y, x] = shifted_cost(y, x, depth[y, x], normal[y, x, 0], normal[y, x, 1], normal[y, x, 2],
                                      shifts if moved[y, x] else centre, d, c, scratch)
