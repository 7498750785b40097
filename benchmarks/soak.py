"""Soak test, outside CI: the daemon under many mixed commands from concurrent clients, and `batch` with its
workers killed on a timer. Everything goes through the command line (``stereodepth daemon start|stop``, plain
``stereodepth match`` calls routed to the daemon by ``STEREODEPTH_DAEMON_SOCKET``, ``stereodepth batch``), in a
private temporary folder that is removed afterwards.

Daemon phase: ``--commands`` N commands (default 1000) from ``--clients`` (4) threads, a fixed mix of good matches
(two presets, with and without ``--viz``), bad input (a missing file, a bad ``-D``; exit 2, nothing written) and
``--help``. Checked: every exit code, every good command's output present once and readable, no output from a bad
one, no file nobody asked for; the daemon's RSS sampled every 0.2 s, "flat" when the median of the last tenth of
the run is within 10 % of the median of the second tenth (the first is warm-up).

Batch phase: ``--pairs`` M synthetic pairs (default 500) of ``--pair-size`` (360x480, so that each takes about a
second with the ``default`` preset and ``-D 64``, and 500 of them several minutes: kills at 30 s must land) in
left/ + right/, ``batch --workers 2``, one worker process SIGKILLed every ``--kill-every`` seconds (30). Checked:
the exit code (0), one manifest record per pair, all ``done``, one readable output per pair, nothing else, at least
3 kills (else the run was too short to show anything); the RSS of the batch process (scheduler and nannies; the
workers restart, so their RSS is only reported as a peak). A batch still running after ``--batch-timeout`` s is
stopped (SIGTERM) and reported as a hang.

    python benchmarks/soak.py                                  # full size: 1000 commands, 500 pairs
    python benchmarks/soak.py --commands 60 --pairs 40 --kill-every 10 --pair-size 120x160   # a small trial
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import psutil

from stereodepth.io import read_pfm, write_image

SIZE = (40, 56)  # the daemon's pair: small, the daemon phase is about the plumbing, not the matching
BATCH_SIZE = (360, 480)
BATCH_DISPARITIES = 64


def _pair(folder: Path, name: str, seed: int, size: tuple[int, int] = SIZE) -> tuple[Path, Path]:
    rng = np.random.default_rng(seed)
    h, w = size
    texture = rng.integers(0, 256, (h, w + 8), dtype=np.uint8)
    shift = 3 + seed % 4
    left, right = folder / "left" / f"{name}.png", folder / "right" / f"{name}.png"
    left.parent.mkdir(parents=True, exist_ok=True)
    right.parent.mkdir(parents=True, exist_ok=True)
    write_image(left, texture[:, 8:])
    write_image(right, texture[:, 8 - shift:w + 8 - shift])
    return left, right


class RssSampler(threading.Thread):
    """Samples the resident set of a process (and, with ``tree=True``, its children) every ``period`` s."""

    def __init__(self, pid: int, tree: bool = False, period: float = 0.2):
        super().__init__(daemon=True)
        self.pid, self.tree, self.period = pid, tree, period
        self.samples: list[tuple[float, int]] = []
        self.stop = threading.Event()

    def run(self) -> None:
        t0 = time.perf_counter()
        while not self.stop.is_set():
            try:
                proc = psutil.Process(self.pid)
                procs = [proc] + (proc.children(recursive=True) if self.tree else [])
                rss = 0
                for p in procs:
                    try:
                        rss += p.memory_info().rss
                    except psutil.Error:
                        pass
                self.samples.append((time.perf_counter() - t0, rss))
            except psutil.Error:
                pass
            self.stop.wait(self.period)

    def summary(self) -> dict:
        values = [r for _, r in self.samples]
        if len(values) < 20:
            return {"samples": len(values), "first_mib": float("nan"), "last_mib": float("nan"),
                    "peak_mib": max(values, default=0) / 2**20, "growth_pct": float("nan")}
        tenth = len(values) // 10
        first = statistics.median(values[tenth:2 * tenth])  # the first tenth is warm-up
        last = statistics.median(values[-tenth:])
        return {"samples": len(values), "first_mib": first / 2**20, "last_mib": last / 2**20,
                "peak_mib": max(values) / 2**20, "growth_pct": 100.0 * (last - first) / first}


def _run(argv: list[str], env: dict, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "stereodepth", *argv], env=env, cwd=cwd, capture_output=True,
                          text=True)


def _commands(n: int, inputs: tuple[Path, Path], out: Path) -> list[tuple[list[str], int, Path | None]]:
    """(argv, expected exit code, the output that must exist afterwards, or None) for each command."""
    left, right = inputs
    mix = []
    for i in range(n):
        kind = i % 10
        target = out / f"c{i:05d}.pfm"
        if kind in (0, 1, 2, 3):
            mix.append((["match", str(left), str(right), "-o", str(target), "-D", "16", "--preset", "fast"], 0, target))
        elif kind in (4, 5):
            mix.append((["match", str(left), str(right), "-o", str(target), "-D", "16"], 0, target))
        elif kind == 6:
            mix.append((["match", str(left), str(right), "-o", str(target), "-D", "16", "--preset", "fast", "--viz",
                         str(target.with_suffix(".png"))], 0, target))
        elif kind == 7:
            mix.append((["match", str(left.with_name("missing.png")), str(right), "-o", str(target), "-D", "16"], 2,
                        None))
        elif kind == 8:
            mix.append((["match", str(left), str(right), "-o", str(target), "-D", "-5"], 2, None))
        else:
            mix.append((["match", "--help"], 0, None))
    return mix


def daemon_phase(root: Path, n: int, clients: int) -> dict:
    sock = root / "d" / "daemon.sock"
    sock.parent.mkdir(mode=0o700)
    env = {k: v for k, v in os.environ.items() if k != "STEREODEPTH_NO_DAEMON"}
    env["STEREODEPTH_DAEMON_SOCKET"] = str(sock)
    inputs = _pair(root / "daemon-in", "p", 1)
    out = root / "daemon-out"
    out.mkdir()
    started = _run(["daemon", "start"], env, root)
    if started.returncode != 0:
        raise SystemExit(f"daemon start failed: {started.stderr.strip()}")
    pid = int(started.stdout.split("pid ")[1].split(",")[0])
    sampler = RssSampler(pid)
    sampler.start()
    todo = _commands(n, inputs, out)
    lock = threading.Lock()
    wrong_exit, lost, tracebacks, durations = [], [], 0, []
    queue = list(enumerate(todo))

    def client() -> None:
        nonlocal tracebacks
        while True:
            with lock:
                if not queue:
                    return
                i, (argv, expected, target) = queue.pop(0)
            t0 = time.perf_counter()
            result = _run(argv, env, root)
            with lock:
                durations.append(time.perf_counter() - t0)
                if result.returncode != expected:
                    wrong_exit.append((i, " ".join(argv[-4:]), result.returncode, expected,
                                       result.stderr.strip().splitlines()[-1:] if result.stderr.strip() else ""))
                if "Traceback" in result.stderr:
                    tracebacks += 1
                if target is not None and not target.is_file():
                    lost.append(i)

    t0 = time.perf_counter()
    threads = [threading.Thread(target=client) for _ in range(clients)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    wall = time.perf_counter() - t0
    status = _run(["daemon", "status"], env, root).stdout.strip()
    alive = psutil.pid_exists(pid)
    _run(["daemon", "stop"], env, root)
    sampler.stop.set()
    sampler.join()
    expected_files = {t.name for _, _, t in todo if t is not None}
    expected_files |= {Path(a[a.index("--viz") + 1]).name for a, _, _ in todo if "--viz" in a}
    present = {p.name for p in out.iterdir()}
    unreadable = sum(1 for name in expected_files & present if name.endswith(".pfm")
                     and read_pfm(out / name).shape != SIZE)
    return {"commands": n, "clients": clients, "wall_s": wall, "median_cmd_s": statistics.median(durations),
            "wrong_exit": wrong_exit, "lost": lost, "unexpected": sorted(present - expected_files),
            "unreadable": unreadable, "tracebacks": tracebacks, "daemon_alive_at_end": alive,
            "status": status, "rss": sampler.summary()}


def _worker_pids(batch_pid: int) -> list[int]:
    """The Dask worker processes of the batch's LocalCluster: the batch process's children started by
    multiprocessing's spawn (not its resource tracker; the nannies live in the batch process itself)."""
    try:
        kids = psutil.Process(batch_pid).children()
    except psutil.Error:
        return []
    workers = []
    for p in kids:
        try:
            if any("spawn_main" in part for part in p.cmdline()):
                workers.append(p.pid)
        except psutil.Error:
            pass
    return workers


