"""Open3D conversions (the ``open3d`` extra): clouds, meshes, depth and RGB-D images, pinhole cameras.

The two libraries disagree on three conventions, and each is converted here, never left to the caller:

- **No depth.** stereodepth marks it NaN; Open3D marks it 0 (its integrators and back-projection skip zeros and
  would spread a NaN). ``to_open3d`` writes 0 where the depth is NaN, ``from_open3d`` reads 0 back as NaN.
- **Units.** stereodepth's depth is in scene units (metres for Strecha and KITTI, mm for Middlebury). Open3D's
  depth *images* from sensors are uint16 counts with ``depth_scale`` counts per unit (1000: millimetres for a scene
  in metres), and its RGB-D images hold float depth = count / depth_scale. ``to_open3d(depth, depth_scale=s)``
  writes the uint16 counts round(z·s); without ``depth_scale`` the image is float32 in scene units;
  ``from_open3d`` divides a uint16 image by ``depth_scale`` (default 1000, Open3D's default).
- **The camera.** stereodepth's pose is world-to-camera, x ~ K [R | t] X, with pixel centres at integer
  coordinates and the camera looking along +z, y down. Open3D's ``extrinsic`` is the same world-to-camera map as
  a 4x4 matrix [[R, t], [0, 1]] (its trajectories and TUM files store the inverse, camera-to-world "poses":
  :func:`stereodepth.interop.frames.pose_to_rt`), and its ``PinholeCameraIntrinsic`` has the same pixel-centre
  origin, so K carries over unchanged; a camera with skew or lens distortion has no Open3D equivalent and is
  refused.

Colours are uint8 RGB here and float [0, 1] in Open3D's clouds and meshes.

Example::

    from stereodepth.interop import to_open3d, from_open3d
    pcd = to_open3d(cloud)                       # a fused PointCloud -> open3d.geometry.PointCloud
    depth = from_open3d(o3d_depth_image)          # uint16 mm -> float32 metres, NaN = none
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InvalidInputError, MissingExtraError


def require_open3d():
    """The ``open3d`` module (its log quietened to errors), or MissingExtraError naming the extra."""
    try:
        import open3d
    except ImportError:
        raise MissingExtraError('this needs Open3D: pip install "stereodepth[open3d]"') from None
    open3d.utility.set_verbosity_level(open3d.utility.VerbosityLevel.Error)
    return open3d


@dataclass
class Mesh:
    """A triangle mesh: vertices (N, 3) float64, triangles (M, 3) int64 (vertex indices), optional per-vertex
    colours (N, 3) uint8 and unit normals (N, 3) float64."""
    vertices: np.ndarray
    triangles: np.ndarray
    colors: np.ndarray | None = None
    normals: np.ndarray | None = None


def _rows(a, n: int | None, name: str, dtype) -> np.ndarray:
    a = np.asarray(a)
    if a.ndim != 2 or a.shape[1] != 3 or (n is not None and len(a) != n):
        want = f"({n}, 3)" if n is not None else "(N, 3)"
        raise InvalidInputError(f"{name} must be an array of shape {want}, got {a.shape}")
    if a.dtype.kind == "f" and not np.isfinite(a).all():
        raise InvalidInputError(f"{name} holds NaN or inf; drop those rows first")
    return np.ascontiguousarray(a, dtype=dtype)


def _colors01(colors, n: int) -> np.ndarray:
    c = np.asarray(colors)
    if c.dtype != np.uint8:
        raise InvalidInputError(f"colours must be uint8 RGB (0..255), got {c.dtype}")
    return _rows(c, n, "colours", np.float64) / 255.0


def _colors8(values) -> np.ndarray:
    return np.clip(np.asarray(values) * 255.0 + 0.5, 0, 255).astype(np.uint8)


def _check_pinhole(K, size, dist=None) -> tuple[np.ndarray, tuple[int, int]]:
    K = np.asarray(K, dtype=np.float64)
    if K.shape != (3, 3) or not np.isfinite(K).all() or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise InvalidInputError(f"K must be a finite 3x3 intrinsic matrix with positive focal lengths, got {K}")
    if K[0, 1] != 0 or np.any(K[2] != (0, 0, 1)) or K[1, 0] != 0:
        raise InvalidInputError(f"Open3D's pinhole camera has no skew: K must be [[fx, 0, cx], [0, fy, cy], [0, 0, "
                                f"1]], got {K.tolist()}")
    if dist is not None and np.any(np.asarray(dist) != 0):
        raise InvalidInputError("Open3D's pinhole camera has no lens distortion: undistort the view first "
                                "(stereodepth.mvs.undistort)")
    if size is None or len(size) != 2 or min(size) < 1:
        raise InvalidInputError(f"the camera needs its image size (width, height), got {size}")
    return K, (int(size[0]), int(size[1]))


def intrinsics_to_open3d(K, size):
    """K (3x3) and size (width, height) -> ``open3d.camera.PinholeCameraIntrinsic`` (the same K)."""
    o3d = require_open3d()
    K, (w, h) = _check_pinhole(K, size)
    return o3d.camera.PinholeCameraIntrinsic(w, h, K[0, 0], K[1, 1], K[0, 2], K[1, 2])


def extrinsic(R, t) -> np.ndarray:
    """World-to-camera R, t -> Open3D's 4x4 ``extrinsic`` [[R, t], [0, 0, 0, 1]]."""
    E = np.eye(4)
    E[:3, :3] = np.asarray(R, dtype=np.float64)
    E[:3, 3] = np.asarray(t, dtype=np.float64).ravel()
    return E


