"""SGM against a direct transcription of Hirschmüller's recurrence, and on synthetic scenes."""

import numpy as np
import pytest

import scenes
from stereodepth.cost.census import census
from stereodepth.cost.volume import CostVolume
from stereodepth.errors import InvalidInputError, MemoryBudgetError
from stereodepth.optimize.sgm import _VERTICAL, aggregate_paths, semi_global_matching

DIRECTIONS = {n: [(0, 1)] + v for n, v in _VERTICAL.items()}


def reference_sgm(cost, p1, p2, paths, guide=None, mode="inverse", threshold=15.0, divisor=4.0):
    """L_r(p, d) = C(p, d) + min(L(p-r, d), L(p-r, d +- 1) + P1, min L(p-r) + P2) - min L(p-r), summed over r."""
    h, w, n = cost.shape
    total = np.zeros((h, w, n), np.int64)
    dirs = DIRECTIONS[paths] + [(-dy, -dx) for dy, dx in DIRECTIONS[paths]]
    for dy, dx in dirs:
        L = np.zeros((h, w, n), np.int64)
        ys = range(h) if dy >= 0 else range(h - 1, -1, -1)
        xs = list(range(w)) if (dx > 0 or (dx == 0 and dy >= 0)) else list(range(w - 1, -1, -1))
        if dy == 0:
            xs = list(range(w)) if dx > 0 else list(range(w - 1, -1, -1))
        for y in ys:
            for x in xs:
                py, px = y - dy, x - dx
                c = cost[y, x].astype(np.int64)
                if not (0 <= py < h and 0 <= px < w):
                    L[y, x] = c
                    continue
                prev = L[py, px]
                pen2 = p2
                if guide is not None:
                    step = abs(float(guide[y, x]) - float(guide[py, px]))
                    if mode == "inverse" and step > 1.0:
                        pen2 = int(max(float(p1), float(p2) / step))
                    elif mode == "edge" and step > threshold:
                        pen2 = int(max(float(p1), float(p2) / divisor))
                m = prev.min()
                best = prev.copy()
                best[1:] = np.minimum(best[1:], prev[:-1] + p1)
                best[:-1] = np.minimum(best[:-1], prev[1:] + p1)
                best = np.minimum(best, m + pen2)
                L[y, x] = c + best - m
        total += L
    return total


@pytest.mark.parametrize("paths", [4, 8, 16])
def test_matches_reference_recurrence_exactly(paths):
    rng = np.random.default_rng(paths)
    cost = rng.integers(0, 60, (9, 11, 7)).astype(np.uint8)
    vol = CostVolume(cost, 0, 63.0)
    got = aggregate_paths(vol, paths=paths, p1=5, p2=40).data
    np.testing.assert_array_equal(got.astype(np.int64), reference_sgm(cost, 5, 40, paths))


@pytest.mark.parametrize("mode", ["inverse", "edge"])
def test_adaptive_p2_matches_reference(mode):
    rng = np.random.default_rng(7)
    cost = rng.integers(0, 60, (8, 10, 6)).astype(np.uint8)
    guide = rng.integers(0, 255, (8, 10)).astype(np.uint8)
    got = aggregate_paths(CostVolume(cost, 0, 63.0), guide, paths=8, p1=4, p2=64, p2_mode=mode, edge_threshold=40,
                          edge_divisor=3).data
    ref = reference_sgm(cost, 4, 64, 8, guide=guide.astype(np.float32), mode=mode, threshold=40, divisor=3)
    np.testing.assert_array_equal(got.astype(np.int64), ref)


