"""Log a command's inputs and results to Rerun (``pip install "stereodepth[rerun]"``, the ``rerun-sdk`` package).

The commands ``match``, ``mvs``, ``reconstruct``, ``video`` and ``batch`` take ``--rerun FILE.rrd`` (a recording
file, written with the command's other outputs: all of them or none) or ``--rerun-connect`` (stream to a
running viewer: Rerun's local one, or the one at ``--rerun-url ADDR``). Entities follow Rerun's conventions:

==================================  ====================================================================
``world``                           ``ViewCoordinates.RDF`` (static): x right, y down, z forward, the
                                    camera frame of OpenCV, COLMAP and this package
``world/cameras/<name>``            ``Transform3D``, the camera's pose as Rerun reads an entity's
                                    transform, parent (world) from child (camera): rotation ``Rᵀ``,
                                    translation the centre ``C = -Rᵀ t``, for the package's
                                    world-to-camera ``x ~ K [R | t] X``
``world/cameras/<name>/image``      ``Pinhole`` (``K``, resolution, ``camera_xyz = RDF``) and ``Image``
``.../image/depth``                 ``DepthImage``: z-depth in scene units (``meter = 1``: one world
                                    unit per depth unit), no depth as 0 (Rerun's "invalid")
``.../image/disparity``             ``Image``, float32 disparity in pixels, NaN invalid
``world/points``                    ``Points3D`` with colours, in scene units
``timings/<stage>``                 ``Scalars``: seconds of that stage
``log``                             ``TextLog``: what was run, one line per item
==================================  ====================================================================

Sequences use a timeline: ``frame`` for ``video``, ``pair`` for ``batch``. :func:`read_rrd` reads a recording back
through Rerun's own reader (``rerun.chunk.RrdReader``), entity by entity.

Rerun is imported only inside these functions; nothing in the package imports it at load time.
"""

from __future__ import annotations

import os
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

import numpy as np

from ..errors import InvalidInputError, MissingExtraError

#: Where ``--rerun-connect`` without an address streams to: the gRPC proxy of a viewer started with ``rerun``.
DEFAULT_URL = "rerun+http://127.0.0.1:9876/proxy"
HINT = 'pip install "stereodepth[rerun]"'


def require_rerun(what: str = "--rerun"):
    """The ``rerun`` module, or MissingExtraError naming ``what`` and the install command."""
    try:
        import rerun
    except ImportError:
        raise MissingExtraError(f"{what} needs the rerun extra (rerun-sdk), which is not installed; run {HINT}") \
            from None
    return rerun


def resolve_url(url: str | None) -> str:
    """The address ``--rerun-connect`` streams to: ``url`` (``--rerun-url``) checked, or :data:`DEFAULT_URL`."""
    if url is None:
        return DEFAULT_URL
    if not url.startswith(("rerun://", "rerun+http://", "rerun+https://")):
        raise InvalidInputError(f"--rerun-url takes a Rerun address like {DEFAULT_URL}, got {url!r}")
    return url


class RerunLog:
    """One recording: the ``log_*`` methods write Rerun archetypes at the entities of the module's table."""

    def __init__(self, recording) -> None:
        import rerun as rr

        self.rr = rr
        self.rec = recording
        recording.log("world", rr.ViewCoordinates.RDF, static=True)

    def set_step(self, timeline: str, step: int) -> None:
        """Put what follows at ``step`` of the sequence timeline ``timeline`` (``frame``, ``pair``)."""
        self.rec.set_time(timeline, sequence=int(step))

    def camera(self, name: str, K: np.ndarray | None = None, R: np.ndarray | None = None,
               t: np.ndarray | None = None, size: tuple[int, int] | None = None, image: np.ndarray | None = None,
               static: bool = False) -> str:
        """A camera at ``world/cameras/<name>``: its pose from the world-to-camera ``R, t`` (when given), its
        intrinsics ``K`` and ``size`` (w, h) as a Pinhole, its image. Returns the image entity path."""
        rr = self.rr
        base = f"world/cameras/{name}"
        if R is not None and t is not None:
            R = np.asarray(R, np.float64)
            centre = -R.T @ np.asarray(t, np.float64).reshape(3)
            self.rec.log(base, rr.Transform3D(translation=centre, mat3x3=R.T,
                                              relation=rr.TransformRelation.ParentFromChild), static=static)
        if K is not None:
            if size is None and image is not None:
                size = (image.shape[1], image.shape[0])
            self.rec.log(f"{base}/image", rr.Pinhole(image_from_camera=np.asarray(K, np.float64),
                                                     resolution=list(size), camera_xyz=rr.ViewCoordinates.RDF),
                         static=static)
        if image is not None:
            self.rec.log(f"{base}/image", rr.Image(_image(image)), static=static)
        return f"{base}/image"

    def depth(self, entity: str, depth: np.ndarray) -> None:
        """A z-depth map (scene units, NaN = no depth) at ``<entity>/depth`` (0 = no depth for Rerun)."""
        z = np.asarray(depth, np.float32)
        z = np.where(np.isfinite(z) & (z > 0), z, 0.0).astype(np.float32)
        self.rec.log(f"{entity}/depth", self.rr.DepthImage(z, meter=1.0))

    def disparity(self, entity: str, disparity: np.ndarray) -> None:
        """A disparity map (px, NaN invalid) as a float32 image at ``<entity>/disparity``."""
        self.rec.log(f"{entity}/disparity", self.rr.Image(np.ascontiguousarray(disparity, np.float32)))

    def points(self, points: np.ndarray, colors: np.ndarray | None = None, entity: str = "world/points") -> None:
        """A point cloud (N, 3) in world (scene) units, with optional uint8 colours (N, 3)."""
        points = np.asarray(points, np.float32).reshape(-1, 3)
        keep = np.isfinite(points).all(axis=1)
        cols = None if colors is None else _rgb8(np.asarray(colors)[keep])
        self.rec.log(entity, self.rr.Points3D(points[keep], colors=cols))

    def timing(self, stage: str, seconds: float) -> None:
        """Seconds of ``stage`` at ``timings/<stage>``."""
        self.rec.log(f"timings/{stage}", self.rr.Scalars(float(seconds)))

    def text(self, line: str) -> None:
        self.rec.log("log", self.rr.TextLog(line))


