"""What a batch runs over: :class:`Item` entries found from folders, ``left/``+``right/`` pairs or a CSV.

An input is, first match wins:

- a ``.csv`` file of ``left,right[,calib]`` rows (an optional header row ``left,right,calib``; relative paths are
  relative to the CSV's folder);
- a folder holding ``left/`` and ``right/`` folders: one pair per image name present in both;
- any other folder: every scene the dataset discovery knows (:func:`stereodepth.datasets.discover.discover`,
  Middlebury, KITTI, ETH3D, SceneFlow), ground truth used for metrics where present.

Every item gets a unique ``name`` (the key of its line in the manifest and of its output files).
"""

from __future__ import annotations

import csv
import hashlib
import os
from dataclasses import asdict, dataclass
from pathlib import Path

from ..errors import FileFormatError, InvalidInputError

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".ppm", ".pgm", ".pfm")


@dataclass(frozen=True)
class Item:
    """One pair of a batch: files (``left``, ``right``, optional ``calib``) or a discovered dataset scene
    (``dataset`` and the :class:`~stereodepth.datasets.discover.SceneRef` fields)."""

    # optional fields, alike in shape only to io.middlebury.MiddleburyCalib's: a different record
    name: str
    left: str | None = None
    right: str | None = None
    calib: str | None = None
    dataset: str | None = None
    scene_name: str | None = None
    scene_path: str | None = None
    frame: str | None = None
    root: str | None = None

    def to_dict(self) -> dict:
        return {k: v for k, v in asdict(self).items() if v is not None}

    def scene_ref(self):
        from ..datasets.discover import SceneRef

        return SceneRef(self.dataset, self.scene_name, self.scene_path, self.frame, self.root)

    def files(self) -> list[Path]:
        """The files the item reads (for its checksum); a dataset scene: every file of its folder."""
        if self.dataset is None:
            return [Path(p) for p in (self.left, self.right, self.calib) if p is not None]
        path = Path(self.scene_path)
        if path.is_file():  # SceneFlow: one left frame
            return [path, path.parent.parent / "right" / path.name]
        if self.frame is not None:  # KITTI: the frame's files in the split's folders
            return sorted(p for p in path.rglob(f"{self.frame}*") if p.is_file())
        return sorted(p for p in path.iterdir() if p.is_file())


def checksum(item: Item, extra: str = "") -> str:
    """sha256 of the item's input files (their names within the item and their bytes) and ``extra`` (the pipeline
    configuration and disparity range)."""
    digest = hashlib.sha256(extra.encode())
    for path in item.files():
        digest.update(path.name.encode() + b"\0")
        try:
            with open(path, "rb") as fh:
                for block in iter(lambda: fh.read(1 << 20), b""):
                    digest.update(block)
        except OSError as exc:
            raise FileFormatError(f"input {path} of {item.name} cannot be read ({exc.strerror})") from None
    return digest.hexdigest()


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name.replace("/", "__"))


def _from_csv(path: Path) -> list[Item]:
    items = []
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = [r for r in csv.reader(fh) if r and any(c.strip() for c in r)]
    except (UnicodeDecodeError, csv.Error) as exc:
        raise FileFormatError(f"{path} is not a CSV text file of left,right[,calib] ({exc})") from None
    if rows and [c.strip().lower() for c in rows[0][:2]] == ["left", "right"]:
        rows = rows[1:]
    for n, row in enumerate(rows, 1):
        cells = [c.strip() for c in row]
        if len(cells) not in (2, 3):
            raise FileFormatError(f"{path} row {n}: expected left,right[,calib], got {len(cells)} fields")
        try:
            left, right, *calib = [str((path.parent / c).resolve()) if c else None for c in cells]
            missing = [f for f in (left, right, *calib) if f is not None and not Path(f).is_file()]
        except (OSError, ValueError) as exc:  # a NUL byte or an over-long name
            raise FileFormatError(f"{path} row {n}: not a usable file name ({exc})") from None
        if missing:
            raise FileFormatError(f"{path} row {n}: {missing[0]} does not exist")
        items.append(Item(_safe(Path(left).stem), left, right, calib[0] if calib else None))
    return items


def _from_left_right(folder: Path) -> list[Item]:
    names = sorted(p.name for p in (folder / "left").iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    return [Item(_safe(Path(n).stem), str((folder / "left" / n).resolve()), str((folder / "right" / n).resolve()))
            for n in names if (folder / "right" / n).is_file()]


def _from_discovery(folder: Path) -> list[Item]:
    from ..datasets.discover import discover

    try:
        found = discover(folder, with_gt=False)
    except FileFormatError:
        return []
    return [Item(_safe(s.key), dataset=s.dataset, scene_name=s.name, scene_path=str(Path(s.path).resolve()),
                 frame=s.frame, root=s.root) for s in found.scenes]


def find_items(inputs: list[str | os.PathLike]) -> list[Item]:
    """Every item of ``inputs`` (CSV files and folders), names made unique; InvalidInputError when there is none."""
    items: list[Item] = []
    if not inputs:
        raise InvalidInputError("no input given: pass folders of pairs or a CSV of left,right[,calib]")
    for raw in inputs:
        path = Path(raw)
        if path.is_file() and path.suffix.lower() == ".csv":
            found = _from_csv(path)
        elif path.is_dir() and (path / "left").is_dir() and (path / "right").is_dir():
            found = _from_left_right(path)
        elif path.is_dir():
            found = _from_discovery(path)
        elif path.exists():
            raise InvalidInputError(f"input {path}: not a folder or a .csv file of left,right[,calib]")
        else:
            raise InvalidInputError(f"input {path} does not exist")
        items.extend(found)
    if not items:
        raise InvalidInputError(f"no stereo pair found in {', '.join(map(str, inputs))}: expected a dataset layout "
                                "(Middlebury, KITTI, ETH3D, SceneFlow), left/ + right/ folders or a CSV of "
                                "left,right[,calib]")
    return unique_names(items)


def unique_names(items: list[Item]) -> list[Item]:
    """``items`` with every name unique: a repeated name gets the first free ``-2``, ``-3``... suffix that is
    neither taken by an earlier item nor the own name of any item (``a, a, a-2`` -> ``a, a-3, a-2``)."""
    own = {item.name for item in items}
    used: set[str] = set()
    unique = []
    for item in items:
        name, n = item.name, 1
        while name in used or (n > 1 and name in own):
            n += 1
            name = f"{item.name}-{n}"
        used.add(name)
        unique.append(item if name == item.name else Item(**{**asdict(item), "name": name}))
    return unique
