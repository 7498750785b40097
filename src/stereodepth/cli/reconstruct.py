"""``stereodepth reconstruct IMAGES -o OUT``: photos to a dense 3D model on the CPU, in one resumable command.

The stages, each resumable on its own:

1. structure from motion (:func:`stereodepth.sfm.run.run_sfm`) into ``OUT/sfm`` (COLMAP's model of the photos'
   cameras, lens included), skipped on a rerun whose photos and SfM options match ``OUT/sfm/inputs.json``;
2. undistortion to pinhole cameras: ``OUT/images`` and ``OUT/sparse``, the COLMAP text model of the undistorted
   cameras that the depth maps use;
3. the dense stage of ``stereodepth mvs`` (its workspace skips the views an earlier run finished), fusion into
   ``OUT/fused.ply`` and, with ``--mesh``, ``OUT/mesh.ply``.

With ``--scale S`` the depth maps are computed at S times the photos' size: they belong to ``OUT/sparse``'s cameras
scaled by S (docs/mvs.md).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer

from ..errors import InvalidInputError
from .common import check_output_folder, check_rerun, console, guarded, rerun_connect_option, rerun_option, rerun_url_option


@guarded
def reconstruct_command(
    images: Path = typer.Argument(..., help="Folder of photos."),
    output: Path = typer.Option(..., "-o", "--output", help="Output folder and resumable workspace: sfm/, sparse/, "
                                "images/, depth/, normal/, fused.ply (and mesh.ply)."),
    scale: float = typer.Option(1.0, "--scale", help="Dense matching at this fraction of the photos' size, in "
                                "(0, 1] (e.g. 0.5)."),
    mesh: bool = typer.Option(False, "--mesh", help="Also OUT/mesh.ply, the Poisson surface of the fused cloud."),
    method: str = typer.Option("patchmatch", "--method", help="patchmatch or planesweep."),
    views: Optional[int] = typer.Option(None, "--views", help="Source views per reference view (default: 5 for "
                                         "patchmatch, 4 for the others)."),
    min_views: int = typer.Option(3, "--min-views", help="Views that must agree on a fused point."),
    max_image_size: int = typer.Option(-1, "--max-image-size", help="Longest side SIFT sees (-1: full size)."),
    matcher: str = typer.Option("auto", "--matcher", help="auto, exhaustive, sequential, spatial or vocabtree."),
    mapper: str = typer.Option("incremental", "--mapper", help="incremental or global."),
    camera_mode: str = typer.Option("single", "--camera-mode", help="single (shared intrinsics) or per-image."),
    principal_point: bool = typer.Option(True, "--refine-principal-point/--centred-principal-point",
                                         help="SfM refines the principal point of a camera shared by 3 or more "
                                         "images (default), or keeps it at the image centre."),
    memory_budget: Optional[str] = typer.Option(None, "--memory-budget", help="Memory for the dense stage, e.g. "
                                                "2GB (see stereodepth mvs --help)."),
    workers: Optional[int] = typer.Option(None, "--workers", help="Dense views on a local Dask cluster of this "
                                          "many processes."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="Dense views on the Dask scheduler at this "
                                            "address; OUT must be on a folder every worker can reach."),
    # the Rerun options of every command that logs to Rerun (one typer parameter each; defined in cli/common.py)
    rerun: Optional[Path] = rerun_option(),
    rerun_connect: bool = rerun_connect_option(),
    rerun_url: Optional[str] = rerun_url_option(),
) -> None:
    """Photos to cameras, depth maps, a fused cloud and (with --mesh) a mesh: sfm, undistortion, mvs in one go.

    A rerun after Ctrl-C, a kill or a crash skips what is done: the SfM model when the photos and its options are
    the same, and every view whose depth maps are written.

    Examples:

      stereodepth reconstruct ../shared/data/mvs/strecha_fountain_P11/images -o fountain --scale 0.5

      stereodepth reconstruct photos/ -o model --mesh --max-image-size 1600

      stereodepth reconstruct photos/ -o /shared/model --scheduler tcp://head:8786

      stereodepth reconstruct photos/ -o model --scale 0.25 --rerun model.rrd
    """
    from ..mvs.mesh import require_pycolmap
    from ..mvs.run import default_sources, methods
    from ..sfm.run import SfMOptions, prepare
    from .common import parse_size

    options = SfMOptions(matcher=matcher, mapper=mapper, camera_mode=camera_mode, max_image_size=max_image_size,
                         refine_principal_point=principal_point)
    photos, chosen = prepare(images, options)  # the photos and the SfM options, before any work
    if not 0 < scale <= 1:
        raise InvalidInputError(f"--scale must be in (0, 1], got {scale}")
    if method not in methods() or method == "voxels":
        raise InvalidInputError(f"unknown --method {method!r}; use patchmatch or planesweep")
    if mesh and method != "patchmatch":
        raise InvalidInputError("--mesh needs normals: use --method patchmatch")
    views = default_sources(method) if views is None else views
    if views < 1:
        raise InvalidInputError(f"--views must be >= 1, got {views}")
    if not 1 <= min_views <= len(photos.names):
        raise InvalidInputError(f"--min-views must be in 1..{len(photos.names)} (the photos), got {min_views}")
    if workers is not None and workers < 1:
        raise InvalidInputError(f"--workers must be >= 1, got {workers}")
    if workers is not None and scheduler is not None:
        raise InvalidInputError("give --workers or --scheduler, not both")
    budget = parse_size(memory_budget, "--memory-budget") if memory_budget is not None else None
    check_output_folder(output, "-o")
    rerun_url = check_rerun(rerun, rerun_connect, rerun_url)
    require_pycolmap()
    scene = _sparse_model(images, output, options, photos, chosen)
    from .mvs import run_dense, undistorted

    scene = undistorted(scene, output)
    _write_pinhole_model(scene, output)
    if scale != 1.0:
        scene = scene.scaled(scale)
    run_dense(scene, output, method, views, None, min_views, budget, workers, scheduler,
              mesh_depth=10 if mesh else None, mesh_trim=7.0, rerun=rerun, rerun_url=rerun_url)


def _inputs_key(photos, options) -> dict:
    """What the SfM model was computed from: each photo's name, size and modification time, and the options."""
    files = {}
    for name in photos.names:
        st = (Path(photos.folder) / name).stat()
        files[name] = [st.st_size, st.st_mtime_ns]
    return {"photos": files, "options": {k: str(v) for k, v in vars(options).items()}}