def test_float_costs_are_scaled_to_16_bits_and_keep_the_winner():
    rng = np.random.default_rng(3)
    cost = rng.random((12, 14, 9)).astype(np.float32) * 1000
    vol = CostVolume(cost, 2, 1000.0)
    s = aggregate_paths(vol, paths=8, p1=50.0, p2=400.0)
    assert s.data.dtype == np.uint16 and s.d_min == 2
    scale = min(8191, 65535 // 4 // 2) / 1400.0
    ref = reference_sgm(np.rint(cost * scale).astype(np.int64), round(50 * scale), round(400 * scale), 8)
    np.testing.assert_array_equal(s.data.astype(np.int64), ref)


def test_path_sums_do_not_overflow_at_the_largest_costs():
    cost = np.full((6, 40, 12), 62, np.uint8)
    cost[:, :, 5] = 0
    s = aggregate_paths(CostVolume(cost, 0, 62.0), paths=16, p1=10, p2=200).data
    np.testing.assert_array_equal(s.astype(np.int64), reference_sgm(cost, 10, 200, 16))
    assert s.max() < 65535


@pytest.mark.parametrize("paths", [4, 8, 16])
@pytest.mark.parametrize("make", [scenes.fronto_parallel, scenes.steps, scenes.random_dot])
def test_recovers_synthetic_disparity(paths, make):
    sc = make()
    vol = census(sc.left, sc.right, sc.max_disparity)
    d = semi_global_matching(vol, sc.left, paths=paths, p1=7, p2=86).disparity
    mask = scenes.interior(sc)
    assert np.mean(d[mask] == sc.disparity[mask]) > 0.97


def test_smoothing_fixes_a_noisy_plane_that_wta_gets_wrong():
    sc = scenes.fronto_parallel(6, height=40, width=80, seed=5)
    rng = np.random.default_rng(0)
    noisy = np.clip(sc.left.astype(int) + rng.normal(0, 25, sc.left.shape), 0, 255).astype(np.uint8)
    vol = census(noisy, sc.right, sc.max_disparity, window=(3, 3))
    mask = scenes.interior(sc)
    wta = vol.data.argmin(axis=2)
    sgm = semi_global_matching(vol, noisy, paths=8, p1=2, p2=20).disparity
    assert np.mean(sgm[mask] == 6) > np.mean(wta[mask] == 6) + 0.2


def test_bad_parameters_raise():
    vol = CostVolume(np.zeros((8, 8, 4), np.uint8), 0, 1.0)
    with pytest.raises(InvalidInputError, match="4, 8 or 16"):
        aggregate_paths(vol, paths=6)
    with pytest.raises(InvalidInputError, match="P1 <= P2"):
        aggregate_paths(vol, p1=10, p2=5)
    with pytest.raises(InvalidInputError, match="reference image"):
        aggregate_paths(vol, None, p2_mode="edge")
    with pytest.raises(InvalidInputError, match="p2_mode"):
        aggregate_paths(vol, None, p2_mode="sometimes")


def test_memory_budget_is_checked_before_allocating():
    vol = CostVolume(np.zeros((100, 100, 50), np.uint8), 0, 1.0)
    with pytest.raises(MemoryBudgetError, match=r"needs about [\d.]+ MiB"):
        aggregate_paths(vol, memory_budget=1000)


@pytest.fixture(params=[1, 2], ids=["one thread", "two threads"])
def threads(request):
    """Both drivers: one thread sweeps down then up, adding; two sweep both halves of the rows at once, then each
    goes on over the other's half, adding."""
    from stereodepth.optimize.sgm import sweep_threads

    with sweep_threads(request.param):
        yield request.param


def test_hand_values_of_a_two_pixel_row(threads):
    # C = [[0, 10], [10, 0]], P1 = 3, P2 = 20, 4 paths. Left to right: [0, 10], then [10 + 0, 0 + min(10, 0 + 3)] =
    # [10, 3]; right to left: [0 + min(10, 0 + 3), 10 + 0] = [3, 10], then [10, 0]; the vertical paths start at
    # every pixel of a one-row image (L = C, twice). S = [[3, 40], [40, 3]].
    cost = np.array([[[0, 10], [10, 0]]], np.uint8)
    sol = semi_global_matching(CostVolume(cost, 0, 63.0), paths=4, p1=3, p2=20)
    np.testing.assert_array_equal(sol.volume.data, [[[3, 40], [40, 3]]])
    np.testing.assert_array_equal(sol.disparity, [[0.0, 1.0]])
    # right pixel 0: S[0, 0] = 3 ties S[1, 1] = 3, the smaller disparity wins; right pixel 1 sees only S[1, 0]
    np.testing.assert_array_equal(sol.winners.right_index, [[0, 0]])


@pytest.mark.parametrize("n_disp", [1, 8, 13, 19, 70])
def test_lane_padding_and_both_drivers_match_the_reference(threads, n_disp):
    # disparity counts below, at and past a multiple of the padded lane count, with the edge rule, d_min = 3
    rng = np.random.default_rng(n_disp)
    cost = rng.integers(0, 63, (7, 12, n_disp)).astype(np.uint8)
    guide = rng.integers(0, 255, (7, 12)).astype(np.uint8)
    sol = semi_global_matching(CostVolume(cost, 3, 63.0), guide, paths=8, p1=4, p2=60, p2_mode="edge")
    ref = reference_sgm(cost, 4, 60, 8, guide=guide.astype(np.float32), mode="edge")
    np.testing.assert_array_equal(sol.volume.data.astype(np.int64), ref)
    np.testing.assert_array_equal(sol.disparity, np.argmin(ref, axis=2) + 3.0)
    h, w, _ = ref.shape
    right = np.full((h, w), -1)
    for xr in range(w):
        lanes = [(ref[:, xr + 3 + i, i], i) for i in range(n_disp) if xr + 3 + i < w]
        if lanes:
            stack = np.stack([v for v, _ in lanes], axis=1)
            right[:, xr] = np.array([i for _, i in lanes])[np.argmin(stack, axis=1)]
    np.testing.assert_array_equal(sol.winners.right_index, right)


@pytest.mark.parametrize("shape", [(1, 1, 3), (1, 9, 10), (6, 1, 9), (2, 3, 17)])
def test_thin_images_match_the_reference(threads, shape):
    # one-pixel-wide or one-row images: every path starts at the border, the rings and row buffers stay in bounds
    cost = np.random.default_rng(sum(shape)).integers(0, 63, shape).astype(np.uint8)
    got = aggregate_paths(CostVolume(cost, 0, 63.0), paths=16, p1=4, p2=60).data
    np.testing.assert_array_equal(got.astype(np.int64), reference_sgm(cost, 4, 60, 16))


def test_one_thread_kernels_release_the_gil():
    # the video loop decodes and encodes in Python threads while a frame is matched on one Numba thread; a kernel
    # that held the GIL would stall them for the whole SGM
    from stereodepth.optimize import sgm

    assert sgm._sweep.targetoptions.get("nogil") is True


@pytest.mark.parametrize("numba_threads", [1, 2], ids=["plain threads", "Numba's threads"])
@pytest.mark.parametrize("shape", [(17, 23, 21), (2, 9, 70), (3, 5, 8)])
def test_two_threads_give_the_one_thread_result_bit_for_bit(monkeypatch, shape, numba_threads):
    # the two sweeps split at the middle row and run at once (an odd height, the smallest splits, padded lanes):
    # the same sums, winners and right-view winners as down-then-up on one thread, and the two-thread driver was
    # used: plain threads when Numba runs on one (the video loop), Numba's own when it runs on more
    import numba

    from stereodepth.optimize import sgm

    if numba.config.NUMBA_NUM_THREADS < numba_threads:
        pytest.skip(f"Numba has {numba.config.NUMBA_NUM_THREADS} thread(s)")
    rng = np.random.default_rng(shape[0])
    cost = rng.integers(0, 63, shape).astype(np.uint8)
    guide = rng.integers(0, 255, shape[:2]).astype(np.uint8)
    vol = CostVolume(cost, 1, 63.0)
    before = numba.get_num_threads()
    numba.set_num_threads(numba_threads)
    calls = []
    name = "_in_two_threads" if numba_threads == 1 else "_halves_at_once"
    real = getattr(sgm, name)
    monkeypatch.setattr(sgm, name, lambda *a: (calls.append(1), real(*a)))
    try:
        with sgm.sweep_threads(1):
            one = semi_global_matching(vol, guide, paths=8, p1=4, p2=60, p2_mode="edge")
            one_s = one.volume.data.copy()
        assert calls == []
        with sgm.sweep_threads(2):
            two = semi_global_matching(vol, guide, paths=8, p1=4, p2=60, p2_mode="edge")
        assert len(calls) == 2  # both halves of both sweeps went through the two threads
    finally:
        numba.set_num_threads(before)
    np.testing.assert_array_equal(two.volume.data, one_s)
    np.testing.assert_array_equal(two.disparity, one.disparity)
    np.testing.assert_array_equal(two.winners.right_index, one.winners.right_index)
    np.testing.assert_array_equal(two.winners.cost, one.winners.cost)
    ref = reference_sgm(cost, 4, 60, 8, guide=guide.astype(np.float32), mode="edge")
    np.testing.assert_array_equal(two.volume.data.astype(np.int64), ref)  # a dropped half-sweep cannot hide
