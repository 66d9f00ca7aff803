"""Accuracy per millisecond of candidate network sizes: ``python -m bridge.train.compare``.

Trains each candidate on the same short budget (same data, seed and schedule), exports it and
measures ONNX Runtime latency on one thread (single image and a batch of 20, median of 200
runs). Prints a markdown table and writes it to ``<out>/table.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

CANDIDATES = {
    "8-16-32 x2": {"channels": (8, 16, 32), "convs_per_block": 2, "hidden": 128},
    "16-32-64 x1": {"channels": (16, 32, 64), "convs_per_block": 1, "hidden": 256},
    "16-32-64 x2": {"channels": (16, 32, 64), "convs_per_block": 2, "hidden": 256},
    "32-64-128 x1": {"channels": (32, 64, 128), "convs_per_block": 1, "hidden": 512},
}


def latency_ms(onnx_path: Path, batch: int, repeats: int = 200) -> float:
    """Median ONNX Runtime time (ms) of one call on a batch, one thread."""
    from ..labeling.model import LabelModel

    model = LabelModel(onnx_path, threads=1)
    x = np.random.default_rng(0).random((batch, 1, 52, 52), dtype=np.float32)
    for _ in range(10):
        model.predict(x)
    times = []
    for _ in range(repeats):
        t = time.perf_counter_ns()
        model.predict(x)
        times.append(time.perf_counter_ns() - t)
    return float(np.median(times) / 1e6)


def _paper_size_reference(out: Path) -> tuple:
    """Latency of an untrained network of the paper's size (about 20 M parameters)."""
    import io

    import torch

    from .network import LabelNet

    net = LabelNet((64, 128, 256), 2, 2048).eval()
    buf = io.BytesIO()
    torch.onnx.export(net, torch.zeros(1, 1, 52, 52), buf, input_names=["image"],
                      output_names=["markers"],
                      dynamic_axes={"image": {0: "b"}, "markers": {0: "b"}},
                      dynamo=False)
    path = out / "paper_size.onnx"
    path.write_bytes(buf.getvalue())
    path.with_suffix(".json").write_text(json.dumps(
        {"method": "palmp", "markerset": "han19", "n_markers": 19, "image_size": 52}))
    params = sum(p.numel() for p in net.parameters())
    return ("64-128-256 x2, FC 2048 (paper size)", params, latency_ms(path, 1),
            latency_ms(path, 20, repeats=20), None, None)


def main() -> None:
    """Train, export and time every candidate; print the table."""
    from .export import export
    from .train import DATA, TrainConfig, build_network, train

    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--method", default="palmp", choices=["rpa", "pca", "palmp"])
    p.add_argument("--epochs", type=int, default=3)
    p.add_argument("--samples-per-epoch", type=int, default=40_000)
    p.add_argument("--out", type=Path, default=Path("runs/compare"))
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--latency-only", action="store_true",
                   help="re-time the networks of an earlier run (e.g. on a quiet machine)")
    args = p.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    rows = []
    for name, arch in CANDIDATES.items():
        run = args.out / name.replace(" ", "_")
        if args.latency_only:
            hist = json.loads((run / "history.json").read_text())
            top = max(hist, key=lambda h: h["val_marker_accuracy"])
            onnx_path = run / "onnx" / f"{args.method}.onnx"
            params = json.loads(onnx_path.with_suffix(".json").read_text())["architecture"]
            rows.append((name, params["parameters"], latency_ms(onnx_path, 1),
                         latency_ms(onnx_path, 20), top["val_marker_accuracy"],
                         top["val_frame_accuracy"]))
            continue
        cfg = TrainConfig(method=args.method,
                          train_data=[str(DATA / f"User{i}") for i in (1, 2, 3)],
                          val_data=[str(DATA / "User4")], epochs=args.epochs,
                          samples_per_epoch=args.samples_per_epoch, **arch)
        print(f"== {name}", flush=True)
        best = train(cfg, run, threads=args.threads)
        onnx_path = export(best, run / "onnx", "python -m bridge.train.compare")
        hist = json.loads((run / "history.json").read_text())
        top = max(hist, key=lambda h: h["val_marker_accuracy"])
        params = sum(p.numel() for p in build_network(cfg).parameters())
        rows.append((name, params, latency_ms(onnx_path, 1), latency_ms(onnx_path, 20),
                     top["val_marker_accuracy"], top["val_frame_accuracy"]))
    if args.latency_only:  # describe the run as it was trained
        card = json.loads(next(args.out.glob(f"*/onnx/{args.method}.json")).read_text())
        args.epochs = card["training"]["epochs"]
        args.samples_per_epoch = card["training"]["samples_per_epoch"]
    rows.append(_paper_size_reference(args.out))
    lines = [f"Method {args.method}, {args.epochs} epochs x {args.samples_per_epoch} samples each "
             "(same data, seed and schedule); latency: ONNX Runtime, one thread, median of 200.",
             "",
             "| network | parameters | ms / image | ms / 20 images | val markers % "
             "| val frames % |",
             "|---|---|---|---|---|---|"]
    lines += [f"| {n} | {p / 1e6:.2f} M | {a:.2f} | {b:.2f} | "
              + ("not trained |  |" if m is None else f"{100 * m:.1f} | {100 * f:.1f} |")
              for n, p, a, b, m, f in rows]
    (args.out / "table.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
