"""MC-CNN training: patch mining from ground truth, the losses, checkpoints and resume, ONNX export, the CLI."""

from types import SimpleNamespace

import numpy as np
import pytest
from typer.testing import CliRunner

torch = pytest.importorskip("torch")

from stereodepth.errors import InvalidInputError  # noqa: E402
from stereodepth.learned.mccnn import cost as C  # noqa: E402
from stereodepth.learned.mccnn.features import normalised_gray  # noqa: E402
from stereodepth.learned.mccnn.patches import Augmentation, mine_examples  # noqa: E402
from stereodepth.learned.mccnn.train import TrainConfig, export_onnx, loss_curve_svg, train  # noqa: E402


def _scene(h=48, w=80, d=6, seed=0):
    import cv2

    rng = np.random.default_rng(seed)
    right = cv2.resize(rng.integers(0, 256, (h // 2, w // 2)).astype(np.uint8), (w, h),
                       interpolation=cv2.INTER_LINEAR)
    right = np.clip(right.astype(int) + rng.integers(-20, 20, (h, w)), 0, 255).astype(np.uint8)
    left = np.roll(right, d, axis=1)
    gt = np.full((h, w), float(d), np.float32)
    gt[:, :d] = np.nan
    return SimpleNamespace(left=left, right=right, gt=gt, masks={})


def test_mined_positive_is_the_matching_patch_and_negative_is_not():
    s = _scene()
    ex = mine_examples([s], 64, np.random.default_rng(0), pos=0.0, neg=(4.0, 10.0), augment=None)
    assert ex.shape == (64, 3, 11, 11) and ex.dtype == np.float32
    # integer disparity, no positive offset: the positive patch is the reference patch
    assert np.abs(ex[:, 0] - ex[:, 1]).max() < 1e-4
    assert np.abs(ex[:, 0] - ex[:, 2]).mean(axis=(1, 2)).min() > 0.05
    again = mine_examples([s], 64, np.random.default_rng(0), pos=0.0, augment=None)
    assert np.array_equal(ex, again)
    # augmentation changes the patches but keeps them finite and near the normalised intensity scale
    aug = mine_examples([s], 64, np.random.default_rng(0), augment=Augmentation())
    assert np.isfinite(aug).all() and not np.allclose(aug[:, 0], ex[:, 0])
    g = normalised_gray(s.left)
    assert abs(float(g.mean())) < 1e-4 and abs(float(g.std()) - 1) < 1e-3


def test_mining_needs_ground_truth():
    s = _scene()
    s.gt[:] = np.nan
    with pytest.raises(InvalidInputError, match="ground truth"):
        mine_examples([s], 8, np.random.default_rng(0))
    with pytest.raises(InvalidInputError, match="no training samples"):
        mine_examples([], 8, np.random.default_rng(0))


@pytest.mark.slow
def test_training_lowers_the_loss_checkpoints_resume_and_onnx(tmp_path):
    torch.set_num_threads(1)
    scenes = [_scene(seed=i) for i in range(2)]
    out = tmp_path / "fast.pt"
    cfg = TrainConfig(steps=40, batch=32, examples_per_epoch=640, checkpoint_every=20, augment=False, seed=1,
                      dense=False, loss="bce", lr_decay_at=1.0)
    res = train(scenes, out, cfg)
    losses = res["losses"]
    assert len(losses) == 40 and np.mean(losses[-10:]) < 0.8 * np.mean(losses[:10])
    # the checkpoint is a mccnn-style dict whose "model" the cost loads
    vol = C.mccnn_fast(scenes[0].left, scenes[0].right, 10, weights=str(out))
    hit = (vol.data[6:-6, 20:-6].argmin(axis=2) == 6).mean()
    assert hit > 0.5
    # resume continues the same run: the first 40 losses are kept, 20 more steps are added
    more = train(scenes, out, TrainConfig(**{**cfg.__dict__, "steps": 60}), resume=True)
    assert more["steps"] == 60 and more["losses"][:40] == losses
    onnx_path = export_onnx(more["network"], tmp_path / "fast.onnx")
    pytest.importorskip("onnxruntime")
    a = C.mccnn_fast(scenes[0].left, scenes[0].right, 10, weights=str(out))
    b = C.mccnn_fast_onnx(scenes[0].left, scenes[0].right, 10, weights=str(onnx_path))
    assert np.abs(a.data - b.data).max() < 1e-4
    svg = loss_curve_svg(more["losses"], tmp_path / "loss.svg", window=10).read_text()
    assert svg.startswith("<svg") and "polyline" in svg


def test_accurate_hinge_runs_and_resume_refuses_other_files(tmp_path):
    scenes = [_scene()]
    res = train(scenes, tmp_path / "acc.pt", TrainConfig(architecture="mccnn_accurate", steps=3, batch=8,
                                                         examples_per_epoch=24, augment=True, dense=False,
                                                         loss="hinge"))
    assert res["steps"] == 3 and all(np.isfinite(res["losses"]))
    # the defaults: crops, the paper's hinge loss and Middlebury offsets
    dense = train([_scene(seed=2)], tmp_path / "dense.pt", TrainConfig(steps=12, batch=64, crop=(30, 60),
                                                                      augment=False, lr=3e-3))
    assert dense["steps"] == 12 and np.mean(dense["losses"][-4:]) < np.mean(dense["losses"][:4])
    from stereodepth.errors import ConfigError, FileFormatError

    with pytest.raises(FileFormatError, match="not a mccnn_fast training checkpoint"):
        train(scenes, tmp_path / "acc.pt", TrainConfig(steps=4), resume=True)
    with pytest.raises(FileFormatError, match="no checkpoint"):
        train(scenes, tmp_path / "none.pt", TrainConfig(steps=4), resume=True)
    with pytest.raises(ConfigError, match="loss"):
        train(scenes, tmp_path / "x.pt", TrainConfig(steps=1, loss="l2"))


def test_cli_train(tmp_path):
    from bench_fixtures import middlebury2014_scene

    from stereodepth.cli.app import app

    middlebury2014_scene(tmp_path / "data" / "trainingQ" / "SceneA")
    middlebury2014_scene(tmp_path / "data" / "trainingQ" / "SceneB", seed=1)
    runner = CliRunner()
    out = tmp_path / "w.pt"
    r = runner.invoke(app, ["train", "mccnn", "--data", str(tmp_path / "data"), "--out", str(out), "--steps", "3",
                            "--batch", "4", "--examples-per-epoch", "8", "--hold-out", "SceneB",
                            "--curve", str(tmp_path / "c.svg")])
    assert r.exit_code == 0, r.output
    assert "1 scenes: SceneA" in r.output and out.is_file() and (tmp_path / "c.svg").is_file()
    r = runner.invoke(app, ["train", "mccnn", "--data", str(tmp_path / "data"), "--out", str(tmp_path / "z.pt"),
                            "--arch", "huge"])
    assert r.exit_code == 2 and "--arch" in r.output and not (tmp_path / "z.pt").exists()
    r = runner.invoke(app, ["train", "mccnn", "--data", str(tmp_path / "data"), "--out", str(tmp_path / "z.pt"),
                            "--hold-out", "SceneA", "--hold-out", "SceneB"])
    assert r.exit_code == 2 and "no scene" in r.output and not (tmp_path / "z.pt").exists()


def test_scene_family_names_middeval3_variants():
    from stereodepth.datasets.middlebury2014 import scene_family

    assert [scene_family(n) for n in ("MotorcycleE", "PianoL", "PlaytableP", "ArtL", "Teddy", "Jadeplant", "PE")] \
        == ["Motorcycle", "Piano", "Playtable", "Art", "Teddy", "Jadeplant", "PE"]


def test_cli_hold_out_leaves_out_the_variants_and_refuses_bad_crops(tmp_path):
    from bench_fixtures import middlebury2014_scene

    from stereodepth.cli.app import app

    for i, name in enumerate(("Scene", "SceneE", "Other")):
        middlebury2014_scene(tmp_path / "data" / name, seed=i)
    runner = CliRunner()
    out = tmp_path / "w.pt"
    r = runner.invoke(app, ["train", "mccnn", "--data", str(tmp_path / "data"), "--out", str(out), "--steps", "2",
                            "--batch", "16", "--dense", "--crops", "2", "--crop", "32x48", "--neg", "1.5,6",
                            "--hold-out", "Scene"])
    assert r.exit_code == 0, r.output
    assert "1 scenes: Other" in r.output and out.is_file()
    for option, value in (("--crop", "32"), ("--crop", "8x8"), ("--neg", "6,1.5"), ("--neg", "a,b")):
        bad = tmp_path / "bad.pt"
        r = runner.invoke(app, ["train", "mccnn", "--data", str(tmp_path / "data"), "--out", str(bad), option, value])
        assert r.exit_code == 2 and option in r.output and not bad.exists(), (option, value, r.output)


def test_dense_crops_spread_the_batch_and_the_learning_rate_drops(tmp_path, monkeypatch):
    from stereodepth.learned.mccnn import train as T

    seen = []
    real = T._pair_loss

    def spy(torch_, s_pos, s_neg, cfg):
        seen.append(len(s_pos))
        return real(torch_, s_pos, s_neg, cfg)

    monkeypatch.setattr(T, "_pair_loss", spy)
    rates = []
    real_step = torch.optim.Adam.step

    def step(self, *a, **k):
        rates.append(self.param_groups[0]["lr"])
        return real_step(self, *a, **k)

    monkeypatch.setattr(torch.optim.Adam, "step", step)
    cfg = TrainConfig(steps=4, batch=90, dense=True, crops=3, crop=(24, 40), augment=False, neg=(1.5, 6.0),
                      lr=1e-3, lr_decay_at=0.5)
    res = train([_scene(seed=3), _scene(seed=4)], tmp_path / "d.pt", cfg)
    assert res["steps"] == 4 and seen == [90] * 4  # 3 crops x 30 triplets
    assert rates == [1e-3, 1e-3, 1e-4, 1e-4]


def test_defaults_follow_the_paper():
    fast, acc = TrainConfig(), TrainConfig(architecture="mccnn_accurate")
    assert (fast.loss_name(), acc.loss_name()) == ("hinge", "bce")
    assert (fast.neg_range(), acc.neg_range()) == ((1.5, 6.0), (1.5, 18.0))
    assert TrainConfig(neg=(4.0, 10.0)).neg_range() == (4.0, 10.0)
    assert fast.dense and fast.crops == 4 and fast.lr_decay_at == 0.8


def test_init_fine_tunes_from_given_weights_and_refuses_another_architecture(tmp_path):
    from stereodepth.cli.app import app
    from stereodepth.learned.mccnn.nets import build

    torch.manual_seed(5)
    start = build("mccnn_fast")
    with torch.no_grad():
        for p in start.parameters():
            p.add_(0.5)  # far from what seed 0's random initialisation gives
    init = tmp_path / "start.pt"
    torch.save({"model": start.state_dict()}, init)  # mccnn's layout
    scenes = [_scene(seed=6)]
    cfg = TrainConfig(steps=2, batch=32, crop=(24, 40), augment=False, lr=1e-5)
    res = train(scenes, tmp_path / "ft.pt", cfg, init=init)
    tuned = res["network"].state_dict()
    fresh = train(scenes, tmp_path / "fresh.pt", cfg)["network"].state_dict()
    for name, value in start.state_dict().items():
        # two tiny steps from the given weights stay next to them, far from a random start
        assert (tuned[name] - value).abs().max() < 1e-3, name
        assert (fresh[name] - value).abs().max() > 0.1, name
    with pytest.raises(InvalidInputError, match="mccnn_accurate"):
        train(scenes, tmp_path / "acc.pt", TrainConfig(architecture="mccnn_accurate", steps=1), init=init)
    assert not (tmp_path / "acc.pt").exists()
    with pytest.raises(InvalidInputError, match="resume"):
        train(scenes, tmp_path / "ft.pt", cfg, init=init, resume=True)
    runner = CliRunner()
    from bench_fixtures import middlebury2014_scene

    middlebury2014_scene(tmp_path / "data" / "SceneA")
    for extra, message in ((["--init", str(tmp_path / "missing.pt")], "not found"),
                           (["--init", str(init), "--resume"], "--resume")):
        out = tmp_path / "cli.pt"
        r = runner.invoke(app, ["train", "mccnn", "--data", str(tmp_path / "data"), "--out", str(out), *extra])
        assert r.exit_code == 2 and message in r.output and not out.exists(), r.output
