"""``stereodepth mvs SCENE -o OUT``: multi-view stereo on a scene folder (COLMAP, Strecha, Middlebury or JSON)."""

from __future__ import annotations

from contextlib import nullcontext
from pathlib import Path
from typing import Optional

import typer

from ..errors import InvalidInputError
from .common import (check_rerun, console, guarded, progress_bar, rerun_connect_option, rerun_option,
                     rerun_url_option)


@guarded
def mvs_command(
    # alike in shape only to `sfm`'s head (an input folder, the output folder, a method choice; cli/sfm.py)
    scene_path: Path = typer.Argument(..., metavar="SCENE", help="Scene folder (COLMAP, Strecha, Middlebury *_par.txt, scene.json) or file."),
    output: Path = typer.Option(..., "-o", "--output", help="Output folder, also the resumable workspace "
                                "(depth/, normal/, cameras/, fused.ply, depth_montage.png; docs/mvs.md)."),
    method: str = typer.Option("patchmatch", "--method", help="patchmatch, planesweep, voxels (voxel colouring / "
                               "space carving) or mvsnet (the learned cost volume; needs --weights)."),
    weights: Optional[Path] = typer.Option(None, "--weights", help="--method mvsnet: an MVSNet checkpoint "
                                           "(MVSNet_pytorch's layout; the learned extra)."),
    min_confidence: float = typer.Option(0.3, "--min-confidence", help="--method mvsnet: drop depths whose "
                                         "photometric confidence is below this (0..1)."),
    scale: float = typer.Option(1.0, "--scale", help="Resize images and cameras by this factor first (e.g. 0.5)."),
    views: Optional[int] = typer.Option(None, "--views", help="Source views per reference view (default: 5 for "
                                         "patchmatch, 4 for the others)."),
    depth_range: Optional[str] = typer.Option(None, "--depth-range", help="NEAR,FAR z-depth in scene units (default: from sparse points)."),
    min_views: int = typer.Option(3, "--min-views", help="Views that must agree on a fused point."),
    mesh: bool = typer.Option(False, "--mesh", help="Also mesh.ply: Poisson surface of the fused cloud (needs the "
                              "mesh extra, pycolmap; PatchMatch normals)."),
    mesh_depth: int = typer.Option(10, "--mesh-depth", help="Octree depth of the Poisson mesh (finer with more)."),
    mesh_trim: float = typer.Option(7.0, "--mesh-trim", help="Cut mesh triangles where the cloud's density is below "
                                    "this (0 keeps the closed surface; small clouds need less)."),
    memory_budget: Optional[str] = typer.Option(None, "--memory-budget", help="Memory for the whole scene, e.g. "
                                                "2GB: one view's PatchMatch arrays plus a cache of images and maps "
                                                "(default 4 GiB per view, cache unbounded)."),
    workers: Optional[int] = typer.Option(None, "--workers", help="Compute the views on a local Dask cluster of "
                                          "this many processes (the dask extra)."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="Compute the views on the Dask scheduler at "
                                            "this address (tcp://host:8786); OUT must be on a folder every worker "
                                            "can reach."),
    figures: bool = typer.Option(True, "--figures/--no-figures", help="Write OUT/figures/<view>.png: each image "
                                 "beside its depth map with a colour bar."),
    rerun: Optional[Path] = rerun_option(),
    rerun_connect: bool = rerun_connect_option(),
    rerun_url: Optional[str] = rerun_url_option(),
) -> None:
    """Depth and normal maps for every view, fused into one point cloud (and meshed with --mesh).

    Each view's maps are written to OUT as soon as it is done; a rerun with the same inputs (after Ctrl-C, a kill
    or a crash) skips the finished views, and a run with other inputs replaces OUT's results.

    Examples:

      stereodepth mvs ../shared/data/mvs/strecha_fountain_P11 -o fountain --scale 0.5

      stereodepth mvs scene/ -o out --mesh

      stereodepth mvs ../shared/data/mvs/strecha_fountain_P11 -o fountain --memory-budget 2GB

      stereodepth mvs scene/ -o /shared/out --scheduler tcp://head:8786

      stereodepth mvs scene/ -o out --method mvsnet --weights mvsnet.pt

      stereodepth mvs ../shared/data/mvs/strecha_fountain_P11 -o fountain --scale 0.25 --rerun fountain.rrd
    """
    from ..mvs import read_scene
    from ..mvs.run import check_min_views, default_sources, methods
    from ..mvs.scene import check_depth_range
    from ..mvs.workspace import check_output_folder
    from .common import parse_size

    views = default_sources(method) if views is None else views
    if views < 1:
        raise InvalidInputError(f"--views must be >= 1, got {views}")
    if min_views < 1:
        raise InvalidInputError(f"--min-views must be >= 1, got {min_views}")
    if mesh:
        if method != "patchmatch":
            raise InvalidInputError("--mesh needs normals: use --method patchmatch")
        if not 1 <= mesh_depth <= 16:
            raise InvalidInputError(f"--mesh-depth must be in 1..16, got {mesh_depth}")
        if mesh_trim < 0:
            raise InvalidInputError(f"--mesh-trim must be >= 0, got {mesh_trim}")
        from ..mvs.mesh import require_pycolmap

        require_pycolmap()  # a missing extra is refused before any work
    rng = None
    if depth_range is not None:
        parts = depth_range.split(",")
        if len(parts) != 2:
            raise InvalidInputError(f"--depth-range takes NEAR,FAR, got {depth_range!r}")
        rng = check_depth_range(parts)
    if method not in methods():
        raise InvalidInputError(f"unknown --method {method!r}; choose one of {', '.join(methods())}")
    params = {}
    if method == "mvsnet" or weights is not None:
        if method != "mvsnet":
            raise InvalidInputError("--weights goes with --method mvsnet")
        if weights is None or not weights.is_file():
            raise InvalidInputError(f"--method mvsnet needs --weights FILE, an MVSNet checkpoint; got {weights}")
        from ..learned.extra import require_torch

        if not 0 <= min_confidence <= 1:
            raise InvalidInputError(f"--min-confidence must be in [0, 1], got {min_confidence}")
        require_torch("--method mvsnet")
        params.update(weights=str(weights), min_confidence=min_confidence)
    budget = parse_size(memory_budget, "--memory-budget") if memory_budget is not None else None
    if workers is not None and workers < 1:
        raise InvalidInputError(f"--workers must be >= 1, got {workers}")
    if workers is not None and scheduler is not None:
        raise InvalidInputError("give --workers or --scheduler, not both")
    if (workers is not None or scheduler is not None) and method == "voxels":
        raise InvalidInputError("--workers and --scheduler need --method patchmatch or planesweep")
    check_output_folder(output)
    rerun_url = check_rerun(rerun, rerun_connect, rerun_url)
    scene = read_scene(scene_path, rng)
    check_min_views(scene, method, min_views)
    scene = undistorted(scene, output)
    if scene.points is None and scene.depth_range is None:
        from ..mvs.workspace import with_cached_sparse_points

        console.print("no sparse points or --depth-range: triangulating feature matches for the depth range "
                      "(kept in OUT/.work for a rerun)", highlight=False)
        scene = with_cached_sparse_points(scene, output)
    if scale != 1.0:
        scene = scene.scaled(scale)
    run_dense(scene, output, method, views, rng, min_views, budget, workers, scheduler,
              mesh_depth=mesh_depth if mesh else None, mesh_trim=mesh_trim, figures=figures, rerun=rerun,
              rerun_url=rerun_url, **params)