def batch_phase(root: Path, pairs: int, kill_every: float, workers: int, size: tuple[int, int] = BATCH_SIZE,
                timeout: float = 3600.0) -> dict:
    folder = root / "batch-in"
    for i in range(pairs):
        _pair(folder, f"p{i:05d}", i, size)
    out = root / "batch-out"
    env = {**os.environ, "STEREODEPTH_NO_DAEMON": "1"}
    cmd = [sys.executable, "-m", "stereodepth", "batch", str(folder), "-o", str(out), "-D", str(BATCH_DISPARITIES),
           "--preset", "default", "--workers", str(workers), "--threads-per-worker", "1", "--retries", "3"]
    t0 = time.perf_counter()
    # stdout to a file: the progress bar of a long run must not fill a pipe nobody reads until the end
    log = open(root / "batch-stdout.txt", "w+")
    proc = subprocess.Popen(cmd, env=env, cwd=root, stdout=log, stderr=subprocess.PIPE, text=True)
    sampler, tree = RssSampler(proc.pid), RssSampler(proc.pid, tree=True)
    sampler.start()
    tree.start()
    kills, hung = 0, False
    errors: list[str] = []
    reader = threading.Thread(target=lambda: errors.extend(proc.stderr), daemon=True)
    reader.start()
    while proc.poll() is None:
        try:
            proc.wait(timeout=min(kill_every, max(0.1, timeout - (time.perf_counter() - t0))))
        except subprocess.TimeoutExpired:
            if time.perf_counter() - t0 >= timeout:
                hung = True
                proc.terminate()
                proc.wait(timeout=120)
                break
            victims = _worker_pids(proc.pid)
            if victims:
                try:
                    os.kill(victims[kills % len(victims)], signal.SIGKILL)
                    kills += 1
                except ProcessLookupError:
                    pass
    reader.join(timeout=30)
    wall = time.perf_counter() - t0
    log.close()
    stderr = "".join(errors)
    for s in (sampler, tree):
        s.stop.set()
        s.join()
    records = []
    manifest = out / "manifest.jsonl"
    if manifest.is_file():
        records = [json.loads(line) for line in manifest.read_text().splitlines() if line.strip()]
    names = [r.get("name") for r in records]
    want = {f"p{i:05d}" for i in range(pairs)}
    outputs = {p.stem for p in out.glob("*.pfm")}
    unreadable = sum(1 for name in outputs & want if read_pfm(out / f"{name}.pfm").shape != size)
    times = [r["time_s"] for r in records if r.get("status") == "done" and r.get("time_s") is not None]
    restarts = sum(line.count("Restarting worker") for line in errors)
    return {"pairs": pairs, "size": size, "exit": proc.returncode, "wall_s": wall, "kills": kills, "hung": hung,
            "median_pair_s": statistics.median(times) if times else float("nan"), "nanny_restarts": restarts,
            "stderr_lines": len(errors),
            "records": len(records), "duplicated": len(names) - len(set(names)),
            "not_done": sum(1 for r in records if r.get("status") != "done"),
            "lost": sorted(want - outputs)[:10], "lost_count": len(want - outputs),
            "unexpected": sorted(outputs - want)[:10], "unreadable": unreadable,
            "stderr_tail": stderr.strip().splitlines()[-1] if stderr.strip() else "", "rss": sampler.summary(),
            "tree_peak_mib": tree.summary()["peak_mib"]}


