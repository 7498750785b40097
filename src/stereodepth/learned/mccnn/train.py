"""Training MC-CNN from patch pairs (Žbontar & LeCun, JMLR 2016, section 3), with checkpoints and resume.

Each step draws a batch of (reference, positive, negative) examples and minimises, as the paper does,

- fast, ``loss="hinge"`` (default): ``max(0, m + s_neg - s_pos)``, margin m = 0.2, on the cosines;
- accurate, ``loss="bce"`` (default): binary cross-entropy of the sigmoid outputs, target 1 for the positive and
  0 for the negative pair (on the fast net, of the cosine mapped to (0, 1), ``p = (1 + s) / 2``).

The examples come from crops by default (``dense``: the features of a few image crops are computed once and every
usable pixel of them gives a triplet) or as separate 11x11 patches with the paper's affine augmentation
(:mod:`.patches`, mined afresh every epoch). The optimizer is Adam (the paper used SGD with momentum 0.9; Adam
converges in far fewer steps, which matters for a CPU run), with the paper's 10x drop of the learning rate near
the end. The defaults are the run measured in benchmarks/RESULTS.md (6000 steps of 4096 triplets from 4 crops of
64x160, about 40 minutes on 2 CPU cores for the fast net).

A checkpoint is ``{"model", "optimizer", "architecture", "step", "losses", "config"}`` written atomically every
``checkpoint_every`` steps and at the end; :func:`train` with ``resume=True`` continues from it (weights, optimizer
moments, step count, losses and the random generators' states; the examples of the interrupted epoch are mined
afresh). The ``model`` entry loads with the same loader as mccnn's checkpoints.
"""

from __future__ import annotations

import io
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ...errors import ConfigError, FileFormatError, InvalidInputError
from ...io.atomic import atomic_write_bytes
from ..extra import require_torch
from .cost import pretrained_state
from .patches import Augmentation, mine_examples


@dataclass
class TrainConfig:
    """Training settings.

    Attributes:
        architecture: ``"mccnn_fast"`` or ``"mccnn_accurate"``.
        steps: optimisation steps in total.
        batch: examples per step.
        examples_per_epoch: examples mined per epoch (then reshuffled batches are drawn from them).
        lr: Adam learning rate.
        loss: ``"bce"`` or ``"hinge"``; None = the paper's: hinge for fast, bce for accurate.
        margin: hinge margin.
        pos, neg: positive offset bound and negative offset range (px); neg None = the paper's Middlebury
            range, 1.5-6 px for fast and 1.5-18 px for accurate (KITTI: 4-10).
        augment: use the paper's augmentation.
        seed: random seed (examples, initial weights, batch order).
        checkpoint_every: steps between checkpoints.
        max_seconds: stop (with a checkpoint) after this much wall time in this call, even before ``steps``.
        dense: train on image crops instead of separate patches: the features of ``crops`` random (rows, cols)
            = ``crop`` windows of both views (each from a random scene) are computed once per step and ``batch``
            (reference, positive, negative) triplets are read from them, spread evenly over the crops (positive at
            round(x - d + o_pos), negative at round(x - d + o_neg)); a crop with fewer usable pixels gives all it
            has. The convolutions are then shared by overlapping patches, about 20x less work per example on the
            fast net; the augmentation is photometric only (brightness and contrast of each view).
        crops: crops per step in dense mode.
        lr_decay_at: fraction of ``steps`` after which the learning rate is divided by 10 (the paper divides it
            at epoch 12 of 14); 1 = never.
    """

    architecture: str = "mccnn_fast"
    steps: int = 6000
    batch: int = 4096
    examples_per_epoch: int = 25600
    lr: float = 1e-3
    loss: str | None = None
    margin: float = 0.2
    pos: float = 0.5
    neg: tuple[float, float] | None = None
    augment: bool = True
    seed: int = 0
    checkpoint_every: int = 200
    max_seconds: float | None = None
    dense: bool = True
    crop: tuple[int, int] = (64, 160)
    crops: int = 4
    lr_decay_at: float = 0.8
    extra: dict = field(default_factory=dict)

    def neg_range(self) -> tuple[float, float]:
        if self.neg is not None:
            return tuple(self.neg)
        return (1.5, 6.0) if self.architecture == "mccnn_fast" else (1.5, 18.0)

    def loss_name(self) -> str:
        name = self.loss or ("hinge" if self.architecture == "mccnn_fast" else "bce")
        if name not in ("bce", "hinge"):
            raise ConfigError(f"loss must be 'bce' or 'hinge', got {name!r}")
        return name


def _loss(torch, net, batch, cfg: TrainConfig):
    # one convolution pass over the three patches of every example
    f = net.features(batch.reshape(-1, 1, *batch.shape[2:])).reshape(batch.shape[0], 3, -1)
    s_pos = net.vector_similarity(f[:, 0], f[:, 1])
    s_neg = net.vector_similarity(f[:, 0], f[:, 2])
    return _pair_loss(torch, s_pos, s_neg, cfg)


