"""``stereodepth complete``: dense depth from sparse depth (LiDAR) and the image, optionally with the right view."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from ..errors import InvalidInputError
from .common import check_output_file, console, guarded

METHODS = ("guided", "ip-basic", "ip-basic-multiscale", "stereo")
_POINT_SUFFIXES = (".bin", ".npy", ".txt", ".csv")


def _is_middlebury(path: Path) -> bool:
    try:
        return "cam0" in path.read_text(errors="replace")
    except OSError:
        raise InvalidInputError(f"calib file {path} is unreadable") from None


def _read_sparse(path: Path, calib: Optional[Path], velo_to_cam: Optional[Path], camera: int,
                 shape: tuple[int, int]):
    import numpy as np

    from ..completion.sparse import project_points, read_lidar_calib, read_velodyne
    from ..io.kitti import read_kitti_depth
    from ..io.pfm import read_pfm

    suffix = path.suffix.lower()
    if suffix in _POINT_SUFFIXES:
        if calib is None or _is_middlebury(calib):
            raise InvalidInputError(f"LiDAR points {path} need --calib with KITTI's P{camera} (and R0_rect, "
                                    "Tr_velo_to_cam, or --velo-to-cam) to be projected into the image")
        lidar_calib = read_lidar_calib(calib, velo_to_cam, camera=camera)
        return project_points(read_velodyne(path), lidar_calib, shape)
    if suffix == ".png":
        sparse = read_kitti_depth(path)
    elif suffix == ".pfm":
        sparse = read_pfm(path)
        if sparse.ndim != 2:
            raise InvalidInputError(f"sparse depth {path} must be a 1-channel PFM, got shape {sparse.shape}")
        sparse = np.where(np.isfinite(sparse) & (sparse > 0), sparse, np.nan).astype(np.float32)
    else:
        raise InvalidInputError(f"sparse input {path}: use a KITTI depth PNG (uint16, m x 256), a depth PFM (NaN or "
                                f"inf = none) or LiDAR points ({', '.join(_POINT_SUFFIXES)}); got {suffix!r}")
    if sparse.shape != shape:
        raise InvalidInputError(f"sparse depth {path} is {sparse.shape[1]}x{sparse.shape[0]} but the image is "
                                f"{shape[1]}x{shape[0]}")
    return sparse


def _stereo_calib(calib: Path, camera: int, shape: tuple[int, int]):
    from ..datasets.kitti import parse_calib
    from ..io.middlebury import read_calib

    if _is_middlebury(calib):
        return read_calib(calib)
    c = parse_calib(calib, (f"P{camera}", f"P{camera + 1}"))
    c.width, c.height = shape[1], shape[0]
    return c


@guarded
def complete_command(
    sparse: Path = typer.Argument(..., help="Sparse depth: a KITTI depth PNG, a depth PFM or LiDAR points "
                                            "(.bin/.npy/.txt, with --calib)."),
    image: Path = typer.Option(..., "--image", "-i", help="The (left) image the depth belongs to."),
    output: Path = typer.Option(..., "-o", "--output", help="The dense depth, a .pfm file (NaN = no depth)."),
    right: Optional[Path] = typer.Option(None, "--right", "-r", help="The right image: LiDAR-guided stereo."),
    # --calib, --velo-to-cam and --method, --max-disparity below are alike in shape only (typer options whose help
    # spans lines): four different settings, each its own typer parameter
    calib: Optional[Path] = typer.Option(None, "--calib", "-c",
                                         help="Middlebury calib.txt or a KITTI calib file (P0..P3; R0_rect and "
                                              "Tr_velo_to_cam for LiDAR points)."),
    velo_to_cam: Optional[Path] = typer.Option(None, "--velo-to-cam",
                                               help="KITTI raw calib_velo_to_cam.txt (R, T), with "
                                                    "calib_cam_to_cam.txt as --calib."),
    camera: int = typer.Option(2, "--camera", help="KITTI camera of the image (its P; the right view is the next)."),
    # alike in shape only to --calib and --velo-to-cam above (see there)
    method: Optional[str] = typer.Option(None, "--method", "-m",
                                         help="guided, ip-basic, ip-basic-multiscale or stereo (default: stereo "
                                              "with --right, else guided)."),
    max_disparity: Optional[int] = typer.Option(None, "--max-disparity",
                                                help="Stereo search range (default: calib ndisp - 1, or 1.25 x the "
                                                     "largest LiDAR disparity)."),
) -> None:
    """Complete sparse depth into a dense depth map, guided by the image (and the right view, if given).

    Depth keeps the unit of the input (m for KITTI PNGs and LiDAR, the calib's unit for Middlebury).

    Examples:

        stereodepth complete 0000000005.png --image image_02.png -o dense.pfm

        stereodepth complete scan.bin --image left.png --calib calib.txt -o dense.pfm --method ip-basic

        stereodepth complete lidar.pfm --image im0.png --right im1.png --calib calib.txt -o dense.pfm
    """
    import time

    import numpy as np

    from ..io.images import read_image
    from ..io.pfm import write_pfm

    chosen = method or ("stereo" if right is not None else "guided")
    if chosen not in METHODS:
        raise InvalidInputError(f"--method must be one of {', '.join(METHODS)}, got {chosen!r}")
    if chosen == "stereo" and (right is None or calib is None):
        raise InvalidInputError("--method stereo needs --right RIGHT and --calib CALIB (to turn depth into "
                                "disparity)")
    if right is not None and chosen != "stereo":
        raise InvalidInputError(f"--right is used by --method stereo only, not {chosen}")
    check_output_file(output, "output", (".pfm",))
    if max_disparity is not None and max_disparity < 1:
        raise InvalidInputError(f"--max-disparity must be >= 1, got {max_disparity}")
    for name, path in (("SPARSE", sparse), ("--image", image), ("--right", right), ("--calib", calib),
                       ("--velo-to-cam", velo_to_cam)):
        if path is not None and not path.is_file():
            raise InvalidInputError(f"{name} {path} does not exist or is not a file")
    left = read_image(image)
    shape = left.shape[:2]
    right_image = read_image(right) if right is not None else None
    if right_image is not None and right_image.shape[:2] != shape:
        raise InvalidInputError(f"--right is {right_image.shape[1]}x{right_image.shape[0]} but --image is "
                                f"{shape[1]}x{shape[0]}")
    stereo_calib = _stereo_calib(calib, camera, shape) if chosen == "stereo" else None
    depth = _read_sparse(sparse, calib, velo_to_cam, camera, shape)
    n = int(np.isfinite(depth).sum())
    if n < 3:
        raise InvalidInputError(f"sparse input {sparse} gives {n} depth sample(s) in the image; completion needs >= 3")

    t0 = time.perf_counter()
    if chosen == "guided":
        from ..completion.guided import guided_completion

        dense = guided_completion(depth, left)
    elif chosen.startswith("ip-basic"):
        from ..completion.ip_basic import ip_basic

        dense = ip_basic(depth, variant="multiscale" if chosen.endswith("multiscale") else "fast")
    else:
        from ..completion.lidar_stereo import lidar_guided_stereo
        from ..depth import depth_to_disparity, disparity_to_depth

        c = stereo_calib
        disp = depth_to_disparity(depth, c.focal, c.baseline, c.doffs)
        top = max_disparity or (int(c.ndisp) - 1 if c.ndisp else int(np.ceil(1.25 * np.nanmax(disp))))
        top = min(top, shape[1] - 1)
        result = lidar_guided_stereo(left, right_image, disp, top)
        dense = disparity_to_depth(result.disparity, c.focal, c.baseline, c.doffs)
    elapsed = time.perf_counter() - t0
    write_pfm(output, dense.astype(np.float32), invalid=np.nan)
    share = 100.0 * float(np.isfinite(dense).mean())
    console.print(f"{n} samples -> {share:.1f} % dense with {chosen} in {elapsed:.2f} s; wrote {output}")
