"""PSMNet float32 on CPU, whole process: the public code's computation, today's main, this tree; D1 beside the time.

Each run is a fresh Python process that imports the package, loads the registered ``psmnet-kitti2015`` checkpoint
(``stereodepth weights fetch psmnet-kitti2015``; STEREODEPTH_CACHE is passed on), matches KITTI 2012 000070 (the
colour pair, 192 levels) and scores D1-all / D1-noc. Three kinds, alternated run by run:

- ``reference``: the public PSMNet code's computation (cost volume filled in a Python loop over the 48 levels,
  batch norms unfolded, the whole 192 x H x W volume upsampled at once), as in RESULTS.md's "Learned stereo"
  section: our module with ``prepare=False, volume="loop", band=None``, run from the baseline tree;
- ``main``: ``match_network(..., precision="float32")`` of the baseline tree (PYTHONPATH=/work/base/src);
- ``new``: the same call on this tree (oneDNN fused primitives, channels-last layouts).

Times: wall seconds of the whole process (start to exit: imports, checkpoint, matching) and its CPU seconds
(getrusage of the child), medians over ``--repeats``. torch threads = ``--threads``.

    python benchmarks/speed_psmnet.py [--data ../shared/data] [--repeats 3] [--base /work/base/src] [--threads 2]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve()
DEFAULT_DATA = HERE.parents[1] / ".." / "shared" / "data"


def worker(kind: str, data: Path, threads: int) -> None:
    """One end-to-end run in this process; prints one JSON line (D1-all, D1-noc, matching seconds)."""
    t_start = time.perf_counter()
    import torch

    from stereodepth.datasets.kitti import load_frame
    from stereodepth.learned.network_method import load_network, match_network
    from stereodepth.metrics import kitti_d1

    torch.set_num_threads(threads)
    sample = load_frame(data / "kitti2012" / "000070", "000070", color=True)
    if kind == "reference":
        model = load_network("psmnet", "psmnet-kitti2015", prepare=False)
        model.volume, model.band = "loop", None
    else:
        model = load_network("psmnet", "psmnet-kitti2015", precision="float32")
    t0 = time.perf_counter()
    disp = match_network(sample.left, sample.right, "psmnet", 191, model=model)
    match_s = time.perf_counter() - t0
    gt = sample.metadata["gt_by_region"]
    print(json.dumps({"kind": kind, "d1_all": float(kitti_d1(disp, gt["all"])["d1_all_all"]),
                      "d1_noc": float(kitti_d1(disp, gt["nonocc"])["d1_all_all"]), "match_s": match_s,
                      "in_process_s": time.perf_counter() - t_start}), flush=True)


def run_once(kind: str, data: Path, threads: int, base: str) -> dict:
    src = base if kind in ("reference", "main") else str(HERE.parents[1] / "src")
    env = {**os.environ, "PYTHONPATH": src, "OMP_NUM_THREADS": str(threads), "STEREODEPTH_NO_DAEMON": "1"}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, str(HERE), "--worker", kind, "--data", str(data), "--threads",
                          str(threads)], env=env, capture_output=True, text=True, check=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    row = json.loads(out.stdout.strip().splitlines()[-1])
    row.update(wall_s=wall, cpu_s=(after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime))
    return row


def table(rows: list[dict]) -> str:
    kinds = ["reference", "main", "new"]
    med = {k: {f: statistics.median(r[f] for r in rows if r["kind"] == k) for f in ("wall_s", "cpu_s", "match_s")}
           for k in kinds}
    labels = {"reference": "public code's computation (loop volume, unfolded BN, whole-volume upsampling)",
              "main": "today's main, float32", "new": "this tree, float32 (oneDNN fused, channels-last)"}
    lines = ["| run | D1-all % | D1-noc % | process wall s | process CPU s | matching wall s | wall vs reference "
             "| CPU vs reference |", "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for k in kinds:
        r = next(r for r in rows if r["kind"] == k)
        lines.append(f"| {labels[k]} | {r['d1_all']:.3f} | {r['d1_noc']:.3f} | {med[k]['wall_s']:.1f} | "
                     f"{med[k]['cpu_s']:.1f} | {med[k]['match_s']:.1f} | "
                     f"{med[k]['wall_s'] / med['reference']['wall_s']:.2f} | "
                     f"{med[k]['cpu_s'] / med['reference']['cpu_s']:.2f} |")
    n = len(rows) // len(kinds)
    return "\n".join(lines) + f"\n\nmedians of {n} alternated runs per kind"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--base", default="/work/base/src", help="src folder of the baseline tree")
    ap.add_argument("--worker", choices=["reference", "main", "new"], help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        worker(args.worker, args.data, args.threads)
        return
    rows = []
    for _ in range(args.repeats):
        for kind in ("reference", "main", "new"):
            rows.append(run_once(kind, args.data, args.threads, args.base))
            print(json.dumps(rows[-1]), flush=True)
    print(table(rows))


if __name__ == "__main__":
    main()
