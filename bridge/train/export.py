"""``handbridge export``: a training checkpoint -> ``models/<method>.onnx`` + model card.

The ONNX graph has a dynamic batch axis (input ``image`` (B, 1, 52, 52) float32, output
``markers`` (B, 19, 3)); it is checked against PyTorch on random images before it is written.
"""

from __future__ import annotations

import argparse
import io
import json
import platform
import shlex
import sys
from pathlib import Path

import numpy as np
import onnx
import torch

from ..labeling.image import SIZE
from ..markerset import default_markerset
from .train import TrainConfig, build_network

LICENCE = (
    "Trained on the han2018 data of Han et al., 'Online optical marker-based hand tracking "
    "with deep labels', ACM TOG 37(4), 2018 (CC BY-NC 4.0): this model inherits the "
    "non-commercial condition."
)


KINDS = {
    "pool": "VGG-style CNN (3x3 conv + BatchNorm + ReLU, 2x2 max-pool per block, 2 FC)",
    "stride": "VGG-style CNN (3x3 conv + BatchNorm + ReLU, the first conv of each block of "
              "stride 2, 2 FC)",
}


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Flags of ``handbridge export``."""
    p.add_argument("checkpoint", type=Path, help="runs/<method>/best.pt")
    p.add_argument("--out", type=Path, default=Path("models"), help="models folder")
    p.add_argument("--command", default="", help="the training command, for the card")


def export(checkpoint: Path, out_dir: Path, command: str = "") -> Path:
    """Write ``<out_dir>/<method>.onnx`` and ``.json``; returns the ONNX path."""
    ck = torch.load(checkpoint, weights_only=False, map_location="cpu")
    cfg = TrainConfig(**ck["config"])
    net = build_network(cfg)
    net.load_state_dict(ck["net"])
    net.eval()
    buf = io.BytesIO()
    torch.onnx.export(
        net, torch.zeros(1, 1, SIZE, SIZE), buf, input_names=["image"], output_names=["markers"],
        dynamic_axes={"image": {0: "batch"}, "markers": {0: "batch"}}, opset_version=17,
        dynamo=False,
    )
    model = onnx.load_from_string(buf.getvalue())
    onnx.checker.check_model(model)
    _check_against_torch(net, buf.getvalue())
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{cfg.method}.onnx"
    path.write_bytes(buf.getvalue())
    best = max(ck["history"], key=lambda h: h["val_marker_accuracy"])
    card = {
        "method": cfg.method,
        "markerset": default_markerset().name,
        "n_markers": len(default_markerset()),
        "image_size": SIZE,
        "architecture": {
            "kind": KINDS[cfg.downsample],
            "channels": list(cfg.channels), "convs_per_block": cfg.convs_per_block,
            "downsample": cfg.downsample,
            "hidden": cfg.hidden, "parameters": sum(p.numel() for p in net.parameters()),
        },
        "input": "depth image (B, 1, 52, 52), see bridge/labeling/image.py",
        "output": "marker positions (B, 19, 3) in the image's normalized frame",
        "data": {"train": cfg.train_data, "validation": cfg.val_data},
        "training": {
            "epochs": cfg.epochs, "samples_per_epoch": cfg.samples_per_epoch,
            "batch_size": cfg.batch_size, "lr": cfg.lr, "seed": cfg.seed,
            "augmentation": "random rotation, scale 0.8-1.2, 0.5 mm noise, "
                            "0-5 occluded, 0-3 ghosts",
            "best_epoch": best["epoch"],
            "command": command or "handbridge train --method " + cfg.method,
            "machine": f"{platform.machine()} CPU, torch {torch.__version__}",
        },
        "validation": {
            "set": f"{cfg.val_frames} frames of User 4 with the training corruption (random "
                   "rotation, 0-5 occluded, 0-3 ghosts), labels by matching; a training proxy, "
                   "see the README for `handbridge eval`",
            "marker_accuracy": round(best["val_marker_accuracy"], 4),
            "frame_accuracy": round(best["val_frame_accuracy"], 4),
        },
        "history": ck["history"],
        "licence": LICENCE,
    }
    path.with_suffix(".json").write_text(json.dumps(card, indent=2) + "\n")
    return path


def _check_against_torch(net: torch.nn.Module, onnx_bytes: bytes) -> None:
    import onnxruntime as ort

    x = np.random.default_rng(0).random((3, 1, SIZE, SIZE), dtype=np.float32)
    sess = ort.InferenceSession(onnx_bytes, providers=["CPUExecutionProvider"])
    got = sess.run(None, {"image": x})[0]
    with torch.no_grad():
        want = net(torch.from_numpy(x)).numpy()
    if not np.allclose(got, want, atol=1e-4):
        raise RuntimeError(f"ONNX and torch disagree by {np.abs(got - want).max():.2e}")


def run(args: argparse.Namespace) -> int:
    """Entry of ``handbridge export``."""
    command = args.command or " ".join(shlex.quote(a) for a in sys.argv)
    print(export(args.checkpoint, args.out, command))
    return 0
