"""``stereodepth calibrate`` (chessboard pairs -> rig.yaml) and ``stereodepth rectify`` (raw pair -> rectified pair
+ calib.txt, ready for ``stereodepth match --calib``)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import cv2
import numpy as np
import typer
from rich.table import Table

from ..errors import InvalidInputError
from ..io.images import read_image, write_image
from .common import check_input_file, check_output_file, check_output_folder, console, guarded


@guarded
def calibrate(
    left_glob: str = typer.Argument(..., help='Left chessboard images, a quoted glob such as "calib/left*.jpg".'),
    right_glob: str = typer.Argument(..., help='Right chessboard images, a quoted glob; sorted, paired by order.'),
    board: str = typer.Option("9x6", "--board", help="Inner corners per row x per column, e.g. 9x6."),
    square: float = typer.Option(..., "--square", help="Side of one square, in the unit wanted for depth (e.g. 0.025 m)."),
    output: Path = typer.Option(..., "-o", "--output", help="Rig file to write (.yaml)."),
    reject_factor: float = typer.Option(3.0, "--reject-factor", help="Drop views above this multiple of the median error."),
    reject_above: float = typer.Option(0.0, "--reject-above", help="...but keep views below this error (px)."),
) -> None:
    """Calibrate a stereo rig from chessboard pairs and print the per-view reprojection errors.

    Example:

      stereodepth calibrate "calib/left*.png" "calib/right*.png" --board 9x6 --square 0.025 -o rig.yaml
    """
    from ..geometry.calibrate import calibrate_stereo, expand_glob, parse_board
    from ..geometry.rig import save_rig

    check_output_file(output, "--output", (".yaml", ".yml"))
    if not square > 0:
        raise InvalidInputError(f"--square must be a positive length, got {square}")
    if not reject_factor > 0:
        raise InvalidInputError(f"--reject-factor must be positive, got {reject_factor}")
    if reject_above < 0:
        raise InvalidInputError(f"--reject-above must be 0 or more (px), got {reject_above}")
    pattern = parse_board(board)
    left, right = expand_glob(left_glob), expand_glob(right_glob)
    if len(left) != len(right):
        raise InvalidInputError(f"{len(left)} left but {len(right)} right images; the pairs go by sorted order, "
                                "so give as many of each")
    result = calibrate_stereo(left, right, pattern, square, reject_factor=reject_factor,
                              reject_above=reject_above)
    table = Table(title="per-view RMS reprojection error (px)")
    for col in ("view", "left", "right", "error", "status"):
        table.add_column(col, justify="left" if col in ("view", "status") else "right")
    for v in result.views:
        status = "used" if v.used else ("rejected" if v.found else "board not found")
        fmt = (lambda x: "-" if x is None else f"{x:.3f}")
        table.add_row(f"{Path(v.left).name} | {Path(v.right).name}", fmt(v.left_error), fmt(v.right_error),
                      fmt(v.error), status)
    console.print(table)
    used = sum(v.used for v in result.views)
    rig = result.rig
    console.print(f"stereo RMS {result.rms:.3f} px over {used} of {len(result.views)} views; "
                  f"baseline {rig.baseline:.6g} (square units); f = {rig.left.K[0, 0]:.1f}, {rig.right.K[0, 0]:.1f} px",
                  highlight=False)
    save_rig(rig, output)
    console.print(f"wrote {output}", highlight=False, soft_wrap=True)


@guarded
def rectify(
    # alike in shape only to `eval`'s parameters (cli/evaluate.py): two input files, then options of their own
    left: Path = typer.Argument(..., help="Raw left image."),
    right: Path = typer.Argument(..., help="Raw right image."),
    rig_file: Optional[Path] = typer.Option(None, "--rig", help="Rig from `calibrate` (.yaml) or KITTI calib_cam_to_cam.txt."),
    uncalibrated: bool = typer.Option(False, "--uncalibrated", help="No rig: rectify from feature matches."),
    method: Optional[str] = typer.Option(
        None, "--method", help="fusiello|bouguet with --rig (default fusiello); hartley|loop-zhang|polar with "
                               "--uncalibrated (default: polar when an epipole lies inside the images, else loop-zhang)."),
    output: Path = typer.Option(..., "-o", "--output", help="Folder for im0.png, im1.png and calib.txt."),
    cameras: str = typer.Option("2,3", "--kitti-cameras", help="Which KITTI cameras a calib_cam_to_cam.txt rig uses."),
    draw: bool = typer.Option(True, "--draw/--no-draw", help="Also write epipolar_before.png and epipolar_after.png."),
    threshold: float = typer.Option(1.0, "--threshold", help="RANSAC Sampson threshold (px)."),
) -> None:
    """Rectify a raw pair; writes im0.png, im1.png and a Middlebury-style calib.txt for `stereodepth match --calib`
    (polar: polar.npz with the maps both ways instead, as depth then needs the maps and triangulation)."""
    from ..geometry.calibfile import write_rectified_calib
    from ..geometry.draw import draw_epipolar_lines, draw_rectified_rows
    from ..geometry.rectification_metrics import distortion
    from ..geometry.rectify import rectify_pair
    from ..geometry.rig import load_rig

    if (rig_file is None) == (not uncalibrated):
        raise InvalidInputError("give exactly one of --rig RIG.yaml and --uncalibrated")
    calibrated, uncalibrated_methods = ("fusiello", "bouguet"), ("hartley", "loop-zhang", "polar")
    if method is not None and method not in calibrated + uncalibrated_methods:
        raise InvalidInputError(f"unknown --method {method!r}; use {' or '.join(calibrated)} with --rig, "
                                f"{', '.join(uncalibrated_methods)} with --uncalibrated")
    if method in calibrated and rig_file is None:
        raise InvalidInputError(f"--method {method} needs a calibrated rig (--rig); with --uncalibrated use "
                                f"{', '.join(uncalibrated_methods)}")
    if method in uncalibrated_methods and rig_file is not None:
        raise InvalidInputError(f"--method {method} is for uncalibrated pairs (--uncalibrated); with --rig use "
                                f"{' or '.join(calibrated)}")
    if not threshold > 0:
        raise InvalidInputError(f"--threshold must be positive (px), got {threshold}")
    check_input_file(left, "left image")
    check_input_file(right, "right image")
    check_input_file(rig_file, "--rig")
    check_output_folder(output, "--output")
    try:
        cams = tuple(int(c) for c in cameras.split(","))
        assert len(cams) == 2
    except (ValueError, AssertionError):
        raise InvalidInputError(f"--kitti-cameras must look like 2,3, got {cameras!r}") from None
    rig = load_rig(rig_file, cameras=cams) if rig_file is not None else None
    a, b = read_image(left), read_image(right)
    result = rectify_pair(a, b, rig=rig, method=method, threshold=threshold)
    rect = result.rectification
    from ..io.atomic import staged_outputs

    with staged_outputs() as stage:  # the rectified pair, its calib and the drawings appear together
        write_image(stage.file(output / "im0.png"), result.left)
        write_image(stage.file(output / "im1.png"), result.right)
        polar = rect.method == "polar"
        if polar:
            from ..geometry.rectify_polar import save_polar
            save_polar(stage.file(output / "polar.npz"), rect)
        else:
            write_rectified_calib(stage.file(output / "calib.txt"), rect, result.ndisp, error=result.error)
        if draw and len(result.pts1):
            F = result.F
            if rig is not None:
                # the rig's F holds for undistorted pixels: draw on the undistorted views
                from ..geometry.camera import undistort_rectify_map
                und = []
                for img, cam in ((a, rig.left), (b, rig.right)):
                    mx, my = undistort_rectify_map(cam, np.eye(3), cam.K, cam.size or (img.shape[1], img.shape[0]))
                    und.append(cv2.remap(img, mx, my, cv2.INTER_LINEAR))
                p1, p2 = rig.left.undistort_pixels(result.pts1), rig.right.undistort_pixels(result.pts2)
                before = draw_epipolar_lines(und[0], und[1], F, p1, p2)
            else:
                before = draw_epipolar_lines(a, b, F, result.pts1, result.pts2)
            q1, q2 = rect.points(result.pts1, result.pts2)
            write_image(stage.file(output / "epipolar_before.png"), before)
            write_image(stage.file(output / "epipolar_after.png"), draw_rectified_rows(result.left, result.right,
                                                                                      q1, q2))
    err = result.error
    if polar:
        console.print(f"method polar; {rect.size[1]} rows (epipolar lines) x {rect.size[0]} columns; ndisp "
                      f"{result.ndisp}; epipoles ({rect.e1[0]:.0f}, {rect.e1[1]:.0f}) / ({rect.e2[0]:.0f}, "
                      f"{rect.e2[1]:.0f}); depth not metric", highlight=False, soft_wrap=True)
    else:
        console.print(f"method {rect.method}; {rect.size[0]}x{rect.size[1]}; ndisp {result.ndisp}; "
                      f"f {rect.focal:.1f} px, baseline {rect.baseline if rect.calibrated else 'unknown (not metric)'}",
                      highlight=False)
    if err is not None:
        console.print(f"|dy| over {err.count} inlier matches: mean {err.mean:.3f}, median {err.median:.3f}, "
                      f"max {err.max:.3f} px", highlight=False, soft_wrap=True)
    if polar:
        lost = [float(np.mean(~np.isfinite(rect.inverse_maps(k)[1]))) for k in (0, 1)]
        console.print(f"lost {lost[0]:.1%} / {lost[1]:.1%} (left / right)", highlight=False, soft_wrap=True)
    else:
        dl, dr = distortion(rect)
        console.print(f"orthogonality {dl.orthogonality:.2f} / {dr.orthogonality:.2f} deg, aspect "
                      f"{dl.aspect_ratio:.3f} / {dr.aspect_ratio:.3f}, empty {dl.empty_fraction:.1%} / "
                      f"{dr.empty_fraction:.1%}, lost {dl.lost_fraction:.1%} / {dr.lost_fraction:.1%} (left / right)",
                      highlight=False, soft_wrap=True)
    written = "polar.npz" if polar else "calib.txt"
    console.print(f"wrote {output / 'im0.png'}, {output / 'im1.png'}, {output / written}", highlight=False,
                  soft_wrap=True)
