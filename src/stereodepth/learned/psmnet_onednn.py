"""PSMNet float32 inference on CPU as fused oneDNN primitives, for CPUs without native bfloat16 (AVX2, AVX-512F).

The network is the one of :mod:`stereodepth.learned.psmnet` after :func:`~stereodepth.learned.psmnet.fuse_for_inference`
(batch norms folded into the convolutions); only the way it is executed changes:

- every convolution runs as one oneDNN primitive with its epilogue fused: ``relu(W * x + b)``, or the residual form
  ``act(W * x + b + r)`` (``act`` = ReLU or identity), through ``torch.ops.mkldnn._convolution_pointwise`` (the
  primitives inductor's CPU backend emits). The separate ReLU and add passes over the volumes disappear, and
  every 3-D convolution takes oneDNN's path: eager PyTorch sends the 64-channel 1/16-resolution convolutions and
  the transposed convolutions to its slow reference kernels (about 2x slower on Zen 3);
- 2-D maps are channels-last (NHWC) and 3-D volumes channels-last-3d (NDHWC), oneDNN's native layouts on AVX2, so
  no layout reorder runs between layers;
- the concatenation volume is written straight into the NDHWC layout, one slice pair per disparity level, with no
  intermediate NCDHW volume and no layout copy.

The arithmetic is float32 throughout: the disparities equal those of the module's own forward pass up to float
rounding (summation order inside oneDNN), a few 1e-5 px.
"""

from __future__ import annotations

from .extra import require_torch

torch = require_torch("PSMNet")
nn = torch.nn
F = torch.nn.functional

_CONVS = (nn.Conv2d, nn.Conv3d)


def onednn_available() -> bool:
    """True when this torch build has oneDNN and the fused convolution operators used here."""
    ops = getattr(torch.ops, "mkldnn", None)
    try:
        return bool(torch.backends.mkldnn.is_available() and ops is not None
                    and hasattr(ops, "_convolution_pointwise") and hasattr(ops, "_convolution_transpose_pointwise"))
    except (AttributeError, RuntimeError):
        return False


def to_channels_last(model: nn.Module) -> nn.Module:
    """Store the convolution weights of ``model`` in channels-last order (in place; the function is unchanged)."""
    for m in model.modules():
        if isinstance(m, nn.Conv2d):
            m.weight.data = m.weight.data.contiguous(memory_format=torch.channels_last)
        elif isinstance(m, (nn.Conv3d, nn.ConvTranspose3d)):
            m.weight.data = m.weight.data.contiguous(memory_format=torch.channels_last_3d)
    return model


def _flatten(module: nn.Module) -> list:
    if isinstance(module, nn.Sequential):
        return [leaf for child in module for leaf in _flatten(child)]
    return [] if isinstance(module, nn.Identity) else [module]


def _conv(conv, x, relu: bool, add=None):
    """``act(conv(x) [+ add])`` as one primitive (``act`` = ReLU when ``relu``)."""
    attr = "relu" if relu else "none"
    args = (list(conv.padding), list(conv.stride), list(conv.dilation), conv.groups)
    ops = torch.ops.mkldnn
    if isinstance(conv, nn.ConvTranspose3d):
        out = ops._convolution_transpose_pointwise(x, conv.weight, conv.bias, args[0], list(conv.output_padding),
                                                   *args[1:], "none" if add is not None else attr, [], "")
        if add is not None:
            out.add_(add)
            if relu:
                out.relu_()
        return out
    if add is None:
        return ops._convolution_pointwise(x, conv.weight, conv.bias, *args, attr, [], "")
    return ops._convolution_pointwise(x, add, conv.weight, conv.bias, *args, "add", None, "relu" if relu else None,
                                      [], "")


