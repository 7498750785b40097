"""Validate and prepare images and stereo pairs.

Images come as uint8, uint16, float32 or float64 arrays, gray ``(H, W)`` or colour ``(H, W, C)``; other dtypes
(bool, int8..int64, uint32, uint64, float16, complex) are refused with an InvalidInputError. Inputs are never
modified.

Every stage works on float32 intensities on the **8-bit working scale** ``[0, 255]``, so that costs and penalties
such as SGM's P1/P2, its edge rule and MI's 256 bins mean the same thing whatever the input depth. The scale is a
rule of the dtype and of what the caller states, never guessed from the pixel values, and for a pair it is decided
once and applied to both views (:func:`prepare_pair`):

* ``uint8``: the values as they are (``bit_depth`` 8 by default; a smaller one, e.g. 6, maps ``2**6 - 1`` to 255).
* ``uint16``: ``bit_depth`` bits, 16 by default, so ``value * 255 / (2**bit_depth - 1)`` (16 bits: ``/ 257``).
  Say ``bit_depth=12`` for 12-bit sensor data (full scale 4095), 10 for 10-bit; a value above the stated full
  scale is an error.
* floats: ``value_range`` ``(lo, hi)``, by default ``(0, 255)``, i.e. floats are taken to be on the working scale
  already, so converting converted data again changes nothing. Images on ``[0, 1]`` need ``value_range=(0, 1)``.
  Floats outside the range are mapped by the same affine rule, not clipped.

``value_range`` may also be given for integer images (e.g. ``(0, 4095)``); give either it or ``bit_depth``.
The working value is ``(value - lo) * 255 / (hi - lo)`` with ``lo = 0, hi = 2**bit_depth - 1`` for integers.

:func:`stereodepth.match` and :meth:`stereodepth.Pipeline.run` take ``bit_depth`` / ``value_range`` and apply
:func:`prepare_pair` before any stage. The stage functions (costs, aggregations, optimizers) read their image
arguments with the default rule: when calling them directly on, say, 12-bit data, pass them the arrays
``prepare_pair(left, right, bit_depth=12)`` returns.
"""

from __future__ import annotations

from typing import Literal

import warnings

import numpy as np

from .errors import InvalidInputError

MIN_SIZE = 8  # smaller images cannot hold a 9x7 census window

#: The dtypes an image may have.
SUPPORTED_DTYPES = (np.dtype(np.uint8), np.dtype(np.uint16), np.dtype(np.float32), np.dtype(np.float64))

WORKING_MAX = 255.0  # the top of the working scale


def validate_image(image: np.ndarray, name: str = "image") -> np.ndarray:
    """Check that ``image`` is a usable 2-D gray or 3-D colour array and return it as an ndarray.

    Raises InvalidInputError for a wrong number of dimensions, an unsupported dtype, an empty or tiny image,
    or NaN / infinite values in a float image.
    """
    if not isinstance(image, np.ndarray):
        raise InvalidInputError(f"{name} must be a numpy array, got {type(image).__name__}")
    if image.ndim not in (2, 3) or (image.ndim == 3 and image.shape[2] not in (1, 3, 4)):
        raise InvalidInputError(
            f"{name} must be (H, W) gray or (H, W, 1|3|4) colour, got shape {image.shape}")
    if image.dtype not in SUPPORTED_DTYPES:
        raise InvalidInputError(f"{name} has unsupported dtype {image.dtype}; use uint8, uint16, float32 or "
                                "float64 (convert with image.astype(...), stating its bit_depth or value_range)")
    h, w = image.shape[:2]
    if h < MIN_SIZE or w < MIN_SIZE:
        raise InvalidInputError(f"{name} is {w}x{h} pixels; stereodepth needs at least {MIN_SIZE}x{MIN_SIZE}")
    if image.dtype.kind == "f" and not np.isfinite(image).all():
        raise InvalidInputError(f"{name} contains NaN or infinite values; fill or mask them before matching")
    return image


