"""Stereo video at 640x480: `stereodepth video`'s loop (this tree and today's main) against OpenCV SGBM, same frames.

Frames: Middlebury 2014 Motorcycle (MiddEval3 quarter size, 741x497, ground truth) cropped to 640x480 by a window
that pans ``--step`` px to the right per frame (the same window in both views, so the crop keeps the disparities
and every frame has its ground truth), written losslessly (FFV1) as a left and a right video.

Each run is a fresh process (alternated, medians over ``--repeats``) that decodes the two videos, matches every
frame, colourises it and encodes the MJPG disparity video:

- ``main fast`` / ``main default``: ``batch.video.match_video`` of the baseline tree (``--base``, e.g. /work/base3/src);
- ``new fast`` / ``new default``: the same call on this tree (reader and writer threads, first frame = warm-up);
- ``SGBM-3WAY`` / ``SGBM-HH``: the same loop (VideoCapture, the package's colouriser, VideoWriter) around OpenCV's
  StereoSGBM with bench.methods' parameters (block 5, P1 = 8 cn 5^2, P2 = 32 cn 5^2, RGB frames), in that mode.

fps = frames / wall seconds of the whole loop (decode to encode, first frame included), CPU s / frame = process
CPU time (all threads) / frames, steady CPU s / frame = the process CPU time after the first frame (which loads
the kernels from Numba's cache) / the frames after it, the figure a loaded machine inflates least; steady fps = the
fps after the first frame, as `match_video` reports it (main's own figure includes the first frame, so only the
new tree's is compared).
Matcher-thread CPU s / frame = the CPU time of the thread that runs the loop's matching, per frame after the first
(``time.thread_time`` around ``batch.video.match_frame``; for OpenCV, around its whole loop body, which does
everything on that thread): the load-independent part of the frame time, since that thread waits for nothing the
other core could do sooner; on an idle 2-core machine fps <= 1 / max(that, CPU s / frame / 2). Accuracy: bad-2 %
over the pixels with ground truth (an invalid pixel counts as bad), mean over the frames; ``same as main`` = share of
pixels whose disparity equals main's bit for bit.

    python benchmarks/speed_video.py [--data ../shared/data] [--frames 16] [--repeats 3] [--base /work/base/src]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve()
DEFAULT_DATA = HERE.parents[1] / ".." / "shared" / "data"
SIZE = (640, 480)
KINDS = ["main fast", "new fast", "SGBM-3WAY", "main default", "new default", "SGBM-HH"]


def make_videos(data: Path, folder: Path, frames: int, step: int) -> tuple[Path, Path, Path, int]:
    """The panning crops as two FFV1 videos, their ground truths as one .npy (frames, 480, 640); max disparity."""
    import cv2

    from stereodepth.datasets import middlebury2014

    s = middlebury2014.load_scene(data / "middlebury2014_trainingQ" / "Motorcycle")
    w, h = SIZE
    y0 = (s.left.shape[0] - h) // 2
    writers = [cv2.VideoWriter(str(folder / f"{side}.avi"), cv2.VideoWriter_fourcc(*"FFV1"), 10, SIZE)
               for side in ("left", "right")]
    gts = []
    for i in range(frames):
        x0 = min(i * step, s.left.shape[1] - w)
        for writer, img in zip(writers, (s.left, s.right)):
            writer.write(cv2.cvtColor(np.ascontiguousarray(img[y0:y0 + h, x0:x0 + w]), cv2.COLOR_RGB2BGR))
        gts.append(s.gt[y0:y0 + h, x0:x0 + w])
    for writer in writers:
        writer.release()
    np.save(folder / "gt.npy", np.stack(gts).astype(np.float32))
    return folder / "left.avi", folder / "right.avi", folder / "gt.npy", int(s.max_disparity)


def _sgbm_video(left: Path, right: Path, out: Path, max_disparity: int, mode: str) -> tuple[list, float]:
    """OpenCV's loop: the disparities and the fps after the first frame."""
    import cv2

    from stereodepth.bench.methods import SGBM_BLOCK
    from stereodepth.viz import colorize_disparity

    caps = [cv2.VideoCapture(str(p)) for p in (left, right)]
    num = 16 * int(np.ceil((max_disparity + 1) / 16))
    sgbm = cv2.StereoSGBM_create(minDisparity=0, numDisparities=num, blockSize=SGBM_BLOCK,
                                 P1=8 * 3 * SGBM_BLOCK ** 2, P2=32 * 3 * SGBM_BLOCK ** 2,
                                 mode={"3way": cv2.STEREO_SGBM_MODE_SGBM_3WAY, "hh": cv2.STEREO_SGBM_MODE_HH}[mode])
    writer = cv2.VideoWriter(str(out / "disparity.avi"), cv2.VideoWriter_fourcc(*"MJPG"), 10, SIZE)
    disps, t_first, spent, cpu_first = [], None, [], None
    while True:
        c0 = time.thread_time()
        grabbed = [c.read() for c in caps]
        if not all(ok for ok, _ in grabbed):
            break
        lf, rf = (cv2.cvtColor(f, cv2.COLOR_BGR2RGB) for _, f in grabbed)
        raw = sgbm.compute(lf, rf).astype(np.float32) / 16.0
        disp = np.where(raw < 0, np.nan, raw).astype(np.float32)
        writer.write(cv2.cvtColor(colorize_disparity(disp, vmin=0.0, vmax=float(max_disparity)), cv2.COLOR_RGB2BGR))
        disps.append(disp)
        spent.append(time.thread_time() - c0)
        if t_first is None:
            t_first, cpu_first = time.perf_counter(), time.process_time()
    writer.release()
    steady_cpu = (time.process_time() - cpu_first) / max(1, len(disps) - 1)
    return disps, (len(disps) - 1) / (time.perf_counter() - t_first), statistics.median(spent[1:] or spent), steady_cpu


