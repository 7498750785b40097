"""End-to-end stereo networks (PSMNet, GC-Net, RAFT-Stereo) as matching methods: images in, disparity out.

:func:`match_network` does what every network needs around its forward pass:

1. checks the pair (same size, usable dtype) and converts it to the network's input: RGB on [0, 1], normalised
   with the ImageNet mean / std for PSMNet and GC-Net, ``2 * I / 255 - 1`` for RAFT-Stereo (gray is replicated);
2. pads at the top and on the right with zeros to a multiple of the network's stride (16 for PSMNet, 32 for
   GC-Net and RAFT-Stereo), as the public test scripts do, and rejects an image too small for the network; the
   disparity levels are rounded up to the network's multiple (16 for PSMNet, 32 for GC-Net) and passed to each
   forward pass (the shared model is never changed, so threads may share it);
3. estimates the memory of the forward pass; past the budget it runs on the pair downscaled by the smallest
   integer factor that fits (area averaging), then upsamples the disparity bilinearly and multiplies it by the
   factor;
4. runs on ``cpu`` or ``cuda`` without gradients and returns float32 disparity (left view reference), cropped to
   the input, clipped to ``[min_disparity, max_disparity]``, NaN where the network output is not finite.

Weights come from :mod:`stereodepth.learned.weights`: a registry name (fetched and verified) or a checkpoint file;
a state dict of another architecture is refused in one line.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..cost.volume import DEFAULT_MEMORY_BUDGET, format_bytes
from ..errors import InvalidInputError, MemoryBudgetError
from ..images import to_float, validate_pair
from .extra import require_torch

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


@dataclass(frozen=True)
class NetworkSpec:
    """How to build, feed and size one network.

    Attributes:
        name: method name (``psmnet``, ``gcnet``, ``raft``).
        architecture: the registry's architecture tag that its weights must carry.
        default_weights: registry name used when no weights are given (None = the user must give them).
        multiple: the padded height and width are multiples of this.
        min_size: the smallest padded height and width the network accepts.
        normalise: ``"imagenet"`` or ``"signed"`` (``2 I / 255 - 1``).
        levels: disparity levels of the network when the range does not ask for more (0 = none: RAFT-Stereo).
        build: ``build(levels) -> torch.nn.Module`` (eval mode, random weights).
        bytes_per: ``bytes_per(height, width, levels)``: memory estimate of the forward pass (padded size).
        level_step: the levels are a multiple of this (16 for PSMNet: its 1/4-resolution volume is halved twice;
            32 for GC-Net: its 1/2-resolution volume is halved four times).
        prepare: ``prepare(model, bfloat16) -> model`` for inference (batch-norm folding, a bfloat16 3-D stage), or
            None.
    """

    name: str
    architecture: str
    default_weights: str | None
    multiple: int
    min_size: int
    normalise: str
    levels: int
    build: Callable
    bytes_per: Callable[[int, int, int], float]
    level_step: int = 16
    prepare: Callable | None = None


def _build_psmnet(levels: int):
    from .psmnet import PSMNet

    return PSMNet(levels)


def _prepare_psmnet(model, bfloat16: bool):
    from .psmnet import fuse_for_inference

    return fuse_for_inference(model, bfloat16=bfloat16)


def psmnet_bytes(height: int, width: int, levels: int, band: int = 32) -> float:
    """Peak memory of PSMNet inference (bytes, float32) at a padded size.

    With ``q = levels/4 * height/4 * width/4`` volume cells: the 64-channel concatenation volume plus about six live
    32-channel volumes of the 3-D stage (``cost0``, the three hourglass outputs, two working tensors) = 256 q
    floats; the regression holds the volume upsampled in d and x (``levels * height/4 * width``) and three bands of
    ``levels * band * width``; the 2-D features about 400 floats per 1/4-resolution pixel.
    """
    q = (levels / 4) * (height / 4) * (width / 4)
    return 4.0 * (256 * q + levels * (height / 4) * width + 3 * levels * band * width
                  + 400 * (height / 4) * (width / 4))


def _build_gcnet(levels: int):
    from .gcnet import GCNet

    return GCNet(levels)


def _gcnet_bytes(height: int, width: int, levels: int) -> float:
    from .gcnet import gcnet_bytes

    return gcnet_bytes(height, width, levels)


def _build_raft(levels: int):
    from .raft_stereo import RAFTStereo

    return RAFTStereo()


def _raft_bytes(height: int, width: int, levels: int) -> float:
    from .raft_stereo import raft_bytes

    return raft_bytes(height, width)


NETWORKS: dict[str, NetworkSpec] = {
    "psmnet": NetworkSpec("psmnet", "psmnet", "psmnet-kitti2015", 16, 256, "imagenet", 192, _build_psmnet,
                          psmnet_bytes, 16, _prepare_psmnet),
    "gcnet": NetworkSpec("gcnet", "gcnet", None, 32, 32, "imagenet", 192, _build_gcnet, _gcnet_bytes, 32),
    "raft": NetworkSpec("raft", "raft_stereo", None, 32, 64, "signed", 0, _build_raft, _raft_bytes),
}


def network_spec(method: str) -> NetworkSpec:
    """The :class:`NetworkSpec` of ``method`` (InvalidInputError listing the networks otherwise)."""
    try:
        return NETWORKS[method]
    except KeyError:
        raise InvalidInputError(f"unknown network {method!r}; use one of {', '.join(NETWORKS)}") from None


def check_device(device: str) -> str:
    """``"cpu"`` or ``"cuda"`` (also ``"cuda:N"``); InvalidInputError for another name or an absent GPU."""
    torch = require_torch("network inference")
    if device != "cpu" and not device.startswith("cuda"):
        raise InvalidInputError(f"device {device!r} is not cpu or cuda")
    if device.startswith("cuda") and not torch.cuda.is_available():
        raise InvalidInputError(f"device {device!r} asked for, but torch sees no CUDA GPU; use --device cpu")
    return device


def use_bfloat16(precision: str, device: str) -> bool:
    """Whether ``precision`` (``"auto"``, ``"float32"``, ``"bfloat16"``) means a bfloat16 3-D stage on ``device``.

    ``auto`` = bfloat16 on a CPU with native bfloat16 units (AMX / AVX512-BF16), float32 elsewhere (GPUs included).
    """
    if precision not in ("auto", "float32", "bfloat16"):
        raise InvalidInputError(f"precision {precision!r} is not auto, float32 or bfloat16")
    if precision == "auto":
        from .psmnet import bfloat16_is_fast

        return device == "cpu" and bfloat16_is_fast()
    return precision == "bfloat16"


def weights_file(method: str, weights: str | os.PathLike | None = None):
    """The checkpoint file of ``method``'s ``weights`` (registry name, fetched and verified, or a file; None = the
    method's registered default). InvalidInputError when there is no default or the entry is for another network;
    FileFormatError for a missing file (:func:`stereodepth.learned.weights.resolve`)."""
    from . import weights as registry

    spec = network_spec(method)
    name = weights if weights is not None else spec.default_weights
    if name is None:
        raise InvalidInputError(f"no public {method} checkpoint is registered; pass --weights FILE (a checkpoint in "
                                f"the official {method} layout)")
    entry = registry.REGISTRY.get(str(name))
    if entry is not None and entry.architecture != spec.architecture:
        raise InvalidInputError(f"weights {name} are for {entry.architecture}, not {method}")
    return registry.resolve(name)


def load_network(method: str, weights: str | os.PathLike | None = None, device: str = "cpu",
                 levels: int | None = None, prepare: bool = True, precision: str = "auto"):
    """Build network ``method``, load its weights (registry name or file) and move it to ``device`` (eval mode).

    ``weights=None`` takes the method's registered default (ConfigError-free: InvalidInputError when it has none).
    A checkpoint whose names or shapes do not fit the architecture raises InvalidInputError; a missing, corrupt or
    mis-hashed file raises FileFormatError. ``prepare`` applies the network's inference transform (batch-norm
    folding for PSMNet, and its 3-D stage in bfloat16 when :func:`use_bfloat16` says so).
    """
    from . import weights as registry

    spec = network_spec(method)
    device = check_device(device)
    path = weights_file(method, weights)
    entry = registry.REGISTRY.get(str(weights if weights is not None else spec.default_weights))
    state = registry.load_checkpoint(path, key=entry.key if entry else None,
                                     strip_prefix=entry.strip_prefix if entry else None)
    if entry is None and state and all(k.startswith("module.") for k in state):
        state = {k[len("module."):]: v for k, v in state.items()}
    model = spec.build(levels or spec.levels)
    registry.load_into(model, state, method)
    model.eval()
    if prepare and spec.prepare is not None:
        model = spec.prepare(model, use_bfloat16(precision, device))
    return model.to(device)


def cached_network(method: str, weights: str | os.PathLike | None = None, device: str = "cpu",
                   precision: str = "auto"):
    """:func:`load_network` through the process's model cache (:data:`stereodepth.model_cache.MODELS`): the same
    object for the same network, weights file (path, modification time, size), device and precision.

    The model is shared (threads, the daemon's commands, batch items): :func:`match_network` passes the levels to
    each forward pass and never changes it.
    """
    from ..model_cache import MODELS, file_key

    device = check_device(device)
    key = ("network", method, file_key(weights_file(method, weights)), device, use_bfloat16(precision, device))
    return MODELS.get(key, lambda: load_network(method, weights, device, precision=precision))


def normalise_image(image: np.ndarray, mode: str) -> np.ndarray:
    """(H, W, 3) float32 network input: ImageNet-normalised ``I / 255`` or ``2 I / 255 - 1``; gray -> 3 channels."""
    f = to_float(image)
    if f.ndim == 2:
        f = np.repeat(f[:, :, None], 3, axis=2)
    f = f[:, :, :3] / np.float32(255.0)
    if mode == "imagenet":
        return ((f - np.float32(IMAGENET_MEAN)) / np.float32(IMAGENET_STD)).astype(np.float32)
    return (2.0 * f - 1.0).astype(np.float32)


def padded_size(height: int, width: int, multiple: int) -> tuple[int, int]:
    """``(height, width)`` rounded up to multiples of ``multiple``."""
    return math.ceil(height / multiple) * multiple, math.ceil(width / multiple) * multiple


def levels_for(spec: NetworkSpec, max_disparity: int | None) -> int:
    """Disparity levels: the network's own, or more (a multiple of its level step) when ``max_disparity`` needs
    them."""
    if spec.levels == 0:
        return 0
    if max_disparity is None:
        return spec.levels
    step = spec.level_step
    return max(spec.levels, step * math.ceil((max_disparity + 1) / step))


def check_network_range(method: str, max_disparity: int | None, min_disparity: int = 0) -> None:
    """Refuse a range no network can serve, before anything is loaded: a non-integer bound, ``min_disparity < 0``
    (the networks search from 0) or ``max_disparity <= min_disparity``. Any larger ``max_disparity`` is served:
    the levels grow with it (:func:`levels_for`), RAFT-Stereo has none."""
    network_spec(method)
    for flag, value in (("--max-disparity", max_disparity), ("--min-disparity", min_disparity)):
        if value is not None and (isinstance(value, bool) or not float(value).is_integer()):
            raise InvalidInputError(f"{flag} must be an integer, got {value!r}")
    if min_disparity < 0:
        raise InvalidInputError(f"--min-disparity {min_disparity}: {method} searches disparities from 0; "
                                "use --min-disparity 0 or --method pipeline")
    if max_disparity is not None and max_disparity <= min_disparity:
        raise InvalidInputError(f"--max-disparity ({max_disparity}) must be greater than --min-disparity "
                                f"({min_disparity})")


def estimate_network_bytes(method: str, height: int, width: int, max_disparity: int | None = None) -> int:
    """Memory estimate (bytes) of running ``method`` on an ``height x width`` pair (after padding)."""
    spec = network_spec(method)
    hp, wp = padded_size(height, width, spec.multiple)
    return int(spec.bytes_per(hp, wp, levels_for(spec, max_disparity)))


def choose_downscale(method: str, height: int, width: int, max_disparity: int | None,
                     budget: int | None = None) -> int:
    """The smallest integer factor f >= 1 at which the pair shrunk by f fits the budget.

    Raises InvalidInputError when the image (even at f = 1) is smaller than the network accepts, and
    MemoryBudgetError when no factor both fits and keeps the network's minimum size.
    """
    spec = network_spec(method)
    budget = DEFAULT_MEMORY_BUDGET if budget is None else int(budget)
    hp, wp = padded_size(height, width, spec.multiple)
    if min(hp, wp) < spec.min_size:
        raise InvalidInputError(
            f"the image is {width}x{height} pixels (padded {wp}x{hp}); {method} needs at least "
            f"{spec.min_size}x{spec.min_size} after padding to a multiple of {spec.multiple}")
    need1 = estimate_network_bytes(method, height, width, max_disparity)
    for f in range(1, 17):
        h, w = max(1, height // f), max(1, width // f)
        hp, wp = padded_size(h, w, spec.multiple)
        if min(hp, wp) < spec.min_size:
            break
        md = None if max_disparity is None else max(1, math.ceil(max_disparity / f))
        if estimate_network_bytes(method, h, w, md) <= budget:
            return f
    raise MemoryBudgetError(
        f"{method} on {width}x{height} pixels needs about {format_bytes(need1)}, over the {format_bytes(budget)} "
        f"budget, and no downscale keeps the {spec.min_size}-pixel minimum; raise the budget (--memory-budget on "
        "the command line, memory_budget= in Python)")


def _resize(image: np.ndarray, height: int, width: int) -> np.ndarray:
    import cv2

    return cv2.resize(to_float(image), (width, height), interpolation=cv2.INTER_AREA)


def run_network(model, left: np.ndarray, right: np.ndarray, method: str, device: str = "cpu",
                levels: int | None = None, progress=None):
    """Forward pass on one pair at its own size: normalise, pad (top, right), run over ``levels`` disparity
    levels (None = the model's own; ignored by RAFT-Stereo), crop; float32 (H, W). ``progress(done, total)`` is
    passed to RAFT-Stereo's forward (called after each update iteration); the other networks ignore it."""
    torch = require_torch("network inference")
    spec = network_spec(method)
    h, w = left.shape[:2]
    hp, wp = padded_size(h, w, spec.multiple)
    if min(hp, wp) < spec.min_size:
        raise InvalidInputError(
            f"the image is {w}x{h} pixels (padded {wp}x{hp}); {method} needs at least "
            f"{spec.min_size}x{spec.min_size} after padding to a multiple of {spec.multiple}")
    tensors = []
    for img in (left, right):
        x = np.zeros((3, hp, wp), np.float32)
        x[:, hp - h:, :w] = normalise_image(img, spec.normalise).transpose(2, 0, 1)
        tensors.append(torch.from_numpy(x)[None].to(device))
    kwargs = {"progress": progress} if progress is not None and method == "raft" else {}
    with torch.inference_mode():
        out = model(*tensors, maxdisp=levels) if levels and spec.levels else model(*tensors, **kwargs)
    return out[0, hp - h:, :w].float().cpu().numpy()


def match_network(left: np.ndarray, right: np.ndarray, method: str = "psmnet", max_disparity: int | None = None,
                  min_disparity: int = 0, *, weights: str | os.PathLike | None = None, device: str = "cpu",
                  memory_budget: int | None = None, precision: str = "auto", model=None,
                  progress=None) -> np.ndarray:
    """Disparity of a rectified pair by an end-to-end network (left view reference, float32, NaN = invalid).

    Parameters:
        left, right: the pair (uint8, uint16 or float; gray or RGB), same size.
        method: ``"psmnet"``, ``"gcnet"`` or ``"raft"``.
        max_disparity: largest disparity of interest (px); the network gets at least its own levels (192) and
            more when this asks for more; the output is clipped to ``[min_disparity, max_disparity]``.
            None = the network's range.
        min_disparity: smallest disparity of interest (px, default 0; networks search from 0, a negative value is
            refused by :func:`check_network_range`).
        weights: registry name or checkpoint file (None = the method's registered default).
        device: ``"cpu"`` or ``"cuda"``.
        memory_budget: bytes (default: the package's 4 GiB); past it the pair is downscaled by an integer factor.
        precision: ``"auto"`` (bfloat16 3-D stage on CPUs with AMX, else float32), ``"float32"`` or ``"bfloat16"``.
        model: an already loaded network (skips ``weights`` and ``device`` loading; for repeated calls). It is
            never modified: the levels go to its forward pass (``model(left, right, maxdisp=levels)`` for PSMNet
            and GC-Net), so threads can share it.
        progress: ``progress(done, total)`` after each RAFT-Stereo update iteration (ignored by the others).
    """
    validate_pair(left, right)
    check_network_range(method, max_disparity, min_disparity)
    spec = network_spec(method)
    h, w = left.shape[:2]
    factor = choose_downscale(method, h, w, max_disparity, memory_budget)
    md = None if max_disparity is None else max(1, math.ceil(max_disparity / factor))
    levels = levels_for(spec, md)  # per call: the 3-D layers do not depend on the number of levels
    if model is None:
        model = load_network(method, weights, device, levels=levels, precision=precision)
    else:
        device = next(model.parameters()).device.type
    if factor == 1:
        disp = run_network(model, left, right, method, device, levels, progress)
    else:
        import cv2

        hs, ws = max(1, h // factor), max(1, w // factor)
        small = run_network(model, _resize(left, hs, ws), _resize(right, hs, ws), method, device, levels, progress)
        disp = cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR) * np.float32(w / ws)
    disp = disp.astype(np.float32)
    disp[~np.isfinite(disp)] = np.nan
    hi = float(max_disparity) if max_disparity is not None else np.inf
    np.clip(disp, float(min_disparity), hi, out=disp)
    return disp