def _dense_loss(torch, net, prepared, rng, cfg: TrainConfig):
    """The loss of up to ``cfg.batch`` triplets read from the features of ``cfg.crops`` random crops (see
    TrainConfig.dense); None when no crop has a usable pixel."""
    from .nets import HALO

    per_crop = max(1, cfg.batch // max(1, cfg.crops))
    s_pos, s_neg = [], []
    for _ in range(max(1, cfg.crops)):
        gl, gr, gt = prepared[rng.integers(len(prepared))]
        h, w = gt.shape
        ch, cw = min(cfg.crop[0], h), min(cfg.crop[1], w)
        y0, x0 = int(rng.integers(0, h - ch + 1)), int(rng.integers(0, w - cw + 1))
        sl = (slice(y0, y0 + ch), slice(x0, x0 + cw))
        d = gt[sl]
        xs = np.arange(cw)[None, :].repeat(ch, 0)
        reach = cfg.neg_range()[1] + 1
        ok = np.isfinite(d) & (d > 0) & (xs - d - reach >= 0) & (xs - d + reach < cw)
        ys_ok, xs_ok = np.nonzero(ok)
        if len(ys_ok) < 8:
            continue
        pick = rng.permutation(len(ys_ok))[:per_crop]
        py, px = ys_ok[pick], xs_ok[pick]
        n = len(py)
        dd = d[py, px]
        xp = np.rint(px - dd + rng.uniform(-cfg.pos, cfg.pos, n)).astype(np.int64)
        xn = np.rint(px - dd + rng.choice((-1.0, 1.0), n) * rng.uniform(*cfg.neg_range(), n)).astype(np.int64)
        left, right = gl[sl], gr[sl]
        if cfg.augment:
            a = Augmentation()
            left = left * rng.uniform(1 / a.contrast, a.contrast) + rng.uniform(-a.brightness, a.brightness)
            right = right * rng.uniform(1 / a.contrast, a.contrast) + rng.uniform(-a.brightness, a.brightness)
        pair = np.stack([np.pad(left, HALO, mode="edge"), np.pad(right, HALO, mode="edge")])[:, None]
        f = net.features(torch.from_numpy(np.ascontiguousarray(pair, np.float32)))  # (2, C, ch, cw)
        ty = torch.from_numpy(py)
        fl = f[0][:, ty, torch.from_numpy(px)].T
        s_pos.append(net.vector_similarity(fl, f[1][:, ty, torch.from_numpy(xp)].T))
        s_neg.append(net.vector_similarity(fl, f[1][:, ty, torch.from_numpy(xn)].T))
    if not s_pos:
        return None
    return _pair_loss(torch, torch.cat(s_pos), torch.cat(s_neg), cfg)


def _pair_loss(torch, s_pos, s_neg, cfg: TrainConfig):
    if cfg.loss_name() == "hinge":
        return torch.clamp(cfg.margin + s_neg - s_pos, min=0).mean()
    if cfg.architecture == "mccnn_fast":
        p_pos, p_neg = (1 + s_pos) / 2, (1 + s_neg) / 2
    else:
        p_pos, p_neg = s_pos, s_neg
    eps = 1e-6
    return -(torch.log(p_pos.clamp(eps, 1)) + torch.log((1 - p_neg).clamp(eps, 1))).mean() / 2


def _save(torch, path: Path, net, opt, step, losses, cfg, rng) -> None:
    buf = io.BytesIO()
    torch.save({"model": net.state_dict(), "optimizer": opt.state_dict(), "architecture": cfg.architecture,
                "step": step, "losses": list(map(float, losses)), "config": asdict(cfg),
                "rng": rng.bit_generator.state, "torch_rng": torch.get_rng_state()}, buf)
    atomic_write_bytes(path, buf.getvalue())


def train(samples, out: str | os.PathLike, config: TrainConfig | None = None, *, resume: bool = False,
          init: str | os.PathLike | None = None, log=None) -> dict:
    """Train an MC-CNN on ``samples`` (objects with left, right, gt, masks), writing checkpoints to ``out``.

    Returns ``{"path", "steps", "losses"}`` (the mean loss of every step). ``resume=True`` continues the
    checkpoint at ``out`` (same architecture; its steps count towards ``config.steps``). ``init`` (registry name
    or file of weights of the same architecture) starts from those weights instead of random ones: fine-tuning,
    e.g. mccnn's Middlebury net on the scale and scenes it will be used on. ``log(step, loss)`` is called every
    50 steps.
    """
    torch = require_torch("MC-CNN training")
    from .nets import build

    cfg = config or TrainConfig()
    cfg.loss_name()
    out = Path(out)
    samples = list(samples)
    rng = np.random.default_rng(cfg.seed)
    torch.manual_seed(cfg.seed)
    net = build(cfg.architecture)
    if init is not None:
        if resume:
            raise InvalidInputError("init and resume exclude each other: resume continues its own weights")
        net.load_state_dict(pretrained_state(init, net, cfg.architecture))
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr)
    step, losses = 0, []
    if resume:
        if not out.is_file():
            raise FileFormatError(f"cannot resume: no checkpoint at {out}")
        from ..weights import load_training_state

        ck = load_training_state(out, "MC-CNN training checkpoint")  # weights_only: a checkpoint cannot run code
        if not isinstance(ck, dict) or ck.get("architecture") != cfg.architecture or "optimizer" not in ck:
            raise FileFormatError(f"{out} is not a {cfg.architecture} training checkpoint; cannot resume")
        net.load_state_dict(ck["model"])
        opt.load_state_dict(ck["optimizer"])
        step, losses = int(ck["step"]), list(ck["losses"])
        rng.bit_generator.state = ck["rng"]
        torch.set_rng_state(ck["torch_rng"])
    augment = Augmentation() if cfg.augment else None
    net.train()
    pool = None
    order = np.empty(0, np.int64)
    cursor = 0
    import time

    started = time.monotonic()
    prepared = None
    if cfg.dense:
        from .features import normalised_gray

        prepared = [(normalised_gray(s.left), normalised_gray(s.right), np.asarray(s.gt, np.float32))
                    for s in samples]
    decay_step = int(cfg.lr_decay_at * cfg.steps) if cfg.lr_decay_at < 1 else None
    while step < cfg.steps:
        if cfg.max_seconds is not None and time.monotonic() - started > cfg.max_seconds:
            break
        for group in opt.param_groups:
            group["lr"] = cfg.lr / 10 if decay_step is not None and step >= decay_step else cfg.lr
        opt.zero_grad()
        if prepared is not None:
            loss = _dense_loss(torch, net, prepared, rng, cfg)
            if loss is None:
                continue
        else:
            if pool is None or cursor + cfg.batch > len(order):
                pool = torch.from_numpy(mine_examples(samples, cfg.examples_per_epoch, rng, cfg.pos, cfg.neg_range(),
                                                      augment))
                order = rng.permutation(len(pool))
                cursor = 0
            batch = pool[torch.from_numpy(order[cursor:cursor + cfg.batch])]
            cursor += cfg.batch
            loss = _loss(torch, net, batch, cfg)
        loss.backward()
        opt.step()
        step += 1
        losses.append(float(loss.detach()))
        if log is not None and step % 50 == 0:
            log(step, float(np.mean(losses[-50:])))
        if step % cfg.checkpoint_every == 0:
            _save(torch, out, net, opt, step, losses, cfg, rng)
    _save(torch, out, net, opt, step, losses, cfg, rng)
    net.eval()
    return {"path": str(out), "steps": step, "losses": losses, "network": net}


