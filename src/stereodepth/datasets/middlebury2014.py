"""Middlebury 2014 / MiddEval3 scenes (Scharstein et al., GCPR 2014).

A scene folder holds ``im0.png`` (left), ``im1.png`` (right) and ``calib.txt``; training scenes add
``disp0GT.pfm`` (``inf`` = no GT) and ``mask0nocc.png`` (255 non-occluded, 128 occluded, 0 no GT).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Iterator

import numpy as np

from ..errors import FileFormatError
from ..io.images import read_image
from ..io.middlebury import read_calib
from ..io.pfm import read_pfm
from .sample import Sample

REQUIRED_FILES = ("im0.png", "im1.png", "calib.txt")


def _require(folder: Path, name: str) -> Path:
    path = folder / name
    if not path.is_file():
        raise FileFormatError(f"Middlebury scene {folder} is missing {name} (a scene needs "
                              f"{', '.join(REQUIRED_FILES)}; training scenes also disp0GT.pfm and mask0nocc.png)")
    return path


def load_scene(folder: str | os.PathLike) -> Sample:
    """Load one MiddEval3 scene folder as a :class:`Sample`.

    ``max_disparity = ndisp - 1`` (calib's ``ndisp`` counts the levels ``0 .. ndisp - 1``), ``min_disparity = 0``.
    ``gt`` is None for test scenes without ``disp0GT.pfm``. ``masks["all"]`` = pixels with GT;
    ``masks["nonocc"]`` = mask0nocc == 255 (when the mask file is present). ``metadata`` holds ``folder``,
    ``ndisp`` and, when present, the raw uint8 ``mask`` for :func:`stereodepth.metrics.middlebury_metrics`.
    Raises FileFormatError naming a missing or malformed file, or sizes that disagree.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise FileFormatError(f"Middlebury scene folder {folder} does not exist")
    left = read_image(_require(folder, "im0.png"))
    right = read_image(_require(folder, "im1.png"))
    calib = read_calib(_require(folder, "calib.txt"))
    if calib.ndisp is None:
        raise FileFormatError(f"calib file {folder / 'calib.txt'} has no ndisp field; it sets the disparity range")
    h, w = left.shape[:2]
    if right.shape[:2] != (h, w):
        raise FileFormatError(f"scene {folder}: im0.png is {w}x{h} but im1.png is {right.shape[1]}x{right.shape[0]}")
    if calib.width is not None and calib.height is not None and (calib.width, calib.height) != (w, h):
        raise FileFormatError(f"scene {folder}: calib.txt says {calib.width}x{calib.height} but im0.png is {w}x{h}")
    gt, masks, metadata = None, {}, {"folder": str(folder), "ndisp": calib.ndisp}
    if (folder / "disp0GT.pfm").is_file():
        gt = read_pfm(folder / "disp0GT.pfm")
        if gt.shape != (h, w):
            raise FileFormatError(f"scene {folder}: disp0GT.pfm is {gt.shape[1]}x{gt.shape[0]}, im0.png {w}x{h}")
        gt[np.isinf(gt)] = np.nan
        masks["all"] = np.isfinite(gt)
    if (folder / "mask0nocc.png").is_file():
        mask = read_image(folder / "mask0nocc.png")
        if mask.ndim == 3:
            mask = mask[:, :, 0]
        if mask.shape != (h, w):
            raise FileFormatError(f"scene {folder}: mask0nocc.png is {mask.shape[1]}x{mask.shape[0]}, "
                                  f"im0.png {w}x{h}")
        masks["nonocc"] = mask == 255
        if gt is not None:
            masks["nonocc"] &= masks["all"]
        metadata["mask"] = mask
    return Sample(name=folder.name, left=left, right=right, gt=gt, masks=masks, calib=calib,
                  max_disparity=int(calib.ndisp) - 1, min_disparity=0, metadata=metadata)


def scene_family(name: str) -> str:
    """The scene a MiddEval3 name shows: a trailing ``E`` (other exposure), ``L`` (other lighting) or ``P``
    (perfect rectification) after a lower-case letter names a variant of the same scene, so
    ``scene_family("MotorcycleE") == "Motorcycle"``, ``"PianoL" -> "Piano"``, ``"ArtL" -> "Art"``; other names
    are returned unchanged. Holding a scene out of training must hold out its variants too."""
    if len(name) >= 3 and name[-1] in "ELP" and name[-2].islower():
        return name[:-1]
    return name


def find_scenes(root: str | os.PathLike) -> list[Path]:
    """Every folder under ``root`` (``root`` included) holding im0.png, im1.png and calib.txt, sorted by name."""
    root = Path(root)
    if not root.is_dir():
        raise FileFormatError(f"Middlebury root {root} does not exist or is not a folder")
    found = [Path(dirpath) for dirpath, _, files in os.walk(root) if all(f in files for f in REQUIRED_FILES)]
    return sorted(found, key=lambda p: (p.name, str(p)))


def iter_scenes(root: str | os.PathLike) -> Iterator[Sample]:
    """Yield :func:`load_scene` of every scene under ``root``, sorted by folder name.

    Raises FileFormatError when ``root`` holds no scene at all (likely a wrong path).
    """
    scenes = find_scenes(root)
    if not scenes:
        raise FileFormatError(f"no Middlebury scene (a folder with {', '.join(REQUIRED_FILES)}) under {root}")
    for folder in scenes:
        yield load_scene(folder)