def worker(kind: str, left: Path, right: Path, max_disparity: int, out: Path) -> None:
    """One run; saves the disparities (frames, H, W) as out/disp.npy and prints one JSON line of timings."""
    import stereodepth  # noqa: F401 - imports out of the timing
    from stereodepth.batch import video
    from stereodepth.io.pfm import read_pfm

    spent, cpu_first = [], []
    match_frame = video.match_frame

    def timed(*a, **k):
        c = time.thread_time()
        try:
            return match_frame(*a, **k)
        finally:
            spent.append(time.thread_time() - c)
            if len(spent) == 1:
                cpu_first.append(time.process_time())

    video.match_frame = timed  # match_video calls it by its module-level name
    c0, t0 = time.process_time(), time.perf_counter()
    info = {}
    if kind.startswith("SGBM"):
        disps, steady, matcher, steady_cpu = _sgbm_video(left, right, out, max_disparity, kind.split("-")[1].lower())
        info = {"fps": steady}
    else:
        info = video.match_video(left, right, out, max_disparity=max_disparity, preset=kind.split()[1], pfm=True)
        matcher = statistics.median(spent[1:] or spent)
        steady_cpu = (time.process_time() - cpu_first[0]) / max(1, info["frames"] - 1)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    if not kind.startswith("SGBM"):
        disps = [np.nan_to_num(read_pfm(p), nan=np.nan, posinf=np.nan)
                 for p in sorted((out / "frames").glob("*.pfm"))]
    np.save(out / "disp.npy", np.stack(disps).astype(np.float32))
    print(json.dumps({"kind": kind, "frames": len(disps), "wall_s": wall, "cpu_s": cpu,
                      "steady_fps": info.get("fps"), "matcher_cpu_s": matcher,
                      "steady_cpu_s": steady_cpu}), flush=True)


def bad2(disp: np.ndarray, gt: np.ndarray) -> float:
    """bad-2 % over the pixels with ground truth; an invalid (NaN) disparity counts as bad."""
    valid = np.isfinite(gt)
    err = np.abs(np.where(np.isfinite(disp), disp, np.inf) - gt)
    return float(100.0 * np.mean(err[valid] > 2.0))


