"""Middlebury 2003 scenes *Cones* and *Teddy* (Scharstein & Szeliski, CVPR 2003), quarter size (450 x 375).

Same layout as 2001 (see :mod:`.middlebury2001`): ``im2.png`` left, ``im6.png`` right (``imL``/``imR`` are the
same views and are ignored), ``disp2.png`` with ``value = 4 * disparity`` and ``0 = unknown``, and the masks
``nonocc.png``, ``all.png``, ``disc.png`` (255 = scored). The search range is 0..59, as in the online evaluation.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Iterator

from . import middlebury2001
from ._files import load_each
from .sample import Sample

#: scene -> (GT scale, max disparity).
SCENES_2003: dict[str, tuple[int, int]] = {"cones": (4, 59), "teddy": (4, 59)}


def load_scene(folder: str | os.PathLike, *, scale: float | None = None, max_disparity: int | None = None) -> Sample:
    """Load a Middlebury 2003 scene folder as a :class:`Sample`; an unknown scene name needs ``scale``."""
    folder = Path(folder)
    scale, max_disparity = middlebury2001._lookup(folder, SCENES_2003, scale, max_disparity, "Middlebury 2003")
    return middlebury2001.load_legacy_scene(folder, scale, max_disparity, "middlebury2003")


def find_scenes(root: str | os.PathLike) -> list[Path]:
    """Every Cones / Teddy folder under ``root`` (included), sorted by name."""
    return middlebury2001.find_scenes(root, names=SCENES_2003)


def iter_scenes(root: str | os.PathLike) -> Iterator[Sample]:
    """Yield every Middlebury 2003 scene under ``root``; FileFormatError when there is none."""
    yield from load_each(find_scenes(root), load_scene, f"no Middlebury 2003 scene (cones, teddy) under {root}")
