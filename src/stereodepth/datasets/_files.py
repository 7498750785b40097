"""File helpers shared by the dataset loaders: scene folders, required files, 8-bit masks, integer-scaled disparity
images."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Callable, Iterator

import numpy as np

from ..errors import FileFormatError
from ..io.images import read_image


def scene_folders(root: str | os.PathLike, is_scene: Callable[[Path], bool], *, casefold: bool = False) -> list[Path]:
    """Every folder under ``root`` (included) that ``is_scene``, sorted by (name, path), the name case-folded if asked.

    Raises FileFormatError when ``root`` is not a folder."""
    root = Path(root)
    if not root.is_dir():
        raise FileFormatError(f"dataset root {root} does not exist or is not a folder")
    found = [Path(d) for d, _, _ in os.walk(root) if is_scene(Path(d))]
    return sorted(found, key=lambda p: (p.name.lower() if casefold else p.name, str(p)))


def load_each(folders: list[Path], load: Callable, none_found: str) -> Iterator:
    """``load`` of every folder in turn; FileFormatError(``none_found``) when there is none."""
    if not folders:
        raise FileFormatError(none_found)
    for folder in folders:
        yield load(folder)


def require(folder: Path, names: tuple[str, ...], what: str) -> Path:
    """Return the first of ``names`` present in ``folder``; raise FileFormatError naming them all otherwise."""
    for name in names:
        path = folder / name
        if path.is_file():
            return path
    listed = " or ".join(names)
    raise FileFormatError(f"{what} {folder} is missing {listed}")


def find_first(folder: Path, names: tuple[str, ...]) -> Path | None:
    """The first of ``names`` present in ``folder``, or None."""
    for name in names:
        if (folder / name).is_file():
            return folder / name
    return None


def read_gray8(path: Path, what: str) -> np.ndarray:
    """Read an 8-bit image as ``(H, W)`` uint8. Palette and RGB files whose channels agree are reduced to gray.

    Raises FileFormatError when the file is not 8-bit or its colour channels differ (not a gray encoding).
    """
    image = read_image(path)
    if image.dtype != np.uint8:
        raise FileFormatError(f"{what} {path} must be an 8-bit image, got {image.dtype}")
    if image.ndim == 3:
        if not ((image[:, :, 0] == image[:, :, 1]).all() and (image[:, :, 1] == image[:, :, 2]).all()):
            raise FileFormatError(f"{what} {path} is a colour image whose channels differ; expected gray levels")
        image = image[:, :, 0]
    return np.ascontiguousarray(image)


def read_scaled_disparity(path: Path, scale: float, what: str = "ground-truth disparity") -> np.ndarray:
    """Read an 8-bit disparity image encoded as ``value = scale * disparity``, ``value 0 = unknown``.

    Returns float32 ``value / scale`` with NaN where the value is 0.
    """
    raw = read_gray8(path, what)
    disp = raw.astype(np.float32) / np.float32(scale)
    disp[raw == 0] = np.nan
    return disp


def check_size(path: Path, array: np.ndarray, shape: tuple[int, int], reference: str) -> None:
    """Raise FileFormatError when ``array`` (read from ``path``) is not ``shape`` (the size of ``reference``)."""
    if array.shape[:2] != shape:
        raise FileFormatError(f"{path} is {array.shape[1]}x{array.shape[0]} but {reference} is "
                              f"{shape[1]}x{shape[0]}; the files of a scene must have one size")


def region_masks(folder: Path, gt: np.ndarray, names: dict[str, str], what: str) -> tuple[dict, dict]:
    """Read the Middlebury v2 region masks present in ``folder`` (255 = scored, anything else = not).

    ``names`` maps a region (``"nonocc"``) to its file (``"nonocc.png"``). Returns ``(masks, raw)``: boolean
    masks restricted to pixels with GT, and the raw uint8 images. ``masks["all"]`` falls back to "has GT".
    """
    has_gt = np.isfinite(gt)
    masks: dict[str, np.ndarray] = {"all": has_gt.copy()}
    raw: dict[str, np.ndarray] = {}
    for region, name in names.items():
        path = folder / name
        if not path.is_file():
            continue
        mask = read_gray8(path, f"{what} mask")
        check_size(path, mask, gt.shape, "the ground truth")
        raw[region] = mask
        masks[region] = (mask == 255) & has_gt
    return masks, raw
