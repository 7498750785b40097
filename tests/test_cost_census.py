"""Census transform and Hamming cost: hand-computed codes, invariance, recovery, errors."""

import numpy as np
import pytest

import scenes
from stereodepth.cost.census import census, census_transform
from stereodepth.errors import InvalidInputError, MemoryBudgetError


def test_code_of_a_3x3_window_by_hand():
    img = np.full((9, 9), 50, np.uint8)
    # neighbours of (4, 4) in row-major order, centre excluded: bit = neighbour < centre
    img[3, 3:6] = [10, 60, 40]
    img[4, 3], img[4, 5] = 70, 20
    img[5, 3:6] = [50, 49, 51]
    code = int(census_transform(img, (3, 3))[4, 4])
    expected = 0
    for v in [10, 60, 40, 70, 20, 50, 49, 51]:
        expected = (expected << 1) | int(v < 50)
    assert code == expected == 0b10101010


def _census_by_numpy(img, win_w, win_h):
    # the definition, one neighbour at a time on Python ints: bit = neighbour < centre, row-major, edges replicated
    ry, rx = win_h // 2, win_w // 2
    pad = np.pad(img.astype(np.float64), ((ry, ry), (rx, rx)), mode="edge")
    h, w = img.shape
    codes = np.zeros((h, w), object)
    for dy in range(win_h):
        for dx in range(win_w):
            if (dy, dx) != (ry, rx):
                codes = codes * 2 + (pad[dy:dy + h, dx:dx + w] < img).astype(object)
    return codes.astype(np.uint64)


@pytest.mark.parametrize("window", [(9, 7), (7, 9), (5, 7), (5, 5), (3, 3), (1, 3), (3, 1), (1, 1)])
def test_codes_match_the_definition_on_both_sides_of_32_bits(window):
    # 62, 62, 34 bits (split into two 32-bit halves in the kernel), 24, 8, 2, 2 and 0 bits (low half only)
    rng = np.random.default_rng(sum(window))
    img = rng.integers(0, 6, (13, 17)).astype(np.float32) * np.float32(0.5)  # many ties: bit = strictly darker
    np.testing.assert_array_equal(census_transform(img, window), _census_by_numpy(img, *window))


def test_hamming_distance_by_hand():
    left = np.zeros((8, 12), np.uint8)
    right = np.zeros((8, 12), np.uint8)
    left[4, 6] = 100   # a bright centre: every neighbour is darker -> all 8 bits set
    right[4, 4] = 100
    right[3, 3] = 200  # one neighbour brighter than the centre -> its bit cleared
    vol = census(left, right, 3, window=(3, 3))
    # left (6, 4) vs right (6 - 2, 4): codes 0b11111111 and 0b01111111 -> distance 1
    assert vol.data[4, 6, 2] == 1
    assert vol.data.dtype == np.uint8


def test_invalid_cost_where_the_match_leaves_the_image():
    sc = scenes.fronto_parallel(5)
    vol = census(sc.left, sc.right, 10, window=(5, 5))
    assert vol.invalid_cost == 24
    assert (vol.data[:, 3, 4:] == 24).all()  # x - d < 0 for d >= 4
    assert (vol.data[:, 3, :4] <= 24).all()
    assert vol.d_min == 0 and vol.d_max == 10


def test_negative_min_disparity_marks_the_right_border():
    sc = scenes.fronto_parallel(5)
    vol = census(sc.left, sc.right, 8, min_disparity=-3, window=(5, 5))
    w = sc.left.shape[1]
    assert (vol.data[:, w - 1, 0:3] == 24).all()  # x - d >= w for d = -3..-1
    assert vol.disparities[0] == -3


def test_unchanged_by_a_monotonic_intensity_change():
    sc = scenes.steps()
    warped = (255 * (sc.right.astype(np.float64) / 255) ** 0.5).astype(np.float32) * 0.7 + 13
    # gamma + gain + offset: strictly increasing on the 256 levels even after float32 rounding (checked), so every
    # comparison inside a census window keeps its outcome and the volume is exactly the same
    levels = (255 * (np.arange(256) / 255) ** 0.5).astype(np.float32) * np.float32(0.7) + np.float32(13)
    assert (np.diff(levels) > 0).all()
    a = census(sc.left, sc.right, sc.max_disparity).data
    b = census(sc.left, warped, sc.max_disparity).data
    np.testing.assert_array_equal(a, b)


def test_strictly_monotonic_float_change_is_exact():
    sc = scenes.steps()
    r = sc.right.astype(np.float32)
    a = census(sc.left, r, sc.max_disparity).data
    b = census(sc.left, np.sqrt(r) * 3.0 + 1.0, sc.max_disparity).data
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("make", [scenes.fronto_parallel, scenes.steps])
def test_wta_recovers_integer_scenes(make):
    # (a binary random-dot image is degenerate for census: every dark centre has the all-zero code)
    sc = make()
    d = census(sc.left, sc.right, sc.max_disparity).data.argmin(axis=2)
    m = scenes.interior(sc)
    assert np.mean(d[m] == sc.disparity[m]) > 0.97


def test_colour_sums_channels():
    sc = scenes.fronto_parallel(4, colour=True)
    vol = census(sc.left, sc.right, 8, window=(3, 3))
    per = [census(sc.left[:, :, c], sc.right[:, :, c], 8, window=(3, 3)).data.astype(int) for c in range(3)]
    np.testing.assert_array_equal(vol.data, sum(per))
    assert vol.invalid_cost == 24


def test_window_errors():
    sc = scenes.fronto_parallel(4)
    with pytest.raises(InvalidInputError, match="odd"):
        census(sc.left, sc.right, 8, window=(4, 3))
    with pytest.raises(InvalidInputError, match="at most 64"):
        census(sc.left, sc.right, 8, window=(9, 9))
    with pytest.raises(MemoryBudgetError):
        census(sc.left, sc.right, 8, memory_budget=10)
