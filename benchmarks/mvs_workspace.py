"""The MVS workspace on Strecha fountain-P11 (../shared/data): a run killed mid-way and rerun, against an
uninterrupted one, and the peak memory of a run under --memory-budget.

Parts (each runs `stereodepth mvs` or the job function in a child process, so that the child's peak RSS is its
own, read with os.wait4):
* ``resume``: an uninterrupted `stereodepth mvs --scale S` (wall time T), then a second run into another folder
  that is sent SIGTERM once ``--kill-after`` of its 22 view passes (11 photometric, 11 geometric) are written, then
  the rerun of that folder (wall time T_r); prints T, T_r, T_r/T and whether every depth and normal file is
  byte-identical to the uninterrupted run's.
* ``rss``: PatchMatch and fusion (mvs.run.compute into a workspace) at ``--scale`` under ``--memory-budget``;
  prints the peak RSS. ``--iterations`` lowers the photometric iterations to save time: the per-view arrays are
  allocated before the iterations, so the peak does not depend on their number. ``--views N`` runs the N middle
  views only (a subset, for a full-size figure on a busy machine: the cache then holds N views' arrays, not 11).

Usage: PYTHONPATH=src python benchmarks/mvs_workspace.py --part resume --scale 0.25
       PYTHONPATH=src python benchmarks/mvs_workspace.py --part rss --scale 1 --memory-budget 2GB --iterations 1
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

DATA = (Path(os.environ.get("STEREODEPTH_DATA", Path(__file__).resolve().parents[1] / ".." / "shared" / "data"))
        / "mvs" / "strecha_fountain_P11")


def _child(cmd: list[str]) -> tuple[int, float, float]:
    """Run ``cmd``; return (exit code, wall seconds, peak RSS in MB). Its CPU seconds go to ``CPU[-1]``."""
    env = {**os.environ, "STEREODEPTH_NO_DAEMON": "1"}
    t = time.perf_counter()
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)
    CPU.append(usage.ru_utime + usage.ru_stime)
    return os.waitstatus_to_exitcode(status), time.perf_counter() - t, usage.ru_maxrss / 1024


CPU: list[float] = []


def _done(out: Path) -> int:
    """Per-view results finished so far: first-pass maps plus final views."""
    return len(list(out.glob(".work/first/*.npz"))) + len(list(out.glob(".work/final/*.json")))


def _killed(cmd: list[str], out: Path, units: int) -> int:
    """Run ``cmd`` and SIGTERM it once ``units`` per-view results are written."""
    env = {**os.environ, "STEREODEPTH_NO_DAEMON": "1"}
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL)
    while proc.poll() is None and _done(out) < units:
        time.sleep(0.2)
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
    proc.wait()
    return proc.returncode


def _maps(out: Path) -> dict:
    return {p.relative_to(out).as_posix(): p.read_bytes() for sub in ("depth", "normal")
            for p in sorted((out / sub).iterdir())}


def resume(args) -> None:
    tmp = Path(tempfile.mkdtemp(prefix="mvs-workspace-"))
    try:
        base = [sys.executable, "-m", "stereodepth", "mvs", str(args.data), "--scale", str(args.scale)]
        code, cold, _ = _child(base + ["-o", str(tmp / "cold")])
        assert code == 0, "the uninterrupted run failed"
        cold_cpu = CPU[-1]
        rows = []
        # "warm": the feature points that set the depth range are already in OUT/.work (as in a rerun), so T and
        # T_r time the dense stage, fusion and the outputs only
        for warm in (True,) if args.warm_only else (False, True):
            whole, killed = tmp / f"whole-{warm}", tmp / f"killed-{warm}"
            for folder in (whole, killed):
                if warm:
                    (folder / ".work").mkdir(parents=True)
                    shutil.copy(tmp / "cold" / ".work" / "sparse.npz", folder / ".work" / "sparse.npz")
            t, t_cpu = cold, cold_cpu
            if warm:
                code, t, _ = _child(base + ["-o", str(whole)])
                assert code == 0, "the uninterrupted run failed"
                t_cpu = CPU[-1]
            else:
                whole = tmp / "cold"
            code = _killed(base + ["-o", str(killed)], killed, args.kill_after)
            done = len(list(killed.glob(".work/final/*.json")))
            first = len(list(killed.glob(".work/first/*.npz")))
            code2, rerun, _ = _child(base + ["-o", str(killed)])
            assert code2 == 0, "the rerun failed"
            rows.append((warm, t, code, first, done, rerun, _maps(whole) == _maps(killed), t_cpu, CPU[-1]))
        print("| scale | feature points cached | uninterrupted T (s) | killed (exit) | view passes written at the kill "
              "(photometric, geometric) | rerun T_r (s) | T_r / T | CPU s, uninterrupted and rerun | CPU ratio "
              "| maps byte-identical |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        for warm, t, code, first, done, rerun, same, t_cpu, r_cpu in rows:
            print(f"| {args.scale} | {'yes' if warm else 'no'} | {t:.1f} | after {args.kill_after} of 22 ({code}) "
                  f"| {first}, {done} | {rerun:.1f} | {rerun / t:.2f} | {t_cpu:.0f}, {r_cpu:.0f} "
                  f"| {r_cpu / t_cpu:.2f} | {same} |")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def rss(args) -> None:
    tmp = Path(tempfile.mkdtemp(prefix="mvs-rss-"))
    try:
        code = (f"from dataclasses import replace\n"
                f"from stereodepth.mvs import read_scene\n"
                f"from stereodepth.mvs.run import compute, write_outputs\n"
                f"from stereodepth.cli.common import parse_size\n"
                f"from stereodepth.mvs.sparse import with_sparse_points\n"
                f"s = read_scene({str(args.data)!r})\n"
                f"k = {args.views}; a = (len(s.views) - k) // 2\n"
                f"s = replace(s, views=s.views[a:a + k])\n"
                f"s = (s if s.points is not None else with_sparse_points(s)).scaled({args.scale})\n"
                f"r = compute(s, 'patchmatch', 4, None, 3, out={str(tmp / 'out')!r}, "
                f"memory_budget=parse_size({args.memory_budget!r}, 'budget'), iterations={args.iterations})\n"
                f"write_outputs(s, r, {str(tmp / 'out')!r})\n"
                f"open({str(tmp / 'cache.txt')!r}, 'w').write(str(r.store.cache.peak))\n")
        status, wall, peak = _child([sys.executable, "-c", code])
        assert status == 0, "the run failed"
        w, h = 1536 * args.scale, 1024 * args.scale
        cache = int((tmp / "cache.txt").read_text()) / 2 ** 20
        print("| size | views | --memory-budget | photometric iterations | peak RSS (MB) | cache peak (MB) "
              "| wall (s) | CPU (s) |")
        print("|---|---|---|---|---|---|---|---|")
        print(f"| {w:.0f}x{h:.0f} | {args.views} | {args.memory_budget} | {args.iterations} | {peak:.0f} | {cache:.0f} "
              f"| {wall:.0f} | {CPU[-1]:.0f} |")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--part", choices=("resume", "rss"), required=True)
    ap.add_argument("--data", type=Path, default=DATA)
    ap.add_argument("--scale", type=float, default=0.5)
    ap.add_argument("--kill-after", type=int, default=6, help="kill once this many of the 2 x 11 view passes "
                    "(11 photometric first, then 11 geometric) are written (6: about half the dense work)")
    ap.add_argument("--warm-only", action="store_true", help="--part resume: only the row with the feature points "
                    "cached (the dense stage alone; half the runs)")
    ap.add_argument("--memory-budget", default="2GB")
    ap.add_argument("--iterations", type=int, default=4)
    ap.add_argument("--views", type=int, default=11, help="--part rss: the N middle views only")
    args = ap.parse_args()
    if not args.data.is_dir():
        sys.exit(f"fountain-P11 not found at {args.data}")
    (resume if args.part == "resume" else rss)(args)


if __name__ == "__main__":
    main()
