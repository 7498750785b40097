"""``stereodepth fuse-tsdf FRAMES... -o mesh.ply``: depth maps with known poses fused into one TSDF mesh."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from ..errors import InvalidInputError
from .common import check_output_file, console, guarded, progress_bar


def _positive(value: Optional[float], option: str) -> None:
    if value is not None and not (value > 0 and value != float("inf")):
        raise InvalidInputError(f"{option} must be a positive number, got {value}")


@guarded
def fuse_tsdf_command(
    frames: List[Path] = typer.Argument(..., metavar="FRAMES", help="Folders of depth maps with their cameras: "
                                        "an `mvs` output (depth/*.pfm, cameras/), an RGB-D folder (depth/*.png, "
                                        "color/, intrinsic.json, poses.txt) or stereo video frames (frames/*.pfm "
                                        "disparities, intrinsic.json, poses.txt; needs --baseline). Several "
                                        "folders are fused together (one world frame)."),
    output: Path = typer.Option(..., "-o", "--output", help="The mesh, a .ply file (with vertex colours when "
                                "every frame has a colour image)."),
    voxel: Optional[float] = typer.Option(None, "--voxel", help="Voxel edge in scene units (default: 1.5 times "
                                          "the median pixel footprint, depth / focal)."),
    trunc: Optional[float] = typer.Option(None, "--trunc", help="Half-width of the truncation band in scene units "
                                          "(default 4 voxels); wider than the depth noise."),
    depth_max: Optional[float] = typer.Option(None, "--depth-max", help="Ignore depths beyond this (scene units)."),
    min_weight: float = typer.Option(1.0, "--min-weight", help="Keep the surface where at least this many frames "
                                     "saw it."),
    depth_scale: float = typer.Option(1000.0, "--depth-scale", help="RGB-D depth PNGs: counts per scene unit "
                                      "(1000: millimetres for a scene in metres)."),
    baseline: Optional[float] = typer.Option(None, "--baseline", help="Video frames: the stereo baseline in scene "
                                             "units (depth = focal x baseline / disparity)."),
    images: Optional[Path] = typer.Option(None, "--images", help="An mvs output's photos, for vertex colours "
                                          "(default FRAMES/images when it exists)."),
    no_color: bool = typer.Option(False, "--no-color", help="Do not integrate colours."),
) -> None:
    """Fuse a sequence of depth maps with known poses into one surface: TSDF volume integration (Curless & Levoy
    1996; KinectFusion) on Open3D's voxel-block hash, then marching cubes. Needs the open3d extra.

    Examples:

      stereodepth fuse-tsdf fountain_mvs -o fountain_tsdf.ply --images ../shared/data/mvs/strecha_fountain_P11/images

      stereodepth fuse-tsdf rgbd_sequence -o room.ply --voxel 0.01 --depth-max 3

      stereodepth fuse-tsdf video_out -o street.ply --baseline 0.54 --voxel 0.05
    """
    from ..interop.frames import JoinedSequences, read_sequence
    from ..interop.open3d import require_open3d
    from ..interop.tsdf import default_voxel, fuse_tsdf, write_mesh

    check_output_file(output, "--output", (".ply",))
    _positive(voxel, "--voxel")
    _positive(trunc, "--trunc")
    _positive(depth_max, "--depth-max")
    _positive(min_weight, "--min-weight")
    _positive(depth_scale, "--depth-scale")
    _positive(baseline, "--baseline")
    if voxel is not None and trunc is not None and trunc <= voxel:
        raise InvalidInputError(f"--trunc ({trunc:g}) must be wider than one voxel (--voxel {voxel:g})")
    if len(set(p.resolve() for p in frames)) != len(frames):
        raise InvalidInputError("a FRAMES folder is given twice")
    parts = [read_sequence(p, depth_scale=depth_scale, baseline=baseline, images=images) for p in frames]
    if baseline is not None and not any(p.kind == "video" for p in parts):
        raise InvalidInputError("--baseline goes with video frames (frames/*.pfm); these folders hold depth")
    if images is not None and not any(p.kind == "mvs" for p in parts):
        raise InvalidInputError("--images goes with an mvs output (RGB-D folders have their own color/)")
    empty = [str(p.folder) for p in parts if len(p) == 0]
    if empty:
        raise InvalidInputError(f"no depth maps in {empty[0]}")
    seq = parts[0] if len(parts) == 1 else JoinedSequences(parts)
    require_open3d()
    if voxel is None:
        voxel = default_voxel(seq)
        if trunc is not None and trunc <= voxel:
            raise InvalidInputError(f"--trunc ({trunc:g}) must be wider than one voxel (the default voxel is "
                                    f"{voxel:g}); give --voxel or a wider --trunc")
    with progress_bar("integrating frames", total=len(seq)) as bar:
        mesh = fuse_tsdf(seq, voxel=voxel, trunc=trunc, depth_max=depth_max, min_weight=min_weight,
                         color=not no_color, progress=lambda done: bar.update(completed=done))
    write_mesh(output, mesh)
    console.print(f"{len(seq)} frames fused at voxel {voxel:.4g}: {len(mesh.vertices)} vertices, "
                  f"{len(mesh.triangles)} triangles; wrote {output}", highlight=False, soft_wrap=True)