def _rgb8(colors: np.ndarray) -> np.ndarray:
    colors = np.asarray(colors)
    if colors.dtype != np.uint8:
        colors = np.clip(colors, 0, 255).astype(np.uint8)
    return colors[:, :3] if colors.ndim == 2 else colors


def _image(image: np.ndarray) -> np.ndarray:
    """uint8 / uint16 gray or RGB as Rerun takes them; float images to uint8 (0..255 assumed), alpha dropped."""
    image = np.asarray(image)
    if image.ndim == 3 and image.shape[2] > 3:
        image = image[:, :, :3]
    if image.dtype not in (np.uint8, np.uint16):
        image = np.clip(np.nan_to_num(image), 0, 255).astype(np.uint8)
    return np.ascontiguousarray(image)


@contextmanager
def rerun_log(path: str | os.PathLike | None = None, url: str | None = None,
              name: str = "stereodepth") -> Iterator[RerunLog | None]:
    """A :class:`RerunLog` saving to ``path`` or streaming to ``url`` (None when both are None: nothing logged).

    The file is complete when the block ends (flushed, the sink closed); on an exception a file this call started
    is removed. Give a staged path (:func:`stereodepth.io.staged_outputs`) so that it appears with the other outputs.
    """
    if path is None and url is None:
        yield None
        return
    rr = require_rerun()
    rec = rr.RecordingStream(application_id=name)
    if path is not None:
        rec.save(str(path))
    else:
        rec.connect_grpc(url)
    try:
        yield RerunLog(rec)
        rec.flush()
    except BaseException:
        rec.disconnect()
        if path is not None:
            Path(path).unlink(missing_ok=True)
        raise
    rec.disconnect()


def write_log(path: str | os.PathLike | None, url: str | None, name: str, logger, *args) -> None:
    """``logger(log, *args)`` into the recording ``path`` (staged: complete or absent) or the viewer at ``url``."""
    from ..io.atomic import staged_outputs

    with staged_outputs() as stage:
        with rerun_log(stage.file(path) if path is not None else None, url, name) as log:
            logger(log, *args)


def log_stereo(log: RerunLog, left: np.ndarray, right: np.ndarray | None, disparity: np.ndarray, calib=None,
               depth: np.ndarray | None = None, points=None, colors=None) -> None:
    """A rectified pair and its results: the left camera is the world frame; with a Middlebury ``calib`` both
    cameras get their Pinhole and the right one sits at ``C = (baseline, 0, 0)`` (world-to-camera ``t = -C``)."""
    K0 = K1 = None
    if calib is not None:
        K0 = calib.cam0
        K1 = calib.cam1 if calib.cam1 is not None else calib.cam0
    eye = np.eye(3)
    entity = log.camera("left", K0, eye if calib is not None else None, np.zeros(3), image=left)
    if right is not None:
        log.camera("right", K1, eye if calib is not None else None,
                   np.array([-float(calib.baseline), 0.0, 0.0]) if calib is not None else None, image=right)
    log.disparity(entity, disparity)
    if depth is not None:
        log.depth(entity, depth)
    if points is not None:
        log.points(points, colors)


def log_scene(log: RerunLog, scene, depths=None, cloud=None, images: bool = True) -> None:
    """An MVS scene: every view's camera (pose, Pinhole, image), its depth map from ``depths`` (view index -> z
    map, e.g. ``MVSResult.depths``), and the fused ``cloud`` (``points``, ``colors``)."""
    for i, view in enumerate(scene.views):
        entity = log.camera(view.stem, view.K, view.R, view.t, view.size, image=view.image() if images else None)
        if depths is not None:
            log.depth(entity, depths[i])
    if cloud is not None:
        log.points(cloud.points, getattr(cloud, "colors", None))