def run_layers(seq: nn.Module, x, add=None, relu_last: bool = False):
    """Run a (nested) Sequential of convolutions, ReLUs and pools, each convolution fused with the ReLU after it;
    with ``add``, the last convolution also adds ``add`` (then ReLU when ``relu_last``)."""
    layers = _flatten(seq)
    i = 0
    while i < len(layers):
        m = layers[i]
        relu = i + 1 < len(layers) and isinstance(layers[i + 1], nn.ReLU)
        if isinstance(m, _CONVS + (nn.ConvTranspose3d,)):
            last = i + 1 + relu >= len(layers)
            x = _conv(m, x, relu or (last and relu_last), add if last else None)
            i += 1 + relu
        else:
            x = m(x)
            i += 1
    return x


def _block(block, x):
    shortcut = x if block.downsample is None else run_layers(block.downsample, x)
    return run_layers(block.conv2, run_layers(block.conv1, x), add=shortcut)


def features(tower, image):
    """The feature tower (B, 3, H, W) -> (B, 32, H/4, W/4), channels-last."""
    out = run_layers(tower.firstconv, image.contiguous(memory_format=torch.channels_last))
    stages = []
    for layer in (tower.layer1, tower.layer2, tower.layer3, tower.layer4):
        for block in layer:
            out = _block(block, out)
        stages.append(out)
    raw, skip = stages[1], stages[3]
    size = skip.shape[2:]
    pyramid = [F.interpolate(run_layers(getattr(tower, f"branch{i}"), skip), size=size, mode="bilinear",
                             align_corners=False).contiguous(memory_format=torch.channels_last) for i in (4, 3, 2, 1)]
    return run_layers(tower.lastconv, torch.cat([raw, skip] + pyramid, 1))


def ndhwc_volume(ref, target, levels: int):
    """:func:`~stereodepth.learned.psmnet.concat_volume` laid out channels-last-3d: a (B, 2C, levels, H, W) view
    of an NDHWC buffer, ``[ref(y, x), target(y, x - d)]`` and zeros where ``x < d``, written level by level."""
    b, c, h, w = ref.shape
    r, t = ref.permute(0, 2, 3, 1), target.permute(0, 2, 3, 1)  # (B, H, W, C) views
    vol = ref.new_empty(b, levels, h, w, 2 * c)
    for d in range(levels):
        vol[:, d, :, :d].zero_()  # all of level d when d >= W (more levels than columns)
        if d < w:
            vol[:, d, :, d:, :c] = r[:, :, d:]
            vol[:, d, :, d:, c:] = t[:, :, :w - d]
    return vol.permute(0, 4, 1, 2, 3)


def _hourglass(hg, x, presqu, postsqu, skip):
    pre = run_layers(hg.conv2, run_layers(hg.conv1, x), add=postsqu, relu_last=True)
    out = run_layers(hg.conv4, run_layers(hg.conv3, pre))
    post = run_layers(hg.conv5, out, add=presqu if presqu is not None else pre, relu_last=True)
    return run_layers(hg.conv6, post, add=skip), pre, post


def regularise(model, ref, target, levels: int):
    """The 3-D stage of ``model`` on the features: the last head's cost (B, 1, levels / 4, H / 4, W / 4)."""
    cost0 = run_layers(model.dres0, ndhwc_volume(ref, target, levels // 4))
    cost0 = run_layers(model.dres1, cost0, add=cost0)
    out1, pre1, post1 = _hourglass(model.dres2, cost0, None, None, cost0)
    out2, _, post2 = _hourglass(model.dres3, out1, pre1, post1, cost0)
    out3, _, _ = _hourglass(model.dres4, out2, pre1, post2, cost0)
    cost1 = run_layers(model.classif1, out1)
    cost2 = run_layers(model.classif2, out2, add=cost1)
    return run_layers(model.classif3, out3, add=cost2).contiguous()


def regularised_cost(model, left, right, levels: int):
    """The final regularised cost (B, 1, levels / 4, H / 4, W / 4) of ``model`` (a folded PSMNet in eval mode) on
    the pair; :func:`stereodepth.learned.psmnet.regress_disparity` turns it into disparity."""
    return regularise(model, features(model.feature_extraction, left), features(model.feature_extraction, right),
                      levels)
