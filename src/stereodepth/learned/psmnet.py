"""PSMNet: pyramid stereo matching network (Chang & Chen, "Pyramid Stereo Matching Network", CVPR 2018,
doi:10.1109/CVPR.2018.00567), stacked-hourglass variant.

Layout (parameter names are those of the public implementation, so its checkpoints load with ``strict=True`` once
the ``module.`` prefix of a DataParallel save is stripped):

- ``feature_extraction``: ``firstconv`` (3 conv-BN-ReLU, stride 2), residual ``layer1``..``layer4`` (the last
  dilated), spatial pyramid pooling ``branch1``..``branch4`` (average pools of 64, 32, 16, 8 cells at 1/4
  resolution, bilinearly upsampled back) and ``lastconv`` -> 32 features at 1/4 resolution;
- a concatenation volume ``V[b, :, d, y, x] = [f_L(y, x), f_R(y, x - d)]`` over ``maxdisp / 4`` levels, zero where
  ``x < d``;
- 3-D convolutions ``dres0``, ``dres1``, three hourglasses ``dres2``..``dres4`` and heads ``classif1``..``classif3``
  (each head adds the previous one's output);
- trilinear upsampling to ``maxdisp`` x H x W and soft-argmin regression ``d_hat = sum_d d * softmax_d(c_d)``.

The public code builds the volume with a Python loop over the disparity levels; here
:func:`concat_volume` builds it in one strided copy (:func:`loop_concat_volume` keeps the loop as the reference).
For inference, :func:`fuse_for_inference` folds every batch normalisation into its convolution and
:func:`regress_disparity` upsamples and regresses a band of rows at a time, so the full-resolution
``maxdisp x H x W`` volume never exists at once.
"""

from __future__ import annotations

import copy
import math

from .extra import require_torch

torch = require_torch("PSMNet")
nn = torch.nn
F = torch.nn.functional

#: Side of the coarsest spatial pyramid pooling window, in 1/4-resolution cells: the padded image must be at least
#: 4 x 64 = 256 pixels in each direction.
SPP_LARGEST = 64
MIN_PADDED_SIZE = 4 * SPP_LARGEST


def convbn(in_planes: int, out_planes: int, kernel_size: int, stride: int, pad: int, dilation: int) -> nn.Sequential:
    """2-D convolution (no bias) + batch normalisation; a dilated convolution pads by its dilation."""
    return nn.Sequential(
        nn.Conv2d(in_planes, out_planes, kernel_size=kernel_size, stride=stride,
                  padding=dilation if dilation > 1 else pad, dilation=dilation, bias=False),
        nn.BatchNorm2d(out_planes))


def convbn_3d(in_planes: int, out_planes: int, kernel_size: int, stride: int, pad: int) -> nn.Sequential:
    """3-D convolution (no bias) + batch normalisation."""
    return nn.Sequential(nn.Conv3d(in_planes, out_planes, kernel_size=kernel_size, padding=pad, stride=stride,
                                   bias=False),
                         nn.BatchNorm3d(out_planes))


class BasicBlock(nn.Module):
    """Residual block: conv-BN-ReLU, conv-BN, plus the (optionally downsampled) input; no ReLU after the sum."""

    expansion = 1

    def __init__(self, inplanes: int, planes: int, stride: int, downsample, pad: int, dilation: int):
        super().__init__()
        self.conv1 = nn.Sequential(convbn(inplanes, planes, 3, stride, pad, dilation), nn.ReLU(inplace=True))
        self.conv2 = convbn(planes, planes, 3, 1, pad, dilation)
        self.downsample = downsample
        self.stride = stride

    def forward(self, x):
        out = self.conv2(self.conv1(x))
        return out + (self.downsample(x) if self.downsample is not None else x)