def run_dense(scene, output: Path, method: str, views: int, rng, min_views: int, budget: int | None,
              workers: int | None, scheduler: str | None, *, mesh_depth: int | None, mesh_trim: float,
              figures: bool = False, rerun: Path | None = None, rerun_url: str | None = None, **params) -> None:
    """The dense stage of ``mvs`` and ``reconstruct`` on a pinhole scene: every view's maps into the workspace at
    ``output`` (a progress bar per pass), fusion, the summary outputs (and the mesh with ``mesh_depth``), with
    ``figures`` OUT/figures/, with ``rerun`` / ``rerun_url`` the Rerun log, all staged with the summary."""
    from ..io import staged_outputs
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from ..mvs.run import compute, write_outputs

    n = len(scene)
    passes = 1  # voxels and planesweep report once per view
    if method == "patchmatch":
        from ..mvs.methods import patchmatch_params

        pm = patchmatch_params(views, None, **params)
        passes = pm.passes(pm.level_count(scene))
    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  console=console, transient=False) as bar:
        task = bar.add_task(f"{method} on {n} views ({scene.views[0].size[0]}x{scene.views[0].size[1]})",
                            total=n * passes)
        result = compute(scene, method, views, rng, min_views, progress=lambda stage, i: bar.advance(task),
                         out=output, memory_budget=budget, workers=workers, scheduler=scheduler, **params)
    with staged_outputs() as stage:  # the figures and the .rrd appear with the summary outputs, or none of them
        if figures:
            _write_figures(stage.folder(output / "figures"), scene, result.depths)
        if rerun is not None or rerun_url is not None:
            from ..interop.rerun import log_scene, rerun_log

            with rerun_log(stage.file(rerun) if rerun is not None else None, rerun_url, "stereodepth mvs") as log:
                log_scene(log, scene, result.depths, result.cloud)
                for stage_name, seconds in result.seconds.items():
                    log.timing(stage_name, seconds)
        meshing = progress_bar(f"Poisson meshing (octree depth {mesh_depth})") if mesh_depth else nullcontext()
        with meshing:  # a spinner with the elapsed time on a terminal: the mesher reports no progress of its own
            write_outputs(scene, result, output, mesh_depth=mesh_depth, mesh_trim=mesh_trim)
    console.print(f"{len(result.cloud)} fused points; depth maps {result.seconds['depth']:.1f} s, fusion "
                  f"{result.seconds['fusion']:.1f} s; wrote {output}", highlight=False, soft_wrap=True)

def _write_figures(folder: Path, scene, depths) -> None:
    """``<stem>.png`` per view: the image beside its depth map (:func:`stereodepth.viz.figure.depth_figure`)."""
    from ..viz.figure import depth_figure, write_figure

    for i, view in enumerate(scene.views):
        write_figure(folder / f"{view.stem}.png", depth_figure(view.image(), depths[i], title=view.name))


def undistorted(scene, output: Path):
    """Dense matching only ever sees pinhole views (as COLMAP's image_undistorter prepares them): views with a lens
    are undistorted into OUT/images first (the images the depth maps belong to); a lens that cannot be undistorted
    is refused."""
    from ..mvs.undistort import distorted_views, undistort_scene

    bent = distorted_views(scene)
    if not bent:
        return scene
    console.print(f"undistorting {len(bent)} of {len(scene)} views to pinhole cameras (OUT/images)",
                  highlight=False)
    return undistort_scene(scene, folder=Path(output) / "images")
