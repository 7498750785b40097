"""``stereodepth photometric``: normals, albedo, depth and a mesh from a DiLiGenT-style photometric folder."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from ..errors import InvalidInputError
from .common import check_input_file, check_output_folder, console, guarded

PS_METHODS = ("robust", "least_squares")
INTEGRATIONS = ("poisson", "bilateral", "frankot_chellappa")


@guarded
def photometric_command(
    folder: Path = typer.Argument(..., help="Folder with the images, light_directions.txt, \\[light_intensities.txt], "
                                            "mask.png, optionally Normal_gt.mat / normal_map.png."),
    output: Path = typer.Option(..., "-o", "--output", help="Output folder (created)."),
    method: str = typer.Option("robust", "--method", help="robust (trimmed) | least_squares (Woodham)."),
    integration: str = typer.Option("poisson", "--integration", help="poisson | bilateral | frankot_chellappa."),
    intrinsics: Optional[Path] = typer.Option(None, "--K", help="3x3 K as text for perspective depth "
                                                                  "(default: orthographic, pixel units)."),
    discard_dark: float = typer.Option(0.3, "--discard-dark", help="robust: darkest fraction dropped per pixel."),
    discard_bright: float = typer.Option(0.3, "--discard-bright", help="robust: brightest fraction dropped."),
) -> None:
    """Photometric stereo, then normal integration; writes normals.npy, normals.png, albedo.png, depth.pfm, mesh.ply.

    Examples:

      stereodepth photometric ../shared/data/photometric/diligent_ball -o ball_out

      stereodepth photometric obj/ -o out --method least_squares --integration bilateral --K obj/K.txt
    """
    if method not in PS_METHODS:
        raise InvalidInputError(f"unknown --method {method!r}; use one of {', '.join(PS_METHODS)}")
    if integration not in INTEGRATIONS:
        raise InvalidInputError(f"unknown --integration {integration!r}; use one of {', '.join(INTEGRATIONS)}")
    for name, value in (("--discard-dark", discard_dark), ("--discard-bright", discard_bright)):
        if not 0.0 <= value < 1.0:
            raise InvalidInputError(f"{name} must be in [0, 1), got {value}")
    if discard_dark + discard_bright >= 1.0:
        raise InvalidInputError(f"--discard-dark {discard_dark} + --discard-bright {discard_bright} drop every "
                                "image; keep their sum below 1")
    check_output_folder(output, "--output")
    check_input_file(intrinsics, "--K")
    import warnings

    import numpy as np

    from ..active import photometric as ps
    from ..active.diligent import read_diligent
    from ..active.integration import METHODS
    from ..active.mesh import grid_mesh, write_mesh_ply
    from ..geometry.normals import mean_angular_error, normals_to_rgb
    from ..depth import depth_to_points
    from ..io.atomic import staged_outputs
    from ..io.images import write_image
    from ..io.pfm import write_depth

    K = None
    if intrinsics is not None:
        try:
            with warnings.catch_warnings():  # numpy warns on a file without numbers; the error below says it
                warnings.simplefilter("ignore", UserWarning)
                K = np.loadtxt(intrinsics, dtype=np.float64, ndmin=2)
        except (OSError, ValueError) as exc:
            raise InvalidInputError(f"cannot read --K {intrinsics}: {exc}") from None
        if K.size == 0:
            raise InvalidInputError(f"--K {intrinsics} holds no numbers; give a 3x3 matrix, 3 numbers per line")
        if K.shape != (3, 3):
            raise InvalidInputError(f"--K {intrinsics} must hold a 3x3 matrix (3 lines of 3 numbers), got "
                                    f"{K.shape[0]} line(s) of {K.shape[1]}")
        if not np.isfinite(K).all():
            raise InvalidInputError(f"{intrinsics} holds NaN or infinite values; give a finite 3x3 matrix")
        if K[0, 0] <= 0 or K[1, 1] <= 0:
            raise InvalidInputError(f"{intrinsics}: the focal lengths K[0,0], K[1,1] must be positive")
    scene = read_diligent(folder)
    if method == "robust":
        res = ps.robust(scene.images, scene.lights, scene.mask, discard_dark, discard_bright)
    else:
        res = ps.least_squares(scene.images, scene.lights, scene.mask)
    normals = res.normals
    valid = np.isfinite(normals).all(axis=2)
    if valid.sum() < 2:
        raise InvalidInputError(f"{int(valid.sum())} pixel(s) inside {folder / 'mask.png'} have a normal: the "
                                "mask is (nearly) empty or the images are black there; photometric stereo needs lit "
                                "pixels")
    depth = METHODS[integration](normals, valid, K)
    H, W = depth.shape
    if K is None:
        v, u = np.mgrid[0:H, 0:W].astype(np.float32)
        depth = depth - np.nanmin(depth) + 1.0     # orthographic: offset free; make it positive, 1 px in front
        points = np.dstack([u, v, depth])
    else:
        pts, _ = depth_to_points(depth, K)
        points = np.full((H, W, 3), np.nan, dtype=np.float32)
        points[np.isfinite(depth) & (depth > 0)] = pts
    vertices, faces = grid_mesh(points, valid)
    albedo = res.albedo
    top = float(np.nanpercentile(albedo, 99.5)) or 1.0
    albedo8 = np.clip(np.nan_to_num(albedo / top) * 255.0 + 0.5, 0, 255).astype(np.uint8)

    with staged_outputs() as stage:  # the five files appear together, or none
        np.save(stage.file(output / "normals.npy"), normals.astype(np.float32))
        write_image(stage.file(output / "normals.png"), normals_to_rgb(normals))
        write_image(stage.file(output / "albedo.png"), albedo8)
        write_depth(stage.file(output / "depth.pfm"), depth.astype(np.float32))
        write_mesh_ply(stage.file(output / "mesh.ply"), vertices, faces)
    console.print(f"{scene.name}: {len(scene.lights)} lights, {int(valid.sum())} pixels, method {method}, "
                  f"integration {integration} ({'perspective' if K is not None else 'orthographic'}); wrote "
                  f"normals.npy, normals.png, albedo.png, depth.pfm, mesh.ply to {output}", highlight=False,
                  soft_wrap=True)
    if scene.normals_gt is not None:
        err = mean_angular_error(normals, scene.normals_gt, scene.mask)
        console.print(f"mean angular error vs ground truth: {err:.2f} deg", highlight=False)
