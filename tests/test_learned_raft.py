"""RAFT-Stereo: the princeton-vl layout round trip (strict), correlation lookup, convex upsampling, sequence loss,
and a short training run on random-dot pairs."""

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from stereodepth.learned import weights  # noqa: E402
from stereodepth.learned.raft_stereo import (CorrPyramid1D, RAFTStereo, RAFTStereoConfig,  # noqa: E402
                                             convex_upsample)
from stereodepth.learned.train_networks import sequence_loss, train_on_random_dots  # noqa: E402

SMALL = RAFTStereoConfig(hidden_dims=(32, 32, 32), n_gru_layers=1, corr_levels=2, corr_radius=3)


def test_layout_round_trip_strict_and_names(tmp_path):
    torch.manual_seed(0)
    model = RAFTStereo()
    names = set(model.state_dict())
    for key in ("fnet.conv1.weight", "fnet.layer3.0.downsample.0.weight", "fnet.conv2.weight",
                "cnet.norm1.running_mean", "cnet.layer5.1.conv2.weight", "cnet.outputs08.1.0.norm1.weight",
                "cnet.outputs32.0.weight", "context_zqr_convs.2.weight", "update_block.encoder.convc1.weight",
                "update_block.gru08.convz.weight", "update_block.gru32.convq.bias",
                "update_block.flow_head.conv2.weight", "update_block.mask.2.weight"):
        assert key in names, key
    assert not any(k.startswith("fnet.norm") for k in names)  # instance norm: no parameters
    assert tuple(model.update_block.encoder.convc1.weight.shape) == (64, 4 * 9, 1, 1)  # levels * (2r + 1)
    assert tuple(model.update_block.mask[2].weight.shape) == (16 * 9, 256, 1, 1)  # (2^2)^2 * 9
    path = tmp_path / "raftstereo-middlebury.pth"
    torch.save({"module." + k: v for k, v in model.state_dict().items()}, path)  # DataParallel save
    state = weights.load_checkpoint(path, strip_prefix="module.")
    again = weights.load_into(RAFTStereo(), state, "raft")
    assert all(torch.equal(a, b) for a, b in zip(model.state_dict().values(), again.state_dict().values()))


def test_correlation_lookup_peaks_at_the_true_match():
    g = torch.Generator().manual_seed(0)
    f2 = torch.randn(1, 16, 2, 20, generator=g)
    d = 3
    f1 = torch.zeros_like(f2)
    f1[..., d:] = f2[..., :-d]  # left feature at x = right feature at x - d
    pyr = CorrPyramid1D(f1, f2, num_levels=1, radius=4)
    x = torch.arange(20, dtype=torch.float32).view(1, 1, 1, 20).expand(1, 1, 2, 20).clone()
    feats = pyr.lookup(x)  # samples at x + [-4 .. 4]
    assert feats.shape == (1, 9, 2, 20)
    assert torch.all(feats[0, :, :, 8:16].argmax(0) == 4 - d)  # offset -d = index 4 - d
    half = pyr.lookup(x - 0.5)[0, 4]  # linear interpolation between the two neighbours
    assert torch.allclose(half[:, 1:], 0.5 * (feats[0, 4, :, 1:] + feats[0, 3, :, 1:]), atol=1e-5)


def test_convex_upsampling_of_a_constant_field():
    flow = torch.full((1, 1, 3, 4), 2.0)
    mask = torch.randn(1, 9 * 16, 3, 4)
    up = convex_upsample(flow, mask, 4)
    assert up.shape == (1, 1, 12, 16)
    assert torch.allclose(up[..., 4:8, 4:12], torch.full((4, 8), 8.0), atol=1e-5)  # interior: 4 x 2


def test_forward_shape_and_sequence_loss_weights():
    torch.manual_seed(0)
    model = RAFTStereo(SMALL, iters=2).eval()
    x = torch.randn(1, 3, 32, 48)
    with torch.no_grad():
        d = model(x, x)
        assert d.shape == (1, 32, 48) and torch.isfinite(d).all()
        model.train()
        assert len(model(x, x)) == 2
    gt = torch.zeros(1, 2, 2)
    preds = [torch.full((1, 2, 2), v) for v in (3.0, 2.0, 1.0)]
    assert float(sequence_loss(preds, gt)) == pytest.approx(0.81 * 3 + 0.9 * 2 + 1.0)


@pytest.mark.slow
def test_sequence_loss_training_converges_on_random_dots():
    """30 Adam steps of a narrow RAFT-Stereo (about a minute on one core): loss and held-out EPE fall."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    torch.manual_seed(0)  # the model's initialisation must not depend on what earlier tests drew
    try:
        run = train_on_random_dots(RAFTStereo(SMALL, iters=4), "sequence", 30, batch=2, height=32, width=64,
                                   max_disparity=12, lr=1e-3, normalise="signed", seed=0)
    finally:
        torch.set_num_threads(threads)
    assert np.mean(run.losses[-5:]) < 0.75 * np.mean(run.losses[:3])
    assert run.epe_after < 0.8 * run.epe_before and run.epe_after < 3.5


def test_progress_is_reported_after_every_update_iteration():
    """The CLI's progress bar for RAFT-Stereo: match_network hands progress(done, total) to each update."""
    from stereodepth.learned.network_method import match_network

    torch.manual_seed(0)
    model = RAFTStereo(SMALL, iters=3).eval()
    seen = []
    rng = np.random.default_rng(0)
    left = (rng.random((64, 96)) * 255).astype(np.uint8)
    disp = match_network(left, np.roll(left, -2, 1), "raft", 16, model=model,
                         progress=lambda done, total: seen.append((done, total)))
    assert seen == [(1, 3), (2, 3), (3, 3)]
    assert disp.shape == left.shape and disp.dtype == np.float32
