"""Middlebury 2001 scenes (Scharstein & Szeliski, IJCV 2002) and the shared loader of the 2001/2003 layout.

A scene folder holds the views ``im0 .. im8`` (``.ppm`` or ``.png``; Tsukuba ships only ``im2`` and ``im6``);
``im2`` is the left (reference) view and ``im6`` the right one. ``disp2`` (``.pgm`` or ``.png``) is the left
ground truth, an 8-bit image with ``value = scale * disparity`` and ``0 = unknown``: scale 16 for Tsukuba, 8 for
Venus, Sawtooth, Bull, Poster, Barn1, Barn2 and Map. The "v2" evaluation masks (Tsukuba, Venus) are
``nonocc.png`` (255 = non-occluded), ``all.png`` (255 = scored, the image border excluded) and ``disc.png``
(255 = near a depth discontinuity); some are palette PNGs, read as their gray levels.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Iterator

import numpy as np

from ..errors import FileFormatError
from ..io.images import read_image
from ._files import check_size, find_first, load_each, read_scaled_disparity, region_masks, require, scene_folders
from .sample import Sample

LEFT_FILES = ("im2.png", "im2.ppm")
RIGHT_FILES = ("im6.png", "im6.ppm")
GT_FILES = ("disp2.png", "disp2.pgm")
MASK_FILES = {"nonocc": "nonocc.png", "all": "all.png", "disc": "disc.png"}

#: scene -> (GT scale, max disparity). Tsukuba and Venus use the ranges of the online evaluation (0..15,
#: 0..19); the others the smallest integer holding their ground truth.
SCENES_2001: dict[str, tuple[int, int]] = {
    "tsukuba": (16, 15), "venus": (8, 19), "sawtooth": (8, 18), "bull": (8, 20), "poster": (8, 21),
    "barn1": (8, 17), "barn2": (8, 17), "map": (8, 29),
}


def is_scene(folder: Path) -> bool:
    """True when ``folder`` holds a left view, a right view and a GT of the 2001/2003 layout."""
    return all(find_first(folder, names) is not None for names in (LEFT_FILES, RIGHT_FILES, GT_FILES))


def load_legacy_scene(folder: str | os.PathLike, scale: float, max_disparity: int | None, dataset: str) -> Sample:
    """Load an ``im2``/``im6``/``disp2`` scene with GT ``value = scale * disparity`` (0 = unknown).

    ``max_disparity=None`` takes the smallest integer >= the largest GT disparity. ``masks`` holds ``all``
    (pixels with GT, narrowed by ``all.png`` when present), and ``nonocc``/``disc`` when their files exist.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise FileFormatError(f"{dataset} scene folder {folder} does not exist")
    what = f"{dataset} scene"
    left_path = require(folder, LEFT_FILES, what)
    left = read_image(left_path)
    right_path = require(folder, RIGHT_FILES, what)
    right = read_image(right_path)
    check_size(right_path, right, left.shape[:2], left_path.name)
    gt_path = require(folder, GT_FILES, what)
    gt = read_scaled_disparity(gt_path, scale)
    check_size(gt_path, gt, left.shape[:2], left_path.name)
    if not np.isfinite(gt).any():
        raise FileFormatError(f"ground truth {gt_path} holds no known disparity (every value is 0)")
    masks, raw = region_masks(folder, gt, MASK_FILES, what)
    if max_disparity is None:
        max_disparity = int(math.ceil(float(np.nanmax(gt))))
    return Sample(name=folder.name, left=left, right=right, gt=gt, masks=masks, calib=None,
                  max_disparity=int(max_disparity), min_disparity=0,
                  metadata={"folder": str(folder), "dataset": dataset, "scale": scale, "raw_masks": raw})


def _lookup(folder: Path, table: dict[str, tuple[int, int]], scale: float | None, max_disparity: int | None,
            dataset: str) -> tuple[float, int | None]:
    known = table.get(folder.name.lower())
    if scale is None:
        if known is None:
            raise FileFormatError(f"{dataset} scene {folder.name!r} ({folder}) is not one of "
                                  f"{', '.join(sorted(table))}; pass scale= (GT value per pixel of disparity)")
        scale = known[0]
    if max_disparity is None and known is not None:
        max_disparity = known[1]
    return scale, max_disparity


def load_scene(folder: str | os.PathLike, *, scale: float | None = None, max_disparity: int | None = None) -> Sample:
    """Load a Middlebury 2001 scene folder as a :class:`Sample` (see the module docstring for the encodings).

    ``scale`` and ``max_disparity`` default to the scene's entry in :data:`SCENES_2001`; an unknown scene needs
    ``scale``. Raises FileFormatError naming a missing or malformed file.
    """
    folder = Path(folder)
    scale, max_disparity = _lookup(folder, SCENES_2001, scale, max_disparity, "Middlebury 2001")
    return load_legacy_scene(folder, scale, max_disparity, "middlebury2001")


def find_scenes(root: str | os.PathLike, *, names: dict | None = None) -> list[Path]:
    """Every folder under ``root`` (included) with the 2001/2003 layout whose name is in ``names`` (default:
    the 2001 scenes), sorted by name."""
    names = SCENES_2001 if names is None else names
    return scene_folders(root, lambda d: d.name.lower() in names and is_scene(d), casefold=True)


def iter_scenes(root: str | os.PathLike) -> Iterator[Sample]:
    """Yield every Middlebury 2001 scene under ``root``; FileFormatError when there is none."""
    yield from load_each(find_scenes(root), load_scene,
                         f"no Middlebury 2001 scene ({', '.join(SCENES_2001)}) under {root}")
