"""Run methods over every scene of some dataset roots, score them, and keep the results on disk.

Layout of the output folder::

    out/scenes/<dataset>/<scene>/left.png, gt.png            thumbnails (fixed colour range, see viz.display_range)
    out/scenes/<dataset>/<scene>/<method>.pfm                 the full disparity map (NaN stored as inf)
    out/scenes/<dataset>/<scene>/<method>.png, <method>_err.png  thumbnails of the map and its error map
    out/scenes/<dataset>/<scene>/<method>_fig.png             the paper figure: left, disparity, error (colour bars)
    out/scenes/<dataset>/<scene>/<method>_view.html           the first method's cloud in the 3D viewer (calibrated
                                                              scenes)
    out/scenes/<dataset>/<scene>/<method>.json                the record: scores, curve, time

A (scene, method)'s files appear together with its record or not at all (:func:`stereodepth.io.staged_outputs`),
so a record on disk means the scene is done: a resumed run skips every (scene, method) whose record exists with
the same method fingerprint, unless ``force``. A run that fails mid-way keeps the finished scenes (that is what
it resumes from) and nothing of the one that failed.

Times are wall-clock seconds of the method call alone (loading and scoring excluded), after one untimed warm-up
call per method and process on a small synthetic pair, so that one-off JIT compilation is not counted.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable

import numpy as np

from ..datasets.discover import SceneRef, discover
from ..errors import FileFormatError
from ..io.atomic import staged_outputs
from ..io.images import write_image
from ..io.pfm import write_pfm
from ..viz import colorize_disparity, display_range, error_map, thumbnail
from .methods import Method
from .pictures import scene_view, write_scene_figure
from .scoring import is_kitti, score

THUMB_WIDTH = 320
_WARM: set[str] = set()


def safe_name(name: str) -> str:
    """A file-system-safe version of a scene or method name (``/`` and odd characters -> ``_``)."""
    return "".join(c if c.isalnum() or c in "-_.+" else "_" for c in name).strip(".") or "_"


def scene_dir(out: Path, ref: SceneRef) -> Path:
    """``out/scenes/<dataset>/<scene>``."""
    return Path(out) / "scenes" / safe_name(ref.dataset) / safe_name(ref.name)


def record_path(out: Path, ref: SceneRef, method: Method) -> Path:
    """Where the record of ``method`` on ``ref`` lives."""
    return scene_dir(out, ref) / f"{safe_name(method.name)}.json"


def load_record(path: Path, method: Method) -> dict | None:
    """The record at ``path`` when it exists, parses and has ``method``'s fingerprint; else None."""
    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return record if record.get("fingerprint") == method.fingerprint else None


def _warm_up(method: Method, matcher: Callable) -> None:
    if method.fingerprint in _WARM or method.fingerprint.startswith("network:"):
        return  # networks compile nothing (and refuse a pair this small)
    rng = np.random.default_rng(0)
    right = rng.integers(0, 256, (40, 72, 3)).astype(np.uint8)
    left = np.roll(right, 4, axis=1)
    matcher(left, right, 0, 15)
    _WARM.add(method.fingerprint)


def _error_threshold(kitti: bool) -> float:
    return 3.0 if kitti else 2.0


def _json_bytes(obj) -> bytes:
    return (json.dumps(obj, indent=1, sort_keys=True, allow_nan=True) + "\n").encode("utf-8")


