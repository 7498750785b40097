"""What the viewer shows, read from files: clouds, meshes, depth/disparity maps, images, MVS output folders.

:func:`load_items` turns each path into one or more *items*, plain dicts of numpy arrays and numbers that
:mod:`stereodepth.viewer.page` encodes into the page. :func:`check_paths` checks every path (exists, known kind)
before any file is read, so that the command fails before any work. Clouds above the point budget are decimated
by a deterministic stride (:func:`decimate`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import FileFormatError, InvalidInputError

#: map and image extensions the viewer reads; a PNG is a KITTI 16-bit disparity if it has one 16-bit channel.
MAP_EXTENSIONS = (".pfm", ".npy", ".png")
IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".ppm", ".pgm", ".bmp", ".tif", ".tiff")
DEFAULT_BUDGET = 1_000_000
#: maps larger than this (either side) are shown at a stride; the readout still takes full-size pixel coordinates.
MAX_MAP_SIDE = 1600


def check_paths(paths) -> list[Path]:
    """The paths as Path objects, each an existing PLY/PFM/NPY/image file or an MVS output folder; raises
    InvalidInputError naming the first bad one."""
    if not paths:
        raise InvalidInputError("give at least one path (a .ply, .pfm, .npy, image file or an MVS output folder)")
    out = []
    for p in map(Path, paths):
        if p.is_dir():
            if not (p / "fused.ply").is_file() and not (p / "depth").is_dir():
                raise InvalidInputError(f"{p} is a folder but not an MVS output (no fused.ply, no depth/); "
                                        "give files or a folder written by `stereodepth mvs`")
        elif not p.is_file():
            raise InvalidInputError(f"{p} does not exist")
        elif p.suffix.lower() not in (".ply",) + MAP_EXTENSIONS + IMAGE_EXTENSIONS:
            raise InvalidInputError(f"{p}: unknown format {p.suffix or '(no extension)'!r}; the viewer reads .ply, "
                                    f".pfm, .npy, images ({', '.join(IMAGE_EXTENSIONS)}) and MVS output folders")
        out.append(p)
    return out


def decimate(points: np.ndarray, colors: np.ndarray | None, budget: int):
    """Keep ``min(n, budget)`` points by a deterministic stride: indices ``floor(i * n / budget)``, i < budget.

    Returns ``(points, colors, n)`` with ``n`` the count before decimation."""
    if budget < 1:
        raise InvalidInputError(f"the point budget must be >= 1, got {budget}")
    n = len(points)
    if n <= budget:
        return points, colors, n
    keep = (np.arange(budget, dtype=np.int64) * n) // budget
    return points[keep], (None if colors is None else colors[keep]), n


def _cloud(path: Path, budget: int, points=None, colors=None) -> dict:
    from ..io.ply import read_ply

    if points is None:
        points, colors = read_ply(path)
    finite = np.isfinite(points).all(axis=1)
    points, colors = points[finite], (None if colors is None else colors[finite])
    points, colors, total = decimate(points, colors, budget)
    return {"kind": "cloud", "name": path.name, "points": points.astype(np.float32),
            "colors": None if colors is None else colors.astype(np.uint8), "total": int(total),
            "focus": focus(points)}


def focus(points: np.ndarray) -> list[float]:
    """Where the view looks and how far it stands: ``[median x, y, z, radius]``, the radius half the diagonal of
    the 1-99 % percentile box, so that a few stray points do not shrink the cloud to a dot."""
    if len(points) == 0:
        return [0.0, 0.0, 0.0, 1.0]
    lo, hi = np.percentile(points, [1, 99], axis=0)
    return [*np.median(points, axis=0).tolist(), max(float(np.linalg.norm(hi - lo)) / 2, 1e-6)]


def _ply(path: Path, budget: int) -> dict:
    from ..io.ply import read_ply_header, read_ply_mesh

    try:
        faces = read_ply_header(path, element="face")[1]
    except FileFormatError:
        faces = 0
    if faces == 0:
        return _cloud(path, budget)
    vertices, triangles = read_ply_mesh(path)
    return {"kind": "mesh", "name": path.name, "vertices": vertices.astype(np.float32),
            "triangles": triangles.astype(np.uint32)}


def map_item(values: np.ndarray, name: str, label: str) -> dict:
    """A depth or disparity map item: the values (float32, NaN invalid, strided above MAX_MAP_SIDE), their Turbo
    colours from :func:`stereodepth.viz.colorize_disparity` over the 0.5-99.5 % range, and the colour bar.

    Near is red in both: a disparity map goes from blue (``vmin``) to red (``vmax``), a depth map the other way
    (coloured as ``-depth``); ``bar_ends`` are the values at the colour bar's left and right ends."""
    from ..viz import colorize_disparity

    values = np.asarray(values, dtype=np.float32)
    step = max(1, int(np.ceil(max(values.shape) / MAX_MAP_SIDE)))
    shown = values[::step, ::step].copy()
    shown[~np.isfinite(shown)] = np.nan
    valid = shown[np.isfinite(shown)]
    lo, hi = (np.percentile(valid, [0.5, 99.5]).tolist() if valid.size else (0.0, 1.0))
    hi = max(hi, lo)
    sign = -1.0 if label == "depth" else 1.0
    a, b = sorted((sign * lo, sign * hi))
    bar = colorize_disparity(np.linspace(a, b, 256, dtype=np.float64)[None, :], vmin=a, vmax=b)[0]
    return {"kind": "map", "name": name, "label": label, "values": shown, "step": step,
            "full_shape": list(values.shape), "rgb": colorize_disparity(sign * shown, vmin=a, vmax=b),
            "vmin": float(lo), "vmax": float(hi), "bar_ends": [sign * a, sign * b], "bar": bar}