def _sparse_model(images: Path, output: Path, options, photos, chosen: str):
    """Stage 1: the SfM model in OUT/sfm (reused when its inputs match), read as a Scene of the photos."""
    from ..io.atomic import atomic_write_bytes
    from ..mvs.colmap import read_colmap
    from ..sfm.run import run_sfm

    sfm = output / "sfm"
    key = _inputs_key(photos, options)
    marker = sfm / "inputs.json"
    done = marker.is_file() and (sfm / "sparse").is_dir() and json.loads(marker.read_text()) == key
    if done:
        console.print("sfm: the model in OUT/sfm matches the photos and options; reusing it", highlight=False)
    else:
        with console.status(f"structure from motion on {len(photos.names)} images ({chosen} matching)...") as status:
            result = run_sfm(images, sfm, options, progress=lambda stage: status.update(f"sfm: {stage}..."))
        console.print(result.summary(), highlight=False, soft_wrap=True)
        atomic_write_bytes(marker, (json.dumps(key, indent=1) + "\n").encode())
    return read_colmap(sfm, image_dir=photos.folder)


def _write_pinhole_model(scene, output: Path) -> None:
    """Stage 2's model: OUT/sparse, the COLMAP text model of the pinhole cameras the depth maps belong to."""
    from ..mvs.colmap import write_colmap_text

    write_colmap_text(scene, output / "sparse")