class feature_extraction(nn.Module):  # noqa: N801 - the public implementation's name (checkpoint keys)
    """The shared 2-D feature tower with spatial pyramid pooling; (B, 3, H, W) -> (B, 32, H/4, W/4)."""

    def __init__(self):
        super().__init__()
        self.inplanes = 32
        self.firstconv = nn.Sequential(convbn(3, 32, 3, 2, 1, 1), nn.ReLU(inplace=True),
                                       convbn(32, 32, 3, 1, 1, 1), nn.ReLU(inplace=True),
                                       convbn(32, 32, 3, 1, 1, 1), nn.ReLU(inplace=True))
        self.layer1 = self._make_layer(32, 3, 1, 1, 1)
        self.layer2 = self._make_layer(64, 16, 2, 1, 1)
        self.layer3 = self._make_layer(128, 3, 1, 1, 1)
        self.layer4 = self._make_layer(128, 3, 1, 1, 2)
        for i, size in enumerate((64, 32, 16, 8), start=1):
            setattr(self, f"branch{i}", nn.Sequential(nn.AvgPool2d((size, size), stride=(size, size)),
                                                      convbn(128, 32, 1, 1, 0, 1), nn.ReLU(inplace=True)))
        self.lastconv = nn.Sequential(convbn(320, 128, 3, 1, 1, 1), nn.ReLU(inplace=True),
                                      nn.Conv2d(128, 32, kernel_size=1, padding=0, stride=1, bias=False))

    def _make_layer(self, planes: int, blocks: int, stride: int, pad: int, dilation: int) -> nn.Sequential:
        downsample = None
        if stride != 1 or self.inplanes != planes:
            downsample = nn.Sequential(nn.Conv2d(self.inplanes, planes, kernel_size=1, stride=stride, bias=False),
                                       nn.BatchNorm2d(planes))
        layers = [BasicBlock(self.inplanes, planes, stride, downsample, pad, dilation)]
        self.inplanes = planes
        layers += [BasicBlock(planes, planes, 1, None, pad, dilation) for _ in range(1, blocks)]
        return nn.Sequential(*layers)

    def forward(self, x):
        out = self.layer1(self.firstconv(x))
        raw = self.layer2(out)
        skip = self.layer4(self.layer3(raw))
        size = skip.shape[2:]
        pyramid = [F.interpolate(getattr(self, f"branch{i}")(skip), size=size, mode="bilinear", align_corners=False)
                   for i in (4, 3, 2, 1)]
        return self.lastconv(torch.cat([raw, skip] + pyramid, 1))


class hourglass(nn.Module):  # noqa: N801 - the public implementation's name (checkpoint keys)
    """3-D encoder-decoder (1/4 -> 1/16 -> 1/4) whose 1/8 states are passed on to the next hourglass."""

    def __init__(self, inplanes: int):
        super().__init__()
        c2 = inplanes * 2
        self.conv1 = nn.Sequential(convbn_3d(inplanes, c2, 3, 2, 1), nn.ReLU(inplace=True))
        self.conv2 = convbn_3d(c2, c2, 3, 1, 1)
        self.conv3 = nn.Sequential(convbn_3d(c2, c2, 3, 2, 1), nn.ReLU(inplace=True))
        self.conv4 = nn.Sequential(convbn_3d(c2, c2, 3, 1, 1), nn.ReLU(inplace=True))
        self.conv5 = nn.Sequential(nn.ConvTranspose3d(c2, c2, kernel_size=3, padding=1, output_padding=1, stride=2,
                                                      bias=False), nn.BatchNorm3d(c2))
        self.conv6 = nn.Sequential(nn.ConvTranspose3d(c2, inplanes, kernel_size=3, padding=1, output_padding=1,
                                                      stride=2, bias=False), nn.BatchNorm3d(inplanes))

    def forward(self, x, presqu, postsqu):
        pre = self.conv2(self.conv1(x))
        pre = F.relu(pre + postsqu if postsqu is not None else pre)
        out = self.conv4(self.conv3(pre))
        post = F.relu(self.conv5(out) + (presqu if presqu is not None else pre))
        return self.conv6(post), pre, post


