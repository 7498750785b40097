"""``stereodepth demo``: the default pipeline on the Middlebury Motorcycle pair that ships with scikit-image."""

from __future__ import annotations

import time
from pathlib import Path

import typer

from .common import check_output_folder, console, guarded, preset_option


@guarded
def demo_command(
    out: Path = typer.Option(Path("demo_out"), "--out", help="Folder for the results."),
    preset: str = preset_option(),
) -> None:
    """Match the Motorcycle pair (Middlebury 2014, shipped by scikit-image) and score it against its GT.

    Writes disparity.pfm, disparity.png (colourised), depth.pfm (mm) and cloud.ply (coloured points, mm).

    Example:

      stereodepth demo --out demo_out
    """
    import numpy as np

    from ..datasets.motorcycle import motorcycle
    from ..depth import disparity_to_depth, disparity_to_points
    from ..io import staged_outputs, write_depth, write_pfm, write_ply
    from ..pipeline import Pipeline
    from ..viz import write_disparity_png
    from .evaluate import middlebury_table

    check_output_folder(out, "--out")
    pipe = Pipeline.preset(preset)
    sample = motorcycle()
    with console.status("compiling kernels (first run only)..."):
        pipe.run(sample.left[:48, :160], sample.right[:48, :160], 32, dense=True)
    with console.status(f"matching Motorcycle ({sample.shape[1]}x{sample.shape[0]}, "
                        f"disparities 0..{sample.max_disparity})..."):
        t0 = time.perf_counter()
        disp = pipe.run(sample.left, sample.right, sample.max_disparity, dense=True)
        elapsed = time.perf_counter() - t0
    calib = sample.calib
    files = [out / "disparity.pfm", out / "disparity.png"]
    with staged_outputs() as stage:  # the files appear together
        write_pfm(stage.file(out / "disparity.pfm"), disp)
        write_disparity_png(stage.file(out / "disparity.png"), disp, vmin=0, vmax=sample.max_disparity)
        if calib is not None:
            write_depth(stage.file(out / "depth.pfm"), disparity_to_depth(disp, calib.focal, calib.baseline,
                                                                          calib.doffs))
            points, colours = disparity_to_points(disp, calib, image=sample.left)
            write_ply(stage.file(out / "cloud.ply"), points, colours)
            files += [out / "depth.pfm", out / "cloud.ply"]
    console.print(middlebury_table(disp, sample.gt, max_disparity=sample.max_disparity + 1))
    console.print(f"preset [bold]{preset}[/], {sample.shape[1]}x{sample.shape[0]} px, "
                  f"{int(np.isfinite(disp).sum())} pixels with disparity, in [bold]{elapsed:.2f} s[/]")
    for path in files:
        console.print(f"  wrote {path}")