def intensity_scale(dtype, *, bit_depth: int | None = None,
                    value_range: tuple[float, float] | None = None) -> tuple[float, float]:
    """The ``(lo, hi)`` input values that map to 0 and 255 on the working scale, for images of ``dtype``.

    Parameters:
        dtype: the images' dtype (uint8, uint16, float32 or float64).
        bit_depth: integer images only: significant bits, 1 to 8 for uint8 (default 8) and 1 to 16 for uint16
            (default 16); ``hi = 2**bit_depth - 1``.
        value_range: ``(lo, hi)`` with ``hi > lo``, both finite; default ``(0, 255)`` for floats.

    Raises InvalidInputError for an unsupported dtype, both settings at once, or a setting out of range.

    Example:
        >>> intensity_scale(np.uint16, bit_depth=12)
        (0.0, 4095.0)
    """
    dtype = np.dtype(dtype)
    if dtype not in SUPPORTED_DTYPES:
        raise InvalidInputError(f"unsupported image dtype {dtype}; use uint8, uint16, float32 or float64")
    if bit_depth is not None and value_range is not None:
        raise InvalidInputError("give either bit_depth or value_range, not both")
    if bit_depth is not None:
        bits = 8 * dtype.itemsize
        if dtype.kind != "u":
            raise InvalidInputError(f"bit_depth applies to integer images; a {dtype} image needs value_range=(lo, hi)")
        if not isinstance(bit_depth, (int, np.integer)) or isinstance(bit_depth, bool) or not 1 <= bit_depth <= bits:
            raise InvalidInputError(f"bit_depth must be an integer from 1 to {bits} for {dtype} images, "
                                    f"got {bit_depth!r}")
        return 0.0, float(2 ** int(bit_depth) - 1)
    if value_range is not None:
        try:
            lo, hi = (float(v) for v in value_range)
        except (TypeError, ValueError):
            raise InvalidInputError(f"value_range must be two numbers (lo, hi), got {value_range!r}") from None
        if not (np.isfinite(lo) and np.isfinite(hi) and hi > lo):
            raise InvalidInputError(f"value_range must be finite with hi > lo, got {value_range!r}")
        return lo, hi
    if dtype.kind == "u":
        return 0.0, float(np.iinfo(dtype).max)
    return 0.0, WORKING_MAX


def _apply_scale(image: np.ndarray, lo: float, hi: float) -> np.ndarray:
    # (value - lo) * 255 / (hi - lo) in float32: integers times 255 are exact (< 2**24), so the one rounding is the
    # division (full scale -> exactly 255; 16 bits -> the correctly rounded value / 257); the identity (uint8,
    # floats on [0, 255]) is a plain copy
    if image.ndim == 3 and image.shape[2] == 4:
        image = image[:, :, :3]
    out = image.astype(np.float32, copy=True)
    if lo != 0.0:
        out -= np.float32(lo)
    if hi - lo != WORKING_MAX:
        out *= np.float32(WORKING_MAX)
        out /= np.float32(hi - lo)
    if out.ndim == 3 and out.shape[2] == 1:
        out = out[:, :, 0]
    return np.ascontiguousarray(out)


def _check_full_scale(image: np.ndarray, hi: float, name: str, bit_depth: int | None) -> None:
    if bit_depth is not None and image.size and float(image.max()) > hi:
        raise InvalidInputError(f"{name} has values up to {int(image.max())}, above the {bit_depth}-bit full scale "
                                f"{int(hi)}; pass the right bit_depth (16 for full-range uint16)")


def to_float(image: np.ndarray, *, bit_depth: int | None = None,
             value_range: tuple[float, float] | None = None) -> np.ndarray:
    """Return a float32 copy of ``image`` on the 8-bit working scale [0, 255], keeping its channels.

    The scale follows the rule in the module docstring: uint8 as is, uint16 ``* 255 / (2**bit_depth - 1)``
    (default 16 bits, ``/ 257``), floats ``(value - lo) * 255 / (hi - lo)`` over ``value_range`` (default
    ``(0, 255)``: unchanged). A 4th (alpha) channel is dropped. For the two views of a pair use
    :func:`prepare_pair`, which checks that both follow one rule.

    Example:
        >>> float(to_float(np.full((8, 8), 4095, np.uint16), bit_depth=12)[0, 0])
        255.0
    """
    lo, hi = intensity_scale(image.dtype, bit_depth=bit_depth, value_range=value_range)
    _check_full_scale(image, hi, "image", bit_depth)
    return _apply_scale(image, lo, hi)


