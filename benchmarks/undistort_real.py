"""Undistortion on real photos: fountain-P11's views (exact pinhole cameras) warped through an OPENCV lens with
k1 = -0.12 by OpenCV's own inverse (cv2.undistortPoints), then undistorted by stereodepth.mvs.undistort, and
compared with the original photo seen by the undistorted camera (same f, shifted principal point: a pure shift).
The same comparison for the distorted photo taken as a pinhole shows what ignoring the lens costs.

``--part depth`` scores what matters downstream: the warped photos and their OPENCV cameras (exact poses, k1 =
-0.12) are written as a COLMAP model and given to ``stereodepth mvs``, which undistorts them before dense matching;
its depth maps are scored as benchmarks/reconstruct.py scores a run (SIFT matches triangulated with the exact
cameras, projected into the run's undistorted cameras: median relative error, share within 1 %) beside those of
its pinhole twin, ``stereodepth mvs`` on the original photos at the same scale (``--twin DIR`` reuses a twin run,
e.g. the ``exact`` folder of ``benchmarks/reconstruct.py --keep``).

Usage: PYTHONPATH=src nice -n 10 python benchmarks/undistort_real.py --scale 0.5 [--data ../shared/data]
       PYTHONPATH=src nice -n 10 python benchmarks/undistort_real.py --part depth --scale 0.5 [--twin DIR]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

from stereodepth.geometry.camera import Camera
from stereodepth.mvs import read_scene
from stereodepth.mvs.undistort import undistort_view

DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"


def original_at(view, K_new, size):
    """The pinhole photo resampled for intrinsics K_new (same f): a shift by the change of principal point."""
    dx, dy = view.K[0, 2] - K_new[0, 2], view.K[1, 2] - K_new[1, 2]
    M = np.float32([[1, 0, dx], [0, 1, dy]])  # dst(q) = src(q + c - c')
    return cv2.warpAffine(view.image(), M, size, flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                          borderMode=cv2.BORDER_CONSTANT, borderValue=0)


def distorted(v, dist):
    """View ``v`` seen through the lens ``dist``: its photo warped by OpenCV's inverse, its camera with the lens."""
    w, h = v.size
    u, vv = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    ideal = cv2.undistortPoints(np.stack([u, vv], -1).reshape(-1, 1, 2), v.K, dist, P=v.K,
                                criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12))
    ideal = ideal.reshape(h, w, 2).astype(np.float32)
    photo = cv2.remap(v.image(), ideal[..., 0], ideal[..., 1], cv2.INTER_LINEAR)
    return photo, replace(v, camera=Camera(v.K, dist, v.size), pixels=photo, path=None, scale=1.0)