def log_batch(log: RerunLog, records: list[dict], output: str | os.PathLike) -> None:
    """A ``batch`` run, one step of the ``pair`` timeline per manifest record (input order): the left image, the
    disparity and depth read back from ``output``, the pair's camera with a Middlebury calibration, its seconds."""
    from ..io.disparity import read_disparity
    from ..io.images import read_image
    from ..io.middlebury import read_calib

    out = Path(output)
    for step, record in enumerate(records):
        log.set_step("pair", step)
        name = record["name"]
        if record.get("status") != "done":
            log.text(f"{name}: failed: {record.get('error')}")
            continue
        inputs = record.get("inputs", {})
        calib = read_calib(inputs["calib"]) if inputs.get("calib") else None
        left = read_image(inputs["left"]) if inputs.get("left") else None
        entity = log.camera("left", None if calib is None else calib.cam0, None, None,
                            image=left, size=tuple(record["shape"][::-1]))
        log.disparity(entity, read_disparity(out / f"{name}.pfm"))
        if (out / f"{name}_depth.pfm").is_file():
            log.depth(entity, read_disparity(out / f"{name}_depth.pfm"))
        if record.get("time_s") is not None:
            log.timing("pair", record["time_s"])
        log.text(f"{name}: done")


def log_video(log: RerunLog, left: str | os.PathLike, sbs: bool, output: str | os.PathLike, info: dict) -> None:
    """A ``video`` run, one step of the ``frame`` timeline per frame: the left input frame and the disparity,
    float from ``frames/NNNNNN.pfm`` when ``--pfm`` wrote them, else the colourised frame of ``disparity.avi``;
    the throughput at ``timings/fps``."""
    import cv2

    from ..io.pfm import read_pfm

    out = Path(output)
    frames = out / "frames"
    inputs, colours = cv2.VideoCapture(str(left)), cv2.VideoCapture(str(info["video"]))
    try:
        for step in range(int(info["frames"])):
            ok, frame = inputs.read()
            if not ok:
                break
            log.set_step("frame", step)
            if sbs:
                frame = frame[:, :frame.shape[1] // 2]
            entity = log.camera("left", image=frame[:, :, ::-1])
            pfm = frames / f"{step:06d}.pfm"
            if pfm.is_file():
                disp = read_pfm(pfm)
                disp[~np.isfinite(disp)] = np.nan
                log.disparity(entity, disp)
            else:
                ok, coloured = colours.read()
                if ok:
                    log.rec.log(f"{entity}/disparity", log.rr.Image(np.ascontiguousarray(coloured[:, :, ::-1])))
    finally:
        inputs.release()
        colours.release()
    log.rec.reset_time()
    log.timing("fps", info["fps"])


def read_rrd(path: str | os.PathLike) -> dict[str, dict[str, list]]:
    """Every entity of a recording, read with Rerun's ``RrdReader``: ``{entity: {"Archetype:field": [values of
    each logged row, in order]}}``, values as Python lists (``entity`` without the leading ``/``)."""
    rr = require_rerun("reading a .rrd")
    out: dict[str, dict[str, list]] = {}
    for chunk in rr.chunk.RrdReader(str(path)).stream().to_chunks():
        batch = chunk.to_record_batch()
        entity = chunk.entity_path.lstrip("/")
        fields = out.setdefault(entity, {})
        for column in batch.schema.names:
            if ":" in column and not column.startswith("rerun."):
                fields.setdefault(column, []).extend(batch.column(column).to_pylist())
    return out


_DTYPES = {6: np.uint8, 8: np.uint16, 34: np.float32, 35: np.float64}
_CHANNELS = {1: 1, 2: 3, 3: 4, 4: 3, 5: 4, None: 1}


def image_of(fields: dict[str, list], archetype: str = "Image", row: int = -1) -> np.ndarray:
    """The array of an ``Image`` / ``DepthImage`` row of :func:`read_rrd`'s entity ``fields`` (buffer + format)."""
    fmt = fields[f"{archetype}:format"][row][0]
    data = np.frombuffer(bytes(fields[f"{archetype}:buffer"][row][0]), dtype=_DTYPES[fmt["channel_datatype"]])
    channels = _CHANNELS[fmt.get("color_model")]
    shape = (fmt["height"], fmt["width"]) + ((channels,) if channels > 1 else ())
    return data.reshape(shape)


def colors_of(packed) -> np.ndarray:
    """Rerun's packed ``0xRRGGBBAA`` colours as (N, 3) uint8 RGB."""
    v = np.asarray(packed, np.uint32)
    return np.stack([(v >> 24) & 255, (v >> 16) & 255, (v >> 8) & 255], axis=1).astype(np.uint8)


def mat3(values) -> np.ndarray:
    """A Rerun ``mat3x3`` (nine numbers, column-major as Rerun stores it) as a 3x3 row-major array."""
    return np.asarray(values, np.float64).reshape(3, 3).T
