"""Depth sequences with known poses, the input of TSDF fusion (:mod:`stereodepth.interop.tsdf`).

Three folder layouts are read, told apart by what they hold:

- **MVS output** (``stereodepth mvs ... -o OUT``): ``OUT/depth/<stem>.pfm`` (z-depth, NaN = none) and
  ``OUT/cameras/`` (the cameras at the run's ``--scale``, so each depth map has its own camera; docs/mvs.md) in
  any of the formats ``mvs`` writes (scene.json, COLMAP text, Strecha ``.camera``).
- **RGB-D folder**: ``depth/<stem>.png`` (uint16, ``depth_scale`` counts per scene unit, default 1000 =
  millimetres for metres, 0 = no depth), optional ``color/<stem>.png|.jpg`` of the same size,
  ``intrinsic.json`` and ``poses.txt``.
- **Stereo video frames** (``stereodepth video ... --pfm``): ``frames/<stem>.pfm`` disparities of the rectified
  left view (``inf`` = none) with ``intrinsic.json`` (the rectified left camera), ``poses.txt`` and a baseline:
  Z = f B / d (:func:`stereodepth.depth.disparity_to_depth`).

``intrinsic.json`` is Open3D's pinhole file: ``{"width": W, "height": H, "intrinsic_matrix": [fx, 0, 0, 0, fy, 0,
cx, cy, 1]}`` (K column by column), pixel centres at integer coordinates. ``poses.txt`` is a TUM trajectory: one
line ``name tx ty tz qx qy qz qw`` per frame, the camera-to-world pose (the camera centre and the rotation taking
camera axes to world axes; ``#`` starts a comment), where ``name`` is the depth file's stem (TUM's own files
are named by their timestamps). The package's pose is the inverse: R = R_cwᵀ, t = −R_cwᵀ C.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import FileFormatError, InvalidInputError

KINDS = ("mvs", "rgbd", "video")
COLOR_EXTENSIONS = (".png", ".jpg", ".jpeg")


@dataclass
class Frame:
    """One depth map and its camera: K (3x3), world-to-camera R, t, depth (H, W) float32 in scene units with NaN =
    none, and an optional uint8 RGB colour image of the same size."""
    name: str
    K: np.ndarray
    R: np.ndarray
    t: np.ndarray
    depth: np.ndarray
    color: np.ndarray | None = None


@dataclass
class DepthSequence:
    """The frames of one folder, checked and listed by :func:`read_sequence`, each loaded when iterated."""
    kind: str
    folder: Path
    names: list[str]
    cameras: list[tuple[np.ndarray, np.ndarray, np.ndarray, tuple[int, int]]]  # K, R, t, (w, h)
    depth_paths: list[Path]
    color_paths: list[Path | None] = field(default_factory=list)
    depth_scale: float = 1000.0
    baseline: float | None = None

    def __len__(self) -> int:
        return len(self.names)

    def __iter__(self):
        return (self.frame(i) for i in range(len(self)))

    def frame(self, i: int) -> Frame:
        from ..io.images import read_image
        from ..io.pfm import read_pfm

        K, R, t, (w, h) = self.cameras[i]
        path = self.depth_paths[i]
        if self.kind == "rgbd":
            raw = read_image(path)
            if raw.ndim != 2 or raw.dtype != np.uint16:
                raise FileFormatError(f"{path}: an RGB-D depth PNG is one 16-bit channel, got {raw.dtype} "
                                      f"{raw.shape}")
            depth = np.where(raw > 0, raw / self.depth_scale, np.nan).astype(np.float32)
        else:
            depth = read_pfm(path)
            if depth.ndim != 2:
                raise FileFormatError(f"{path}: a depth or disparity PFM has one channel, got {depth.shape}")
            if self.kind == "video":
                from ..depth import disparity_to_depth

                depth = disparity_to_depth(np.where(np.isfinite(depth), depth, np.nan), float(K[0, 0]),
                                           self.baseline)
            depth = np.where(np.isfinite(depth) & (depth > 0), depth, np.nan).astype(np.float32)
        if depth.shape != (h, w):
            raise FileFormatError(f"{path} is {depth.shape[1]}x{depth.shape[0]} but its camera says {w}x{h}")
        color = None
        cpath = self.color_paths[i] if self.color_paths else None
        if cpath is not None:
            color = read_image(cpath)
            if color.dtype == np.uint16:
                color = (color >> 8).astype(np.uint8)
            if color.ndim == 2:
                color = np.repeat(color[..., None], 3, axis=2)
            if self.kind == "mvs" and color.shape[:2] != (h, w):  # the photo at full size, the map at --scale
                import cv2

                if abs(color.shape[1] / color.shape[0] - w / h) < 0.02:
                    color = cv2.resize(color, (w, h), interpolation=cv2.INTER_AREA)
            if color.shape[:2] != (h, w) or color.dtype != np.uint8:
                raise FileFormatError(f"{cpath} is {color.shape[1]}x{color.shape[0]} {color.dtype}; the depth map "
                                      f"is {w}x{h} (colour images must match it, 8 or 16 bit)")
        return Frame(self.names[i], K, R, t, depth, color)


@dataclass
class JoinedSequences:
    """Several :class:`DepthSequence` in one world frame, read one after the other as one sequence."""
    parts: list[DepthSequence]

    def __len__(self) -> int:
        return sum(len(p) for p in self.parts)

    def __iter__(self):
        return (f for p in self.parts for f in p)

    def frame(self, i: int) -> Frame:
        for p in self.parts:
            if i < len(p):
                return p.frame(i)
            i -= len(p)
        raise IndexError(i)

    @property
    def color_paths(self) -> list[Path | None]:
        return [c for p in self.parts for c in (p.color_paths if p.color_paths else [None] * len(p))]


def pose_to_rt(position, quaternion_xyzw) -> tuple[np.ndarray, np.ndarray]:
    """A camera-to-world pose (centre C, quaternion qx qy qz qw, TUM's order) -> world-to-camera R, t."""
    from ..mvs.colmap import quaternion_to_rotation

    q = np.asarray(quaternion_xyzw, dtype=np.float64)
    if q.shape != (4,) or not np.isfinite(q).all() or np.linalg.norm(q) == 0:
        raise InvalidInputError(f"a pose quaternion is 4 finite numbers, not all 0, got {q.tolist()}")
    R_cw = quaternion_to_rotation([q[3], q[0], q[1], q[2]])
    C = np.asarray(position, dtype=np.float64).ravel()
    return R_cw.T, -R_cw.T @ C


def rt_to_pose(R, t) -> tuple[np.ndarray, np.ndarray]:
    """World-to-camera R, t -> (camera centre C, quaternion qx qy qz qw of the camera-to-world rotation)."""
    from ..mvs.colmap import rotation_to_quaternion

    R = np.asarray(R, dtype=np.float64)
    w, x, y, z = rotation_to_quaternion(R.T)
    return -R.T @ np.asarray(t, dtype=np.float64).ravel(), np.array([x, y, z, w])


def read_poses(path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """A TUM trajectory file -> {name: (R, t) world-to-camera} (see the module docstring)."""
    path = Path(path)
    if not path.is_file():
        raise InvalidInputError(f"poses file {path} does not exist")
    poses = {}
    for k, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
        words = line.split("#")[0].split()
        if not words:
            continue
        try:
            if len(words) != 8:
                raise ValueError
            values = [float(v) for v in words[1:]]
        except ValueError:
            raise FileFormatError(f"{path} line {k}: expected 'name tx ty tz qx qy qz qw', got {line.strip()!r}") \
                from None
        if not np.isfinite(values).all():
            raise FileFormatError(f"{path} line {k}: non-finite pose {values}")
        if words[0] in poses:
            raise FileFormatError(f"{path} line {k}: a second pose for {words[0]}")
        poses[words[0]] = pose_to_rt(values[:3], values[3:])
    if not poses:
        raise FileFormatError(f"{path} holds no pose")
    return poses


def write_poses(path, names, Rs, ts) -> Path:
    """Write world-to-camera poses as a TUM trajectory (camera-to-world, the module docstring's format)."""
    from ..io.atomic import atomic_write_bytes

    lines = ["# name tx ty tz qx qy qz qw (camera-to-world)"]
    for name, R, t in zip(names, Rs, ts):
        C, q = rt_to_pose(R, t)
        lines.append(" ".join([name] + [f"{v:.10g}" for v in (*C, *q)]))
    return atomic_write_bytes(path, ("\n".join(lines) + "\n").encode())


def read_intrinsic(path) -> tuple[np.ndarray, tuple[int, int]]:
    """Open3D's ``intrinsic.json`` -> (K, (width, height))."""
    path = Path(path)
    if not path.is_file():
        raise InvalidInputError(f"intrinsics file {path} does not exist")
    try:
        doc = json.loads(path.read_text())
        K = np.asarray(doc["intrinsic_matrix"], dtype=np.float64).reshape(3, 3).T
        size = (int(doc["width"]), int(doc["height"]))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
        raise FileFormatError(f"{path}: expected Open3D's intrinsic JSON (width, height, intrinsic_matrix of 9 "
                              f"numbers): {exc}") from None
    if not np.isfinite(K).all() or K[0, 0] <= 0 or K[1, 1] <= 0 or min(size) < 1:
        raise FileFormatError(f"{path}: focal lengths and size must be positive, got K {K.tolist()}, size {size}")
    return K, size


def write_intrinsic(path, K, size) -> Path:
    """Write K and (width, height) as Open3D's ``intrinsic.json``."""
    from ..io.atomic import atomic_write_bytes

    doc = {"width": int(size[0]), "height": int(size[1]),
           "intrinsic_matrix": np.asarray(K, dtype=np.float64).T.ravel().tolist()}
    return atomic_write_bytes(path, json.dumps(doc, indent=1).encode())


def detect_kind(folder) -> str:
    """Which layout ``folder`` holds (see the module docstring); raises InvalidInputError naming what is missing."""
    folder = Path(folder)
    if not folder.exists():
        raise InvalidInputError(f"frames folder {folder} does not exist")
    if not folder.is_dir():
        raise InvalidInputError(f"frames {folder} is not a folder: give an MVS output, RGB-D or video frames folder")
    if (folder / "cameras").is_dir() and any((folder / "depth").glob("*.pfm")):
        return "mvs"
    if any((folder / "depth").glob("*.png")):
        return "rgbd"
    if any((folder / "frames").glob("*.pfm")):
        return "video"
    raise InvalidInputError(f"{folder}: no frames found (looked for depth/*.pfm with cameras/, depth/*.png, "
                            "frames/*.pfm)")


def _mvs_cameras(folder: Path) -> dict[str, tuple]:
    """stem -> ((K, R, t, size), image name) of an MVS output's ``cameras/`` folder."""
    from ..geometry.camera import Camera
    from ..mvs.strecha import read_strecha_camera

    cams = folder / "cameras"
    out = {}
    for path in sorted(cams.glob("*.camera")):
        camera, R, t = read_strecha_camera(path)
        name = path.name[:-len(".camera")]
        out[Path(name).stem] = ((camera.K, R, t, camera.size), name)
    if out:
        return out
    if (cams / "scene.json").is_file():
        try:
            doc = json.loads((cams / "scene.json").read_text())
            for v in doc["views"]:
                camera = Camera(np.array(v["K"], float), v.get("dist"), tuple(v["size"]))
                out[Path(v["name"]).stem] = ((camera.K, np.array(v["R"], float), np.array(v["t"], float),
                                              camera.size), v["name"])
        except (OSError, UnicodeDecodeError, json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
            raise FileFormatError(f"{cams / 'scene.json'}: cannot read the cameras: {exc}") from None
        return out
    if (cams / "cameras.txt").is_file():
        from ..mvs.colmap import _read_text

        cameras, images, _ = _read_text(cams, 0.5)
        for _, q, t, cam_id, name in images:
            from ..mvs.colmap import quaternion_to_rotation

            camera = cameras[cam_id][0]
            out[Path(name).stem] = ((camera.K, quaternion_to_rotation(q), np.asarray(t, float), camera.size), name)
        return out
    raise InvalidInputError(f"{cams}: no cameras found (scene.json, cameras.txt or *.camera)")


def read_sequence(folder, *, depth_scale: float = 1000.0, baseline: float | None = None,
                  images=None) -> DepthSequence:
    """List and check the frames of ``folder`` (any layout of the module docstring) without loading them: every
    depth file needs a camera and a pose. ``depth_scale``: counts per scene unit of RGB-D depth PNGs (default
    1000); ``baseline``: the stereo baseline in scene units (video frames only, required there); ``images``: the
    folder of an MVS output's photos, for colours (default ``folder/images`` when it exists; they are resized to
    the depth maps' size)."""
    folder = Path(folder)
    kind = detect_kind(folder)
    if not np.isfinite(depth_scale) or depth_scale <= 0:
        raise InvalidInputError(f"--depth-scale must be a positive number, got {depth_scale}")
    sub, ext = {"mvs": ("depth", ".pfm"), "rgbd": ("depth", ".png"), "video": ("frames", ".pfm")}[kind]
    depth_paths = sorted((folder / sub).glob(f"*{ext}"))
    names = [p.stem for p in depth_paths]
    color_paths: list[Path | None] = []
    if kind == "mvs":
        cams = _mvs_cameras(folder)
        missing = [n for n in names if n not in cams]
        if missing:
            raise InvalidInputError(f"{folder}: depth maps without a camera in cameras/: {', '.join(missing[:5])}")
        cameras = [cams[n][0] for n in names]
        pictures = Path(images) if images is not None else folder / "images"
        if images is not None and not pictures.is_dir():
            raise InvalidInputError(f"--images {pictures} is not a folder")
        if pictures.is_dir():
            color_paths = [pictures / cams[n][1] if (pictures / cams[n][1]).is_file() else None for n in names]
    else:
        if kind == "video" and (baseline is None or not np.isfinite(baseline) or baseline <= 0):
            raise InvalidInputError(f"{folder} holds video disparities: give the stereo baseline (--baseline, in "
                                    f"scene units), got {baseline}")
        K, size = read_intrinsic(folder / "intrinsic.json")
        poses = read_poses(folder / "poses.txt")
        missing = [n for n in names if n not in poses]
        if missing:
            raise InvalidInputError(f"{folder / 'poses.txt'} has no pose for {', '.join(missing[:5])}")
        cameras = [(K, *poses[n], size) for n in names]
        if kind == "rgbd" and (folder / "color").is_dir():
            for n in names:
                found = [folder / "color" / f"{n}{e}" for e in COLOR_EXTENSIONS if (folder / "color" / f"{n}{e}").is_file()]
                color_paths.append(found[0] if found else None)
    return DepthSequence(kind, folder, names, cameras, depth_paths, color_paths, depth_scale, baseline)


__all__ = ["DepthSequence", "Frame", "JoinedSequences", "KINDS", "detect_kind", "pose_to_rt", "read_intrinsic", "read_poses",
           "read_sequence", "rt_to_pose", "write_intrinsic", "write_poses"]
