"""Speed of multi-view PatchMatch (`stereodepth mvs`'s default method) against another checkout, with the accuracy
beside it: fountain-P11 (11 views, 4 sources each, the package's defaults), photometric pass, geometric pass and
fusion timed apart, scored as benchmarks/mvs.py does (share of the triangulated SIFT points whose depth is within
1 %). Each run is its own process; runs of the two checkouts alternate, and the table gives medians.

Usage: python benchmarks/speed_mvs.py --scale 0.25 [--base /work/base] [--repeats 1] [--params '{"levels": 1}']
       (--params: PatchMatchParams fields for this tree's runs only; "coarse" is the time of the coarser levels
       of a coarse-to-fine run, "photometric" and "geometric" those of the finest level)
       (--worker SRC: one run of the checkout whose src/ is SRC, printed as JSON; used by the parent)
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def worker(scale: float, data: Path, params: dict) -> dict:
    import numpy as np

    sys.path.insert(0, str(HERE))
    from mvs import feature_agreement  # the scorer of benchmarks/mvs.py

    from stereodepth.mvs import read_scene
    from stereodepth.mvs.fusion import fuse
    from stereodepth.mvs.patchmatch import PatchMatchParams, patchmatch_scene
    from stereodepth.mvs.sparse import triangulate_features

    full = read_scene(data / "mvs" / "strecha_fountain_P11")
    obs = triangulate_features(full)
    scene = full.scaled(scale)
    z = np.concatenate([scene.views[i].project(obs.points[obs.view == i])[1] for i in range(len(scene))])
    near, far = np.percentile(z, [0.5, 99.5])
    scene = scene.with_depth_range(near * 0.9, far * 1.1)
    stages = {"photometric": 0.0, "geometric": 0.0, "coarse photometric": 0.0, "coarse geometric": 0.0}
    last = [time.perf_counter()]

    def progress(stage, _i):
        now = time.perf_counter()
        stages[stage] = stages.get(stage, 0.0) + now - last[0]
        last[0] = now

    t0, c0 = time.perf_counter(), time.process_time()
    last[0] = t0
    res = patchmatch_scene(scene, PatchMatchParams(**params), progress=progress)
    t1 = time.perf_counter()
    cloud = fuse(scene, {i: r.depth for i, r in res.items()}, {i: r.normal for i, r in res.items()}, min_views=3)
    t2, c2 = time.perf_counter(), time.process_time()
    _, share, n = feature_agreement(scene, obs, {i: r.depth for i, r in res.items()}, scale)
    return {"wall_s": t2 - t0, "photometric_s": stages["photometric"], "geometric_s": stages["geometric"],
            "coarse_s": stages["coarse photometric"] + stages["coarse geometric"],
            "fusion_s": t2 - t1, "cpu_s": c2 - c0, "within_1pct": share, "points": n, "fused": len(cloud),
            "size": "x".join(map(str, scene.views[0].size))}


def run(src: Path, scale: float, data: Path, params: str = "{}") -> dict:
    env = dict(os.environ, PYTHONPATH=str(src), STEREODEPTH_NO_DAEMON="1")
    out = subprocess.run([sys.executable, __file__, "--worker", str(src), "--scale", str(scale), "--data", str(data),
                          "--params", params], env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scale", type=float, default=0.25)
    ap.add_argument("--base", type=Path, default=Path("/work/base"), help="the checkout to compare with")
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--data", type=Path, default=HERE.parent / ".." / "shared" / "data")
    ap.add_argument("--params", default="{}", help="PatchMatchParams fields (JSON) for this tree's runs")
    ap.add_argument("--no-base", action="store_true", help="run this tree only")
    ap.add_argument("--worker", type=Path, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker is not None:
        print(json.dumps(worker(args.scale, args.data.resolve(), json.loads(args.params))))
        return
    codes = {"base": args.base.resolve() / "src", "new": HERE.parent / "src"}
    if args.no_base:
        codes.pop("base")
    params = {"base": "{}", "new": args.params}
    for name, src in codes.items():  # compile (or load) each checkout's kernels outside the timed runs
        run(src, 0.05, args.data, params[name])
    runs: dict = {k: [] for k in codes}
    for _ in range(args.repeats):
        for name, src in codes.items():
            runs[name].append(run(src, args.scale, args.data, params[name]))
            print(f"{name}: {json.dumps(runs[name][-1])}", file=sys.stderr, flush=True)
    cols = ["wall_s", "coarse_s", "photometric_s", "geometric_s", "fusion_s", "cpu_s"]
    med = {k: {c: statistics.median(r.get(c, 0.0) for r in v) for c in cols + ["within_1pct"]}
           for k, v in runs.items()}
    size = runs["new"][0]["size"]
    ref = med.get("base", med["new"])
    print(f"fountain-P11 {size}, {args.repeats} run(s) each, medians (s); new: {args.params}\n")
    print("| code | wall | coarse | photometric | geometric | fusion | CPU | within 1 % | wall, CPU vs base |")
    print("|---|--:|--:|--:|--:|--:|--:|--:|--:|")
    for k in codes:
        m = med[k]
        print(f"| {k} | {m['wall_s']:.1f} | {m['coarse_s']:.1f} | {m['photometric_s']:.1f} | {m['geometric_s']:.1f} | "
              f"{m['fusion_s']:.1f} | {m['cpu_s']:.1f} | {100 * m['within_1pct']:.2f} % | "
              f"{ref['wall_s'] / m['wall_s']:.2f}x, {ref['cpu_s'] / m['cpu_s']:.2f}x |")


if __name__ == "__main__":
    main()
