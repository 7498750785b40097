"""``stereodepth sfm IMAGES -o OUT``: structure from motion on photos alone (pycolmap, the mesh extra)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from .common import check_output_folder, console, guarded


@guarded
def sfm_command(
    # alike in shape only to `mvs`'s head (an input folder, the output folder, a method choice; cli/mvs.py)
    images: Path = typer.Argument(..., metavar="IMAGES", help="Folder of photos (jpg, png, tif...), at least 2."),
    output: Path = typer.Option(..., "-o", "--output", help="Output folder: sparse/ (COLMAP binary model), "
                                "database.db, sfm_top_view.png, sfm_summary.json, images (a link to IMAGES)."),
    matcher: str = typer.Option("auto", "--matcher", help="auto, exhaustive, sequential (video frames), spatial "
                                "(GPS in EXIF) or vocabtree (needs --vocab-tree). auto: exhaustive up to 100 "
                                "images, then sequential for numbered frames, vocabtree with a file, else "
                                "exhaustive."),
    vocab_tree: Optional[Path] = typer.Option(None, "--vocab-tree", help="A COLMAP vocabulary tree file (none is "
                                              "bundled)."),
    mapper: str = typer.Option("incremental", "--mapper", help="incremental or global (GLOMAP)."),
    camera_mode: str = typer.Option("single", "--camera-mode", help="single (shared intrinsics, one image size) "
                                    "or per-image."),
    camera_model: str = typer.Option("SIMPLE_RADIAL", "--camera-model", help="COLMAP camera model to fit "
                                     "(SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV, FULL_OPENCV)."),
    max_image_size: int = typer.Option(-1, "--max-image-size", help="Longest side SIFT sees (-1: full size); "
                                       "the model stays at full size."),
    max_features: int = typer.Option(8192, "--max-features", help="SIFT features per image."),
    threads: int = typer.Option(-1, "--threads", help="Worker threads (-1: all cores)."),
    seed: int = typer.Option(0, "--seed", help="Random seed of RANSAC and mapping."),
    verbose: bool = typer.Option(False, "--verbose", help="Show COLMAP's own log on stderr."),
    principal_point: bool = typer.Option(True, "--refine-principal-point/--centred-principal-point",
                                         help="After mapping, refine the principal point of a camera shared by 3 "
                                         "or more images (default), or keep it at the image centre."),
) -> None:
    """Recover cameras and sparse points from photos: SIFT, matching, mapping; a COLMAP model out.

    Prints registered images out of all, mean reprojection error, mean track length and the point count, and
    draws the cameras and points from above (OUT/sfm_top_view.png). Undistort the model before dense matching.

    Examples:

      stereodepth sfm ../shared/data/mvs/strecha_fountain_P11/images -o fountain_sfm --max-image-size 1024

      stereodepth sfm frames/ -o out --matcher sequential --camera-mode single
    """
    from ..mvs.mesh import require_pycolmap
    from ..sfm.run import SfMOptions, prepare, run_sfm

    options = SfMOptions(matcher=matcher, mapper=mapper, camera_mode=camera_mode, camera_model=camera_model,
                         max_image_size=max_image_size, max_features=max_features, vocab_tree=vocab_tree,
                         threads=threads, seed=seed, verbose=verbose, refine_principal_point=principal_point)
    photos, chosen = prepare(images, options)  # every check before any work
    if output.exists() and not output.is_dir():
        from ..errors import InvalidInputError

        raise InvalidInputError(f"output {output} exists and is not a folder")
    check_output_folder(output, "-o")  # under a file, or a folder that takes no files
    require_pycolmap()
    with console.status(f"structure from motion on {len(photos)} images ({chosen} matching)...") as status:
        result = run_sfm(images, output, options, progress=lambda stage: status.update(f"sfm: {stage}..."))
    console.print(result.summary(), highlight=False, soft_wrap=True)
    console.print(f"wrote {output}/sparse and {output}/sfm_top_view.png", highlight=False, soft_wrap=True)
