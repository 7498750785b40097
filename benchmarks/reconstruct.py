"""Photos to a model on fountain-P11: ``stereodepth reconstruct`` from the 11 images alone, beside ``stereodepth
mvs`` given Strecha's exact cameras, each as its own process (../shared/data; the exact cameras are used only for
scoring the first).

Scores, the same for both runs:
* camera centres: the recovered ones aligned to the exact ones by a similarity (Umeyama), the largest residual as
  a share of the scene extent;
* depth maps at real surface points: SIFT matches between neighbouring views triangulated with the exact cameras
  (stereodepth.mvs.sparse, kept when they reproject within 0.5 px), moved into the run's frame by the inverse of
  that similarity, projected into the run's own (undistorted, scaled) camera of the view, and compared with the
  depth map there (nearest pixel): the median relative error and the share within 1 % (no depth = a miss);
* the SfM cameras themselves (OUT/sfm, lens included): the same points projected with them against the exact pixel,
  and their z-depth in each SfM camera against the exact z (no dense stage involved), with the recovered
  intrinsics beside Strecha's;
* wall and CPU time (user + system, all threads) of each command, and its stages as the command reports them:
  SfM features, matching, mapping and the principal-point bundle adjustment, then depth maps and fusion.

``--reuse DIR`` scores the two output folders a ``--keep DIR`` run left, without running anything.

Usage: PYTHONPATH=src python benchmarks/reconstruct.py --scale 0.5 [--data ../shared/data]
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from stereodepth.io.pfm import read_pfm
from stereodepth.mvs import read_scene
from stereodepth.mvs.sparse import Observations, triangulate_features
from stereodepth.sfm import centre_residual, umeyama

DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"


def feature_points(exact, cache: Path | None) -> Observations:
    """The exact-camera feature points (:func:`triangulate_features`), kept in ``cache`` (.npz) when given."""
    if cache is not None and cache.is_file():
        z = np.load(cache)
        return Observations(z["points"], z["view"], z["pixel"])
    obs = triangulate_features(exact)
    if cache is not None:
        np.savez(cache, points=obs.points, view=obs.view, pixel=obs.pixel)
    return obs


def camera_check(model: Path, image_dir: Path, exact, obs: Observations) -> str:
    """The SfM cameras of the COLMAP model ``model`` against the exact ones at the feature points ``obs``: a line
    with the intrinsics, the median reprojection offset (px) and the median relative z error after the
    similarity of the camera centres."""
    from stereodepth.mvs.colmap import read_colmap

    sfm = read_colmap(model, image_dir=image_dir)
    by = {v.name: v for v in sfm.views}
    reg = [i for i, v in enumerate(exact.views) if v.name in by]
    s, R, t = umeyama(np.array([by[exact.views[i].name].center for i in reg]),
                      np.array([exact.views[i].center for i in reg]))
    px, dz = [], []
    for i in reg:
        v, e = by[exact.views[i].name], exact.views[i]
        X = obs.points[obs.view == i]
        Xc = v.to_camera((X - t) @ R / s)
        px.append(np.linalg.norm(v.camera.project(Xc) - obs.pixel[obs.view == i], axis=1))
        ze = e.to_camera(X)[:, 2]
        dz.append(np.abs(s * Xc[:, 2] - ze) / ze)
    px, dz = np.concatenate(px), np.concatenate(dz)
    K, E = sfm.views[0].K, exact.views[0].K
    return (f"SfM camera f {K[0, 0]:.2f}/{K[1, 1]:.2f} c ({K[0, 2]:.2f}, {K[1, 2]:.2f}) "
            f"k {sfm.views[0].camera.dist[0]:.5f} (exact f {E[0, 0]:.2f}/{E[1, 1]:.2f} c ({E[0, 2]:.2f}, {E[1, 2]:.2f})); at the feature points: "
            f"reprojection {np.median(px):.2f} px median, z error {np.median(dz):.5f} median, "
            f"{100 * np.mean(dz <= 0.001):.1f} % within 0.1 %")


def depth_agreement(scene, out: Path, obs, exact_names, similarity) -> tuple[float, float, int]:
    """Median relative error and share within 1 % of OUT/depth at the exact-frame feature points ``obs``."""
    s, R, t = similarity  # exact = s R x + t
    by_name = {v.name: v for v in scene.views}
    rel = []
    for i, name in enumerate(exact_names):
        X = obs.points[obs.view == i]
        v = by_name[name]
        uv, z = v.project((X - t) @ R / s)
        d = read_pfm(out / "depth" / f"{v.stem}.pfm")
        finite = np.isfinite(uv).all(axis=1) & (z > 0)
        q = np.where(finite[:, None], np.round(np.nan_to_num(uv)), -1).astype(np.int64)
        h, w = d.shape
        ok = finite & (q[:, 0] >= 0) & (q[:, 0] < w) & (q[:, 1] >= 0) & (q[:, 1] < h)
        r = np.full(len(X), np.inf)
        r[ok] = np.abs(d[q[ok, 1], q[ok, 0]] - z[ok]) / z[ok]
        rel.append(np.where(np.isfinite(r), r, np.inf))
    rel = np.concatenate(rel)
    return float(np.median(rel)), float(np.mean(rel <= 0.01)), len(rel)


def cpu_seconds() -> float:
    use = resource.getrusage(resource.RUSAGE_CHILDREN)
    return use.ru_utime + use.ru_stime


def stage_seconds(text: str) -> str:
    """The stage times the command printed: SfM's ``features 12.3 s, ...`` and mvs's ``depth maps 1.2 s, ...``."""
    found = re.findall(r"(features|matching|mapping|principal point|depth maps|fusion) ([0-9.]+) s", text)
    return ", ".join(f"{k} {float(v):.0f}" for k, v in found)


def run(argv: list[str], log: Path | None = None) -> tuple[float, float, str]:
    """Run ``stereodepth ARGV``: (wall s, CPU s, the stage times it printed)."""
    t, c = time.perf_counter(), cpu_seconds()
    proc = subprocess.run([sys.executable, "-m", "stereodepth", *argv], capture_output=True, text=True,
                          env={**os.environ, "STEREODEPTH_NO_DAEMON": "1"})
    if proc.returncode != 0:
        sys.exit(f"{' '.join(argv)} failed:\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}")
    if log is not None:
        log.write_text(proc.stdout)
    print(proc.stdout.strip().splitlines()[-1], flush=True)
    return time.perf_counter() - t, cpu_seconds() - c, stage_seconds(proc.stdout)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=DATA)
    ap.add_argument("--scale", type=float, default=0.5)
    ap.add_argument("--keep", type=Path, default=None, help="keep both output folders here")
    ap.add_argument("--reuse", type=Path, default=None, help="score the folders a --keep run left here")
    ap.add_argument("--points", type=Path, default=None, help="keep the scoring points in this .npz (reused)")
    ap.add_argument("--only", choices=("reconstruct", "exact"), default=None, help="run one of the two")
    args = ap.parse_args()
    root = args.data / "mvs" / "strecha_fountain_P11"
    if not root.is_dir():
        sys.exit(f"fountain-P11 not found at {root}; pass --data pointing to the shared/data folder")
    exact = read_scene(root)
    names = [v.name for v in exact.views]
    obs = feature_points(exact, args.points)
    work = args.reuse or args.keep or Path(tempfile.mkdtemp(prefix="reconstruct-bench-"))
    work.mkdir(parents=True, exist_ok=True)
    rec, given = work / "reconstruct", work / "exact"
    rows = []
    if args.only != "exact":
        score_reconstruct(args, root, rec, exact, names, obs, rows)
    if args.only != "reconstruct":
        score_exact(args, root, given, exact, names, obs, rows)
    print()
    print("| run | max centre residual / extent | feature points | median rel. error | within 1 % | wall s | CPU s "
          "| stages (wall s) |")
    print("|---|--:|--:|--:|--:|--:|--:|---|")
    for r in rows:
        print(f"| {r[0]} | {r[1]} | {r[2]} | {r[3]:.4f} | {100 * r[4]:.2f} % | {r[5][0]:.1f} | {r[5][1]:.1f} "
              f"| {r[5][2]} |")


def _timed(args, argv, log: Path) -> tuple[float, float, str]:
    if args.reuse:
        return float("nan"), float("nan"), stage_seconds(log.read_text()) if log.is_file() else ""
    return run(argv, log)


def score_reconstruct(args, root, rec, exact, names, obs, rows) -> None:
    seconds = _timed(args, ["reconstruct", str(root / "images"), "-o", str(rec), "--scale", str(args.scale)],
                     rec.parent / "reconstruct.log")
    model = read_scene(rec)  # OUT/sparse and OUT/images: the undistorted pinhole cameras
    by_name = {v.name: v for v in model.views}
    centres = np.array([by_name[n].center for n in names])
    exact_centres = np.array([v.center for v in exact.views])
    residual, extent = centre_residual(centres, exact_centres)
    similarity = umeyama(centres, exact_centres)
    med, share, n = depth_agreement(model.scaled(args.scale), rec, obs, names, similarity)
    rows.append(("reconstruct (photos only)", f"{100 * residual.max() / extent:.3f} %", n, med, share, seconds))
    print(camera_check(rec / "sfm" / "sparse", root / "images", exact, obs), flush=True)


def score_exact(args, root, given, exact, names, obs, rows) -> None:
    seconds = _timed(args, ["mvs", str(root), "-o", str(given), "--scale", str(args.scale)],
                     given.parent / "exact.log")
    identity = (1.0, np.eye(3), np.zeros(3))
    med, share, n = depth_agreement(exact.scaled(args.scale), given, obs, names, identity)
    rows.append(("mvs (exact cameras)", "0 (given)", n, med, share, seconds))


if __name__ == "__main__":
    main()
