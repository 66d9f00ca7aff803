"""A tiny training run end to end: train, resume, export, load in the Labeler (needs torch)."""

import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from bridge.labeling import Labeler  # noqa: E402
from bridge.labeling.model import LabelModel  # noqa: E402
from bridge.train.dataset import make_batch  # noqa: E402
from bridge.train.export import export  # noqa: E402
from bridge.train.train import TrainConfig, train  # noqa: E402

DATA = "bridge/data"


def test_batches_are_consistent(markerset, demo_frames):
    user4_frames = demo_frames["right"]
    rng = np.random.default_rng(0)
    b = make_batch(user4_frames[:32], "palmp", markerset.triad_indices, rng,
                   n_occluded=5, n_ghosts=3)
    assert b.images.shape == (32, 1, 52, 52) and b.targets.shape == (32, 19, 3)
    assert (b.truth >= 0).sum(axis=1).tolist() == [14] * 32  # 19 - 5 visible
    assert ((b.truth == -1) & np.isfinite(b.observed).all(-1)).sum(axis=1).tolist() == [3] * 32
    # PalmP hides at most one triad marker: the labeler runs it with two seen
    seen = np.stack([np.isin(list(markerset.triad_indices), t) for t in b.truth]).sum(axis=1)
    assert seen.min() == 2 and (seen == 2).any() and (seen == 3).any()
    # the targets of visible markers are their observed coordinates
    i, p = np.nonzero(b.truth >= 0)
    np.testing.assert_allclose(b.targets[i, b.truth[i, p]], b.observed[i, p], atol=1e-5)


@pytest.mark.slow
def test_train_resume_export_and_label(tmp_path, demo_frames):
    user4_frames = demo_frames["right"]
    cfg = TrainConfig(method="pca", train_data=[f"{DATA}/demo_right.trc"],
                      val_data=[f"{DATA}/demo_left.trc"], epochs=2, samples_per_epoch=512,
                      batch_size=64, val_frames=50, channels=(4, 8, 8), hidden=16)
    run = tmp_path / "run"
    train(cfg, run, threads=1, stop_after=1)  # a session that ends after one epoch
    first = json.loads((run / "history.json").read_text())
    assert len(first) == 1
    best = train(cfg, run, threads=1)  # resumes at epoch 1
    history = json.loads((run / "history.json").read_text())
    assert [h["epoch"] for h in history] == [0, 1] and history[0] == first[0]
    models = tmp_path / "models"
    path = export(best, models, "test")
    card = json.loads(path.with_suffix(".json").read_text())
    assert card["method"] == "pca" and card["n_markers"] == 19 and "CC BY-NC" in card["licence"]
    model = LabelModel(path)
    assert model.predict(np.zeros((3, 1, 52, 52), np.float32)).shape == (3, 19, 3)
    labeler = Labeler({"pca": model, "rpa": model, "palmp": model})
    result = labeler.label(user4_frames[0], "pca")
    assert result.labels.shape == (19,) and result.method == "pca"


def test_a_strided_network_halves_the_image_without_pooling():
    from bridge.train.network import LabelNet

    net = LabelNet((4, 8, 8), 1, 16, downsample="stride")
    assert not any(isinstance(m, torch.nn.MaxPool2d) for m in net.modules())
    convs = [m for m in net.modules() if isinstance(m, torch.nn.Conv2d)]
    assert [c.stride for c in convs] == [(2, 2)] * 3
    assert net.head[1].in_features == 8 * 7 * 7  # 52 -> 26 -> 13 -> 7
    assert net(torch.zeros(2, 1, 52, 52)).shape == (2, 19, 3)
    with pytest.raises(ValueError, match="downsample"):
        LabelNet(downsample="average")
    with pytest.raises(ValueError, match="convs_per_block"):
        LabelNet(convs_per_block=0)


def test_a_strided_run_exports_with_its_card(tmp_path):
    cfg = TrainConfig(method="palmp", train_data=[f"{DATA}/demo_right.trc"],
                      val_data=[f"{DATA}/demo_left.trc"], epochs=1, samples_per_epoch=128,
                      batch_size=64, val_frames=20, channels=(4, 8, 8), hidden=16,
                      downsample="stride")
    path = export(train(cfg, tmp_path / "run", threads=1), tmp_path / "models", "test")
    arch = json.loads(path.with_suffix(".json").read_text())["architecture"]
    assert arch["downsample"] == "stride" and "stride 2" in arch["kind"]
    assert LabelModel(path).predict(np.zeros((2, 1, 52, 52), np.float32)).shape == (2, 19, 3)


def test_quantized_models_label_like_the_originals(tmp_path, demo_frames):
    pytest.importorskip("onnx")
    from bridge.labeling.corruption import unlabeled_cloud
    from bridge.labeling.model import DEFAULT_MODELS
    from bridge.train.quantize import quantize_models

    files = quantize_models(DEFAULT_MODELS, tmp_path)
    assert sorted(f.name for f in files) == ["palmp.onnx", "pca.onnx", "rpa.onnx"]
    rpa = json.loads((DEFAULT_MODELS / "rpa.json").read_text())
    assert "quantization" not in rpa  # the shipped random network is fp32: quantized now
    assert "quantization" in json.loads((tmp_path / "rpa.json").read_text())
    size = (DEFAULT_MODELS / "rpa.onnx").stat().st_size
    assert (tmp_path / "rpa.onnx").stat().st_size < size / 2
    again = quantize_models(tmp_path, tmp_path, ("rpa",))  # already quantized: left alone
    assert again == [tmp_path / "rpa.onnx"] and (tmp_path / "rpa.onnx").stat().st_size < size / 2
    fp32, int8 = Labeler.from_models(DEFAULT_MODELS), Labeler.from_models(tmp_path)
    rng = np.random.default_rng(0)
    same = 0
    frames = demo_frames["right"][::30]
    for f in frames:
        pts, _ = unlabeled_cloud(f, 0, rng)
        same += np.array_equal(fp32.label(pts, "multi").labels, int8.label(pts, "multi").labels)
    assert same >= len(frames) - 1
