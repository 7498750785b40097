"""Multi-view stereo on ray-cast scenes with exact depth: PatchMatch and plane sweep, per view, side by side.

The scenes are the tests' (tests/mvs_scenes.py: a NumPy ray caster independent of the code under test): slanted
planes, and a box and a sphere on a ground plane before a wall, 5 views on a 40 degree arc. Score: the share of
the pixels seen by two or more views (their surface point projects inside another view at that view's rendered
depth) whose depth is within 0.5 % of the true depth (a pixel without depth counts as a miss), per view and over
all views; and the wall time per depth map.

Usage: PYTHONPATH=src python benchmarks/mvs_synthetic.py [--sizes 128x96,256x192] [--scenes planes,box]
       [--methods patchmatch,planesweep] [--radius R] [--shifted-passes N] [--tol 0.005]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from mvs_scenes import as_scene, box_sphere_scene, covisible, planes_scene  # noqa: E402

from stereodepth.mvs.patchmatch import PatchMatchParams, patchmatch_scene  # noqa: E402
from stereodepth.mvs.plane_sweep import plane_sweep_depth  # noqa: E402
from stereodepth.mvs.view_selection import select_source_views  # noqa: E402

SCENES = {"planes": planes_scene, "box": box_sphere_scene}


def within(rendered, i: int, depth: np.ndarray, tol: float) -> tuple[int, int]:
    """(pixels within ``tol`` relative depth, pixels seen by two or more views) of view ``i``."""
    seen = covisible(rendered, i)
    rel = np.abs(depth - rendered.depths[i]) / rendered.depths[i]
    good = np.where(np.isfinite(rel), rel, 1.0) < tol
    return int(np.sum(good & seen)), int(seen.sum())


def run(method: str, rendered, radius: int | None, shifted_passes: int = 0) -> tuple[dict[int, np.ndarray], float]:
    scene = as_scene(rendered)
    t0 = time.perf_counter()
    if method == "patchmatch":
        params = PatchMatchParams(radius=radius, step=1 if radius is not None else None,
                                  shifted_passes=shifted_passes)
        depths = {i: r.depth for i, r in patchmatch_scene(scene, params).items()}
    else:
        depths = {i: plane_sweep_depth(scene, i, select_source_views(scene, i, 4), n_depths=256,
                                       optimizer="sgm") for i in range(len(scene))}
    return depths, (time.perf_counter() - t0) / len(scene)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="128x96,256x192")
    ap.add_argument("--scenes", default="planes,box")
    ap.add_argument("--methods", default="patchmatch,planesweep")
    ap.add_argument("--radius", type=int, default=None, help="PatchMatch window radius (default: from the size)")
    ap.add_argument("--shifted-passes", type=int, default=0, help="PatchMatch shiftable-window passes at the end")
    ap.add_argument("--tol", type=float, default=0.005)
    args = ap.parse_args()
    print(f"| scene | size | method | within {100 * args.tol:g} %, views 0-4 | all views | s / depth map |")
    print("|---|---|---|---|--:|--:|")
    for size_text in args.sizes.split(","):
        size = tuple(int(v) for v in size_text.split("x"))
        for name in args.scenes.split(","):
            rendered = SCENES[name](n_views=5, size=size)
            for method in args.methods.split(","):
                depths, per_map = run(method, rendered, args.radius, args.shifted_passes)
                counts = [within(rendered, i, depths[i], args.tol) for i in range(5)]
                shares = " / ".join(f"{g / n:.3f}" for g, n in counts)
                total = sum(g for g, _ in counts) / sum(n for _, n in counts)
                print(f"| {name} | {size_text} | {method} | {shares} | {total:.3f} | {per_map:.1f} |", flush=True)


if __name__ == "__main__":
    main()
