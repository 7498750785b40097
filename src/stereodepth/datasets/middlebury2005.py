"""Middlebury 2005 and 2006 scenes (Scharstein & Pal, CVPR 2007; Hirschmüller & Scharstein, CVPR 2007).

A scene folder holds ``view1.png`` (left), ``view5.png`` (right), ``disp1.png`` (left GT) and usually
``disp5.png`` (right GT) and ``dmin.txt``. The GT is 8-bit with ``value = scale * disparity`` and ``0 = unknown``,
where ``scale`` is the size's downsampling factor: 3 for ``ThirdSize`` (the common download), 2 for ``HalfSize``,
1 for ``FullSize``; it is read from the name of an enclosing folder and defaults to 3. ``dmin.txt`` holds the
disparity offset of the full-size images (depth ``Z = b f / (d + dmin)``), kept in ``metadata["dmin"]``.

No occlusion masks ship. When ``disp5.png`` is present, ``masks["nonocc"]`` is derived by a left-right check of the
two GT maps: a left pixel with GT ``d`` is non-occluded when the right GT at ``x - round(d)`` is within 1 px of
``d``. ``masks["all"]`` = pixels with GT. The search range is 0 .. floor(255 / scale), what the encoding can hold.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Iterator

import numpy as np

from ..errors import FileFormatError
from ..io.images import read_image
from ._files import check_size, load_each, read_scaled_disparity, require, scene_folders
from .sample import Sample

SIZE_SCALES = {"fullsize": 1, "halfsize": 2, "thirdsize": 3}
DEFAULT_SCALE = 3
SCENES_2005 = ("art", "books", "computer", "dolls", "drumsticks", "dwarves", "laundry", "moebius", "reindeer")


def is_scene(folder: Path) -> bool:
    """True when ``folder`` holds view1.png, view5.png and disp1.png."""
    return all((folder / n).is_file() for n in ("view1.png", "view5.png", "disp1.png"))


def scale_of(folder: Path) -> int:
    """The GT scale implied by the nearest enclosing ``FullSize`` / ``HalfSize`` / ``ThirdSize`` folder (else 3)."""
    for part in reversed(folder.resolve().parts):
        if part.lower() in SIZE_SCALES:
            return SIZE_SCALES[part.lower()]
    return DEFAULT_SCALE


def nonocc_from_lr(disparity_left: np.ndarray, disparity_right: np.ndarray, *, tolerance: float = 1.0) -> np.ndarray:
    """Non-occluded left pixels: GT ``d`` at (x, y) whose right GT at (x - round(d), y) is within ``tolerance``."""
    h, w = disparity_left.shape
    has = np.isfinite(disparity_left)
    xs = np.arange(w)[None, :] - np.floor(np.where(has, disparity_left, 0.0) + 0.5).astype(np.int64)
    inside = has & (xs >= 0) & (xs < w)
    rows = np.broadcast_to(np.arange(h)[:, None], (h, w))
    other = np.full((h, w), np.nan, np.float32)
    other[inside] = disparity_right[rows[inside], xs[inside]]
    with np.errstate(invalid="ignore"):
        return inside & (np.abs(other - disparity_left) <= tolerance)


def _read_dmin(path: Path) -> float:
    try:
        return float(path.read_text().split()[0])
    except (OSError, ValueError, IndexError) as exc:
        raise FileFormatError(f"dmin file {path} must hold one number (the disparity offset): {exc}") from None


def load_scene(folder: str | os.PathLike, *, scale: int | None = None, max_disparity: int | None = None) -> Sample:
    """Load a Middlebury 2005/2006 scene folder as a :class:`Sample` (encodings in the module docstring).

    ``scale`` defaults to :func:`scale_of` the folder; ``max_disparity`` to ``floor(255 / scale)``.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise FileFormatError(f"Middlebury 2005/2006 scene folder {folder} does not exist")
    scale = scale_of(folder) if scale is None else scale
    what = "Middlebury 2005/2006 scene"
    left = read_image(require(folder, ("view1.png",), what))
    right = read_image(require(folder, ("view5.png",), what))
    check_size(folder / "view5.png", right, left.shape[:2], "view1.png")
    gt = read_scaled_disparity(require(folder, ("disp1.png",), what), scale)
    check_size(folder / "disp1.png", gt, left.shape[:2], "view1.png")
    masks = {"all": np.isfinite(gt)}
    if (folder / "disp5.png").is_file():
        gt_right = read_scaled_disparity(folder / "disp5.png", scale)
        check_size(folder / "disp5.png", gt_right, left.shape[:2], "view1.png")
        masks["nonocc"] = nonocc_from_lr(gt, gt_right)
    metadata = {"folder": str(folder), "scale": scale,
                "dataset": "middlebury2005" if folder.name.lower() in SCENES_2005 else "middlebury2006"}
    if (folder / "dmin.txt").is_file():
        metadata["dmin"] = _read_dmin(folder / "dmin.txt")
    if max_disparity is None:
        max_disparity = 255 // scale
    return Sample(name=folder.name, left=left, right=right, gt=gt, masks=masks, calib=None,
                  max_disparity=int(max_disparity), min_disparity=0, metadata=metadata)


def find_scenes(root: str | os.PathLike) -> list[Path]:
    """Every folder under ``root`` (included) with view1.png, view5.png and disp1.png, sorted by name."""
    return scene_folders(root, is_scene)


def iter_scenes(root: str | os.PathLike) -> Iterator[Sample]:
    """Yield every 2005/2006 scene under ``root``; FileFormatError when there is none."""
    yield from load_each(find_scenes(root), load_scene,
                         f"no Middlebury 2005/2006 scene (view1.png, view5.png, disp1.png) under {root}")
