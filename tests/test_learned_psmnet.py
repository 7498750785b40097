"""PSMNet: the public layout, the loop-free volume, the regression, batch-norm folding and the KITTI checkpoint."""

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from stereodepth.errors import InvalidInputError  # noqa: E402
from stereodepth.learned import weights  # noqa: E402
from stereodepth.learned.psmnet import (PSMNet, concat_volume, fuse_for_inference, loop_concat_volume,  # noqa: E402
                                        regress_disparity)

#: Parameter count of the public stacked-hourglass PSMNet (its checkpoint holds exactly these numbers).
PSMNET_PARAMETERS = 5224768


def _checkpoint_or_skip():
    try:
        return weights.resolve("psmnet-kitti2015", download=False)
    except Exception as exc:  # noqa: BLE001 - any reason the file is not here
        pytest.skip(f"PSMNet KITTI 2015 checkpoint not available: {exc}")


def _randomise_batchnorm(model, seed=0):
    g = torch.Generator().manual_seed(seed)
    for m in model.modules():
        if isinstance(m, (torch.nn.BatchNorm2d, torch.nn.BatchNorm3d)):
            n = m.num_features
            m.running_mean.copy_(torch.randn(n, generator=g) * 0.1)
            m.running_var.copy_(torch.rand(n, generator=g) + 0.5)
            m.weight.data.copy_(torch.rand(n, generator=g) + 0.5)
            m.bias.data.copy_(torch.randn(n, generator=g) * 0.1)


def test_layout_has_the_public_names_and_parameter_count():
    model = PSMNet(192)
    names = set(model.state_dict())
    for key in ("feature_extraction.firstconv.0.0.weight", "feature_extraction.layer2.0.downsample.1.running_var",
                "feature_extraction.layer4.2.conv2.0.weight", "feature_extraction.branch1.1.0.weight",
                "feature_extraction.lastconv.2.weight", "dres0.0.0.weight", "dres1.2.1.bias",
                "dres2.conv5.0.weight", "dres4.conv6.1.running_mean", "classif1.2.weight", "classif3.0.1.weight"):
        assert key in names, key
    assert sum(p.numel() for p in model.parameters()) == PSMNET_PARAMETERS
    # dilation 2 in layer4 pads by 2 (size kept)
    assert model.feature_extraction.layer4[0].conv1[0][0].dilation == (2, 2)


def test_concat_volume_equals_the_loop_of_the_public_code():
    g = torch.Generator().manual_seed(1)
    ref, tgt = torch.randn(2, 5, 3, 11, generator=g), torch.randn(2, 5, 3, 11, generator=g)
    fast, loop = concat_volume(ref, tgt, 6), loop_concat_volume(ref, tgt, 6)
    assert torch.equal(fast, loop)
    # hand values: level 2, column 7 pairs ref(x=7) with target(x=5); column 1 < 2 is zero
    assert torch.equal(fast[:, :5, 2, :, 7], ref[..., 7]) and torch.equal(fast[:, 5:, 2, :, 7], tgt[..., 5])
    assert not fast[:, :, 2, :, 1].any()


