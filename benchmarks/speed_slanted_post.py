"""`slanted` split into its parts: the CPU seconds of PatchMatch's post-processing
(:func:`stereodepth.refine.patchmatch_refinement.refine_patchmatch`), of the ``accurate`` fallback match and of the
whole ``stereodepth.match(left, right, ndisp, preset="slanted", dense=True)``, for another source tree (default
/work/base4/src) beside this checkout, scene by scene in one run, alternating the two, on the MiddEval3-Q training
scenes; with bad-2 (all pixels with ground truth, clipped to [0, ndisp]) and whether the two disparity maps are
identical. Each worker is :func:`speed_slanted.worker` (kernels compiled on a small pair first, never timed).

    python benchmarks/speed_slanted_post.py [--data ../shared/data] [--scenes ArtL,Teddy] [--base /work/base4/src]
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

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import speed_slanted  # noqa: E402  (the worker and the data default of the whole-preset benchmark)


def worker(root: Path, scene: str, out: Path) -> None:
    """Time one scene as speed_slanted's worker does, the post-processing and the fallback apart (CPU s)."""
    import stereodepth.pipeline as pipeline
    import stereodepth.refine.patchmatch_refinement as refinement

    parts = {"post": 0.0, "fallback": 0.0}

    def timed(fn, key, only=None):
        def wrapped(*args, **kwargs):
            c0 = time.process_time()
            result = fn(*args, **kwargs)
            if only is None or only(kwargs):
                parts[key] = time.process_time() - c0  # the last call is the scene's (after the warm-ups)
                if key == "post":
                    np.save(out, result)
            return result
        return wrapped

    refinement.refine_patchmatch = timed(refinement.refine_patchmatch, "post")
    pipeline.match = timed(pipeline.match, "fallback", lambda kw: kw.get("preset") == "accurate")
    speed_slanted.worker(root, scene, 1, False)
    print(json.dumps(parts), flush=True)


def run_worker(src: Path, root: Path, scene: str, out: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(src), "STEREODEPTH_NO_DAEMON": "1"}
    cmd = [sys.executable, __file__, "--worker", scene, "--data", str(root.parent), "--out", str(out)]
    lines = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True).stdout.strip().splitlines()
    whole, parts = json.loads(lines[-2]), json.loads(lines[-1])
    disp = np.load(out)
    return {**whole, **parts, "disp": disp}


def _scenes(root: Path, wanted: list[str]) -> list[str]:
    # the MiddEval3-Q scene names under root, or the wanted subset of them; exits with a line on a bad one
    if not root.is_dir():
        sys.exit(f"MiddEval3-Q data not found at {root}; pass --data pointing to the shared/data folder")
    names = sorted(p.name for p in root.iterdir() if (p / "calib.txt").is_file())
    unknown = sorted(set(wanted) - set(names))
    if unknown:
        sys.exit(f"unknown scene(s) {', '.join(unknown)}; the scenes are {', '.join(names)}")
    return wanted or names


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=Path(os.environ.get("STEREODEPTH_DATA",
                                                                     speed_slanted.DEFAULT_DATA)))
    ap.add_argument("--scenes", default="", help="comma-separated subset (default: all 15)")
    ap.add_argument("--base", type=Path, default=Path("/work/base4/src"), help="source tree of the baseline")
    ap.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--out", type=Path, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    root = args.data / "middlebury2014_trainingQ"
    if args.worker is None:
        scenes = _scenes(root, [n for n in filter(None, args.scenes.split(","))])
    else:
        return worker(root, args.worker, args.out)
    import tempfile

    mine = HERE.parent / "src"
    rows = []
    print("| scene | base CPU s | new CPU s | base post | new post | post ratio | base fallback | new fallback "
          "| base bad-2 % | new bad-2 % | identical |\n|---|--:|--:|--:|--:|--:|--:|--:|--:|--:|:-:|", flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        for i, scene in enumerate(scenes):
            order = [("base", args.base), ("new", mine)][:: 1 if i % 2 == 0 else -1]  # alternate who goes first
            got = {key: run_worker(src, root, scene, Path(tmp) / f"{key}.npy") for key, src in order}
            b, n = got["base"], got["new"]
            same = bool(np.array_equal(b["disp"], n["disp"], equal_nan=True))
            rows.append((b, n, same))
            print(f"| {scene} | {b['cpu']:.1f} | {n['cpu']:.1f} | {b['post']:.2f} | {n['post']:.2f} | "
                  f"{b['post'] / n['post']:.2f}x | {b['fallback']:.2f} | {n['fallback']:.2f} | {b['bad2']:.2f} | "
                  f"{n['bad2']:.2f} | {'yes' if same else 'NO'} |", flush=True)
    total = {k: (sum(r[0][k] for r in rows), sum(r[1][k] for r in rows)) for k in ("cpu", "post", "fallback", "time")}
    print(f"| **total / mean** | {total['cpu'][0]:.1f} | {total['cpu'][1]:.1f} | {total['post'][0]:.2f} | "
          f"{total['post'][1]:.2f} | {total['post'][0] / total['post'][1]:.2f}x | {total['fallback'][0]:.2f} | "
          f"{total['fallback'][1]:.2f} | {np.mean([r[0]['bad2'] for r in rows]):.2f} | "
          f"{np.mean([r[1]['bad2'] for r in rows]):.2f} | {sum(r[2] for r in rows)}/{len(rows)} |")
    print(f"whole CPU s base / new {total['cpu'][0] / total['cpu'][1]:.3f}x (median per scene "
          f"{statistics.median(r[0]['cpu'] / r[1]['cpu'] for r in rows):.3f}x); wall s {total['time'][0]:.1f} / "
          f"{total['time'][1]:.1f}; {len(rows)} scenes; max_disparity = ndisp; {os.cpu_count()} CPUs; "
          f"load average {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
