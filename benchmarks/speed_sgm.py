"""`default`'s stages and its SGM, this tree beside a baseline tree, same pixels (issue 25 item 5).

Two parts, each run in fresh processes that alternate the baseline (``--base``, e.g. today's main) and this tree:

- ``stages``: one 640x480 crop of Motorcycle (MiddEval3-Q, the video benchmark's first frame, -D 69), Numba on one
  thread as in the video loop: CPU seconds per frame of each stage of ``Pipeline.preset("default").run`` (the stage
  functions wrapped with a CPU clock), the median over ``--repeats`` processes of the mean of 5 warm frames;
- ``scenes``: the whole `default` match (``match(..., preset="default")``) on full MiddEval3-Q training scenes with
  Numba's default threads: process CPU seconds and wall seconds of one warm call, medians over ``--repeats``.

Both parts compare the disparities of the two trees bit for bit (``same pixels``). The machine may be shared: the
ratios of CPU seconds measured in alternation are the figures to read.

    python benchmarks/speed_sgm.py [--data ../shared/data] [--base /work/base2/src] [--repeats 3]
        [--scenes Motorcycle,Adirondack]
"""

from __future__ import annotations

import argparse
import functools
import importlib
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
#: (module, function, label) of the stages timed in ``stages``; the rest of the match is "other".
STAGES = [("stereodepth.cost.census", "census_transform", "census codes"),
          ("stereodepth.optimize.sgm", "semi_global_matching", "SGM: 8 paths + winners"),
          ("stereodepth.refine.chain", "left_right_check", "left-right check"),
          ("stereodepth.refine.chain", "refine_subpixel", "sub-pixel"),
          ("stereodepth.refine.chain", "median_filter", "median 5x5"),
          ("stereodepth.refine.chain", "remove_speckles", "speckles")]
OTHER = "other (Hamming volume, out-of-view cost, gray, fill)"


def _crop(data: Path):
    from stereodepth.datasets import middlebury2014

    s = middlebury2014.load_scene(data / "middlebury2014_trainingQ" / "Motorcycle")
    y0 = (s.left.shape[0] - 480) // 2
    return (np.ascontiguousarray(s.left[y0:y0 + 480, :640]), np.ascontiguousarray(s.right[y0:y0 + 480, :640]),
            int(s.max_disparity))


def worker_stages(data: Path, out: Path) -> None:
    import numba

    import stereodepth

    numba.set_num_threads(1)
    spent = dict.fromkeys([label for _, _, label in STAGES], 0.0)
    for module, name, label in STAGES:
        mod = importlib.import_module(module)
        f = getattr(mod, name)

        def timed(*a, _f=f, _label=label, **k):
            c = time.process_time()
            try:
                return _f(*a, **k)
            finally:
                spent[_label] += time.process_time() - c

        setattr(mod, name, functools.wraps(f)(timed))
    left, right, max_d = _crop(data)
    pipe = stereodepth.Pipeline.preset("default")
    disp = pipe.run(left, right, max_d)
    for k in spent:
        spent[k] = 0.0
    frames = 5
    c0 = time.process_time()
    for _ in range(frames):
        pipe.run(left, right, max_d)
    total = (time.process_time() - c0) / frames
    row = {k: v / frames for k, v in spent.items()}
    row[OTHER] = total - sum(row.values())
    row["total"] = total
    np.save(out, disp)
    print(json.dumps(row), flush=True)


def worker_scene(data: Path, scene: str, out: Path) -> None:
    import stereodepth
    from stereodepth.datasets import middlebury2014

    s = middlebury2014.load_scene(data / "middlebury2014_trainingQ" / scene)
    stereodepth.match(s.left, s.right, max_disparity=int(s.max_disparity), preset="default")
    c0, t0 = time.process_time(), time.perf_counter()
    disp = stereodepth.match(s.left, s.right, max_disparity=int(s.max_disparity), preset="default")
    row = {"cpu_s": time.process_time() - c0, "wall_s": time.perf_counter() - t0, "shape": list(disp.shape)}
    np.save(out, disp)
    print(json.dumps(row), flush=True)


