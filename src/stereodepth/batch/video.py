"""Stereo video: every frame pair through the pipeline, in order, to a colourised disparity video (and PFMs).

Frames are read with OpenCV's ``VideoCapture`` (two files, or one side-by-side file whose left half is the left
view), optionally rectified with the maps of a calibrated rig (Fusiello's method, ``geometry.rectify_calibrated``),
matched, colourised over the fixed range [min_disparity, max_disparity] (so a colour means the same disparity in
every frame, ``viz.colorize_disparity``) and written with ``VideoWriter``. With Dask, frames go to the workers in
chunks of ``chunk`` frames; each chunk is gathered in submission order (``Client.gather`` of a list), at most two
chunks in flight, so the output keeps the input order and memory stays bounded.

In this process the work is a three-stage pipeline: a reader thread decodes (and rectifies) the next frames while
this thread matches the current one, and a writer thread colourises, encodes and saves the previous ones (OpenCV's
decoder and encoder release the GIL); queues of :data:`QUEUE_DEPTH` frames bound the memory. The matcher's Numba
kernels run on ``match_threads`` threads (default: the cores left after one for decoding and encoding, at least
one), except SGM's two sweeps, which run on two plain threads of their own whenever there are two cores
(``optimize.sgm.sweep_threads``): they take the second core when the reader and writer leave it idle, without
Numba's OpenMP workers, which spin-wait a while after each parallel kernel (GNU libgomp). The first frame warms the
kernels and the scratch buffers (``stereodepth.scratch``) and is left out of the fps, and the disparities are those
of ``pipeline.run`` on each frame, bit for bit.

The disparity video and the frames folder are staged under temporary names and renamed together at the end
(:func:`stereodepth.io.atomic.staged_outputs`): a failed or interrupted run leaves neither a half-written video nor
frame PFMs, and a rerun's ``frames/`` replaces the old one instead of mixing old frames with new ones (a rerun
without PFMs removes an earlier run's ``frames/``, which no longer matches the video). A video that
ends before the frame count its header announces (a truncated file) is an error, not a shorter result.
"""

from __future__ import annotations

import os
import queue
import threading
import time
from pathlib import Path

import numpy as np

from ..errors import FileFormatError, InvalidInputError

VIDEO_NAME = "disparity.avi"
#: Frames queued between the reader, the matcher and the writer (each way).
QUEUE_DEPTH = 3
_DONE = object()


def _open(path) -> "object":
    import cv2

    if not Path(path).is_file():
        raise FileFormatError(f"video {path} does not exist")
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        raise FileFormatError(f"cannot open video {path}: OpenCV has no reader for it (corrupt file or codec)")
    return cap


def _props(cap) -> tuple[int, int, int, float]:
    import cv2

    return (int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)),
            int(cap.get(cv2.CAP_PROP_FRAME_COUNT)), float(cap.get(cv2.CAP_PROP_FPS) or 0.0))


def _frames(caps: list, sbs: bool, maps=None):
    """Yield (left, right) RGB frames in order (rectified with ``maps`` when given)."""
    import cv2

    while True:
        grabbed = [cap.read() for cap in caps]
        if not all(ok for ok, _ in grabbed):
            return
        images = [cv2.cvtColor(f, cv2.COLOR_BGR2RGB) for _, f in grabbed]
        if sbs:
            half = images[0].shape[1] // 2
            pair = np.ascontiguousarray(images[0][:, :half]), np.ascontiguousarray(images[0][:, half:2 * half])
        else:
            pair = images[0], images[1]
        yield pair if maps is None else tuple(_rectify(img, m) for img, m in zip(pair, maps))


def _rectify(image: np.ndarray, maps) -> np.ndarray:
    import cv2

    return cv2.remap(image, *maps, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)


