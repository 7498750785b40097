"""ETH3D two-view stereo (Schöps et al., CVPR 2017).

The images archive unpacks to ``two_view_training/<scene>/`` with ``im0.png`` (left), ``im1.png`` (right) and
``calib.txt`` (Middlebury 2014 format, see :mod:`stereodepth.io.middlebury`); the GT archive to
``two_view_training_gt/<scene>/`` with ``disp0GT.pfm`` (float32 PFM, ``inf`` = no GT) and ``mask0nocc.png``
(255 = non-occluded). The GT may also sit in the scene folder itself. The images are gray scenes stored as PNG.
The search range is ``0 .. ndisp - 1`` from calib.txt, or 0..63 when it has no ndisp.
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
from ._files import check_size, read_gray8, require, scene_folders
from .sample import Sample

DEFAULT_NDISP = 64
GT_TREE = "two_view_training_gt"


def is_scene(folder: Path) -> bool:
    """True when ``folder`` holds im0.png, im1.png and calib.txt."""
    return all((folder / n).is_file() for n in ("im0.png", "im1.png", "calib.txt"))


def gt_folder(folder: Path) -> Path:
    """Where the GT of scene ``folder`` lives: the folder itself when it holds disp0GT.pfm, else
    ``<root>/two_view_training_gt/<scene>`` beside the images' tree."""
    if (folder / "disp0GT.pfm").is_file():
        return folder
    return folder.parent.parent / GT_TREE / folder.name


def load_scene(folder: str | os.PathLike) -> Sample:
    """Load one ETH3D two-view scene as a :class:`Sample` (``gt`` None when no GT is found)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise FileFormatError(f"ETH3D scene folder {folder} does not exist")
    what = "ETH3D scene"
    left = read_image(require(folder, ("im0.png",), what))
    right = read_image(require(folder, ("im1.png",), what))
    check_size(folder / "im1.png", right, left.shape[:2], "im0.png")
    calib = read_calib(require(folder, ("calib.txt",), what))
    ndisp = calib.ndisp if calib.ndisp else DEFAULT_NDISP
    gt, masks = None, {}
    metadata = {"folder": str(folder), "dataset": "eth3d", "ndisp": ndisp}
    gdir = gt_folder(folder)
    if (gdir / "disp0GT.pfm").is_file():
        gt = read_pfm(gdir / "disp0GT.pfm")
        check_size(gdir / "disp0GT.pfm", gt, left.shape[:2], str(folder / "im0.png"))
        gt[np.isinf(gt)] = np.nan
        masks["all"] = np.isfinite(gt)
        if (gdir / "mask0nocc.png").is_file():
            mask = read_gray8(gdir / "mask0nocc.png", "ETH3D mask")
            check_size(gdir / "mask0nocc.png", mask, left.shape[:2], str(folder / "im0.png"))
            masks["nonocc"] = (mask == 255) & masks["all"]
            metadata["mask"] = mask
    return Sample(name=folder.name, left=left, right=right, gt=gt, masks=masks, calib=calib,
                  max_disparity=int(ndisp) - 1, min_disparity=0, metadata=metadata)


def find_scenes(root: str | os.PathLike) -> list[Path]:
    """Every scene folder under ``root`` (included), sorted by name."""
    return scene_folders(root, is_scene)


def iter_scenes(root: str | os.PathLike) -> Iterator[Sample]:
    """Yield every ETH3D scene with GT under ``root``; FileFormatError when there is none."""
    found = False
    for folder in find_scenes(root):
        sample = load_scene(folder)
        if sample.gt is not None:
            found = True
            yield sample
    if not found:
        raise FileFormatError(f"no ETH3D scene with GT (im0.png, im1.png, calib.txt + disp0GT.pfm) under {root}")