def concat_volume(ref, target, levels: int):
    """Concatenation volume (B, 2C, levels, H, W): ``[ref(y, x), target(y, x - d)]``, zeros where ``x < d``.

    Built without a loop over ``d``: the target is padded by ``levels - 1`` zero columns on the left and unfolded
    into ``levels`` overlapping windows of width W (window ``k`` starts at column ``k``, i.e. ``d = levels - 1 -
    k``); the reference half is the broadcast reference times the ``x >= d`` mask.
    """
    b, c, h, w = ref.shape
    padded = F.pad(target, (levels - 1, 0))
    shifted = padded.unfold(3, w, 1).flip(3).permute(0, 1, 3, 2, 4)  # (B, C, levels, H, W)
    d = torch.arange(levels, device=ref.device)
    x = torch.arange(w, device=ref.device)
    mask = (x[None, :] >= d[:, None]).to(ref.dtype)[None, None, :, None, :]
    return torch.cat([ref[:, :, None] * mask, shifted], 1)


def loop_concat_volume(ref, target, levels: int):
    """The public implementation's volume: one slice assignment per disparity level (reference for timing)."""
    b, c, h, w = ref.shape
    volume = ref.new_zeros(b, 2 * c, levels, h, w)
    for i in range(levels):
        if i > 0:
            volume[:, :c, i, :, i:] = ref[:, :, :, i:]
            volume[:, c:, i, :, i:] = target[:, :, :, :-i]
        else:
            volume[:, :c, i] = ref
            volume[:, c:, i] = target
    return volume


def regress_disparity(cost, maxdisp: int, height: int, width: int, band: int | None = 32):
    """Soft-argmin disparity (B, H, W) of the trilinearly upsampled cost (B, 1, maxdisp / 4, H / 4, W / 4).

    ``d_hat(y, x) = sum_d d * softmax_d(c_up(d, y, x))`` with ``c_up`` the trilinear (``align_corners=False``)
    upsampling to ``maxdisp x height x width``. Trilinear interpolation is separable, so the volume is first
    upsampled in d and x, then in y one band of ``band`` output rows at a time; ``band=None`` upsamples the whole
    volume at once as the public code does (same result up to float rounding).
    """
    if band is None:
        up = F.interpolate(cost, [maxdisp, height, width], mode="trilinear", align_corners=False)[:, 0]
        return _soft_argmin(up, maxdisp)
    h4 = cost.shape[3]
    dx = F.interpolate(cost[:, 0].transpose(1, 2), [maxdisp, width], mode="bilinear", align_corners=False)
    dx = dx.transpose(1, 2)  # (B, maxdisp, h4, W)
    src = (torch.arange(height, dtype=torch.float64) + 0.5) * (h4 / height) - 0.5
    src = src.clamp(min=0.0)
    y0 = src.floor().long().clamp(max=h4 - 1)
    y1 = (y0 + 1).clamp(max=h4 - 1)
    frac = (src - y0.double()).to(cost.dtype).to(cost.device)
    out = cost.new_empty(cost.shape[0], height, width)
    for start in range(0, height, band):
        stop = min(height, start + band)
        a = frac[start:stop][None, None, :, None]
        rows = torch.lerp(dx[:, :, y0[start:stop]], dx[:, :, y1[start:stop]], a)
        out[:, start:stop] = _soft_argmin(rows, maxdisp)
    return out


def _soft_argmin(volume, maxdisp: int):
    """``sum_d d * softmax_d(volume)`` over dim 1 of (B, maxdisp, H, W)."""
    disp = torch.arange(maxdisp, dtype=volume.dtype, device=volume.device)[None, :, None, None]
    return (F.softmax(volume, dim=1) * disp).sum(1)