def run_scene(ref: SceneRef, methods: list[Method], out: str | os.PathLike, force: bool = False) -> list[dict]:
    """Run every method still to do on one scene; write its files; return every method's record."""
    out = Path(out)
    folder = scene_dir(out, ref)
    records, todo = [], []
    for m in methods:
        rec = None if force else load_record(record_path(out, ref, m), m)
        (records.append(rec) if rec is not None else todo.append(m))
    if not todo:
        return records
    sample = ref.load()
    if sample.gt is None:
        raise FileFormatError(f"scene {ref.key} ({ref.path}) has no ground truth to score against")
    vmin, vmax = display_range(sample.gt, sample.calib, max_disparity=sample.max_disparity)
    kitti = is_kitti(sample)
    thumbs = {"left.png": lambda: thumbnail(sample.left, max_width=THUMB_WIDTH),
              "gt.png": lambda: thumbnail(colorize_disparity(sample.gt, vmin=vmin, vmax=vmax), max_width=THUMB_WIDTH)}
    thumbs = {k: f for k, f in thumbs.items() if force or not (folder / k).is_file()}  # written with the first record
    h, w = sample.shape
    dmin = sample.min_disparity
    dmax = min(sample.max_disparity, dmin + w - 1)  # a range wider than the image cannot be searched
    for m in todo:
        matcher = m.matcher()
        _warm_up(m, matcher)
        start = time.perf_counter()
        disp = matcher(sample.left, sample.right, dmin, dmax)
        elapsed = time.perf_counter() - start
        disp = np.asarray(disp, dtype=np.float32)
        if disp.shape != (h, w):
            raise FileFormatError(f"method {m.name} returned a {disp.shape} map for the {h}x{w} scene {ref.key}")
        scores = score(sample, disp)
        base = safe_name(m.name)
        rel = folder.relative_to(out).as_posix()
        files = {"left": f"{rel}/left.png", "gt": f"{rel}/gt.png", "disparity": f"{rel}/{base}.pfm",
                 "thumb": f"{rel}/{base}.png", "error": f"{rel}/{base}_err.png", "figure": f"{rel}/{base}_fig.png"}
        with staged_outputs() as stage:  # the method's files and its record together, or none of them
            for name, make in thumbs.items():
                write_image(stage.file(folder / name), make())
            write_pfm(stage.file(folder / f"{base}.pfm"), disp)
            write_image(stage.file(folder / f"{base}.png"),
                        thumbnail(colorize_disparity(disp, vmin=vmin, vmax=vmax), max_width=THUMB_WIDTH))
            write_image(stage.file(folder / f"{base}_err.png"),
                        thumbnail(error_map(disp, sample.gt, threshold=_error_threshold(kitti)), max_width=THUMB_WIDTH))
            write_scene_figure(stage.file(folder / f"{base}_fig.png"), sample, disp, vmin, vmax,
                               _error_threshold(kitti))
            view = scene_view(sample, disp, f"{ref.key}: {m.name}") if m is methods[0] else None
            if view is not None:  # the first method's cloud, for calibrated scenes
                stage.file(folder / f"{base}_view.html").write_bytes(view.encode("utf-8"))
                files["view"] = f"{rel}/{base}_view.html"
            record = {
                "dataset": ref.dataset, "scene": ref.name, "key": ref.key, "path": ref.path,
                "method": m.name, "spec": m.spec, "fingerprint": m.fingerprint, "time_s": elapsed,
                "height": h, "width": w, "min_disparity": dmin, "max_disparity": sample.max_disparity,
                "searched_max": dmax, "error_threshold": _error_threshold(kitti), "display_range": [vmin, vmax],
                **scores, "files": files,
            }
            stage.file(record_path(out, ref, m)).write_bytes(_json_bytes(record))
        thumbs = {}
        records.append(record)
    order = {m.name: i for i, m in enumerate(methods)}
    return sorted(records, key=lambda r: order[r["method"]])


@dataclass
class BenchResult:
    """What a run produced: every record (one per scene and method), the scenes, and what was skipped."""

    records: list[dict] = field(default_factory=list)
    scenes: list[SceneRef] = field(default_factory=list)
    methods: list[Method] = field(default_factory=list)
    skipped: list[tuple[str, str]] = field(default_factory=list)
    computed: int = 0
    reused: int = 0


def _count_todo(scenes: Iterable[SceneRef], methods: list[Method], out: Path, force: bool) -> int:
    return sum(1 for s in scenes for m in methods if force or load_record(record_path(out, s, m), m) is None)


def run(roots: list[str | os.PathLike], methods: list[Method], out: str | os.PathLike, workers: int = 1,
        force: bool = False, on_scene_done: Callable[[SceneRef], None] | None = None,
        datasets: set[str] | None = None) -> BenchResult:
    """Run ``methods`` on every scene with GT under ``roots`` (optionally only ``datasets``), ``workers`` scenes
    at a time (separate processes when > 1). ``on_scene_done`` is called after each scene (progress bars)."""
    if workers < 1:
        raise FileFormatError(f"workers must be >= 1, got {workers}")
    out = Path(out)
    found = discover(*roots)
    scenes = [s for s in found.scenes if datasets is None or s.dataset in datasets]
    if not scenes:
        raise FileFormatError(f"no scene of dataset(s) {', '.join(sorted(datasets or []))} under the roots; "
                              f"found {', '.join(sorted({s.dataset for s in found.scenes}))}")
    out.mkdir(parents=True, exist_ok=True)
    result = BenchResult(scenes=scenes, methods=methods, skipped=found.skipped)
    todo = _count_todo(scenes, methods, out, force)
    by_key: dict[str, list[dict]] = {}
    if workers == 1:
        for ref in scenes:
            by_key[ref.key] = run_scene(ref, methods, out, force)
            if on_scene_done:
                on_scene_done(ref)
    else:
        # spawn, not fork: forking a process whose OpenMP / TBB threads already run (Numba, OpenCV) is unsafe
        with ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn")) as pool:
            futures = {pool.submit(run_scene, ref, methods, out, force): ref for ref in scenes}
            for future in as_completed(futures):
                ref = futures[future]
                by_key[ref.key] = future.result()
                if on_scene_done:
                    on_scene_done(ref)
    result.records = [r for ref in scenes for r in by_key[ref.key]]
    result.computed = todo
    result.reused = len(result.records) - todo
    return result
