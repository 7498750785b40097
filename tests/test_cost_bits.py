"""The Numba intrinsics of cost.bits: popcount and the float32 min/max that vectorise without masked stores."""

import numpy as np
from numba import njit

from stereodepth.cost.bits import fmax32, fmin32, minnum32, popcount64


@njit(cache=False)
def _pairs(a, b, lo, hi, nan_safe):
    for i in range(a.shape[0]):
        lo[i] = fmin32(a[i], b[i])
        hi[i] = fmax32(a[i], b[i])
        nan_safe[i] = minnum32(a[i], b[i])


@njit(cache=False)
def _popcounts(values, out):
    for i in range(values.shape[0]):
        out[i] = popcount64(values[i])


def test_min_and_max_by_hand_with_infinities():
    a = np.array([1.5, -2.0, np.inf, -np.inf, 3.0, 7.0, -1e30, 0.0], np.float32)
    b = np.array([2.5, -3.0, 0.0, 5.0, 3.0, np.inf, 1e30, 1e-45], np.float32)
    lo, hi, nan_safe = (np.empty_like(a) for _ in range(3))
    _pairs(a, b, lo, hi, nan_safe)
    np.testing.assert_array_equal(lo, np.array([1.5, -3.0, 0.0, -np.inf, 3.0, 7.0, -1e30, 0.0], np.float32))
    np.testing.assert_array_equal(hi, np.array([2.5, -2.0, np.inf, 5.0, 3.0, np.inf, 1e30, 1e-45], np.float32))
    np.testing.assert_array_equal(nan_safe, lo)


def test_minnum_ignores_a_nan_operand():
    a = np.array([np.nan, 4.0, np.nan], np.float32)
    b = np.array([2.0, np.nan, np.nan], np.float32)
    lo, hi, nan_safe = (np.empty_like(a) for _ in range(3))
    _pairs(a, b, lo, hi, nan_safe)
    np.testing.assert_array_equal(nan_safe[:2], [2.0, 4.0])
    assert np.isnan(nan_safe[2])


def test_popcount_by_hand():
    values = np.array([0, 1, 0b1011, 2 ** 63, 2 ** 64 - 1, 0x5555555555555555], np.uint64)
    out = np.empty(len(values), np.uint64)
    _popcounts(values, out)
    np.testing.assert_array_equal(out, [0, 1, 3, 1, 64, 32])