def _run(src: str, args: list[str]) -> dict:
    env = {**os.environ, "PYTHONPATH": src, "STEREODEPTH_NO_DAEMON": "1"}
    res = subprocess.run([sys.executable, str(HERE), *args], env=env, capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(res.stderr[-2000:])
    return json.loads(res.stdout.strip().splitlines()[-1])


def _same(a: Path, b: Path) -> str:
    x, y = np.load(a), np.load(b)
    return f"{100.0 * np.mean((x == y) | (np.isnan(x) & np.isnan(y))):.3f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA)
    ap.add_argument("--base", default="/work/base2/src")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--scenes", default="Motorcycle,Adirondack")
    ap.add_argument("--parts", default="stages,scenes")
    ap.add_argument("--worker", choices=["stages", "scene"], help=argparse.SUPPRESS)
    ap.add_argument("--scene", help=argparse.SUPPRESS)
    ap.add_argument("--out", type=Path, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker == "stages":
        worker_stages(args.data, args.out)
        return
    if args.worker == "scene":
        worker_scene(args.data, args.scene, args.out)
        return
    trees = {"base": args.base, "new": str(HERE.parents[1] / "src")}
    parts = args.parts.split(",")
    with tempfile.TemporaryDirectory(prefix="speed_sgm.") as tmp:
        tmp = Path(tmp)
        if "stages" in parts:
            rows = {k: [] for k in trees}
            for _ in range(args.repeats):
                for k, src in trees.items():
                    rows[k].append(_run(src, ["--worker", "stages", "--data", str(args.data),
                                              "--out", str(tmp / f"stages-{k}.npy")]))
                    print(k, json.dumps(rows[k][-1]), flush=True)
            labels = [label for _, _, label in STAGES] + [OTHER, "total"]
            med = {k: {lab: statistics.median(r[lab] for r in rows[k]) for lab in labels} for k in trees}
            print(f"\n640x480 Motorcycle crop, -D 69, `default`, 1 Numba thread: CPU ms per frame, medians of "
                  f"{args.repeats} processes (5 warm frames each); same pixels "
                  f"{_same(tmp / 'stages-base.npy', tmp / 'stages-new.npy')} %")
            print("| stage | base ms | new ms | base / new |\n|---|--:|--:|--:|")
            for lab in labels:
                b, n = 1e3 * med["base"][lab], 1e3 * med["new"][lab]
                print(f"| {lab} | {b:.1f} | {n:.1f} | {b / n:.2f} |")
        if "scenes" in parts:
            print("\n| scene | size | base CPU s | new CPU s | base / new CPU | base / new wall | same pixels % |"
                  "\n|---|---|--:|--:|--:|--:|--:|")
            for scene in args.scenes.split(","):
                rows = {k: [] for k in trees}
                for _ in range(args.repeats):
                    for k, src in trees.items():
                        rows[k].append(_run(src, ["--worker", "scene", "--scene", scene, "--data", str(args.data),
                                                  "--out", str(tmp / f"{scene}-{k}.npy")]))
                cpu = {k: statistics.median(r["cpu_s"] for r in rows[k]) for k in trees}
                wall = {k: statistics.median(r["wall_s"] for r in rows[k]) for k in trees}
                h, w = rows["new"][0]["shape"]
                print(f"| {scene} | {w}x{h} | {cpu['base']:.3f} | {cpu['new']:.3f} | {cpu['base'] / cpu['new']:.2f} "
                      f"| {wall['base'] / wall['new']:.2f} | {_same(tmp / f'{scene}-base.npy', tmp / f'{scene}-new.npy')} |",
                      flush=True)


if __name__ == "__main__":
    main()
