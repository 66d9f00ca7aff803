"""Int8 fully connected layers: a faster, slightly less accurate copy of a models folder.

::

    python -m bridge.train.quantize SRC DST [--methods palmp pca]
    handbridge eval --data ../shared/data/han2018/User4 --method palmp --models DST

The shipped PalmP and PCA networks are quantized this way (``make models``); the random
network (RPA, Multi) stays fp32: Multi's vote needs its accuracy more than its 20 images need
the speed.

ONNX Runtime's dynamic quantization of the Gemm/MatMul nodes only (the two fully connected
layers, 95 % of the weights): their weights become int8, activations are quantized per call;
the convolutions stay fp32. Each card is copied with ``"quantization"`` added. Measured on
User 4 (README): PalmP 1.16 -> 0.92 ms, 99.53 -> 99.48 % markers, 95.95 -> 95.50 % frames.
A model already quantized is copied as it is. Needs the ``onnx`` package (the ``train`` extra).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

METHODS = ("palmp", "pca", "rpa")
NOTE = ("ONNX Runtime dynamic quantization of the Gemm/MatMul nodes (int8 weights, per-call "
        "activation scale), python -m bridge.train.quantize; convolutions fp32")


def quantize_models(src: Path, dst: Path, methods: tuple[str, ...] = METHODS) -> list[Path]:
    """Quantize ``<method>.onnx`` of src into dst (src may be dst) with its card, for each of
    methods present; returns the files written.
    """
    import shutil
    import tempfile

    from onnxruntime.quantization import QuantType, quantize_dynamic

    dst.mkdir(parents=True, exist_ok=True)
    out = []
    for m in methods:
        model, card = src / f"{m}.onnx", src / f"{m}.json"
        if not model.exists():
            continue
        data = json.loads(card.read_text())
        if "quantization" not in data:
            with tempfile.TemporaryDirectory() as tmp:
                q = Path(tmp) / model.name
                quantize_dynamic(model, q, op_types_to_quantize=["Gemm", "MatMul"],
                                 weight_type=QuantType.QInt8)
                shutil.copy(q, dst / model.name)
            data["quantization"] = NOTE
        elif model.resolve() != (dst / model.name).resolve():
            shutil.copy(model, dst / model.name)
        (dst / card.name).write_text(json.dumps(data, indent=2) + "\n")
        out.append(dst / model.name)
    return out


def main(argv: list[str] | None = None) -> int:
    """Entry of ``python -m bridge.train.quantize``."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("src", type=Path, help="folder with <method>.onnx and .json")
    p.add_argument("dst", type=Path)
    p.add_argument("--methods", nargs="+", choices=METHODS, default=list(METHODS))
    args = p.parse_args(argv)
    try:
        written = quantize_models(args.src, args.dst, tuple(args.methods))
    except ImportError as exc:  # onnxruntime's quantizer imports onnx (the train extra)
        from ..cli import missing_extra

        if (hint := missing_extra(exc)) is None:
            raise
        print(f"bridge.train.quantize: {hint}", file=sys.stderr)
        return 2
    for path in written:
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
