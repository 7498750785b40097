"""``stereodepth batch``: match every pair of folders / CSV files on dask.distributed, resumable, with a manifest."""

from __future__ import annotations

import signal
from pathlib import Path
from typing import List, Optional

import typer

from .common import (check_output_folder, check_rerun, config_option, console, guarded, min_disparity_option,
                     network_method_option, parse_size, preset_option, rerun_connect_option, rerun_option,
                     rerun_url_option, swap_option)

# dask, the pipeline and the runner are imported in the command (``stereodepth --help`` stays fast).

SHOWN_FAILURES = 20  # failed pairs listed by name; the manifest has them all


def _terminate(signum, frame):  # SIGTERM: unwind like Ctrl-C, so the cluster closes and no partial file stays
    raise KeyboardInterrupt


@guarded
def batch_command(
    inputs: List[Path] = typer.Argument(..., help="Folders (any dataset layout, or left/ + right/) or CSV files "
                                        "of left,right[,calib]."),
    output: Path = typer.Option(..., "-o", "--output", help="Output folder: <name>.pfm per pair, manifest.jsonl."),
    max_disparity: Optional[int] = typer.Option(None, "--max-disparity", "-D",
                                                help="Largest disparity (default: the dataset's, or calib ndisp-1)."),
    # the pipeline's options, the same as `match`'s: typer takes one parameter per option, so both list them; each
    # is defined once in cli/common.py
    min_disparity: int = min_disparity_option(),
    preset: str = preset_option(),
    config: Optional[Path] = config_option(),
    cost: Optional[str] = swap_option("cost"),
    aggregation: Optional[str] = swap_option("aggregation"),
    optimizer: Optional[str] = swap_option("optimizer"),
    method: str = network_method_option(),
    weights: Optional[str] = typer.Option(None, "--weights", help="Network weights: a registry name or a checkpoint "
                                          "file every worker can read."),
    dense: bool = typer.Option(False, "--dense", help="Fill holes so that every pixel has a disparity."),
    memory_budget: Optional[str] = typer.Option(None, "--memory-budget", help="Per pair, e.g. 1GB (default 4 GiB)."),
    tiling: bool = typer.Option(True, "--tiling/--no-tiling", help="Past the budget, match in tiles "
                                "(default) or refuse."),
    viz: bool = typer.Option(False, "--viz", help="Also write a colourised <name>.png per pair."),
    depth: bool = typer.Option(False, "--depth", help="Also write <name>_depth.pfm for pairs with a calibration."),
    workers: Optional[int] = typer.Option(None, "--workers", "-w",
                                          help="LocalCluster worker processes (default: cores / threads; 0 = "
                                               "in this process)."),
    threads_per_worker: int = typer.Option(1, "--threads-per-worker", "-t", help="Threads per worker."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="Address of a running Dask scheduler, e.g. "
                                            "tcp://10.0.0.1:8786 (instead of a LocalCluster)."),
    retries: int = typer.Option(2, "--retries", help="Extra tries of a pair that fails for a reason a retry can "
                                "change (a lost worker), before it is recorded failed."),
    rerun: Optional[Path] = rerun_option(),
    rerun_connect: bool = rerun_connect_option(),
    rerun_url: Optional[str] = rerun_url_option(),
) -> None:
    """Match many pairs on Dask; a rerun skips what is done and valid.

    Options, inputs and the output folder are checked before any pair runs (exit code 2, one line); so is the
    local cluster's start (tried 3 times; exit 2 when it never starts). A pair that fails is retried only when a
    retry can change it (a lost worker, a system error), not for bad input; the run goes on with the others and
    exits with 1 when any pair failed (listed, and recorded in the manifest). Lost workers are restarted; after
    5 minutes with no worker at all, the pairs left are recorded failed (exit 1; a rerun computes them).
    One run at a time per output folder: a second is refused while the first runs.

    Examples:

      stereodepth batch ../data/middlebury2014_trainingQ -o out --preset fast --workers 2

      stereodepth batch pairs.csv -o out -D 64 --scheduler tcp://127.0.0.1:8786

      stereodepth batch ../data/middlebury2014_trainingQ -o out --preset fast --depth --rerun out.rrd
    """
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    from ..errors import InvalidInputError
    from ..batch.runner import run, summary
    from .match import build_pipeline

    if workers is not None and workers < 0:
        raise InvalidInputError(f"--workers must be >= 0, got {workers}")
    if threads_per_worker < 1:
        raise InvalidInputError(f"--threads-per-worker must be >= 1, got {threads_per_worker}")
    check_output_folder(output, "output")  # a file, under a file, read-only: before the cluster starts
    budget = parse_size(memory_budget, "--memory-budget") if memory_budget is not None else None
    rerun_url = check_rerun(rerun, rerun_connect, rerun_url)
    network = method not in ("pipeline", "mccnn")
    if method == "mccnn":
        preset = "mccnn"
    pipe = build_pipeline(preset, config, cost, aggregation, optimizer)
    previous = signal.signal(signal.SIGTERM, _terminate)
    # the bar starts with the first finished pair, so that a refusal (no input, no scheduler) prints one line only
    bar = Progress(TextColumn("[bold]batch"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[last]}"),
                   TimeRemainingColumn(), console=console, transient=False)
    task = bar.add_task("batch", total=None, last="")
    computed: list[str] = []

    def on_record(record: dict, done: int, total: int) -> None:
        if not computed:
            bar.start()
        state = "ok" if record["status"] == "done" else "FAILED"
        computed.append(record["name"])
        bar.update(task, completed=done, total=total, last=f"{record['name']} {state}")

    try:
        records = run(inputs, output, pipeline=pipe, max_disparity=max_disparity, min_disparity=min_disparity,
                      dense=dense, memory_budget=budget, tiling=tiling, viz=viz, depth=depth,
                      method=method if network else "pipeline", weights=weights, workers=workers,
                      threads_per_worker=threads_per_worker, scheduler=scheduler, retries=retries,
                      on_record=on_record)
    finally:
        bar.stop()
        signal.signal(signal.SIGTERM, previous)
    failed = [r for r in records if r["status"] != "done"]
    for r in failed[:SHOWN_FAILURES]:
        console.print(f"  failed: {r['name']}: {r.get('error')}", highlight=False, soft_wrap=True)
    if len(failed) > SHOWN_FAILURES:
        console.print(f"  ... and {len(failed) - SHOWN_FAILURES} more failed (see the manifest)", highlight=False)
    console.print(f"{summary(records)}; {len(records) - len(computed)} skipped (already done)", highlight=False)
    console.print(f"  manifest: {output / 'manifest.jsonl'}", highlight=False, soft_wrap=True)
    if rerun is not None or rerun_url is not None:
        from ..interop.rerun import log_batch, write_log

        write_log(rerun, rerun_url, "stereodepth batch", log_batch, records, output)
    if failed:
        raise typer.Exit(code=1)
