"""Poisson surface reconstruction of a fused point cloud (the ``mesh`` extra: pycolmap).

Screened Poisson reconstruction (Kazhdan & Hoppe, "Screened Poisson surface reconstruction", ACM ToG 32(3), 2013,
doi:10.1145/2487228.2487237) fits an indicator function χ whose gradient matches the oriented points' normal field
V and whose zero-crossing passes through the points:

    E(χ) = ∫ ‖∇χ(x) − V(x)‖² dx + α Σ_p χ(p)²

solved on an octree of depth ``depth``; the mesh is χ's iso-surface, with the triangles that lie where the points
are sparse (octree density below ``trim``) cut away. COLMAP's implementation does the work (pycolmap's CPU wheel
has it: ``pycolmap.poisson_meshing``); this module checks the input, passes the options and reads the result back.
It needs the normals that fusion writes (:func:`stereodepth.mvs.fusion.fuse` with PatchMatch normals); read the
mesh back with :func:`stereodepth.io.read_ply_mesh`.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from ..errors import FileFormatError, InvalidInputError, MissingExtraError


def require_pycolmap():
    """pycolmap, or MissingExtraError naming the extra. OpenCV is loaded first: with pycolmap's wheel loaded before
    it, ``cv2.imwrite`` of a PNG aborts the process (their bundled PNG libraries clash, heap corruption)."""
    import cv2  # noqa: F401  (the load order above)

    try:
        import pycolmap
    except ImportError:
        raise MissingExtraError('meshing needs pycolmap: pip install "stereodepth[mesh]"') from None
    return pycolmap


def poisson_mesh(cloud_path: str | os.PathLike, mesh_path: str | os.PathLike, *, depth: int = 10,
                 point_weight: float = 1.0, trim: float = 7.0, threads: int = -1) -> Path:
    """Mesh the PLY point cloud at ``cloud_path`` (x, y, z with nx, ny, nz) into the PLY mesh ``mesh_path``.

    Parameters:
        depth: octree depth (default 10; each level halves the finest cell; 10 gives cells of 1/1024 of the
            cloud's extent).
        point_weight: α, the weight of the screening term that pulls the surface through the points (default 1).
        trim: triangles whose octree density is below this are removed (default 7; COLMAP's 10 cut real surface
            off the fountain-P11 cloud at depth 10: benchmarks/RESULTS.md); 0 keeps the closed surface.
        threads: worker threads (default -1: all cores).

    Returns the mesh path. Raises MissingExtraError without pycolmap, InvalidInputError for bad options or a
    cloud without normals, FileFormatError when no mesh comes out. The mesh is written atomically.
    """
    from ..io.atomic import atomic_path
    from ..io.ply import read_ply_header

    if not 1 <= depth <= 16:
        raise InvalidInputError(f"Poisson octree depth must be in 1..16, got {depth}")
    if point_weight < 0 or trim < 0:
        raise InvalidInputError(f"point_weight and trim must be >= 0, got {point_weight}, {trim}")
    cloud = Path(cloud_path)
    names, count = read_ply_header(cloud)
    if not {"nx", "ny", "nz"} <= set(names):
        raise InvalidInputError(f"{cloud} has no normals (nx, ny, nz): Poisson meshing needs oriented points; fuse "
                                "PatchMatch depth maps with their normals")
    if count < 10:
        raise InvalidInputError(f"{cloud} has {count} points; Poisson meshing needs at least 10")
    pycolmap = require_pycolmap()
    options = pycolmap.PoissonMeshingOptions(depth=int(depth), point_weight=float(point_weight), trim=float(trim),
                                             num_threads=int(threads))
    with tempfile.TemporaryDirectory() as folder, atomic_path(mesh_path) as tmp:
        raw = Path(folder) / "mesh.ply"
        pycolmap.poisson_meshing(str(cloud), str(raw), options)
        if not raw.is_file() or raw.stat().st_size == 0:
            raise FileFormatError(f"Poisson meshing of {cloud} produced no mesh")
        if read_ply_header(raw, element="face")[1] == 0:
            raise InvalidInputError(f"Poisson meshing of {cloud} left no triangles: trim {trim:g} removed them all "
                                    "(a sparse cloud has low densities); lower the trim (--mesh-trim), e.g. 0")
        tmp.write_bytes(raw.read_bytes())
    return Path(mesh_path)


__all__ = ["poisson_mesh"]
