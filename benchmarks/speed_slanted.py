"""`slanted`: today's main (a subprocess on another source tree, default /work/base/src) beside this checkout, scene
by scene in one run, alternating the two, on the MiddEval3-Q training scenes. Each scene is matched through
``stereodepth.match(left, right, ndisp - 1, preset="slanted", dense=True)`` (calib's ndisp counts the levels 0 ..
ndisp - 1; ``--ndisp-as-max`` passes ndisp itself) and scored by bad-2 over all pixels with ground truth, clipped
to [0, ndisp]. Each worker compiles its kernels on a small pair first, so no JIT compile is timed; ``default``'s
time (this checkout) is the reference.

    python benchmarks/speed_slanted.py [--data ../shared/data] [--scenes ArtL,Teddy] [--base /work/base/src]
    python benchmarks/speed_slanted.py --no-base --params "levels=3"   # the preset's optimizer with these changed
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
DEFAULT_DATA = HERE.parent.parent / "shared" / "data"


def worker(root: Path, scene: str, offset: int, with_default: bool, params: str = "") -> None:
    """Match one scene with the ``stereodepth`` on sys.path and print one JSON line (``params``: keyword
    arguments replacing the ``slanted`` preset's optimizer parameters, run through ``Pipeline.run``, which
    ``match`` calls)."""
    from stereodepth import Pipeline, match
    from stereodepth.datasets.middlebury2014 import iter_scenes
    from stereodepth.metrics import middlebury_metrics

    pipe = Pipeline.preset("slanted")
    pipe.optimizer.params.update(eval(f"dict({params})"))  # a benchmark's own command line
    warm = np.random.default_rng(0).integers(0, 255, (48, 96), dtype=np.uint8)
    match(np.roll(warm, 4, axis=1), warm, 16, preset="slanted", dense=True)
    pipe.run(np.roll(warm, 4, axis=1), warm, 16, dense=True)
    match(np.roll(warm, 4, axis=1), warm, 16, preset="default", dense=True)
    s = next(s for s in iter_scenes(root) if s.name == scene)
    ndisp = s.metadata["ndisp"]
    t0, c0 = time.perf_counter(), time.process_time()
    if params:
        disp = pipe.run(s.left, s.right, ndisp - 1 + offset, 0, dense=True)
    else:
        disp = match(s.left, s.right, ndisp - 1 + offset, 0, preset="slanted", dense=True)
    t_slanted, cpu = time.perf_counter() - t0, time.process_time() - c0
    bad2 = middlebury_metrics(disp, s.gt, mask=s.metadata["mask"], region="all", max_disparity=ndisp)["bad2"]
    t_default = float("nan")
    if with_default:
        t0 = time.perf_counter()
        match(s.left, s.right, ndisp - 1 + offset, 0, preset="default", dense=True)
        t_default = time.perf_counter() - t0
    print(json.dumps({"scene": scene, "time": t_slanted, "cpu": cpu, "bad2": bad2, "default": t_default}), flush=True)


def run_worker(src: Path, root: Path, scene: str, offset: int, with_default: bool, params: str = "") -> dict:
    env = {**os.environ, "PYTHONPATH": str(src), "STEREODEPTH_NO_DAEMON": "1"}
    cmd = [sys.executable, __file__, "--worker", scene, "--data", str(root.parent), "--offset", str(offset),
           "--params", params]
    if with_default:
        cmd.append("--with-default")
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=Path(os.environ.get("STEREODEPTH_DATA", DEFAULT_DATA)))
    ap.add_argument("--scenes", default="", help="comma-separated subset (default: all 15)")
    ap.add_argument("--base", type=Path, default=Path("/work/base/src"), help="source tree of today's main")
    ap.add_argument("--no-base", action="store_true", help="time this checkout only")
    ap.add_argument("--ndisp-as-max", action="store_true", help="max_disparity = ndisp instead of ndisp - 1")
    ap.add_argument("--params", default="", help="this checkout only: the slanted preset's optimizer parameters "
                    "replaced, e.g. 'levels=3' (the --base tree runs the preset as it is)")
    ap.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--offset", type=int, default=0, help=argparse.SUPPRESS)
    ap.add_argument("--with-default", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    root = args.data / "middlebury2014_trainingQ"
    if args.worker is not None:
        return worker(root, args.worker, args.offset, args.with_default, args.params)
    if not root.is_dir():
        sys.exit(f"MiddEval3-Q data not found at {root}; pass --data pointing to the shared/data folder")
    names = sorted(p.name for p in root.iterdir() if (p / "calib.txt").is_file())
    wanted = [n for n in filter(None, args.scenes.split(","))]
    unknown = sorted(set(wanted) - set(names))
    if unknown:
        sys.exit(f"unknown scene(s) {', '.join(unknown)}; the scenes are {', '.join(names)}")
    scenes = wanted or names
    offset = 1 if args.ndisp_as_max else 0
    mine = HERE.parent / "src"
    rows = []
    print("| scene | main s | new s | main / new | main / new CPU s | main bad-2 % | new bad-2 % | default s |\n"
          "|---|--:|--:|--:|--:|--:|--:|--:|", flush=True)
    for i, scene in enumerate(scenes):
        base = None
        if not args.no_base and i % 2 == 0:  # alternate which tree goes first
            base = run_worker(args.base, root, scene, offset, False)
        new = run_worker(mine, root, scene, offset, True, args.params)
        if not args.no_base and base is None:
            base = run_worker(args.base, root, scene, offset, False)
        base = base or {"time": float("nan"), "cpu": float("nan"), "bad2": float("nan")}
        rows.append((scene, base, new))
        print(f"| {scene} | {base['time']:.1f} | {new['time']:.1f} | {base['time'] / new['time']:.2f}x | "
              f"{base['cpu'] / new['cpu']:.2f}x | "
              f"{base['bad2']:.2f} | {new['bad2']:.2f} | {new['default']:.2f} |", flush=True)
    tb, tn = sum(r[1]["time"] for r in rows), sum(r[2]["time"] for r in rows)
    ratio = statistics.median(r[1]["time"] / r[2]["time"] for r in rows)
    cpu = statistics.median(r[1]["cpu"] / r[2]["cpu"] for r in rows)
    print(f"| **total / mean** | {tb:.1f} | {tn:.1f} | {tb / tn:.2f}x (median per scene {ratio:.2f}x) | "
          f"median {cpu:.2f}x | "
          f"{np.mean([r[1]['bad2'] for r in rows]):.2f} | {np.mean([r[2]['bad2'] for r in rows]):.2f} | "
          f"{sum(r[2]['default'] for r in rows):.2f} |")
    print(f"{len(rows)} scenes; max_disparity = ndisp{' ' if offset else ' - 1'}; {os.cpu_count()} CPUs; "
          f"load average {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