def _table(daemon: dict | None, batch: dict | None) -> str:
    rows = ["| phase | size | wall s | exit codes wrong | lost | duplicated / unexpected | RSS first -> last MiB "
            "(growth) | peak MiB |", "|---|---|---|---|---|---|---|---|"]
    if daemon:
        r = daemon["rss"]
        rows.append(f"| daemon | {daemon['commands']} commands, {daemon['clients']} clients "
                    f"(median {daemon['median_cmd_s']:.2f} s each) | {daemon['wall_s']:.0f} | "
                    f"{len(daemon['wrong_exit'])} | {len(daemon['lost'])} | {len(daemon['unexpected'])} | "
                    f"{r['first_mib']:.0f} -> {r['last_mib']:.0f} ({r['growth_pct']:+.1f} %) | {r['peak_mib']:.0f} |")
    if batch:
        r = batch["rss"]
        h, w = batch["size"]
        rows.append(f"| batch (scheduler process; workers restart) | {batch['pairs']} pairs of {w}x{h} (median "
                    f"{batch['median_pair_s']:.2f} s each), {batch['kills']} workers killed | {batch['wall_s']:.0f} | "
                    f"exit {batch['exit']} (want 0) | {batch['lost_count']} | "
                    f"{batch['duplicated']} / {len(batch['unexpected'])} | {r['first_mib']:.0f} -> "
                    f"{r['last_mib']:.0f} ({r['growth_pct']:+.1f} %) | {r['peak_mib']:.0f} "
                    f"(with workers {batch['tree_peak_mib']:.0f}) |")
    return "\n".join(rows)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--commands", type=int, default=1000, help="daemon commands in all (0 = skip the phase)")
    ap.add_argument("--clients", type=int, default=4, help="concurrent daemon clients")
    ap.add_argument("--pairs", type=int, default=500, help="batch pairs (0 = skip the phase)")
    ap.add_argument("--kill-every", type=float, default=30.0, help="seconds between two killed batch workers")
    ap.add_argument("--workers", type=int, default=2, help="batch --workers")
    ap.add_argument("--pair-size", default=f"{BATCH_SIZE[0]}x{BATCH_SIZE[1]}", help="batch pairs' HxW")
    ap.add_argument("--batch-timeout", type=float, default=3600.0, help="seconds before a batch counts as hung")
    ap.add_argument("--keep", action="store_true", help="keep the temporary folder (its path is printed)")
    args = ap.parse_args()
    if args.commands < 0 or args.pairs < 0 or args.clients < 1 or args.kill_every <= 0 or args.workers < 1:
        ap.error("sizes must be >= 0, --clients and --workers >= 1, --kill-every > 0")
    try:
        size = tuple(int(v) for v in args.pair_size.lower().split("x"))
        assert len(size) == 2 and min(size) >= 16
    except (ValueError, AssertionError):
        ap.error(f"--pair-size takes HxW (each >= 16), got {args.pair_size!r}")
    root = Path(tempfile.mkdtemp(prefix="stereodepth-soak-"))
    try:
        daemon = daemon_phase(root, args.commands, args.clients) if args.commands else None
        batch = (batch_phase(root, args.pairs, args.kill_every, args.workers, size, args.batch_timeout)
                 if args.pairs else None)
    finally:
        if args.keep:
            print(f"kept {root}")
        else:
            shutil.rmtree(root, ignore_errors=True)
    print(_table(daemon, batch))
    problems = []
    if daemon:
        for key in ("wrong_exit", "lost", "unexpected"):
            if daemon[key]:
                problems.append(f"daemon {key}: {daemon[key][:5]}")
        if daemon["unreadable"] or daemon["tracebacks"]:
            problems.append(f"daemon: {daemon['unreadable']} unreadable outputs, {daemon['tracebacks']} tracebacks")
        if not daemon["rss"]["growth_pct"] <= 10:
            problems.append(f"daemon RSS grew {daemon['rss']['growth_pct']:.1f} %")
        print(f"daemon status at the end: {daemon['status']}")
    if batch:
        if batch["exit"] != 0 or batch["lost_count"] or batch["duplicated"] or batch["unexpected"] \
                or batch["not_done"] or batch["unreadable"]:
            problems.append(f"batch: exit {batch['exit']}, lost {batch['lost']}, duplicated {batch['duplicated']}, "
                            f"not done {batch['not_done']}, unexpected {batch['unexpected']}, "
                            f"unreadable {batch['unreadable']}; {batch['stderr_tail']}")
        if not batch["rss"]["growth_pct"] <= 10:
            problems.append(f"batch RSS grew {batch['rss']['growth_pct']:.1f} %")
        if batch["hung"]:
            problems.append(f"batch still running after {args.batch_timeout:.0f} s: stopped")
        if batch["kills"] < 3:
            problems.append(f"batch: only {batch['kills']} kill(s) landed; too short a run to show anything")
        print(f"batch: {batch['nanny_restarts']} worker restarts by the nannies, {batch['stderr_lines']} stderr "
              f"lines; last: {batch['stderr_tail'][:200]}")
    for p in problems:
        print("PROBLEM:", p)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