def test_regression_soft_argmin_known_answers_and_bands():
    h4, w4, maxdisp = 5, 7, 32
    flat = torch.zeros(1, 1, maxdisp // 4, h4, w4)
    out = regress_disparity(flat, maxdisp, 4 * h4, 4 * w4)
    assert out.shape == (1, 20, 28)
    assert torch.allclose(out, torch.full_like(out, (maxdisp - 1) / 2), atol=1e-4)  # uniform softmax: the mean
    g = torch.Generator().manual_seed(2)
    cost = torch.randn(1, 1, maxdisp // 4, h4, w4, generator=g) * 3
    banded = regress_disparity(cost, maxdisp, 4 * h4, 4 * w4, band=3)
    whole = regress_disparity(cost, maxdisp, 4 * h4, 4 * w4, band=None)
    assert torch.allclose(banded, whole, atol=1e-4)
    peak = torch.zeros(1, 1, maxdisp // 4, h4, w4)
    peak[:, :, 5] = 60.0  # level 5 of 8 -> full-resolution disparities around 4 * 5 + 1.5 = 21.5
    d = regress_disparity(peak, maxdisp, 4 * h4, 4 * w4)
    assert abs(float(d.mean()) - 21.5) < 0.6


def _close(a, b, tol=1e-5):
    return float((a - b).abs().max()) <= tol * float(a.abs().max())


def test_batchnorm_folding_keeps_the_function():
    torch.manual_seed(0)
    model = PSMNet(16).eval()
    _randomise_batchnorm(model)
    fused = fuse_for_inference(model)
    assert not any(isinstance(m, (torch.nn.BatchNorm2d, torch.nn.BatchNorm3d)) for m in fused.modules())
    x2 = torch.randn(1, 32, 24, 24)
    v = torch.randn(1, 32, 8, 12, 12)
    with torch.inference_mode():
        # 2-D residual blocks (with a strided 1x1 downsample), 3-D conv-BN, the hourglass's transposed convs
        assert _close(model.feature_extraction.layer2(x2), fused.feature_extraction.layer2(x2))
        assert _close(model.dres0(torch.cat([v, v], 1)), fused.dres0(torch.cat([v, v], 1)))
        a = model.dres2(v, None, None)
        b = fused.dres2(v, None, None)
        assert all(_close(p, q) for p, q in zip(a, b))
        half = fuse_for_inference(model, bfloat16=True)
        assert half.dres2.conv1[0][0].weight.dtype == torch.bfloat16 and half.volume_dtype == torch.bfloat16
        assert half.feature_extraction.lastconv[2].weight.dtype == torch.float32  # 2-D features stay float32
        c = half.dres2(v.to(torch.bfloat16).contiguous(memory_format=torch.channels_last_3d), None, None)[0]
        err = (c.float() - a[0]).abs().mean() / a[0].abs().mean()
        assert float(err) < 0.05  # bfloat16: close, not equal


def test_a_state_dict_of_another_architecture_is_refused_in_one_line():
    model = PSMNet(192)
    state = model.state_dict()
    state.pop("classif3.2.weight")
    state["classif3.2.weight_extra"] = torch.zeros(1)
    with pytest.raises(InvalidInputError, match="does not fit psmnet"):
        weights.load_into(PSMNet(192), state, "psmnet")
    bad_shape = PSMNet(192).state_dict()
    bad_shape["dres0.0.0.weight"] = torch.zeros(32, 32, 3, 3, 3)
    with pytest.raises(InvalidInputError, match="wrong shape"):
        weights.load_into(PSMNet(192), bad_shape, "psmnet")


def test_public_checkpoint_loads_strictly():
    path = _checkpoint_or_skip()
    state = weights.load_checkpoint(path, key="state_dict", strip_prefix="module.")
    model = weights.load_into(PSMNet(192), state, "psmnet")
    assert sum(v.numel() for k, v in state.items() if "running" not in k and "num_batches" not in k) == \
        PSMNET_PARAMETERS
    assert torch.equal(model.classif3[2].weight, state["classif3.2.weight"])


@pytest.mark.slow
@pytest.mark.realdata
def test_kitti_000070_reproduces_the_public_code(data_root):
    """D1-all of the public code with this checkpoint: 2.88 % (disp_occ), 2.28 % (disp_noc); within 0.1 point."""
    _checkpoint_or_skip()
    from stereodepth.datasets.kitti import load_frame
    from stereodepth.learned.network_method import match_network
    from stereodepth.metrics import kitti_d1

    s = load_frame(data_root / "kitti2012" / "000070", "000070", color=True)
    disp = match_network(s.left, s.right, "psmnet", 191)
    assert disp.dtype == np.float32 and disp.shape == s.left.shape[:2]
    gt = s.metadata["gt_by_region"]
    assert abs(kitti_d1(disp, gt["all"])["d1_all_all"] - 2.88) < 0.1
    assert abs(kitti_d1(disp, gt["nonocc"])["d1_all_all"] - 2.28) < 0.1


def test_onednn_volume_is_the_concat_volume_in_ndhwc():
    from stereodepth.learned.psmnet_onednn import ndhwc_volume

    g = torch.Generator().manual_seed(3)
    ref, tgt = torch.randn(1, 4, 3, 9, generator=g), torch.randn(1, 4, 3, 9, generator=g)
    vol = ndhwc_volume(ref.contiguous(memory_format=torch.channels_last),
                       tgt.contiguous(memory_format=torch.channels_last), 5)
    assert vol.shape == (1, 8, 5, 3, 9) and vol.is_contiguous(memory_format=torch.channels_last_3d)
    assert torch.equal(vol, concat_volume(ref, tgt, 5))
    wide = ndhwc_volume(ref.contiguous(memory_format=torch.channels_last),
                        tgt.contiguous(memory_format=torch.channels_last), 12)  # more levels than the 9 columns
    assert torch.equal(wide, concat_volume(ref, tgt, 12)) and not wide[:, :, 9:].any()


def test_onednn_forward_equals_the_module_forward():
    """The fused oneDNN executor (float32, channels-last) computes the folded network's function."""
    from stereodepth.learned import psmnet_onednn

    if not psmnet_onednn.onednn_available():
        pytest.skip("this torch has no oneDNN fused convolutions")
    torch.manual_seed(0)
    model = PSMNet(16).eval()
    _randomise_batchnorm(model)
    plain = fuse_for_inference(model, onednn=False)
    fast = fuse_for_inference(model)
    assert fast.onednn and not plain.onednn
    g = torch.Generator().manual_seed(4)
    left = torch.randn(1, 3, 256, 272, generator=g)
    right = torch.roll(left, -3, 3) + 0.05 * torch.randn(1, 3, 256, 272, generator=g)
    with torch.inference_mode():
        want, got = model(left, right, 32), fast(left, right, 32)
        assert _close(plain(left, right, 32), want, 1e-4)
    assert got.shape == want.shape == (1, 256, 272)
    assert float((got - want).abs().max()) < 1e-3 and float(want.std()) > 0.1  # a real, non-constant answer