def depth_to_open3d(depth, *, depth_scale: float | None = None):
    """A z-depth map (H, W) in scene units, NaN = none -> ``open3d.geometry.Image``: float32 in scene units, or
    with ``depth_scale`` uint16 counts round(z·depth_scale); 0 = no depth in both. A depth whose count would be
    0 or above 65535 is refused (choose another ``depth_scale``)."""
    o3d = require_open3d()
    z = np.asarray(depth, dtype=np.float64)
    if z.ndim != 2:
        raise InvalidInputError(f"a depth map is 2-D (H, W), got shape {z.shape}")
    valid = np.isfinite(z)
    if (z[valid] <= 0).any():
        raise InvalidInputError(f"depths must be > 0 (NaN = none), got {z[valid].min():g}")
    if depth_scale is None:
        return o3d.geometry.Image(np.where(valid, z, 0).astype(np.float32))
    if not np.isfinite(depth_scale) or depth_scale <= 0:
        raise InvalidInputError(f"depth_scale must be a positive number, got {depth_scale}")
    counts = np.where(valid, np.round(z * depth_scale), 0)
    if valid.any() and (counts[valid].min() < 1 or counts[valid].max() > 65535):
        raise InvalidInputError(f"depths {z[valid].min():g}..{z[valid].max():g} times depth_scale {depth_scale:g} "
                                "leave uint16's 1..65535; choose another depth_scale")
    return o3d.geometry.Image(counts.astype(np.uint16))


def rgbd_to_open3d(depth, color=None, *, depth_max: float | None = None):
    """A depth map (scene units, NaN = none) and an optional uint8 RGB image -> ``open3d.geometry.RGBDImage``
    (float depth in scene units, 0 = none; depths beyond ``depth_max`` dropped). Without ``color`` a black image
    stands in (Open3D's RGB-D image always has one)."""
    o3d = require_open3d()
    d = depth_to_open3d(depth)
    h, w = np.asarray(depth).shape
    if color is None:
        color = np.zeros((h, w, 3), np.uint8)
    color = np.asarray(color)
    if color.dtype != np.uint8 or color.shape != (h, w, 3):
        raise InvalidInputError(f"the colour image must be uint8 RGB of the depth's size ({h}, {w}, 3), got "
                                f"{color.dtype} {color.shape}")
    trunc = float(depth_max) if depth_max is not None else float("inf")
    return o3d.geometry.RGBDImage.create_from_color_and_depth(
        o3d.geometry.Image(np.ascontiguousarray(color)), d, depth_scale=1.0, depth_trunc=trunc,
        convert_rgb_to_intensity=False)


def to_open3d(obj, *, colors=None, normals=None, color=None, depth_scale: float | None = None):
    """stereodepth data -> the Open3D object:

    - a fused :class:`stereodepth.mvs.fusion.PointCloud`, or points (N, 3) with optional ``colors`` (uint8) and
      ``normals`` -> ``open3d.geometry.PointCloud``;
    - a :class:`Mesh` or a ``(vertices, triangles)`` pair (as :func:`stereodepth.io.read_ply_mesh` returns it)
      -> ``open3d.geometry.TriangleMesh``;
    - a :class:`stereodepth.geometry.camera.Camera` -> ``open3d.camera.PinholeCameraIntrinsic``;
    - a :class:`stereodepth.mvs.scene.View` -> ``open3d.camera.PinholeCameraParameters`` (intrinsic and the
      world-to-camera extrinsic);
    - a depth map (H, W) -> ``open3d.geometry.Image`` (:func:`depth_to_open3d`, ``depth_scale``), or with
      ``color`` an ``open3d.geometry.RGBDImage`` (:func:`rgbd_to_open3d`).
    """
    o3d = require_open3d()
    from ..geometry.camera import Camera
    from ..mvs.fusion import PointCloud
    from ..mvs.scene import View

    if isinstance(obj, PointCloud):
        return to_open3d(obj.points, colors=obj.colors, normals=obj.normals)
    if isinstance(obj, Camera):
        _check_pinhole(obj.K, obj.size, obj.dist)
        return intrinsics_to_open3d(obj.K, obj.size)
    if isinstance(obj, View):
        params = o3d.camera.PinholeCameraParameters()
        params.intrinsic = to_open3d(obj.camera)
        params.extrinsic = extrinsic(obj.R, obj.t)
        return params
    if isinstance(obj, (Mesh, tuple)):
        mesh = obj if isinstance(obj, Mesh) else Mesh(*obj)
        v = _rows(mesh.vertices, None, "vertices", np.float64)
        tri = _rows(mesh.triangles, None, "triangles", np.int32)
        if len(tri) and (tri.min() < 0 or tri.max() >= len(v)):
            raise InvalidInputError(f"triangle indices must be in 0..{len(v) - 1}, got {tri.min()}..{tri.max()}")
        out = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(v), o3d.utility.Vector3iVector(tri))
        if mesh.colors is not None:
            out.vertex_colors = o3d.utility.Vector3dVector(_colors01(mesh.colors, len(v)))
        if mesh.normals is not None:
            out.vertex_normals = o3d.utility.Vector3dVector(_rows(mesh.normals, len(v), "normals", np.float64))
        return out
    a = np.asarray(obj)
    if a.ndim == 2 and a.shape[1] == 3 and color is None and depth_scale is None:
        pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(_rows(a, None, "points", np.float64)))
        if colors is not None:
            pcd.colors = o3d.utility.Vector3dVector(_colors01(colors, len(a)))
        if normals is not None:
            pcd.normals = o3d.utility.Vector3dVector(_rows(normals, len(a), "normals", np.float64))
        return pcd
    if a.ndim == 2:
        if color is not None:
            if depth_scale is not None:
                raise InvalidInputError("an RGB-D image holds float depth in scene units: drop depth_scale")
            return rgbd_to_open3d(a, color)
        return depth_to_open3d(a, depth_scale=depth_scale)
    raise InvalidInputError(f"to_open3d takes a PointCloud, points (N, 3), a Mesh or (vertices, triangles), a "
                            f"Camera, a View or a depth map (H, W); got {type(obj).__name__} {a.shape}")


