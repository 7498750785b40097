"""Multi-view stereo benchmark: PatchMatch and plane sweep on Strecha fountain-P11 and the Middlebury temple and
dino SparseRings (../shared/data), side by side in one process.

Scores:
* agreement with real surface points: SIFT matches between neighbouring views triangulated with the exact cameras
  at the shared size, kept when they reproject within 0.5 px in both views (stereodepth.mvs.sparse); per method,
  the median relative depth error of the depth maps at those points (nearest pixel at the run's scale) and the
  share within 1 % (a pixel without depth counts as a miss);
* temple/dino (black background): the share of fused points that project inside every view's silhouette
  (gray > 12 of 255, closed), and the share of silhouette pixels covered by a projected fused point;
* time per depth map and per scene (depth maps + fusion), wall clock, and the process's CPU time.

Usage: PYTHONPATH=src python benchmarks/mvs.py --scale 0.5 --scenes fountain,temple,dino
       [--methods patchmatch,planesweep] [--figure docs/figures/mvs.png]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import cv2
import numpy as np

from stereodepth.mvs import read_scene
from stereodepth.mvs.fusion import fuse
from stereodepth.mvs.patchmatch import PatchMatchParams, patchmatch_scene
from stereodepth.mvs.plane_sweep import plane_sweep_depth
from stereodepth.mvs.sparse import triangulate_features
from stereodepth.mvs.view_selection import select_source_views

DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"
SCENES = {"fountain": DATA / "mvs" / "strecha_fountain_P11",
          "temple": DATA / "middlebury_mview" / "templeSparseRing",
          "dino": DATA / "middlebury_mview" / "dinoSparseRing"}


def feature_agreement(scene, obs, depths, scale):
    rel = []
    for i, d in depths.items():
        sel = obs.view == i
        X, p = obs.points[sel], obs.pixel[sel]
        _, z = scene.views[i].project(X)
        q = np.round((p + 0.5) * scale - 0.5).astype(int)
        h, w = d.shape
        ok = (q[:, 0] >= 0) & (q[:, 0] < w) & (q[:, 1] >= 0) & (q[:, 1] < h)
        dz = d[q[ok, 1], q[ok, 0]]
        r = np.abs(dz - z[ok]) / z[ok]
        rel.append(np.where(np.isfinite(r), r, np.inf))
    rel = np.concatenate(rel)
    return float(np.median(rel)), float(np.mean(rel <= 0.01)), len(rel)


def silhouettes(scene):
    out = []
    for v in scene.views:
        g = cv2.cvtColor(v.image(), cv2.COLOR_RGB2GRAY) if v.image().ndim == 3 else v.image()
        m = cv2.morphologyEx((g > 12).astype(np.uint8), cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8))
        out.append(m.astype(bool))
    return out


def silhouette_scores(scene, cloud, sils):
    inside_all = np.ones(len(cloud), bool)
    covered = []
    for v, s in zip(scene.views, sils):
        uv, z = v.project(cloud.points.astype(np.float64))
        h, w = s.shape
        with np.errstate(invalid="ignore"):
            q = np.round(uv).astype(np.int64) if len(uv) else np.zeros((0, 2), np.int64)
        ok = (z > 0) & (q[:, 0] >= 0) & (q[:, 0] < w) & (q[:, 1] >= 0) & (q[:, 1] < h)
        ins = np.zeros(len(cloud), bool)
        ins[ok] = s[q[ok, 1], q[ok, 0]]
        inside_all &= ins
        hit = np.zeros_like(s)
        hit[q[ok, 1], q[ok, 0]] = True
        covered.append((hit & s).sum() / max(s.sum(), 1))
    return float(inside_all.mean()) if len(cloud) else 0.0, float(np.mean(covered))


def run_method(scene, method, args):
    t0, c0 = time.perf_counter(), time.process_time()
    if method == "patchmatch":
        res = patchmatch_scene(scene, PatchMatchParams(n_sources=args.views, best_k=min(args.best_k, args.views),
                                                       iterations=args.iterations, radius=args.radius,
                                                       step=args.step,
                                                       geometric_iterations=args.geometric,
                                                       max_cost=args.max_cost, sigma_color=args.sigma_color,
                                                       min_texture=args.min_texture,
                                                       shifted_passes=args.shifted_passes, levels=args.levels))
        depths = {i: r.depth for i, r in res.items()}
        normals = {i: r.normal for i, r in res.items()}
        if args.save:
            np.savez_compressed(args.save.replace(".npz", f"_{scene.views[0].name.split('.')[0]}.npz"),
                                **{f"depth{i}": r.depth for i, r in res.items()},
                                **{f"normal{i}": r.normal for i, r in res.items()},
                                **{f"cost{i}": r.cost for i, r in res.items()})
    else:
        depths, normals = {}, None
        for i, v in enumerate(scene.views):
            src = select_source_views(scene, i, args.views)
            depths[i] = plane_sweep_depth(scene, i, src, n_depths=args.depths, best_k=min(3, len(src)),
                                          max_cost=0.6)
    t1 = time.perf_counter()
    cloud = fuse(scene, depths, normals, min_views=3)
    t2, c2 = time.perf_counter(), time.process_time()
    return depths, cloud, {"depth_s": t1 - t0, "fusion_s": t2 - t1, "cpu_s": c2 - c0}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scale", type=float, default=0.5)
    ap.add_argument("--scenes", default="fountain,temple,dino")
    ap.add_argument("--methods", default="patchmatch,planesweep")
    ap.add_argument("--views", type=int, default=4)
    ap.add_argument("--iterations", type=int, default=4)
    ap.add_argument("--geometric", type=int, default=1)
    ap.add_argument("--depths", type=int, default=128)
    ap.add_argument("--best-k", type=int, default=2)
    ap.add_argument("--radius", type=int, default=None, help="window radius (default: from the image size)")
    ap.add_argument("--step", type=int, default=None)
    ap.add_argument("--max-cost", type=float, default=0.6)
    ap.add_argument("--sigma-color", type=float, default=0.1)
    ap.add_argument("--min-texture", type=float, default=0.015)
    ap.add_argument("--shifted-passes", type=int, default=0, help="shiftable-window passes at the end")
    ap.add_argument("--levels", type=int, default=None, help="coarse-to-fine levels (default: by the image size)")
    ap.add_argument("--save", default=None, help="PatchMatch depth and cost maps to this .npz (diagnosis)")
    ap.add_argument("--figure", default=None)
    args = ap.parse_args()
    rows, tiles = [], []
    for name in args.scenes.split(","):
        full = read_scene(SCENES[name])
        obs = triangulate_features(full)
        scene = full.scaled(args.scale) if args.scale != 1 else full
        z = np.concatenate([scene.views[i].project(obs.points[obs.view == i])[1] for i in range(len(scene))])
        near, far = np.percentile(z, [0.5, 99.5])
        scene = scene.with_depth_range(near * 0.9, far * 1.1)
        sils = silhouettes(scene) if name != "fountain" else None
        for method in args.methods.split(","):
            depths, cloud, t = run_method(scene, method, args)
            med, share, n = feature_agreement(scene, obs, depths, args.scale)
            sil = silhouette_scores(scene, cloud, sils) if sils else (float("nan"), float("nan"))
            w, h = scene.views[0].size
            rows.append((name, f"{w}x{h}", method, n, med, share, sil[0], sil[1], len(cloud),
                         t["depth_s"] / len(scene), t["depth_s"] + t["fusion_s"], t["cpu_s"]))
            print("| " + " | ".join(_fmt(v) for v in rows[-1]) + " |", flush=True)
            inv = [1.0 / depths[i] for i in (0, len(scene) // 2)]
            tiles.append((f"{name} {method}", inv))
    print()
    print("| scene | size | method | feature points | median rel. error | within 1 % | fused in all silhouettes | "
          "silhouette covered | fused points | s / depth map | s / scene | CPU s |")
    print("|---" * 12 + "|")
    for r in rows:
        print("| " + " | ".join(_fmt(v) for v in r) + " |")
    if args.figure:
        _figure(tiles, args.figure)


def _fmt(v):
    if isinstance(v, float):
        return "-" if not np.isfinite(v) else (f"{v:.4f}" if v < 1 else f"{v:.1f}")
    return str(v)


def _figure(tiles, path):
    from stereodepth.viz import colorize_disparity

    rows = []
    for label, maps in tiles:
        imgs = []
        for m in maps:
            finite = m[np.isfinite(m)]
            lo, hi = np.percentile(finite, [2, 98]) if finite.size else (0, 1)
            c = colorize_disparity(m.astype(np.float32), vmin=float(lo), vmax=float(max(hi, lo + 1e-9)))
            imgs.append(cv2.resize(c, (320, round(320 * c.shape[0] / c.shape[1])), interpolation=cv2.INTER_AREA))
        row = np.hstack(imgs)
        cv2.putText(row, label, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (255, 255, 255), 1, cv2.LINE_AA)
        rows.append(row)
    width = max(r.shape[1] for r in rows)
    out = np.vstack([np.pad(r, ((0, 0), (0, width - r.shape[1]), (0, 0))) for r in rows])
    cv2.imwrite(str(path), out[..., ::-1])
    print(f"figure: {path}")


if __name__ == "__main__":
    main()
