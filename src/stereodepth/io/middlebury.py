"""Middlebury 2014 / MiddEval3 ``calib.txt`` (Scharstein et al., GCPR 2014).

One ``key=value`` per line: ``cam0`` and ``cam1`` (rectified 3x3 intrinsics, ``[f 0 cx; 0 f cy; 0 0 1]``), ``doffs``
(= cx1 - cx0, the x offset of the principal points), ``baseline`` (mm), ``width``, ``height``, ``ndisp`` (a
conservative bound on the number of disparity levels), ``isint``, ``vmin``, ``vmax``, ``dyavg``, ``dymax``.
Depth in mm: ``Z = baseline * f / (d + doffs)``. The real files carry arbitrary extra spaces, which are tolerated.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import FileFormatError, InvalidInputError
from .atomic import atomic_write_bytes

_INT_FIELDS = ("width", "height", "ndisp", "vmin", "vmax")
_FLOAT_FIELDS = ("doffs", "baseline", "dyavg", "dymax")
_ORDER = ("cam0", "cam1", "doffs", "baseline", "width", "height", "ndisp", "isint", "vmin", "vmax", "dyavg",
          "dymax")


@dataclass(kw_only=True)
class MiddleburyCalib:
    """Calibration of a rectified Middlebury pair (keyword arguments only).

    ``cam0`` (3x3 float64) and ``baseline`` are required; ``doffs`` defaults to 0; other fields may be None.
    """

    # optional fields, alike in shape only to batch.inputs.Item's: a different record
    cam0: np.ndarray
    cam1: np.ndarray | None = None
    doffs: float = 0.0
    baseline: float
    width: int | None = None
    height: int | None = None
    ndisp: int | None = None
    isint: bool | None = None
    vmin: int | None = None
    vmax: int | None = None
    dyavg: float | None = None
    dymax: float | None = None
    extra: dict[str, str] = field(default_factory=dict)  # unknown keys, kept verbatim

    @property
    def focal(self) -> float:
        """Focal length in pixels, ``cam0[0, 0]``."""
        return float(self.cam0[0, 0])

    @property
    def cx(self) -> float:
        """Principal point x of the left (reference) camera, ``cam0[0, 2]``."""
        return float(self.cam0[0, 2])

    @property
    def cy(self) -> float:
        """Principal point y of the left (reference) camera, ``cam0[1, 2]``."""
        return float(self.cam0[1, 2])


def _parse_matrix(text: str, key: str, path: Path) -> np.ndarray:
    body = text.strip()
    if not (body.startswith("[") and body.endswith("]")):
        raise FileFormatError(f"calib file {path}: field {key} must be a matrix '[a b c; d e f; g h i]', "
                              f"got {text.strip()!r}")
    rows = [r.split() for r in body[1:-1].split(";")]
    try:
        matrix = np.array([[float(v) for v in r] for r in rows], dtype=np.float64)
    except ValueError:
        raise FileFormatError(f"calib file {path}: field {key} holds a non-number in {text.strip()!r}") from None
    if matrix.shape != (3, 3) or not np.isfinite(matrix).all():
        raise FileFormatError(f"calib file {path}: field {key} must be a finite 3x3 matrix, got {text.strip()!r}")
    return matrix


def _parse_number(text: str, key: str, path: Path, integer: bool) -> float | int:
    try:
        value = float(text.strip())
    except ValueError:
        raise FileFormatError(f"calib file {path}: field {key} must be a number, got {text.strip()!r}") from None
    if not np.isfinite(value):
        raise FileFormatError(f"calib file {path}: field {key} must be finite, got {text.strip()!r}")
    if integer:
        if not value.is_integer():
            raise FileFormatError(f"calib file {path}: field {key} must be an integer, got {text.strip()!r}")
        return int(value)
    return value


def parse_calib(text: str, *, path: str | os.PathLike = "<string>") -> MiddleburyCalib:
    """Parse the text of a ``calib.txt``; ``path`` is only used in error messages."""
    path = Path(path)
    raw: dict[str, str] = {}
    for number, line in enumerate(text.splitlines(), 1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        if "=" not in line:
            raise FileFormatError(f"calib file {path}, line {number}: expected 'key=value', got {line.strip()!r}")
        key, value = line.split("=", 1)
        key = re.sub(r"\s+", "", key)
        if key in raw:
            raise FileFormatError(f"calib file {path}: field {key} is given twice (line {number})")
        raw[key] = value
    for required in ("cam0", "baseline"):
        if required not in raw:
            raise FileFormatError(f"calib file {path} has no {required} field; a Middlebury calib.txt needs "
                                  "cam0 and baseline")
    values: dict[str, object] = {"cam0": _parse_matrix(raw["cam0"], "cam0", path)}
    if "cam1" in raw:
        values["cam1"] = _parse_matrix(raw["cam1"], "cam1", path)
    for key in _FLOAT_FIELDS:
        if key in raw:
            values[key] = _parse_number(raw[key], key, path, integer=False)
    for key in _INT_FIELDS:
        if key in raw:
            values[key] = _parse_number(raw[key], key, path, integer=True)
    if "isint" in raw:
        flag = _parse_number(raw["isint"], "isint", path, integer=True)
        if flag not in (0, 1):
            raise FileFormatError(f"calib file {path}: field isint must be 0 or 1, got {flag}")
        values["isint"] = bool(flag)
    if "doffs" not in values:  # doffs is defined as cx1 - cx0
        values["doffs"] = float(values["cam1"][0, 2] - values["cam0"][0, 2]) if "cam1" in values else 0.0
    if values["baseline"] <= 0:
        raise FileFormatError(f"calib file {path}: baseline must be positive, got {values['baseline']}")
    if values["cam0"][0, 0] <= 0:
        raise FileFormatError(f"calib file {path}: cam0 focal length must be positive, got {values['cam0'][0, 0]}")
    values["extra"] = {k: v.strip() for k, v in raw.items() if k not in _ORDER}
    return MiddleburyCalib(**values)


def read_calib(path: str | os.PathLike) -> MiddleburyCalib:
    """Read a Middlebury ``calib.txt``. Raises FileFormatError naming the file and the bad or missing field."""
    path = Path(path)
    if not path.is_file():
        raise FileFormatError(f"calib file {path} does not exist")
    try:
        text = path.read_text(encoding="ascii", errors="strict")
    except (OSError, UnicodeDecodeError) as exc:
        raise FileFormatError(f"cannot read calib file {path}: {exc}") from exc
    return parse_calib(text, path=path)


def _fmt(value: float) -> str:
    value = float(value)
    return str(int(value)) if value.is_integer() else repr(value)


def _fmt_matrix(m: np.ndarray) -> str:
    return "[" + "; ".join(" ".join(_fmt(v) for v in row) for row in np.asarray(m, dtype=np.float64)) + "]"


def format_calib(calib: MiddleburyCalib) -> str:
    """Return the ``calib.txt`` text of ``calib``; None fields are left out. Numbers round-trip exactly."""
    if np.shape(calib.cam0) != (3, 3) or (calib.cam1 is not None and np.shape(calib.cam1) != (3, 3)):
        raise InvalidInputError("calib cam0 and cam1 must be 3x3 matrices")
    lines = []
    for key in _ORDER:
        value = getattr(calib, key)
        if value is None:
            continue
        if key in ("cam0", "cam1"):
            lines.append(f"{key}={_fmt_matrix(value)}")
        elif key == "isint":
            lines.append(f"isint={int(bool(value))}")
        else:
            lines.append(f"{key}={_fmt(value)}")
    lines += [f"{k}={v}" for k, v in calib.extra.items()]
    return "\n".join(lines) + "\n"


def write_calib(path: str | os.PathLike, calib: MiddleburyCalib) -> Path:
    """Write ``calib`` as a Middlebury ``calib.txt``, atomically. Returns the path."""
    return atomic_write_bytes(path, format_calib(calib).encode("ascii"))