def export_onnx(net, path: str | os.PathLike) -> Path:
    """Write the feature extractor of a fast net as ONNX in the mccnn layout: input ``input`` (H, W) normalised
    gray, output ``output`` (C, H - 10, W - 10) L2-normalised features (what :func:`.cost.mccnn_fast_onnx` reads)."""
    torch = require_torch("ONNX export")

    class _Features(torch.nn.Module):
        def __init__(self, inner):
            super().__init__()
            self.inner = inner

        def forward(self, image):
            return self.inner.features(image[None, None])[0]

    buf = io.BytesIO()
    net = net.eval()
    torch.onnx.export(_Features(net), torch.zeros(32, 32), buf, input_names=["input"], output_names=["output"],
                      dynamic_axes={"input": {0: "height", 1: "width"}}, dynamo=False)
    return atomic_write_bytes(path, buf.getvalue())


def loss_curve_svg(losses, path: str | os.PathLike, window: int = 50, max_points: int = 600) -> Path:
    """An SVG line chart of the per-step loss and its running mean over ``window`` steps (each line drawn
    through at most about ``max_points`` of its points)."""
    from ...viz.svg import line_chart

    y = np.asarray(losses, float)
    steps = np.arange(1, len(y) + 1)
    smooth = np.convolve(y, np.ones(window) / window, mode="valid") if len(y) >= window else y
    every = max(1, len(y) // max_points)  # a long run keeps a readable file: every k-th point of each line
    series = {"loss": (steps[::every].tolist(), y[::every].tolist()),
              f"mean of {window}": (steps[len(y) - len(smooth):][::every].tolist(), smooth[::every].tolist())}
    svg = line_chart(series, "MC-CNN training loss", "step", "loss")
    return atomic_write_bytes(path, svg.encode())