def _image(path: Path) -> dict | None:
    """An RGB image item, or None when ``path`` is a one-channel 16-bit PNG (a KITTI disparity)."""
    import cv2

    from ..io.images import read_image

    if path.suffix.lower() == ".png":
        raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if raw is not None and raw.dtype == np.uint16 and raw.ndim == 2:
            return None
    image = read_image(path)
    if image.dtype != np.uint8:
        image = (image.astype(np.float64) / max(float(image.max()), 1.0) * 255.0 + 0.5).astype(np.uint8)
    if image.ndim == 2:
        image = np.repeat(image[:, :, None], 3, axis=2)
    step = max(1, int(np.ceil(max(image.shape[:2]) / MAX_MAP_SIDE)))
    return {"kind": "image", "name": path.name, "rgb": np.ascontiguousarray(image[::step, ::step, :3])}


def _label(path: Path) -> str:
    return "depth" if "depth" in path.name.lower() or path.parent.name == "depth" else "disparity"


def _map_file(path: Path) -> dict:
    from ..io.disparity import read_disparity
    from ..io.pfm import read_pfm

    if path.suffix.lower() == ".pfm":
        values = read_pfm(path)
        if values.ndim != 2:
            raise FileFormatError(f"{path} is a 3-channel PFM; the viewer shows one-channel maps")
        values[np.isinf(values)] = np.nan
    else:
        values = read_disparity(path)
    return map_item(values, path.name, _label(path))


def _frusta(folder: Path, scale: float) -> np.ndarray | None:
    """Line segments (S, 2, 3) of each camera's frustum (centre to the four image corners at depth ``scale``),
    read from the Strecha ``.camera`` files of an MVS output's cameras/ folder; None when there are none."""
    from ..mvs.strecha import read_strecha_camera

    files = sorted(folder.glob("*.camera")) if folder.is_dir() else []
    if not files:
        return None
    segments = []
    for f in files:
        camera, R, t = read_strecha_camera(f)
        w, h = camera.size
        corners = np.array([[0, 0, 1], [w, 0, 1], [w, h, 1], [0, h, 1]], np.float64)
        rays = corners @ np.linalg.inv(camera.K).T * scale  # camera frame, z = scale
        centre = -R.T @ t
        world = rays @ R + centre  # R^T x + C, row-wise
        for i in range(4):
            segments += [(centre, world[i]), (world[i], world[(i + 1) % 4])]
    return np.asarray(segments, np.float32)


def _mvs(folder: Path, budget: int) -> list[dict]:
    items = []
    cloud = None
    if (folder / "fused.ply").is_file():
        cloud = _cloud(folder / "fused.ply", budget)
        items.append(cloud)
    if cloud is not None and len(cloud["points"]):
        p = cloud["points"]
        extent = float(np.linalg.norm(np.percentile(p, 95, axis=0) - np.percentile(p, 5, axis=0)))
        frusta = _frusta(folder / "cameras", 0.1 * max(extent, 1e-6))
        if frusta is not None:
            cloud["lines"] = frusta
    for depth in sorted((folder / "depth").glob("*.pfm")) if (folder / "depth").is_dir() else []:
        items.append(_map_file(depth))
    return items


def load_items(paths, budget: int = DEFAULT_BUDGET) -> list[dict]:
    """Read every path (see :func:`check_paths`) into viewer items, clouds decimated to ``budget`` points each."""
    items: list[dict] = []
    for path in check_paths(paths):
        ext = path.suffix.lower()
        if path.is_dir():
            items += _mvs(path, budget)
        elif ext == ".ply":
            items.append(_ply(path, budget))
        elif ext in (".pfm", ".npy"):
            items.append(_map_file(path))
        else:
            image = _image(path)
            items.append(image if image is not None else _map_file(path))
    return items



def cloud_item(name: str, points: np.ndarray, colors: np.ndarray | None = None,
               budget: int = DEFAULT_BUDGET) -> dict:
    """A cloud item of points already in memory (N, 3), decimated to ``budget`` (as a PLY file's is)."""
    return _cloud(Path(name), budget, np.asarray(points), colors)