def prepare_pair(left: np.ndarray, right: np.ndarray, *, bit_depth: int | None = None,
                 value_range: tuple[float, float] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Validate a pair and bring both views to the working scale with ONE rule (see the module docstring).

    Both views must have the same dtype (or both be floats), so that one ``(lo, hi)`` holds for both. With
    floats and no ``value_range``, a pair lying entirely within [0, 1] draws a UserWarning (it is still read on
    [0, 255]: pass ``value_range=(0, 1)`` if it is on [0, 1]).

    Returns float32 ``(left, right)``, (H, W) or (H, W, 3), new arrays.
    """
    validate_pair(left, right)
    if left.dtype != right.dtype and not (left.dtype.kind == "f" and right.dtype.kind == "f"):
        raise InvalidInputError(f"left image is {left.dtype} and right image {right.dtype}; give both views the "
                                "same dtype so that one intensity scale holds for the pair")
    lo, hi = intensity_scale(left.dtype, bit_depth=bit_depth, value_range=value_range)
    _check_full_scale(left, hi, "left image", bit_depth)
    _check_full_scale(right, hi, "right image", bit_depth)
    if left.dtype.kind == "f" and value_range is None and max(float(left.max()), float(right.max())) <= 1.0:
        warnings.warn("both views lie within [0, 1] but float images are read on [0, 255] by default; pass "
                      "value_range=(0, 1) if that is their scale", UserWarning, stacklevel=3)
    return _apply_scale(left, lo, hi), _apply_scale(right, lo, hi)


def to_gray(image: np.ndarray, *, weights: Literal["bt601", "mean"] = "bt601",
            value_range: tuple[float, float] | None = None, unit: bool = False) -> np.ndarray:
    """Return a float32 gray image: the package's one gray conversion.

    ``weights="bt601"`` (default): ITU-R BT.601 luma Y = 0.299 R + 0.587 G + 0.114 B, what the two-view costs match
    on. ``weights="mean"``: the plain channel mean (R + G + B) / 3, which the photo-consistency of multi-view
    stereo and PatchMatch's NCC and gradient terms use. An image of other than 3 channels takes the mean either way
    (a 4th, alpha channel is dropped). ``value_range``: as in :func:`to_float` (e.g. ``(0, 1)`` for float images on
    [0, 1]).

    Scale: the 8-bit working scale [0, 255] in float32 arithmetic (default), or with ``unit=True`` [0, 1],
    computed in float64 from the source values as ((value - lo) / (hi - lo)) weighted over the channels and rounded
    to float32 once, so that its last bit does not depend on the order of two roundings.
    """
    if weights not in ("bt601", "mean"):
        raise InvalidInputError(f"gray weights must be 'bt601' or 'mean', got {weights!r}")
    if unit:
        validate_image(image)
        lo, hi = intensity_scale(np.asarray(image).dtype, value_range=value_range)
        f = np.asarray(image)
        f = (f[:, :, :3] if f.ndim == 3 and f.shape[2] == 4 else f).astype(np.float64)
        if lo != 0.0:
            f -= lo
        f /= hi - lo
    else:
        f = to_float(image, value_range=value_range)
    if f.ndim == 3 and f.shape[2] == 3 and weights == "bt601":
        gray = f[:, :, 0] * f.dtype.type(0.299) + f[:, :, 1] * f.dtype.type(0.587) + f[:, :, 2] * f.dtype.type(0.114)
    elif f.ndim == 3:
        gray = f.mean(axis=2, dtype=f.dtype)
    else:
        gray = f
    return np.ascontiguousarray(gray, dtype=np.float32)


def as_channels(image: np.ndarray) -> np.ndarray:
    """Return a float32 (H, W, C) view of ``image`` (C = 1 for gray) on the 8-bit scale."""
    f = to_float(image)
    return f[:, :, None] if f.ndim == 2 else f


def validate_same_size(left: np.ndarray, right: np.ndarray) -> None:
    """Validate both views of a pair, rectified or raw: each a usable image, and both of the same size."""
    validate_image(left, "left image")
    validate_image(right, "right image")
    if left.shape[:2] != right.shape[:2]:
        raise InvalidInputError(
            f"left and right images differ in size: {left.shape[1]}x{left.shape[0]} vs "
            f"{right.shape[1]}x{right.shape[0]}; both views of a pair must have the same size")


def validate_pair(left: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Validate both views of a rectified pair: each a usable image, and both of the same size and channel count."""
    validate_same_size(left, right)
    cl = 1 if left.ndim == 2 else left.shape[2]
    cr = 1 if right.ndim == 2 else right.shape[2]
    if cl != cr:
        raise InvalidInputError(f"left has {cl} channel(s) and right {cr}; convert both to gray or both to colour")
    return left, right


def validate_disparity_range(max_disparity: int, min_disparity: int, width: int) -> tuple[int, int]:
    """Check an inclusive integer disparity range [min_disparity, max_disparity] against the image width."""
    for name, value in (("max_disparity", max_disparity), ("min_disparity", min_disparity)):
        if isinstance(value, bool) or not float(value).is_integer():
            raise InvalidInputError(f"{name} must be an integer, got {value!r}")
    max_disparity, min_disparity = int(max_disparity), int(min_disparity)
    if max_disparity <= min_disparity:
        raise InvalidInputError(
            f"max_disparity ({max_disparity}) must be greater than min_disparity ({min_disparity})")
    if max_disparity - min_disparity >= width:
        raise InvalidInputError(
            f"disparity range [{min_disparity}, {max_disparity}] is wider than the image ({width} px); "
            f"use a max_disparity below {min_disparity + width}")
    if abs(min_disparity) >= width or abs(max_disparity) >= width:
        raise InvalidInputError(
            f"disparity range [{min_disparity}, {max_disparity}] leaves a {width} px wide image entirely")
    return max_disparity, min_disparity
