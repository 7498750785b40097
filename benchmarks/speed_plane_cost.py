"""`slanted`'s plane cost per window sample: the full cost (no early exit) of one fixed plane at every pixel of a
MiddEval3-Q scene, one thread, CPU seconds, with the preset's window (radius 14, stride 2, census alone). This tree
with its census Hamming tables (``table``) and without (``codes``: the three codes and two popcounts a sample), and
a base tree (a subprocess, default /work/base3/src) beside them; ns per sample and cycles at ``--ghz``.

    python benchmarks/speed_plane_cost.py [--data ../shared/data] [--scenes ArtL,Teddy] [--base /work/base3/src]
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
DEFAULT_DATA = HERE.parent.parent / "shared" / "data"
PLANES = ((0.0, 0.0, 0.5), (0.08, -0.05, 0.4), (-0.2, 0.1, 0.6))  # (a, b, c as a share of the range at the centre)


def worker(root: Path, scene: str, repeat: int) -> None:
    """Time the plane costs with the ``stereodepth`` on sys.path and print one JSON line."""
    import numba
    import numpy as np

    from stereodepth.datasets.middlebury2014 import iter_scenes
    from stereodepth.optimize import patchmatch_kernels as kernels
    from stereodepth.optimize.patchmatch_stereo import plane_views, weight_table

    numba.set_num_threads(1)
    s = next(s for s in iter_scenes(root) if s.name == scene)
    d_hi = float(s.metadata["ndisp"] - 1)
    radius, stride = 14, 2
    prm = kernels.KernelParams(0.0, d_hi, 0.6, radius, stride, 0.9, 10.0, 2.0, 0.0, 1.0, 0, 0.1, 1.0, 1)
    views = plane_views(s.left, s.right, radius, stride, "support", 1.0)
    variants = {"codes": views}
    if hasattr(kernels, "with_hamming"):
        variants["table"] = kernels.with_hamming(views, prm)
    lut = weight_table(20.0)
    h, w = s.left.shape[:2]
    iy = np.arange(h)[:, None] + np.arange(-radius, radius + 1, stride)[None, :]
    ix = np.arange(w)[:, None] + np.arange(-radius, radius + 1, stride)[None, :]
    samples = int(((iy >= 0) & (iy < h)).sum()) * int(((ix >= 0) & (ix < w)).sum())
    out = {"scene": scene, "samples": samples}
    for name, vs in variants.items():
        times, sums = [], []
        for a, b, share in PLANES:
            planes = np.empty((h, w, 3), np.float64)
            planes[:, :, 0], planes[:, :, 1] = a, b
            planes[:, :, 2] = share * d_hi - a * (w / 2) - b * (h / 2)
            cost = np.empty((h, w), np.float32)
            kernels.score_planes(planes[:8, :8].copy(), cost[:8, :8].copy(), vs[0], vs[1], prm, lut)  # compile
            best = float("inf")
            for _ in range(repeat):
                c0 = time.process_time()
                kernels.score_planes(planes, cost, vs[0], vs[1], prm, lut)
                best = min(best, time.process_time() - c0)
            times.append(best)
            sums.append(float(cost.astype(np.float64).sum()))
        out[name] = {"cpu": sum(times), "checksum": sums}
    print(json.dumps(out), flush=True)


def run_worker(src: Path, root: Path, scene: str, repeat: int) -> dict:
    env = {**os.environ, "PYTHONPATH": str(src), "STEREODEPTH_NO_DAEMON": "1", "NUMBA_NUM_THREADS": "1"}
    cmd = [sys.executable, __file__, "--worker", scene, "--data", str(root.parent), "--repeat", str(repeat)]
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=Path(os.environ.get("STEREODEPTH_DATA", DEFAULT_DATA)))
    ap.add_argument("--scenes", default="ArtL,Teddy", help="comma-separated MiddEval3-Q scenes")
    ap.add_argument("--base", type=Path, default=Path("/work/base3/src"), help="source tree to compare with")
    ap.add_argument("--repeat", type=int, default=3, help="timed runs per plane (the fastest counts)")
    ap.add_argument("--ghz", type=float, default=2.45, help="clock for the cycles column")
    ap.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    root = args.data / "middlebury2014_trainingQ"
    if args.worker is not None:
        return worker(root, args.worker, args.repeat)
    if not root.is_dir():
        sys.exit(f"MiddEval3-Q data not found at {root}; pass --data pointing to the shared/data folder")
    print("| scene | samples / plane | base ns/sample | codes ns/sample | table ns/sample | table cycles/sample | "
          "base / table | same costs |\n|---|--:|--:|--:|--:|--:|--:|---|", flush=True)
    ratios = []
    for i, scene in enumerate(filter(None, args.scenes.split(","))):
        order = (args.base, HERE.parent / "src") if i % 2 == 0 else (HERE.parent / "src", args.base)
        res = {str(src): run_worker(src, root, scene, args.repeat) for src in order}
        base, new = res[str(args.base)], res[str(HERE.parent / "src")]
        n = new["samples"] * len(PLANES)
        ns = {k: 1e9 * v["cpu"] / n for k, v in (("base", base["codes"]), ("codes", new["codes"]),
                                                  ("table", new["table"]))}
        same = base["codes"]["checksum"] == new["table"]["checksum"] == new["codes"]["checksum"]
        ratios.append(ns["base"] / ns["table"])
        print(f"| {scene} | {new['samples']} | {ns['base']:.2f} | {ns['codes']:.2f} | {ns['table']:.2f} | "
              f"{ns['table'] * args.ghz:.1f} | {ratios[-1]:.2f}x | {'yes' if same else 'NO'} |", flush=True)
    print(f"median base / table {statistics.median(ratios):.2f}x; {len(PLANES)} planes, 1 thread, CPU s; "
          f"load average {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
