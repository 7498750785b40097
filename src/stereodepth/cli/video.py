"""``stereodepth video``: a stereo video (two files or one side-by-side file) to a colourised disparity video."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from ..registry import presets
from .common import (check_input_file, check_output_folder, check_rerun, console, guarded, progress_bar,
                     rerun_connect_option, rerun_option, rerun_url_option)

# OpenCV, the pipeline and dask are imported in the command (``stereodepth --help`` stays fast).


@guarded
def video_command(
    left: Path = typer.Argument(..., help="Left video (or the side-by-side video with --sbs)."),
    right: Optional[Path] = typer.Argument(None, help="Right video (not with --sbs)."),
    output: Path = typer.Option(..., "-o", "--output", help="Output folder: disparity.avi, frames/NNNNNN.pfm."),
    max_disparity: int = typer.Option(..., "--max-disparity", "-D", help="Largest disparity searched."),
    min_disparity: int = typer.Option(0, "--min-disparity", help="Smallest disparity searched."),
    sbs: bool = typer.Option(False, "--sbs", help="One side-by-side video: left half = left view."),
    preset: str = typer.Option("default", "--preset", "-p", help=f"One of: {', '.join(presets.builtin_names())}."),
    config: Optional[Path] = typer.Option(None, "--config", help="Pipeline configuration (TOML); overrides --preset."),
    rig: Optional[Path] = typer.Option(None, "--rig", help="Calibrated rig (.yaml from `calibrate`, or KITTI "
                                       "calib_cam_to_cam.txt): rectify every frame first."),
    pfm: bool = typer.Option(False, "--pfm", help="Also write every frame's disparity as PFM."),
    workers: int = typer.Option(0, "--workers", "-w", help="Dask LocalCluster workers (0 = in this process)."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="Address of a running Dask scheduler."),
    chunk: int = typer.Option(8, "--chunk", help="Frames per chunk sent to the workers."),
    rerun: Optional[Path] = rerun_option(),
    rerun_connect: bool = rerun_connect_option(),
    rerun_url: Optional[str] = rerun_url_option(),
) -> None:
    """Match a stereo video frame by frame, in order; print the throughput.

    Examples:

      stereodepth video left.avi right.avi -o out -D 64 --pfm

      stereodepth video sbs.mp4 --sbs -o out -D 64 --rig rig.yaml --workers 2

      stereodepth video left.avi right.avi -o out -D 64 --pfm --rerun video.rrd
    """
    from ..batch.video import match_video
    from ..errors import InvalidInputError
    from .match import build_pipeline

    if sbs and right is not None:
        raise InvalidInputError("--sbs reads one side-by-side video; drop the right video, or drop --sbs")
    if not sbs and right is None:
        raise InvalidInputError("give the right video too, or --sbs for one side-by-side video")
    check_input_file(left, "left video" if not sbs else "side-by-side video")
    check_input_file(right, "right video")
    check_input_file(rig, "--rig")
    check_output_folder(output, "--output")
    if workers < 0:
        raise InvalidInputError(f"--workers must be >= 0, got {workers}")
    if chunk < 1:
        raise InvalidInputError(f"--chunk must be >= 1 frame, got {chunk}")
    rerun_url = check_rerun(rerun, rerun_connect, rerun_url)
    pipe = build_pipeline(preset, config, None, None, None)
    with progress_bar("matching frames") as bar:
        info = match_video(left, right, output, max_disparity=max_disparity, min_disparity=min_disparity, sbs=sbs,
                           pipeline=pipe, rig=rig, pfm=pfm, workers=workers, scheduler=scheduler, chunk=chunk,
                           progress=lambda done, total: bar.update(completed=done, total=total))
    console.print(f"{info['frames']} frames of {info['size'][0]}x{info['size'][1]}: {info['fps']:.2f} fps",
                  highlight=False)
    console.print(f"  wrote {info['video']}", highlight=False, soft_wrap=True)
    if rerun is not None or rerun_url is not None:
        from ..interop.rerun import log_video, write_log

        write_log(rerun, rerun_url, "stereodepth video", log_video, left, sbs, output, info)