def run_once(kind: str, videos, max_disparity: int, base: str, folder: Path) -> tuple[dict, np.ndarray]:
    src = base if kind.startswith("main") else str(HERE.parents[1] / "src")
    out = Path(tempfile.mkdtemp(dir=folder, prefix="run-"))
    env = {**os.environ, "PYTHONPATH": src, "STEREODEPTH_NO_DAEMON": "1"}
    res = subprocess.run([sys.executable, str(HERE), "--worker", kind, "--left", str(videos[0]), "--right",
                          str(videos[1]), "--max-disparity", str(max_disparity), "--out", str(out)],
                         env=env, capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"{kind} failed: {res.stderr[-2000:]}")
    return json.loads(res.stdout.strip().splitlines()[-1]), np.load(out / "disp.npy")


def table(rows: list[dict], disps: dict, gt: np.ndarray) -> str:
    lines = ["| run | fps (median) | CPU s / frame | steady CPU s / frame | matcher-thread CPU s / frame "
             "| fps vs peer | steady fps (after frame 1) | steady vs peer | bad-2 % (GT) | same as main % |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    fps = {k: statistics.median(r["frames"] / r["wall_s"] for r in rows if r["kind"] == k) for k in KINDS}
    cpu = {k: statistics.median(r["cpu_s"] / r["frames"] for r in rows if r["kind"] == k) for k in KINDS}
    peer = {"fast": "SGBM-3WAY", "default": "SGBM-HH"}
    matcher = {k: statistics.median(r["matcher_cpu_s"] for r in rows if r["kind"] == k) for k in KINDS}
    steady_cpu = {k: statistics.median(r["steady_cpu_s"] for r in rows if r["kind"] == k) for k in KINDS}
    steady = {k: statistics.median([r["steady_fps"] for r in rows if r["kind"] == k] or [float("nan")])
              for k in KINDS}
    for k in KINDS:
        preset = k.split()[-1]
        ratio = f"{fps[k] / fps[peer[preset]]:.2f} x {peer[preset]}" if preset in peer else ""
        steady_ratio = f"{steady[k] / steady[peer[preset]]:.2f}" if k.startswith("new") else ""
        same = ""
        if preset in peer:
            d, m = disps[k], disps[f"main {preset}"]
            same = f"{100.0 * np.mean((d == m) | (np.isnan(d) & np.isnan(m))):.3f}"
        score = np.mean([bad2(d, g) for d, g in zip(disps[k], gt)])
        lines.append(f"| {k} | {fps[k]:.2f} | {cpu[k]:.3f} | {steady_cpu[k]:.3f} | {matcher[k]:.3f} | {ratio} "
                     f"| {steady[k]:.2f} "
                     f"| {steady_ratio} | {score:.2f} | {same} |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA)
    ap.add_argument("--frames", type=int, default=16)
    ap.add_argument("--step", type=int, default=6, help="pan per frame, px")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--base", default="/work/base/src")
    ap.add_argument("--worker", choices=KINDS, help=argparse.SUPPRESS)
    ap.add_argument("--left", type=Path, help=argparse.SUPPRESS)
    ap.add_argument("--right", type=Path, help=argparse.SUPPRESS)
    ap.add_argument("--max-disparity", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--out", type=Path, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        worker(args.worker, args.left, args.right, args.max_disparity, args.out)
        return
    with tempfile.TemporaryDirectory(prefix="speed_video.") as tmp:
        folder = Path(tmp)
        left, right, gt_path, max_d = make_videos(args.data, folder, args.frames, args.step)
        gt = np.load(gt_path)
        rows, disps = [], {}
        for _ in range(args.repeats):
            for kind in KINDS:
                row, disp = run_once(kind, (left, right), max_d, args.base, folder)
                rows.append(row)
                disps[kind] = disp
                print(json.dumps(row), flush=True)
        print(f"{args.frames} frames of {SIZE[0]}x{SIZE[1]}, -D {max_d}, Motorcycle (MiddEval3-Q) panning crops")
        print(table(rows, disps, gt))


if __name__ == "__main__":
    main()
