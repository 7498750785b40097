"""Depth sequences with an exactly known surface for the TSDF tests: the project's ray caster
(:mod:`stereodepth.mvs.synthetic`) renders textured planes, boxes and spheres seen by known cameras, and the
distance from any point to the union of those objects is computed in closed form."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from stereodepth.mvs import synthetic as syn


def planes_sequence(n_views: int = 6, size=(128, 96)):
    """(objects, Rendered) of the planes scene (a slanted wall and a card in front) on a 50-degree arc."""
    return syn.planes_objects(0), syn.planes_scene(n_views=n_views, size=size, spread=50)


def distance_to_objects(objects, X: np.ndarray) -> np.ndarray:
    """Distance from each point (N, 3) to the nearest object surface (bounded or infinite planes, spheres)."""
    out = []
    for ob in objects:
        if isinstance(ob, syn.Sphere):
            out.append(np.abs(np.linalg.norm(X - ob.center, axis=1) - ob.radius))
            continue
        n = np.cross(ob.u, ob.v)
        d = X - ob.origin
        a, b, c = d @ ob.u, d @ ob.v, d @ n
        if ob.extent is not None:
            a = np.clip(a, -ob.extent[0], ob.extent[0]) - a
            b = np.clip(b, -ob.extent[1], ob.extent[1]) - b
        else:
            a = b = np.zeros_like(c)
        out.append(np.sqrt(a * a + b * b + c * c))
    return np.min(out, axis=0)


def frames_of(r):
    """The rendering as TSDF frames (NaN where a ray hit nothing)."""
    from stereodepth.interop.frames import Frame

    return [Frame(n, r.K, R, t, np.where(np.isfinite(d), d, np.nan).astype(np.float32), img)
            for n, R, t, d, img in zip(r.names, r.Rs, r.ts, r.depths, r.images)]


def write_rgbd_folder(r, folder: Path, depth_scale: float = 1000.0) -> Path:
    """depth/*.png (uint16 counts), color/*.png, intrinsic.json, poses.txt (TUM, camera-to-world)."""
    from stereodepth.interop.frames import write_intrinsic, write_poses
    from stereodepth.io import write_image

    (folder / "depth").mkdir(parents=True)
    (folder / "color").mkdir()
    stems = [Path(n).stem for n in r.names]
    for stem, d, img in zip(stems, r.depths, r.images):
        write_image(folder / "depth" / f"{stem}.png",
                    np.where(np.isfinite(d), np.round(d * depth_scale), 0).astype(np.uint16))
        write_image(folder / "color" / f"{stem}.png", img)
    write_intrinsic(folder / "intrinsic.json", r.K, r.size)
    write_poses(folder / "poses.txt", stems, r.Rs, r.ts)
    return folder


def write_mvs_folder(r, folder: Path, fmt: str = "json") -> Path:
    """depth/*.pfm (NaN = none) and cameras/ in ``fmt`` (json, colmap, strecha), as `stereodepth mvs` writes them."""
    from stereodepth.io.pfm import write_pfm
    from stereodepth.mvs.formats import write_cameras

    (folder / "depth").mkdir(parents=True)
    for name, d in zip(r.names, r.depths):
        write_pfm(folder / "depth" / f"{Path(name).stem}.pfm", np.where(np.isfinite(d), d, np.nan).astype(np.float32),
                  invalid=np.nan)
    write_cameras(syn.as_scene(r), folder / "cameras", fmt)
    return folder


def write_video_folder(r, folder: Path, baseline: float) -> Path:
    """frames/*.pfm disparities d = f B / Z (inf = none), intrinsic.json, poses.txt."""
    from stereodepth.interop.frames import write_intrinsic, write_poses
    from stereodepth.io.pfm import write_pfm

    (folder / "frames").mkdir(parents=True)
    stems = [f"{k:06d}" for k in range(len(r.names))]
    for stem, d in zip(stems, r.depths):
        write_pfm(folder / "frames" / f"{stem}.pfm", (r.K[0, 0] * baseline / d).astype(np.float32))
    write_intrinsic(folder / "intrinsic.json", r.K, r.size)
    write_poses(folder / "poses.txt", stems, r.Rs, r.ts)
    return folder
