"""COLMAP's dense workspace (the layout ``image_undistorter`` writes and ``patch_match_stereo`` / ``stereo_fusion``
read), so that COLMAP's fusion and meshers run on our depth maps and we read theirs.

Layout of a workspace folder::

    images/<name>                                   the undistorted images (pinhole cameras)
    sparse/cameras.txt, images.txt, points3D.txt    the model (COLMAP text; the binary files are read too)
    stereo/depth_maps/<name>.<kind>.bin             z-depth, <kind> = photometric or geometric; <= 0: none
    stereo/normal_maps/<name>.<kind>.bin            camera-frame unit normals, 3 channels
    stereo/patch-match.cfg                          per image: its name, then "__auto__, N" (sources to pick)
    stereo/fusion.cfg                               the names of the images to fuse, one per line

The array files (COLMAP's ``mvs::Mat<float>``) are a text header ``WIDTH&HEIGHT&CHANNELS&`` and then
WIDTH·HEIGHT·CHANNELS little-endian float32, channel after channel, each channel row after row: value (row, col,
c) sits at index ``c·W·H + row·W + col`` (a NumPy (C, H, W) array in C order).

Pixel convention: COLMAP's dense stage back-projects pixel (col, row) as ``K⁻¹ (col, row, 1)`` with the model's K,
without the half pixel of its sparse convention (where the first pixel's centre is (0.5, 0.5)). The workspace is
therefore written and read with that rule (cx, cy as the package has them, ``offset=0`` in mvs/colmap.py), which
places our depth maps exactly under COLMAP's fusion, and COLMAP's own maps exactly as its fusion sees them.

Fusion needs to know which images overlap: it counts the sparse points two images share. When the scene has no
tracks, the writer makes some from the depth maps: a grid of pixels of each map, back-projected, and each point
listed in every image whose depth map agrees with it (1 % in depth).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import FileFormatError, InvalidInputError
from ..io.atomic import atomic_write_bytes, staged_folder
from .maps import DepthMap, NormalMap
from .scene import Scene

KINDS = ("photometric", "geometric")


def read_colmap_array(path) -> np.ndarray:
    """A COLMAP ``.bin`` array: (H, W) float32 for one channel, else (H, W, C)."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise FileFormatError(f"cannot read {path}: {exc.strerror}") from None
    head, pos = [], 0
    for _ in range(3):
        end = data.find(b"&", pos, pos + 24)
        try:
            head.append(int(data[pos:end].decode("ascii")) if end > pos else -1)
        except (UnicodeDecodeError, ValueError):
            head.append(-1)
        pos = end + 1
    w, h, c = head
    if min(head) <= 0:
        raise FileFormatError(f"{path} is not a COLMAP array (header WIDTH&HEIGHT&CHANNELS& expected)")
    if len(data) - pos != 4 * w * h * c:
        raise FileFormatError(f"{path}: header says {w}x{h}x{c} float32 ({4 * w * h * c} bytes), the file holds "
                              f"{len(data) - pos}")
    a = np.frombuffer(data, dtype="<f4", offset=pos).reshape(c, h, w).astype(np.float32)
    return a[0] if c == 1 else np.ascontiguousarray(a.transpose(1, 2, 0))


def write_colmap_array(path, array: np.ndarray) -> Path:
    """Write (H, W) or (H, W, C) values as a COLMAP ``.bin`` array, atomically."""
    a = np.asarray(array, dtype=np.float32)
    if a.ndim == 2:
        a = a[..., None]
    if a.ndim != 3 or 0 in a.shape:
        raise InvalidInputError(f"a COLMAP array is (H, W) or (H, W, C), got shape {np.shape(array)}")
    h, w, c = a.shape
    body = np.ascontiguousarray(a.transpose(2, 0, 1)).astype("<f4").tobytes()
    return atomic_write_bytes(path, f"{w}&{h}&{c}&".encode("ascii") + body)


@dataclass(frozen=True, eq=False)
class ColmapWorkspace:
    """A dense workspace read back: its scene (pinhole views, images in ``images/``) and the maps found."""
    scene: Scene
    depth_maps: tuple[DepthMap, ...]
    normal_maps: tuple[NormalMap, ...]


