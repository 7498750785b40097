"""``stereodepth eval``: score a disparity map against ground truth (Middlebury SDK or KITTI devkit rules)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

from typing import TYPE_CHECKING

import typer

from ..errors import InvalidInputError
from .common import check_input_file, console, guarded

if TYPE_CHECKING:
    import numpy as np
    from rich.table import Table

# The readers and metrics (NumPy, SciPy, OpenCV) are imported in the functions that use them.

MIDDLEBURY_COLUMNS = ("bad0.5", "bad1", "bad2", "bad4", "invalid", "avgerr", "rms", "A50", "A90", "A95", "A99")


def middlebury_table(disp: np.ndarray, gt: np.ndarray, mask: np.ndarray | None = None, *,
                     max_disparity: float | None = None) -> Table:
    """A rich table of the Middlebury metrics: one row per metric, one column per region (nonocc with a mask, all).

    Parameters:
        disp, gt: the estimate and the ground truth, float32 (H, W), NaN = invalid / unknown.
        mask: Middlebury mask (255 non-occluded, 128 occluded); None scores every GT pixel as one region.
        max_disparity: clip the estimates to [0, max_disparity] as the MiddEval3 SDK does (px); None: no clip.
    """
    from rich import box
    from rich.table import Table

    from ..metrics import middlebury_metrics

    table = Table(title="Middlebury metrics", box=box.SIMPLE_HEAD)
    table.add_column("metric")
    regions = (["nonocc"] if mask is not None else []) + ["all"]
    scores = [middlebury_metrics(disp, gt, mask=mask, region=r if mask is not None else None,
                                 max_disparity=max_disparity) for r in regions]
    for region in regions:
        table.add_column(region, justify="right")
    for col in MIDDLEBURY_COLUMNS:
        unit = "%" if col.startswith(("bad", "invalid")) else "px"
        table.add_row(f"{col} ({unit})", *(f"{m[col]:.2f}" for m in scores))
    return table


@guarded
def eval_command(
    # alike in shape only to `rectify`'s parameters (cli/geometry.py): two input files, then options of their own
    disparity: Path = typer.Argument(..., help="Estimated disparity (.pfm, .png KITTI, .npy)."),
    gt: Path = typer.Argument(..., help="Ground-truth disparity (.pfm, .png KITTI, .npy)."),
    mask: Optional[Path] = typer.Option(None, "--mask", help="Middlebury mask PNG (255 nonocc, 128 occluded)."),
    kitti: bool = typer.Option(False, "--kitti", help="KITTI D1 (errors > 3 px and > 5 %) instead of Middlebury."),
    max_disparity: Optional[float] = typer.Option(None, "--max-disparity",
                                                  help="Clip estimates to [0, N] as the SDK does (ndisp)."),
    depth: bool = typer.Option(False, "--depth", help="Both maps are depth: AbsRel, RMSE, SILog, delta scores."),
    align: str = typer.Option("none", "--align", help="With --depth: none, median or lsq (for relative maps)."),
    max_depth: Optional[float] = typer.Option(None, "--max-depth", help="With --depth: score GT up to this depth."),
) -> None:
    """Print the metric table of a disparity map against ground truth.

    Examples:

      stereodepth eval disp.pfm disp0GT.pfm --mask mask0nocc.png --max-disparity 73

      stereodepth eval disp.png disp_occ/000070_10.png --kitti

      stereodepth eval depth.pfm depth_gt.png --depth --align median --max-depth 80
    """
    from rich.table import Table

    from ..io import read_disparity, read_image
    from ..metrics import kitti_d1

    if align not in ("none", "median", "lsq"):
        raise InvalidInputError(f"--align must be none, median or lsq, got {align!r}")
    if align != "none" and not depth:
        raise InvalidInputError("--align scores depth maps: add --depth")
    if max_depth is not None and not max_depth > 0:
        raise InvalidInputError(f"--max-depth must be positive, got {max_depth}")
    if max_disparity is not None and not max_disparity > 0:
        raise InvalidInputError(f"--max-disparity must be positive, got {max_disparity}")
    if kitti and depth:
        raise InvalidInputError("--kitti scores disparities, --depth depth maps: give one of them")
    check_input_file(mask, "--mask")
    est, ref = read_disparity(disparity), read_disparity(gt)
    if est.shape != ref.shape:
        raise InvalidInputError(f"{disparity} is {est.shape[1]}x{est.shape[0]} but {gt} is "
                                f"{ref.shape[1]}x{ref.shape[0]}")
    if depth:
        from ..metrics import depth_metrics

        m = depth_metrics(est, ref, align=None if align == "none" else align, max_depth=max_depth)
        table = Table(title=f"depth metrics over {m['n']} GT pixels (align: {align})")
        columns = ("abs_rel", "sq_rel", "rmse", "rmse_log", "silog", "delta1", "delta2", "delta3", "invalid")
        for col in columns:
            table.add_column(col, justify="right")
        table.add_row(*(f"{m[k]:.4f}" if k in ("abs_rel", "sq_rel", "rmse", "rmse_log") else f"{m[k]:.2f}"
                        for k in columns))
        console.print(table)
        return
    if kitti:
        m = kitti_d1(est, ref)
        table = Table(title="KITTI D1 (% of GT pixels with error > 3 px and > 5 %)")
        for col in ("D1 all/all", "D1 all/est", "density %", "EPE all", "EPE est"):
            table.add_column(col, justify="right")
        table.add_row(*(f"{m[k]:.2f}" for k in ("d1_all_all", "d1_all_est", "density", "epe_all", "epe_est")))
        console.print(table)
        return
    mask_img = read_image(mask) if mask is not None else None
    if mask_img is not None:
        if mask_img.ndim == 3:
            mask_img = mask_img[:, :, 0]
        if mask_img.shape != ref.shape:
            raise InvalidInputError(f"mask {mask} is {mask_img.shape[1]}x{mask_img.shape[0]}, the GT "
                                    f"{ref.shape[1]}x{ref.shape[0]}")
    console.print(middlebury_table(est, ref, mask_img, max_disparity=max_disparity))
