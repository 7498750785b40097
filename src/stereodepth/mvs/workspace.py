"""The MVS workspace: where each view's maps are written as soon as that view is done, and read back on demand, so
that a run's memory is bounded for the whole scene and a rerun after a crash or SIGTERM resumes.

Layout under the output folder OUT (docs/mvs.md):

    OUT/depth/<image stem>.pfm     final z-depth, float32, NaN = no depth
    OUT/normal/<image stem>.npy    final unit normals (H, W, 3) float32, camera frame
    OUT/.work/key.json             what the maps were computed from: the scene (cameras, image bytes, depth
                                   ranges), the method, its options and the code (a hash of its modules)
    OUT/.work/first/<stem>.npz     PatchMatch's first (photometric) pass: depth, normal, cost; the geometric pass
                                   of the other views reads them; removed once every view is final
    OUT/.work/final/<stem>.json    written after the view's depth and normal files: the view is done

Every file is written to a temporary name and renamed into place (:mod:`stereodepth.io.atomic`), so a killed run
leaves whole files only. Opening a workspace whose key.json differs from this run's key (a changed option, image,
camera or code) removes the earlier run's maps and summary outputs first, so OUT never mixes two runs; opening one
with the same key keeps the finished views, which are then skipped, and the rerun is bit-identical to an
uninterrupted one (maps are stored as the float32 arrays they were computed as).

:class:`MemoryStore` is the same interface without a folder (the Python API's ``patchmatch_scene``).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from pathlib import Path

import numpy as np

from ..errors import InvalidInputError
from ..io.atomic import why_not_writable
from ..io.checksum import sha256_file
from .cache import LazyMaps, LRUCache
from .maps import DepthMap, DepthNormal, NormalMap
from .scene import Scene

FIRST, FINAL = "first", "final"
#: The summary outputs a run writes beside depth/ and normal/; an entry not written by this run is removed.
SUMMARY = ("cameras", "fused.ply", "mesh.ply", "depth_montage.png")


def check_output_folder(out) -> Path:
    """Refuse, before any work, an output folder that cannot be used: an existing file, a folder (or the nearest
    existing parent of a missing one) that is not writable, or a parent that is a file."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InvalidInputError(f"output {out} exists and is not a folder; give a folder to -o")
    anchor = out
    while not anchor.exists():
        anchor = anchor.parent
    if not anchor.is_dir():
        raise InvalidInputError(f"cannot create output folder {out}: {anchor} is a file")
    why = why_not_writable(anchor)
    if why is not None:
        raise InvalidInputError(f"cannot write into {anchor} ({why}); choose another -o")
    for name in ("depth", "normal", ".work"):
        if (out / name).exists() and not (out / name).is_dir():
            raise InvalidInputError(f"output {out / name} exists and is not a folder; remove it or choose another -o")
        why = why_not_writable(out / name) if (out / name).is_dir() else None
        if why is not None:
            raise InvalidInputError(f"cannot write into {out / name} ({why}); choose another -o")
    return out


def code_version(modules) -> str:
    """A hash of the package version and the source of ``modules`` (module objects): a changed algorithm
    recomputes the maps."""
    from .. import __version__

    h = hashlib.sha256(__version__.encode())
    for m in modules:
        h.update(Path(m.__file__).read_bytes())
    return h.hexdigest()[:16]


def scene_key(scene: Scene, ranges: dict) -> list:
    """What a view's maps depend on in the scene: its name, camera, pose, image bytes and depth range."""
    views = []
    for i, v in enumerate(scene.views):
        image = (hashlib.sha256(np.ascontiguousarray(v.pixels).tobytes()).hexdigest() if v.pixels is not None
                 else sha256_file(v.path))
        views.append({"name": v.name, "K": v.K.tolist(), "dist": np.asarray(v.camera.dist).tolist(),
                      "size": list(v.size), "R": v.R.tolist(), "t": v.t.tolist(), "image": image,
                      "range": list(ranges[i]) if i in ranges else None})
    return views