def _tracks(scene: Scene, depth_maps, per_view: int, tol: float = 0.01):
    """(points (N, 3), observations: list of [(view index, x, y)]) from a pixel grid of every depth map."""
    by_name = {d.name: d for d in depth_maps}
    index = {v.name: i for i, v in enumerate(scene.views)}
    points, obs = [], []
    for dm in depth_maps:
        h, w = dm.depth.shape
        step = max(1, int(np.sqrt(h * w / per_view)))
        ys, xs = np.mgrid[step // 2:h:step, step // 2:w:step].reshape(2, -1)
        z = dm.depth[ys, xs]
        ok = np.isfinite(z) & (z > 0)
        X = dm.view.backproject(dm.depth)[ys[ok], xs[ok]]
        seen = [[(index[dm.name], float(x), float(y))] for x, y in zip(xs[ok], ys[ok])]
        for other in depth_maps:
            if other is dm:
                continue
            uv, zj = other.view.project(X)
            oh, ow = other.depth.shape
            with np.errstate(invalid="ignore"):
                q = np.round(uv)
                inside = (zj > 0) & (q[:, 0] >= 0) & (q[:, 0] <= ow - 1) & (q[:, 1] >= 0) & (q[:, 1] <= oh - 1)
            k = np.nonzero(inside)[0]
            dj = by_name[other.name].depth[q[k, 1].astype(int), q[k, 0].astype(int)]
            with np.errstate(invalid="ignore"):
                agree = np.abs(dj - zj[k]) <= tol * zj[k]
            for n in k[agree]:
                seen[n].append((index[other.name], float(uv[n, 0]), float(uv[n, 1])))
        for x, s in zip(X, seen):
            if len(s) >= 2:
                points.append(x)
                obs.append(s)
    return np.array(points).reshape(-1, 3), obs


def _write_model(scene: Scene, folder: Path, points: np.ndarray, obs) -> None:
    from .colmap import _colmap_params, rotation_to_quaternion

    folder.mkdir(parents=True, exist_ok=True)
    per_image = [[] for _ in scene.views]  # (x, y, point id)
    tracks = []
    for pid, track in enumerate(obs, start=1):
        els = []
        for i, x, y in track:
            els.append(f"{i + 1} {len(per_image[i])}")
            per_image[i].append(f"{x:.6f} {y:.6f} {pid}")
        tracks.append(els)
    cams = ["# CAMERA_ID MODEL WIDTH HEIGHT PARAMS[] (dense convention: cx, cy without COLMAP's half pixel)"]
    ims = ["# IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME", "# POINTS2D[] as (X, Y, POINT3D_ID)"]
    for i, v in enumerate(scene.views, start=1):
        model, params = _colmap_params(v, 0.0)
        if model != "PINHOLE":
            raise InvalidInputError(f"view {v.name} is not a pinhole camera ({model}); undistort the scene first "
                                    "(stereodepth.mvs.undistort.undistort_scene)")
        cams.append(f"{i} {model} {v.size[0]} {v.size[1]} " + " ".join(f"{p:.17g}" for p in params))
        q = rotation_to_quaternion(v.R)
        ims.append(f"{i} " + " ".join(f"{x:.17g}" for x in (*q, *v.t)) + f" {i} {v.name}")
        ims.append(" ".join(per_image[i - 1]))
    pts = ["# POINT3D_ID X Y Z R G B ERROR TRACK[] as (IMAGE_ID, POINT2D_IDX)"]
    for pid, (p, els) in enumerate(zip(points, tracks), start=1):
        pts.append(f"{pid} {p[0]:.9g} {p[1]:.9g} {p[2]:.9g} 128 128 128 0 " + " ".join(els))
    for name, lines in (("cameras.txt", cams), ("images.txt", ims), ("points3D.txt", pts)):
        atomic_write_bytes(folder / name, ("\n".join(lines) + "\n").encode("utf-8"))


def write_colmap_workspace(scene: Scene, depth_maps, normal_maps, folder, kind: str = "geometric",
                           n_sources: int = 20, tracks_per_view: int = 2000) -> Path:
    """Write ``scene`` (pinhole views) with its ``depth_maps`` (DepthMaps) and ``normal_maps`` (NormalMaps, or None
    to derive them from the depths) as a COLMAP dense workspace ``folder`` (see the module docstring), through a
    staging folder: it appears complete or not at all. Each map must belong to a view of the scene, at that view's
    size. Returns the folder.

    Example::

        write_colmap_workspace(scene, depth_maps_of(scene, res.depths), normal_maps_of(scene, res.normals), "ws")
        pycolmap.stereo_fusion("ws/fused.ply", "ws")
    """
    from ..io.images import write_image
    from ..geometry.normals import normals_from_depth

    if kind not in KINDS:
        raise InvalidInputError(f"map kind must be photometric or geometric, got {kind!r}")
    depth_maps = list(depth_maps)
    if not depth_maps:
        raise InvalidInputError("a dense workspace needs at least one depth map")
    names = {v.name: v for v in scene.views}
    for m in depth_maps + list(normal_maps or []):
        v = names.get(m.name)
        if v is None or v.size != m.view.size or not np.allclose(v.K, m.view.K):
            raise InvalidInputError(f"map of {m.name} does not belong to a view of the scene at its size and K")
    normals = {m.name: m.normal for m in normal_maps} if normal_maps is not None else {}
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise InvalidInputError(f"workspace {folder} exists and is not a folder")
    with staged_folder(folder) as stage:
        points, obs = _tracks(scene, depth_maps, tracks_per_view)
        _write_model(scene, stage / "sparse", points, obs)
        for sub in ("images", "stereo/depth_maps", "stereo/normal_maps"):
            (stage / sub).mkdir(parents=True)
        for v in scene.views:
            (stage / "images" / v.name).parent.mkdir(parents=True, exist_ok=True)
            write_image(stage / "images" / v.name, v.image())
        for dm in depth_maps:
            d = np.where(np.isfinite(dm.depth) & (dm.depth > 0), dm.depth, 0.0)
            n = normals.get(dm.name)
            if n is None:
                n = normals_from_depth(dm.view.K, dm.depth)
            n = np.where(np.isfinite(n).all(axis=-1, keepdims=True), n, 0.0)
            for sub, a in (("depth_maps", d), ("normal_maps", n)):
                target = stage / "stereo" / sub / f"{dm.name}.{kind}.bin"
                target.parent.mkdir(parents=True, exist_ok=True)
                write_colmap_array(target, a)
        mapped = [dm.name for dm in depth_maps]
        cfg = "".join(f"{v.name}\n__auto__, {n_sources}\n" for v in scene.views)
        atomic_write_bytes(stage / "stereo" / "patch-match.cfg", cfg.encode())
        atomic_write_bytes(stage / "stereo" / "fusion.cfg", ("\n".join(mapped) + "\n").encode())
    return folder


def read_colmap_workspace(folder, kind: str = "geometric") -> ColmapWorkspace:
    """Read a COLMAP dense workspace: the scene from ``sparse/`` and ``images/`` (dense pixel convention, see the
    module docstring) and every ``<name>.<kind>.bin`` depth and normal map found. A map smaller than its image
    (COLMAP's ``max_image_size``) gets the view scaled as COLMAP's fusion scales it, K's rows times the size
    ratio."""
    from dataclasses import replace

    from ..geometry.camera import Camera
    from .colmap import read_colmap

    if kind not in KINDS:
        raise InvalidInputError(f"map kind must be photometric or geometric, got {kind!r}")
    folder = Path(folder)
    scene = read_colmap(folder, image_dir=folder / "images", offset=0.0)
    depth_maps, normal_maps = [], []
    for v in scene.views:
        for sub, out in (("depth_maps", depth_maps), ("normal_maps", normal_maps)):
            path = folder / "stereo" / sub / f"{v.name}.{kind}.bin"
            if not path.is_file():
                continue
            a = read_colmap_array(path)
            h, w = a.shape[:2]
            view = v
            if (w, h) != v.size:
                K = v.K.copy()
                K[0] *= w / v.size[0]
                K[1, 1:] *= h / v.size[1]
                view = replace(v, camera=Camera(K, None, (w, h)), scale=v.scale * w / v.size[0])
            if sub == "depth_maps":
                out.append(DepthMap(view, np.where(a > 0, a, np.nan)))
            else:
                if a.ndim != 3 or a.shape[2] != 3:
                    raise FileFormatError(f"{path}: a normal map has 3 channels, got shape {a.shape}")
                bad = ~(np.abs(a).sum(axis=-1) > 0)
                a[bad] = np.nan
                out.append(NormalMap(view, a))
    return ColmapWorkspace(scene, tuple(depth_maps), tuple(normal_maps))


def _read_vis(path: Path, n: int) -> np.ndarray:
    """Per point, the number of images that saw it, from COLMAP's ``fused.ply.vis`` (uint64 count, then per point
    a uint32 count and that many uint32 image indices)."""
    data = path.read_bytes() if path.is_file() else b""
    if len(data) < 8 or int(np.frombuffer(data, "<u8", 1)[0]) != n:
        return np.ones(n, np.int64)
    words, out, pos = np.frombuffer(data, "<u4", offset=8), np.empty(n, np.int64), 0
    for k in range(n):
        out[k] = words[pos]
        pos += 1 + words[pos]
    return out


def colmap_stereo_fusion(folder, kind: str = "geometric", min_pixels: int = 5, depth_tolerance: float = 0.01,
                         normal_tolerance: float = 10.0, reprojection_tolerance: float = 2.0, threads: int = -1):
    """Fuse the workspace ``folder`` with COLMAP's own ``stereo_fusion`` (pycolmap, the mesh extra) into
    ``folder/fused.ply``; returns it as a :class:`~stereodepth.mvs.fusion.PointCloud` (support = the images that
    saw each point). The tolerances mean what they mean in :func:`stereodepth.mvs.fusion.fuse`; ``min_pixels``
    is COLMAP's count of agreeing pixels a point needs."""
    from ..io.ply import read_ply
    from .fusion import PointCloud
    from .mesh import require_pycolmap

    if kind not in KINDS:
        raise InvalidInputError(f"map kind must be photometric or geometric, got {kind!r}")
    folder = Path(folder)
    if not (folder / "stereo" / "fusion.cfg").is_file():
        raise FileFormatError(f"{folder} is not a COLMAP dense workspace (no stereo/fusion.cfg)")
    if min_pixels < 1:
        raise InvalidInputError(f"min_pixels must be >= 1, got {min_pixels}")
    pycolmap = require_pycolmap()
    options = pycolmap.StereoFusionOptions(min_num_pixels=int(min_pixels), max_depth_error=float(depth_tolerance),
                                           max_normal_error=float(normal_tolerance),
                                           max_reproj_error=float(reprojection_tolerance), num_threads=int(threads))
    out = folder / "fused.ply"
    pycolmap.stereo_fusion(out, folder, "COLMAP", input_type=kind, options=options, output_type="ply")
    if not out.is_file():
        raise FileFormatError(f"COLMAP's stereo fusion wrote no {out}")
    points, colours = read_ply(out)
    return PointCloud(points, _ply_normals(out, len(points)), colours if colours is not None else
                      np.full((len(points), 3), 128, np.uint8), _read_vis(folder / "fused.ply.vis", len(points)))


def _ply_normals(path: Path, n: int) -> np.ndarray:
    """The nx, ny, nz vertex properties of a binary little-endian PLY (as COLMAP writes), zeros if absent."""
    from ..io.ply import _TYPES, _parse_header

    raw = path.read_bytes()
    fmt, elements, start = _parse_header(raw, path)
    props = elements[0][2]
    names = [p[0] for p in props]
    if fmt != "binary_little_endian" or not {"nx", "ny", "nz"} <= set(names):
        return np.zeros((n, 3), np.float32)
    records = np.frombuffer(raw, np.dtype([(m, "<" + _TYPES[t]) for m, _, t in props]), count=n, offset=start)
    return np.stack([records["nx"], records["ny"], records["nz"]], 1).astype(np.float32)