def _depth_back(values: np.ndarray, depth_scale: float | None) -> np.ndarray:
    scale = depth_scale if depth_scale is not None else (1000.0 if values.dtype == np.uint16 else 1.0)
    if not np.isfinite(scale) or scale <= 0:
        raise InvalidInputError(f"depth_scale must be a positive number, got {scale}")
    z = values.astype(np.float64) / scale
    return np.where(values > 0, z, np.nan).astype(np.float32)


def from_open3d(obj, *, depth_scale: float | None = None):
    """An Open3D object -> stereodepth data (the inverse of :func:`to_open3d`):

    - ``PointCloud`` -> :class:`stereodepth.mvs.fusion.PointCloud` (float32 points; normals and uint8 colours,
      or None where the cloud has none; support 1);
    - ``TriangleMesh`` -> :class:`Mesh`;
    - ``PinholeCameraIntrinsic`` -> :class:`stereodepth.geometry.camera.Camera`;
    - ``PinholeCameraParameters`` -> ``(Camera, R, t)``, world-to-camera;
    - a depth ``Image`` (one channel) -> float32 depth, NaN where 0: uint16 counts / ``depth_scale`` (default
      1000), float / ``depth_scale`` (default 1); a colour ``Image`` -> its uint8 array;
    - ``RGBDImage`` -> ``(depth, colour)``, the depth as float32 scene units with NaN where Open3D has 0.
    """
    o3d = require_open3d()
    from ..geometry.camera import Camera
    from ..mvs.fusion import PointCloud

    g, cam = o3d.geometry, o3d.camera
    if isinstance(obj, g.PointCloud):
        pts = np.asarray(obj.points, dtype=np.float32)
        nrm = np.asarray(obj.normals, dtype=np.float32) if obj.has_normals() else None
        col = _colors8(obj.colors) if obj.has_colors() else None
        return PointCloud(pts, nrm, col, np.ones(len(pts), np.int64))
    if isinstance(obj, g.TriangleMesh):
        return Mesh(np.asarray(obj.vertices, dtype=np.float64).copy(), np.asarray(obj.triangles, dtype=np.int64),
                    _colors8(obj.vertex_colors) if obj.has_vertex_colors() else None,
                    np.asarray(obj.vertex_normals, dtype=np.float64).copy() if obj.has_vertex_normals() else None)
    if isinstance(obj, cam.PinholeCameraIntrinsic):
        return Camera(np.asarray(obj.intrinsic_matrix, dtype=np.float64).copy(), size=(obj.width, obj.height))
    if isinstance(obj, cam.PinholeCameraParameters):
        E = np.asarray(obj.extrinsic, dtype=np.float64)
        return from_open3d(obj.intrinsic), E[:3, :3].copy(), E[:3, 3].copy()
    if isinstance(obj, g.RGBDImage):
        depth = _depth_back(np.asarray(obj.depth), depth_scale if depth_scale is not None else 1.0)
        return depth, np.asarray(obj.color).copy()
    if isinstance(obj, g.Image):
        a = np.asarray(obj)
        if a.ndim == 2 or (a.ndim == 3 and a.shape[2] == 1):
            return _depth_back(a.reshape(a.shape[:2]), depth_scale)
        return a.copy()
    raise InvalidInputError(f"from_open3d takes an Open3D PointCloud, TriangleMesh, PinholeCameraIntrinsic, "
                            f"PinholeCameraParameters, Image or RGBDImage; got {type(obj).__name__}")


__all__ = ["Mesh", "depth_to_open3d", "extrinsic", "from_open3d", "intrinsics_to_open3d", "require_open3d",
           "rgbd_to_open3d", "to_open3d"]