def with_cached_sparse_points(scene: Scene, out, triangulate=None) -> Scene:
    """``scene`` with triangulated feature points (:func:`stereodepth.mvs.sparse.with_sparse_points`), kept in
    OUT/.work/sparse.npz with a key of the images and cameras, so that a rerun (a resumed one) does not match the
    features again. ``out`` must have passed :func:`check_output_folder`."""
    from dataclasses import replace

    from .sparse import with_sparse_points

    triangulate = triangulate or with_sparse_points
    if scene.points is not None or scene.depth_range is not None:
        return scene
    key = json.dumps(scene_key(scene, {}), sort_keys=True)
    path = Path(out) / ".work" / "sparse.npz"
    try:
        with np.load(path) as z:
            if str(z["key"]) == key:
                return replace(scene, points=z["points"])
    except (OSError, ValueError, KeyError):
        pass
    result = triangulate(scene)
    if result.points is not None:
        from ..io.atomic import atomic_write

        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(path, lambda p: np.savez(p, points=result.points, key=np.array(key)))
    return result


def _gray_loader(scene: Scene):
    from .scene import gray_image

    return lambda i: gray_image(scene.views[i].image())


class MemoryStore:
    """Per-view maps held in memory; images through ``cache``. ``computed`` lists the (stage, view) pairs
    computed (not reloaded) in this run."""

    def __init__(self, scene: Scene, cache: LRUCache | None = None):
        self.scene = scene
        self.cache = cache if cache is not None else LRUCache()
        self.computed: list[tuple[str, int]] = []
        self._maps: dict = {}

    def grays(self) -> LazyMaps:
        return LazyMaps(self.cache, "gray", range(len(self.scene)), _gray_loader(self.scene))

    def done(self, stage: str, i: int) -> bool:
        return (stage, i) in self._maps

    def save(self, stage: str, i: int, result) -> None:
        self._maps[(stage, i)] = result
        self.computed.append((stage, i))

    def load(self, stage: str, i: int):
        return self._maps[(stage, i)]

    def finish(self) -> None:
        """Every view is final: the first-pass maps and the gray images are no longer needed."""
        self._maps = {k: v for k, v in self._maps.items() if k[0] != FIRST}
        self.cache.drop(lambda key: key[0] in (FIRST, "gray"))

    def final_depth(self, i: int) -> np.ndarray:
        return self._maps[(FINAL, i)].depth

    def final_normal(self, i: int) -> np.ndarray:
        return self._maps[(FINAL, i)].normal

    def depths(self) -> LazyMaps:
        """View index -> final z-depth map, loaded on demand through the cache."""
        return LazyMaps(self.cache, "depth", range(len(self.scene)), self.final_depth)

    def normals(self) -> LazyMaps:
        """View index -> final camera-frame normal map, loaded on demand through the cache."""
        return LazyMaps(self.cache, "normal", range(len(self.scene)), self.final_normal)

    def depth_map(self, i: int) -> DepthMap:
        """View ``i``'s final depth with its view (camera)."""
        return DepthMap(self.scene.views[i], self.depths()[i])

    def normal_map(self, i: int) -> NormalMap:
        """View ``i``'s final normals with its view (camera)."""
        return NormalMap(self.scene.views[i], self.normals()[i])