class PSMNet(nn.Module):
    """PSMNet, stacked hourglass; ``forward(left, right)`` -> disparity (B, H, W) in pixels of the input.

    Parameters:
        maxdisp: default number of disparity levels at full resolution (a multiple of 16; 192 for the public
            checkpoints); ``forward`` takes another per call.

    Attributes (inference options, not parameters):
        volume: ``"shift"`` (one strided copy, default) or ``"loop"`` (the public code's loop over levels).
        band: rows per band of the final upsampling + regression (None = the whole volume at once).
        volume_dtype: None (the features' dtype) or ``torch.bfloat16``: the 3-D stage then runs in that dtype, in
            the channels-last-3d layout (set by :func:`fuse_for_inference`); the regression stays float32.
        onednn: True (set by :func:`fuse_for_inference`) runs float32 CPU inference as fused oneDNN primitives in
            channels-last layouts (:mod:`stereodepth.learned.psmnet_onednn`); other devices and dtypes, and
            training, take the module's own path.

    Inputs are ImageNet-normalised RGB (see :func:`stereodepth.learned.network_method.normalise_image`) of a
    height and width that are multiples of 16 and at least 256. In training mode the forward pass returns the three
    heads' disparities (the loss weights 0.5, 0.7, 1.0 of the paper apply to them).
    """

    def __init__(self, maxdisp: int = 192):
        super().__init__()
        self.maxdisp = maxdisp
        self.volume = "shift"
        self.band: int | None = 32
        self.volume_dtype = None
        self.onednn = False
        self.feature_extraction = feature_extraction()
        self.dres0 = nn.Sequential(convbn_3d(64, 32, 3, 1, 1), nn.ReLU(inplace=True),
                                   convbn_3d(32, 32, 3, 1, 1), nn.ReLU(inplace=True))
        self.dres1 = nn.Sequential(convbn_3d(32, 32, 3, 1, 1), nn.ReLU(inplace=True), convbn_3d(32, 32, 3, 1, 1))
        self.dres2 = hourglass(32)
        self.dres3 = hourglass(32)
        self.dres4 = hourglass(32)
        for i in (1, 2, 3):
            setattr(self, f"classif{i}", nn.Sequential(convbn_3d(32, 32, 3, 1, 1), nn.ReLU(inplace=True),
                                                       nn.Conv3d(32, 1, kernel_size=3, padding=1, stride=1,
                                                                 bias=False)))
        self._init_weights()

    def _init_weights(self) -> None:
        """He-normal convolutions (fan-out), unit / zero batch normalisations, as in the public code."""
        for m in self.modules():
            if isinstance(m, (nn.Conv2d, nn.Conv3d)):
                n = math.prod(m.kernel_size) * m.out_channels
                m.weight.data.normal_(0, math.sqrt(2.0 / n))
            elif isinstance(m, (nn.BatchNorm2d, nn.BatchNorm3d)):
                m.weight.data.fill_(1)
                m.bias.data.zero_()

    def forward(self, left, right, maxdisp: int | None = None):
        """Disparity (B, H, W) of the pair over ``maxdisp`` levels (None = :attr:`maxdisp`; a multiple of 16, so
        that the 1/4-resolution volume halves twice in the hourglasses). Passing the levels per call leaves the
        module unchanged, so threads can share one model with different ranges."""
        levels = self.maxdisp if maxdisp is None else int(maxdisp)
        h, w = left.shape[2], left.shape[3]
        if self.onednn and not self.training and left.device.type == "cpu" and left.dtype == torch.float32:
            from . import psmnet_onednn

            return regress_disparity(psmnet_onednn.regularised_cost(self, left, right, levels), levels, h, w,
                                     self.band)
        costs = self.regularise(self.feature_extraction(left), self.feature_extraction(right), levels)
        if self.training:
            return tuple(regress_disparity(c, levels, h, w, None) for c in costs)
        return regress_disparity(costs[2], levels, h, w, self.band)

    def regularise(self, ref, target, levels: int):
        """The 3-D stage: the three heads' costs (B, 1, levels / 4, H / 4, W / 4) of the features' volume."""
        build = loop_concat_volume if self.volume == "loop" else concat_volume
        cost = build(ref, target, levels // 4)
        if self.volume_dtype is not None:
            cost = cost.to(self.volume_dtype).contiguous(memory_format=torch.channels_last_3d)
        cost0 = self.dres0(cost)
        del cost
        cost0 = self.dres1(cost0) + cost0
        out1, pre1, post1 = self.dres2(cost0, None, None)
        out1 = out1 + cost0
        out2, _, post2 = self.dres3(out1, pre1, post1)
        out2 = out2 + cost0
        out3, _, _ = self.dres4(out2, pre1, post2)
        out3 = out3 + cost0
        cost1 = self.classif1(out1)
        cost2 = self.classif2(out2) + cost1
        cost3 = self.classif3(out3) + cost2
        if self.volume_dtype is not None:
            cost1, cost2, cost3 = (c.float().contiguous() for c in (cost1, cost2, cost3))
        return cost1, cost2, cost3


def bfloat16_is_fast() -> bool:
    """True when this CPU has native bfloat16 matrix units (AVX512-BF16 / AMX) that oneDNN uses."""
    try:
        return bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())
    except (AttributeError, RuntimeError):
        return False