def depth_part(args, dist) -> None:
    """The distorted model through ``stereodepth mvs`` beside its pinhole twin, scored at the feature points."""
    from dataclasses import replace as swap

    from stereodepth.io.images import write_image
    from stereodepth.mvs.colmap import read_colmap, write_colmap_text
    from stereodepth.mvs.undistort import undistorted_camera

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from reconstruct import depth_agreement, feature_points, run  # noqa: E402  (benchmarks/reconstruct.py)

    root = args.data / "mvs" / "strecha_fountain_P11"
    exact = read_scene(root)
    names = [v.name for v in exact.views]
    obs = feature_points(exact, args.points)
    work = args.keep or Path(tempfile.mkdtemp(prefix="undistort-real-"))
    model = work / "distorted"
    (model / "images").mkdir(parents=True, exist_ok=True)
    bent = []
    for v in exact.scaled(args.model_scale).views:
        photo, view = distorted(v, dist)
        path = write_image(model / "images" / f"{v.stem}.png", photo)  # lossless: the lens is the only change
        bent.append(swap(view, name=path.name, pixels=None, path=path))
    write_colmap_text(swap(exact, views=tuple(bent), points=None), model / "sparse")
    rows = []
    if args.reuse and (work / "out" / "fused.ply").is_file():
        seconds = (float("nan"), float("nan"), "reused")
    else:
        seconds = run(["mvs", str(model), "-o", str(work / "out"), "--scale", str(args.scale / args.model_scale)])
    lensed = read_colmap(model / "sparse", image_dir=model / "images")
    flat = swap(lensed, views=tuple(swap(v, camera=undistorted_camera(v)[0]) for v in lensed.views))
    by_stem = {v.stem: v for v in flat.views}
    flat = swap(flat, views=tuple(swap(by_stem[Path(n).stem], name=n) for n in names)).scaled(
        args.scale / args.model_scale)
    identity = (1.0, np.eye(3), np.zeros(3))
    med, share, n = depth_agreement(flat, work / "out", obs, names, identity)
    rows.append((f"OPENCV k1 = {args.k1} model, undistorted by mvs", n, med, share, seconds))
    twin = args.twin
    if twin is None:
        twin = work / "twin"
        seconds = run(["mvs", str(root), "-o", str(twin), "--scale", str(args.scale)])
    else:
        seconds = (float("nan"), float("nan"), "reused")
    med, share, n = depth_agreement(exact.scaled(args.scale), twin, obs, names, identity)
    rows.append(("pinhole twin (the original photos)", n, med, share, seconds))
    print("| run | feature points | median rel. error | within 1 % | wall s | CPU s |")
    print("|---|--:|--:|--:|--:|--:|")
    for r in rows:
        print(f"| {r[0]} | {r[1]} | {r[2]:.4f} | {100 * r[3]:.2f} % | {r[4][0]:.1f} | {r[4][1]:.1f} |")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=DATA)
    ap.add_argument("--scale", type=float, default=0.5)
    ap.add_argument("--k1", type=float, default=-0.12)
    ap.add_argument("--model-scale", type=float, default=1.0, help="--part depth: the size the distorted model's "
                    "photos are written at (1: full size, as a user's; mvs then runs at --scale / this)")
    ap.add_argument("--part", choices=("images", "depth"), default="images")
    ap.add_argument("--twin", type=Path, default=None, help="--part depth: a pinhole mvs run at the same scale")
    ap.add_argument("--keep", type=Path, default=None, help="--part depth: keep the model and runs here")
    ap.add_argument("--points", type=Path, default=None, help="--part depth: the scoring points' .npz cache")
    ap.add_argument("--reuse", action="store_true", help="--part depth: score the mvs run already in --keep")
    args = ap.parse_args()
    dist = np.array([args.k1, 0, 0, 0], float)
    if args.part == "depth":
        return depth_part(args, dist)
    scene = read_scene(args.data / "mvs" / "strecha_fountain_P11").scaled(args.scale)
    rows = []
    for v in scene.views:
        w, h = v.size
        photo, bent = distorted(v, dist)
        t = time.perf_counter()
        flat = undistort_view(bent)
        seconds = time.perf_counter() - t
        ref = original_at(v, flat.K, flat.size).astype(np.float64)
        qy, qx = np.mgrid[0:flat.size[1], 0:flat.size[0]]
        ox, oy = qx + v.K[0, 2] - flat.K[0, 2], qy + v.K[1, 2] - flat.K[1, 2]
        inner = (ox >= 8) & (ox <= w - 9) & (oy >= 8) & (oy <= h - 9)  # inside the pinhole photo, off its border
        err = np.abs(flat.image().astype(np.float64) - ref)[inner].mean()
        naive = np.abs(photo.astype(np.float64) - v.image())[8:-8, 8:-8].mean()
        rows.append((v.name, f"{w}x{h}", f"{flat.size[0]}x{flat.size[1]}", err, naive, seconds))
    print("| view | photo | undistorted | mean abs diff to the pinhole photo (gray levels) | distorted photo as "
          "pinhole | undistortion s |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r[0]} | {r[1]} | {r[2]} | {r[3]:.2f} | {r[4]:.2f} | {r[5]:.2f} |")
    a, b = np.median([r[3] for r in rows]), np.median([r[4] for r in rows])
    print(f"\nmedian over views: undistorted {a:.2f}, ignored lens {b:.2f}")


if __name__ == "__main__":
    main()