class Workspace(MemoryStore):
    """The maps of ``scene`` under ``out`` (see the module docstring) for the inputs described by ``key`` (a
    JSON-able dict); loads go through ``cache``."""

    def __init__(self, out, scene: Scene, key: dict, cache: LRUCache | None = None):
        super().__init__(scene, cache)
        self.out = check_output_folder(out)
        self.work = self.out / ".work"
        self.created = self._make_folders()
        self.key = json.loads(json.dumps(key))
        old = self._read_key()
        if old != self.key:
            self._clear()
        for sub in (self.out / "depth", self.out / "normal", self.work / FIRST, self.work / FINAL):
            sub.mkdir(parents=True, exist_ok=True)
            for stray in sub.glob(".*.tmp*"):  # temporary files of a killed run
                stray.unlink()
        for stage in self.work.glob("stage-*"):
            shutil.rmtree(stage, ignore_errors=True)
        if old != self.key:
            from ..io.atomic import atomic_write_bytes

            atomic_write_bytes(self.work / "key.json", json.dumps(self.key, indent=1).encode())

    @classmethod
    def attach(cls, out, scene: Scene, key: dict, cache: LRUCache | None = None) -> "Workspace":
        """The workspace at ``out`` that another process opened for ``key``, as a worker uses it: nothing is
        cleared or cleaned (the other views are in progress). Raises InvalidInputError when its key differs."""
        self = cls.__new__(cls)
        MemoryStore.__init__(self, scene, cache)
        self.out, self.work, self.created = Path(out), Path(out) / ".work", []
        self.key = json.loads(json.dumps(key))
        if self._read_key() != self.key:
            raise InvalidInputError(f"the workspace {out} was opened for other inputs; rerun the command")
        return self

    def key_digest(self) -> str:
        return hashlib.sha256(json.dumps(self.key, sort_keys=True).encode()).hexdigest()[:16]

    def _make_folders(self) -> list[Path]:
        missing = []
        p = self.out
        while not p.exists():
            missing.append(p)
            p = p.parent
        self.out.mkdir(parents=True, exist_ok=True)
        return missing  # innermost first

    def _read_key(self):
        try:
            return json.loads((self.work / "key.json").read_text())
        except (OSError, ValueError):
            return None

    def _clear(self) -> None:
        """Remove what an earlier run with other inputs left: its maps, its work files and its summary outputs."""
        for entry in self.work.iterdir() if self.work.is_dir() else ():
            if entry.name != "sparse.npz":  # keyed on its own inputs
                remove_entry(entry)
        for sub, ext in (("depth", ".pfm"), ("normal", ".npy")):
            for f in (self.out / sub).glob(f"*{ext}"):
                f.unlink()
        for name in SUMMARY:
            remove_entry(self.out / name)

    def _paths(self, stage: str, i: int):
        stem = self.scene.views[i].stem
        if stage == FIRST:
            return (self.work / FIRST / f"{stem}.npz",)
        return (self.out / "depth" / f"{stem}.pfm", self.out / "normal" / f"{stem}.npy",
                self.work / FINAL / f"{stem}.json")

    def done(self, stage: str, i: int) -> bool:
        return all(p.is_file() for p in self._paths(stage, i))

    def save(self, stage: str, i: int, result) -> None:
        from ..io.atomic import atomic_write, atomic_write_bytes
        from ..io.pfm import write_pfm

        paths = self._paths(stage, i)
        if stage == FIRST:
            atomic_write(paths[0], lambda p: np.savez(p, depth=result.depth, normal=result.normal, cost=result.cost,
                                                      sources=np.asarray(result.sources, np.int64)))
        else:
            write_pfm(paths[0], result.depth.astype(np.float32), invalid=np.nan)  # NaN: no depth
            atomic_write(paths[1], lambda p: np.save(p, result.normal))
            atomic_write_bytes(paths[2], json.dumps({"view": self.scene.views[i].name}).encode())
        self.cache.discard((stage, i))
        self.computed.append((stage, i))

    def load(self, stage: str, i: int):

        def read():
            if stage == FIRST:
                with np.load(self._paths(FIRST, i)[0]) as z:
                    return DepthNormal(z["depth"], z["normal"], z["cost"], z["sources"].tolist())
            return DepthNormal(self.final_depth(i), self.final_normal(i), None, [])

        return self.cache.get((stage, i), read)

    def final_depth(self, i: int) -> np.ndarray:
        from ..io.pfm import read_pfm

        return read_pfm(self._paths(FINAL, i)[0])

    def final_normal(self, i: int) -> np.ndarray:
        return np.load(self._paths(FINAL, i)[1])

    def finish(self) -> None:
        """Every view is final: drop the first-pass maps (files and cache) and the gray images."""
        shutil.rmtree(self.work / FIRST, ignore_errors=True)
        self.cache.drop(lambda key: key[0] in (FIRST, "gray"))

    def abandon(self) -> None:
        """After a failure: when no view was finished, remove what this run created (its work files, empty map
        folders and the folders it made for OUT), so no empty folder is left behind."""
        if any(p.is_file() for i in range(len(self.scene)) for p in self._paths(FIRST, i) + self._paths(FINAL, i)):
            return
        for entry in self.work.iterdir() if self.work.is_dir() else ():
            if entry.name != "sparse.npz":  # the feature points stay for a rerun
                remove_entry(entry)
        for folder in (self.out / "depth", self.out / "normal", self.work, *self.created):
            try:
                folder.rmdir()  # only when empty
            except OSError:
                pass


def remove_entry(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    elif path.exists() or path.is_symlink():
        path.unlink()
