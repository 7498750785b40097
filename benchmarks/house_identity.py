"""Bit-identity of a refactor: the same cases run by two checkouts, compared array by array (issue 28).

Each checkout runs in its own subprocess (``PYTHONPATH=<checkout>/src``) and writes its outputs to an ``.npz``; the
table gives, per case, the largest |difference| (NaN where the other side has a number counts as a difference:
``inf``) and the time of each side. ``0`` means identical to the last bit, NaN pattern included.

Cases: the core presets (fast, default, accurate) on MiddEval3-Q scenes; SGM, belief propagation and cross-based
aggregation on one of their cost volumes; adaptive support weights and geodesic support on a crop; photometric
stereo on DiLiGenT ball (least squares and the robust method); space carving on the Middlebury templeSparseRing
(coarse voxels); the ``slanted`` preset (PatchMatch Stereo) on the stereo scenes; multi-view PatchMatch on
fountain-P11's first view at scale 0.25 (its 4 sources, depth range 4..14 m); the guided filter of depth from
focus, and depth from focus on a rendered focal stack.

    python benchmarks/house_identity.py [--base /work/base] [--data ../shared/data] [--scenes ArtL,Teddy]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
DEFAULT_DATA = HERE.parents[0] / ".." / "shared" / "data"


def _cases(data: Path, scenes: list[str]):
    """(name, thunk returning a dict of arrays) for every case."""
    from stereodepth.datasets.middlebury2014 import load_scene

    cases = []
    for name in scenes:
        def stereo(name=name):
            s = load_scene(data / "middlebury2014_trainingQ" / name)
            from stereodepth.pipeline import match

            return {p: match(s.left, s.right, s.max_disparity, preset=p) for p in ("fast", "default", "accurate")}

        cases.append((f"presets {name}", stereo))

        def slanted(name=name):
            s = load_scene(data / "middlebury2014_trainingQ" / name)
            from stereodepth.pipeline import match

            return {"slanted": match(s.left, s.right, s.max_disparity, preset="slanted", dense=True)}

        cases.append((f"slanted {name}", slanted))

    def census_volume():
        from stereodepth.cost.census import census
        from stereodepth.images import to_gray

        s = load_scene(data / "middlebury2014_trainingQ" / scenes[0])
        left, right = to_gray(s.left), to_gray(s.right)
        return s, left, census(left, right, s.max_disparity)

    def sgm():
        from stereodepth.optimize.sgm import semi_global_matching

        _, left, vol = census_volume()
        out = {"sgm4_" + mode: semi_global_matching(vol, left, paths=4, p2_mode=mode).disparity
               for mode in ("constant", "inverse", "edge")}
        out["sgm8"] = semi_global_matching(vol, left, paths=8).disparity
        return out

    def bp_cross():
        from stereodepth.aggregate.cross_based import cross_based
        from stereodepth.optimize.belief_propagation import belief_propagation

        s, left, vol = census_volume()
        return {"bp": belief_propagation(vol, left).disparity, "cross": cross_based(vol, s.left, s.right).data}

    def support_weights():
        # adaptive support weights and geodesic support on a crop (they cost O(r^2) per cell)
        from stereodepth.aggregate.adaptive_weights import adaptive_weights
        from stereodepth.aggregate.geodesic import geodesic
        from stereodepth.cost.pixelwise import truncated_absolute_difference

        s = load_scene(data / "middlebury2014_trainingQ" / scenes[0])
        left, right = s.left[100:180, 100:220], s.right[100:180, 100:220]
        vol = truncated_absolute_difference(left, right, 24)
        return {"asw": adaptive_weights(vol, left, right, radius=5).data,
                "geodesic": geodesic(vol, left, radius=5).data,
                "geodesic_both": geodesic(vol, left, right, radius=5, both_views=True).data}

    cases.append((f"sgm {scenes[0]}", sgm))
    cases.append((f"asw/geodesic {scenes[0]} crop", support_weights))
    cases.append((f"bp/cross {scenes[0]}", bp_cross))

    def focus_guided_filter():
        # the guided filter of depth from focus alone (base: focus.dff.guided_volume_filter, its own copy)
        try:
            from stereodepth.aggregate.guided_filter import guided_filter_slices as gf
        except ImportError:
            from stereodepth.focus.dff import guided_volume_filter as gf
        rng = np.random.default_rng(4)
        guide = rng.uniform(0, 255, (240, 320)).astype(np.float32)
        volume = rng.uniform(0, 50, (240, 320, 16)).astype(np.float32)
        return {"filtered": gf(volume, guide, radius=8, eps=100.0)}

    cases.append(("focus guided filter 320x240x16", focus_guided_filter))

    def photometric():
        from stereodepth.active import photometric as ps
        from stereodepth.active.diligent import read_diligent

        s = read_diligent(data / "photometric" / "diligent_ball")
        return {"least_squares": ps.least_squares(s.images, s.lights, s.mask).normals,
                "robust": ps.robust(s.images, s.lights, s.mask).normals}

    cases.append(("photometric ball", photometric))

    def voxels():
        sys.path.insert(0, str(HERE))
        from voxels import readme_box

        from stereodepth.mvs import read_scene
        from stereodepth.mvs.voxel_colouring import space_carving

        folder = data / "middlebury_mview" / "templeSparseRing"
        m = space_carving(read_scene(folder), readme_box(folder), voxel_size=0.004, background=20.0, max_rounds=1)
        return {"occupied": m.occupied, "coloured": m.coloured, "colours": m.colours, "carved": np.array(m.carved)}

    cases.append(("voxels temple 0.004", voxels))

    def mvs_fountain(scale=0.25):
        # multi-view PatchMatch (photometric and geometric pass) of fountain-P11's first view at scale 0.25
        from stereodepth.mvs import read_scene
        from stereodepth.mvs.patchmatch import PatchMatchParams, patchmatch_scene

        scene = read_scene(data / "mvs" / "strecha_fountain_P11").scaled(scale).with_depth_range(4.0, 14.0)
        r = patchmatch_scene(scene, PatchMatchParams(), views=[0])[0]
        return {"depth": r.depth, "normal": r.normal, "cost": r.cost}

    cases.append(("mvs fountain 0.25 view 0", mvs_fountain))

    def focus():
        from stereodepth.focus.dff import depth_from_focus
        from stereodepth.focus.lens import ThinLens
        from stereodepth.focus.render import render_focal_stack

        rng = np.random.default_rng(3)
        img = rng.uniform(0, 255, (96, 128)).astype(np.float32)
        depth = np.where(np.arange(128)[None, :] < 64, 1000.0, 1060.0) * np.ones((96, 1))
        s = np.linspace(950.0, 1100.0, 12)
        stack = render_focal_stack(img, depth, s, ThinLens(50.0, 1.4, 0.01))
        r = depth_from_focus(stack, s)
        return {"depth": r.depth, "confidence": r.confidence, "index": r.index, "aif": r.all_in_focus}

    cases.append(("depth from focus", focus))
    return cases


def worker(out: Path, data: Path, scenes: list[str], only: str | None, repeat: int) -> None:
    # with repeat > 0 the case is run 1 + repeat times and its time is the median of the warm runs (JIT excluded)
    arrays, times = {}, {}
    for name, thunk in _cases(data, scenes):
        if only and not any(o in name for o in only.split(",")):
            continue
        spent = []
        for _ in range(1 + repeat):
            t0 = time.perf_counter()
            result = thunk()
            spent.append(time.perf_counter() - t0)
        for key, value in result.items():
            arrays[f"{name}|{key}"] = np.asarray(value)
        times[name] = float(np.median(spent[1:])) if repeat else spent[0]
    np.savez(out, **arrays, __times__=np.array([f"{k}|{v}" for k, v in times.items()]))


def max_diff(a: np.ndarray, b: np.ndarray) -> float:
    if a.shape != b.shape:
        return float("inf")
    if a.dtype.kind in "biu":
        return float(np.abs(a.astype(np.int64) - b.astype(np.int64)).max(initial=0))
    na, nb = np.isnan(a), np.isnan(b)
    if (na != nb).any():
        return float("inf")
    x, y = a[~na].astype(np.float64), b[~nb].astype(np.float64)
    return float(np.where(x == y, 0.0, np.abs(x - y)).max(initial=0.0))  # equal infinities differ by 0


def run_side(src: Path, args, tmp: Path, tag: str) -> dict:
    out = tmp / f"{tag}.npz"
    env = dict(os.environ, PYTHONPATH=str(src), STEREODEPTH_NO_DAEMON="1")
    cmd = [sys.executable, __file__, "--worker", str(out), "--data", str(args.data), "--scenes", args.scenes,
           "--repeat", str(args.repeat)]
    if args.only:
        cmd += ["--only", args.only]
    subprocess.run(cmd, env=env, check=True)
    with np.load(out) as z:
        return {k: z[k] for k in z.files}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", type=Path, default=Path("/work/base"))
    ap.add_argument("--data", type=Path, default=Path(os.environ.get("STEREODEPTH_DATA", DEFAULT_DATA)))
    ap.add_argument("--scenes", default="ArtL,Teddy,Motorcycle")
    ap.add_argument("--only", help="run only the cases whose name contains one of these (comma-separated)")
    ap.add_argument("--repeat", type=int, default=0,
                    help="time warm runs: each case runs 1 + REPEAT times, the median of the last REPEAT is reported")
    ap.add_argument("--rounds", type=int, default=1, help="base / new subprocesses, alternated, this many times each")
    ap.add_argument("--worker", type=Path, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        worker(args.worker, args.data, args.scenes.split(","), args.only, args.repeat)
        return
    t_base, t_new = {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.rounds):  # alternated, so that both sides see the same load
            base = run_side(args.base / "src", args, Path(tmp), "base")
            new = run_side(HERE.parent / "src", args, Path(tmp), "new")
            for side, times in ((base, t_base), (new, t_new)):
                for s in side.pop("__times__"):
                    case, seconds = s.rsplit("|", 1)
                    times.setdefault(case, []).append(float(seconds))
    print("| case | output | max abs diff | base s | new s | new / base |\n|---|---|--:|--:|--:|--:|")
    worst = 0.0
    for key in sorted(set(base) | set(new)):
        case, out = key.split("|")
        d = max_diff(base[key], new[key]) if key in base and key in new else float("inf")
        worst = max(worst, d)
        tb, tn = np.median(t_base.get(case, [np.nan])), np.median(t_new.get(case, [np.nan]))
        print(f"| {case} | {out} | {d:g} | {tb:.2f} | {tn:.2f} | {tn / tb:.2f} |")
    what = f"median of {args.rounds} alternated rounds x {args.repeat} warm runs" if args.repeat else \
        "one run, JIT and loading included"
    print(f"\nlargest |diff| over all outputs: {worst:g}  (base {args.base}, new {HERE.parent}; times: {what}; "
          f"load average {os.getloadavg()[0]:.1f})")


if __name__ == "__main__":
    main()