def fuse_for_inference(model: nn.Module, bfloat16: bool = False, onednn: bool = True) -> nn.Module:
    """A copy of ``model`` in eval mode with every (conv, batch-norm) pair of a Sequential folded into one conv.

    ``BN(W * x) = gamma (W * x - mu) / sqrt(var + eps) + beta`` = ``(s W) * x + (beta - s mu)`` with ``s = gamma /
    sqrt(var + eps)`` per output channel (for a transposed convolution the output channels are weight dim 1).
    The copy computes the same function up to float rounding; its state-dict names differ (load weights first).
    ``bfloat16=True`` also casts the 3-D stage to bfloat16 in the channels-last-3d layout (about 7x faster 3-D
    convolutions on CPUs with AMX; 8-bit mantissa, so disparities move by a few hundredths of a pixel).
    ``onednn=True`` (float32 only, where torch has oneDNN) stores the weights channels-last and makes CPU forward
    passes run as fused oneDNN primitives (:mod:`stereodepth.learned.psmnet_onednn`).
    """
    fused = copy.deepcopy(model).eval()
    convs = (nn.Conv2d, nn.Conv3d, nn.ConvTranspose3d)
    norms = (nn.BatchNorm2d, nn.BatchNorm3d)
    for seq in [m for m in fused.modules() if isinstance(m, nn.Sequential)]:
        items = list(seq._modules.items())
        for (_, conv), (bn_name, bn) in zip(items, items[1:]):
            if isinstance(conv, convs) and isinstance(bn, norms):
                with torch.no_grad():
                    s = bn.weight / torch.sqrt(bn.running_var + bn.eps)
                    shape = [1, -1] if isinstance(conv, nn.ConvTranspose3d) else [-1, 1]
                    shape += [1] * (conv.weight.dim() - 2)
                    conv.weight.mul_(s.reshape(shape))
                    bias = bn.bias - s * bn.running_mean
                    if conv.bias is not None:
                        bias = bias + s * conv.bias
                    conv.bias = nn.Parameter(bias)
                seq._modules[bn_name] = nn.Identity()
    if bfloat16:
        for name in ("dres0", "dres1", "dres2", "dres3", "dres4", "classif1", "classif2", "classif3"):
            getattr(fused, name).to(torch.bfloat16).to(memory_format=torch.channels_last_3d)
        fused.volume_dtype = torch.bfloat16
    elif onednn:
        from . import psmnet_onednn

        if psmnet_onednn.onednn_available():
            fused.onednn = True
            psmnet_onednn.to_channels_last(fused)
    return fused