class _Stage(threading.Thread):
    """A daemon thread feeding (``source``: an iterator, its items put on :attr:`out`) or draining (``sink``: called
    on every item taken from :attr:`inbox`) a bounded queue; its exception is re-raised by :meth:`finish`."""

    def __init__(self, source=None, sink=None):
        super().__init__(daemon=True)
        self.source, self.sink, self.error = source, sink, None
        self.out: queue.Queue = queue.Queue(QUEUE_DEPTH)
        self.inbox: queue.Queue = queue.Queue(QUEUE_DEPTH)
        self.stop = threading.Event()

    def run(self) -> None:
        try:
            if self.source is not None:
                for item in self.source:
                    while not self.stop.is_set():
                        try:
                            self.out.put(item, timeout=0.1)
                            break
                        except queue.Full:
                            pass
                    if self.stop.is_set():
                        return
            else:
                while (item := self.inbox.get()) is not _DONE:
                    if self.error is None:
                        self.sink(item)
        except BaseException as exc:  # noqa: BLE001 - handed to the main thread by finish()
            self.error = exc
        finally:
            if self.source is not None:
                self.stop.set()
                self.out.put(_DONE)

    def items(self):
        """The source's items, in order (the main thread's side of a feeding stage)."""
        while (item := self.out.get()) is not _DONE:
            yield item
        self.finish()

    def put(self, item) -> None:
        """Hand ``item`` to a draining stage (raises its error as soon as it has failed)."""
        if self.error is not None:
            self.finish()
        self.inbox.put(item)

    def finish(self) -> None:
        """Stop the stage, wait for it and raise its exception, if any."""
        if self.source is not None:
            self.stop.set()
            while self.is_alive():
                try:
                    self.out.get(timeout=0.1)
                except queue.Empty:
                    pass
        else:
            self.inbox.put(_DONE)
        self.join()
        if self.error is not None:
            error, self.error = self.error, None
            raise error


def default_match_threads() -> int:
    """Numba threads for matching in :func:`match_video`: the cores left after one for decoding and encoding."""
    return max(1, (os.cpu_count() or 1) - 1)


def match_frame(pipeline, left: np.ndarray, right: np.ndarray, max_disparity: int, min_disparity: int,
                maps=None) -> np.ndarray:
    """One frame pair (rectified first with ``maps`` = ((mx1, my1), (mx2, my2)) when given) -> disparity."""
    if maps is not None:
        left, right = _rectify(left, maps[0]), _rectify(right, maps[1])
    return pipeline.run(left, right, max_disparity, min_disparity)


