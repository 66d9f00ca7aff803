"""Int8 fully connected layers: a faster, slightly less accurate copy of a models folder.

::

    python -m bridge.train.quantize models /tmp/models-int8
    handbridge eval --data ../shared/data/han2018/User4 --method palmp --models /tmp/models-int8

ONNX Runtime's dynamic quantization of the Gemm/MatMul nodes only (the two fully connected
layers, 95 % of the weights): their weights become int8, activations are quantized per call;
the convolutions stay fp32. Each card is copied with ``"quantization"`` added. Measured on
User 4 (README): PalmP 1.16 -> 0.95 ms, 99.44 -> 99.39 % markers, 95.25 -> 94.65 % frames.
Needs the ``onnx`` package (the ``train`` extra).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

METHODS = ("palmp", "pca", "rpa")
NOTE = ("ONNX Runtime dynamic quantization of the Gemm/MatMul nodes (int8 weights, per-call "
        "activation scale), python -m bridge.train.quantize; convolutions fp32")


def quantize_models(src: Path, dst: Path) -> list[Path]:
    """Quantize every ``<method>.onnx`` of src into dst with its card; returns the new files."""
    from onnxruntime.quantization import QuantType, quantize_dynamic

    dst.mkdir(parents=True, exist_ok=True)
    out = []
    for m in METHODS:
        model, card = src / f"{m}.onnx", src / f"{m}.json"
        if not model.exists():
            continue
        quantize_dynamic(model, dst / model.name, op_types_to_quantize=["Gemm", "MatMul"],
                         weight_type=QuantType.QInt8)
        data = json.loads(card.read_text())
        data["quantization"] = NOTE
        (dst / card.name).write_text(json.dumps(data, indent=2) + "\n")
        out.append(dst / model.name)
    return out


def main(argv: list[str] | None = None) -> int:
    """Entry of ``python -m bridge.train.quantize``."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("src", type=Path, help="folder with <method>.onnx and .json")
    p.add_argument("dst", type=Path)
    args = p.parse_args(argv)
    for path in quantize_models(args.src, args.dst):
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