def match_video(left: str | os.PathLike, right: str | os.PathLike | None, output: str | os.PathLike, *,
                max_disparity: int, min_disparity: int = 0, sbs: bool = False, preset: str = "default",
                pipeline=None, rig: str | os.PathLike | None = None, pfm: bool = False, workers: int = 0,
                chunk: int = 8, client=None, scheduler: str | None = None, fourcc: str = "MJPG",
                progress=None, match_threads: int | None = None) -> dict:
    """Match a stereo video; write ``OUT/disparity.avi`` (colourised) and, with ``pfm``, ``OUT/frames/NNNNNN.pfm``.

    Parameters:
        left, right: the two videos, or with ``sbs=True`` one side-by-side video (``right=None``).
        output: the output folder (created).
        max_disparity, min_disparity: the inclusive range (px).
        preset, pipeline: the pipeline (default preset "default").
        rig: a calibrated rig file (``stereodepth calibrate`` YAML or KITTI calib): frames are rectified first.
        workers: 0 (default) matches in this process; N > 0 a LocalCluster of N workers; or ``scheduler`` /
            ``client`` for an existing cluster. chunk: frames per chunk sent to the workers (default 8).
        fourcc: the disparity video's codec (default "MJPG").
        progress: called as ``progress(frames_done, frames_declared)`` after each frame is written (from the writer
            thread).
        match_threads: Numba threads of the in-process matcher (None = :func:`default_match_threads`).

    Returns a dict: frames, fps (frames matched and written per second, wall clock, after the first frame),
    first_frame_s (the first frame's matching, with the warm-up of kernels and buffers), size, video path.
    Raises FileFormatError / InvalidInputError before writing anything when a video cannot be opened or the two
    streams differ in size or frame count.
    """
    import cv2

    from ..io.atomic import staged_outputs
    from ..io.pfm import write_pfm
    from ..pipeline import Pipeline
    from ..viz import colorize_disparity

    if sbs != (right is None):
        raise InvalidInputError("give two videos (left and right), or one side-by-side video (sbs=True, --sbs)")
    if chunk < 1:
        raise InvalidInputError(f"chunk must be >= 1 frame, got {chunk}")
    if match_threads is not None and match_threads < 1:
        raise InvalidInputError(f"match_threads must be >= 1, got {match_threads}")
    out = Path(output)
    if out.exists() and not out.is_dir():
        raise InvalidInputError(f"output {out} is a file, not a folder; give a folder name")
    caps = [_open(left)] + ([] if sbs else [_open(right)])
    try:
        props = [_props(c) for c in caps]
        if not sbs:
            (w1, h1, n1, _), (w2, h2, n2, _) = props
            if (w1, h1) != (w2, h2):
                raise InvalidInputError(f"the videos differ in size: {left} is {w1}x{h1}, {right} is {w2}x{h2}")
            if n1 != n2:
                raise InvalidInputError(f"the videos differ in length: {left} has {n1} frames, {right} {n2}")
        width, height, count, fps_in = props[0]
        if sbs:
            if width % 2:
                raise InvalidInputError(f"side-by-side video {left} is {width} px wide; the halves need an even width")
            width //= 2
        if count == 0 or width == 0:
            raise FileFormatError(f"video {left} has no frames")
        pipe = pipeline if pipeline is not None else Pipeline.preset(preset)
        maps = None
        if rig is not None:
            from ..geometry.rectify_calibrated import fusiello
            from ..geometry.rig import load_rig

            rect = fusiello(load_rig(rig), size=(width, height))
            maps = (rect.left.maps(rect.size), rect.right.maps(rect.size))
            width, height = rect.size
        from ..images import validate_disparity_range

        max_disparity, min_disparity = validate_disparity_range(max_disparity, min_disparity, width)
        own, cluster = None, None
        if client is None and (workers > 0 or scheduler is not None):
            from .runner import _connect

            own, cluster = _connect(scheduler, workers if workers > 0 else None, 1)
            client = own
        n = 0
        t0 = None
        with staged_outputs() as stage:  # after the scheduler answered
            tmp = stage.file(out / VIDEO_NAME)
            frames_dir = stage.folder(out / "frames") if pfm else None
            writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*fourcc), fps_in or 25.0, (width, height))
            if not writer.isOpened():
                raise FileFormatError(f"OpenCV cannot write a {fourcc} video to {out / VIDEO_NAME}")

            def emit(disp: np.ndarray) -> None:
                nonlocal n
                rgb = colorize_disparity(disp, vmin=float(min_disparity), vmax=float(max_disparity))
                writer.write(cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
                if pfm:
                    write_pfm(frames_dir / f"{n:06d}.pfm", disp)
                n += 1
                if progress is not None:
                    progress(n, count)

            reader = _Stage(source=_frames(caps, sbs, maps if client is None else None))
            sink = _Stage(sink=emit)
            threads = None
            try:
                t0 = time.perf_counter()
                t_warm = None
                reader.start()
                sink.start()
                if client is None:
                    import numba

                    from ..optimize.sgm import sweep_threads

                    threads = numba.get_num_threads()
                    numba.set_num_threads(min(match_threads or default_match_threads(), threads))
                    with sweep_threads(min(2, os.cpu_count() or 1)):
                        for l_img, r_img in reader.items():
                            sink.put(match_frame(pipe, l_img, r_img, max_disparity, min_disparity))  # rectified
                            if t_warm is None:
                                t_warm = time.perf_counter()
                else:
                    remote_pipe, remote_maps = client.scatter(pipe, broadcast=True), maps
                    if maps is not None:
                        remote_maps = client.scatter(maps, broadcast=True)
                    pending: list = []
                    batch: list = []
                    for pair in reader.items():
                        batch.append(client.submit(match_frame, remote_pipe, *pair, max_disparity, min_disparity,
                                                   remote_maps, pure=False))
                        if len(batch) == chunk:
                            pending.append(batch)
                            batch = []
                            if len(pending) > 2:
                                for disp in client.gather(pending.pop(0)):
                                    sink.put(disp)
                    pending.append(batch)
                    for b in pending:
                        for disp in client.gather(b):
                            sink.put(disp)
                sink.finish()
                elapsed = time.perf_counter() - t0
                warm_s = (t_warm - t0) if t_warm is not None else 0.0
            finally:
                if threads is not None:
                    numba.set_num_threads(threads)
                for stage_thread in (reader, sink):
                    if stage_thread.is_alive():
                        try:
                            stage_thread.finish()
                        except BaseException:  # noqa: BLE001 - the error already raised wins
                            pass
                writer.release()
                if own is not None:
                    own.close()
                    if cluster is not None:
                        cluster.close()
            if not pfm and (out / "frames").is_dir():
                stage.remove(out / "frames")
            if n == 0:
                raise FileFormatError(f"no frame could be read from {left}")
            if n < count:
                raise FileFormatError(f"video {left if sbs else f'{left} or {right}'} ends after {n} of the "
                                      f"{count} frames its header announces: the file is truncated or corrupt")
    finally:
        for cap in caps:
            cap.release()
    steady = elapsed - warm_s if n > 1 else elapsed  # the first frame (warm-up) left out when there are others
    rate = (n - 1 if n > 1 else n) / steady if steady > 0 else float("inf")
    return {"frames": n, "fps": rate, "first_frame_s": warm_s, "size": (width, height),
            "video": str(out / VIDEO_NAME), "frames_declared": count}
