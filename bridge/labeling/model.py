"""A labeling network loaded with ONNX Runtime, and its model card.

Files: ``<models>/<method>.onnx`` (input ``image`` (B, 1, 52, 52) float32, output ``markers``
(B, M, 3) float32 in the image's normalized frame) and ``<models>/<method>.json`` (the card).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import onnxruntime as ort

from ..errors import ModelError
from .image import SIZE

PACKAGE = Path(__file__).resolve().parents[1]
"""The ``bridge`` package's folder."""


def shipped_models(package: Path = PACKAGE) -> Path:
    """Where the shipped models are: ``bridge/models`` of an installed wheel (setup.py copies
    the checkout's ``models/`` there), else ``models/`` beside the package (a checkout, an
    editable install). package: the ``bridge`` package's folder.
    """
    installed = package / "models"
    return installed if installed.is_dir() else package.parent / "models"


DEFAULT_MODELS = shipped_models()


@dataclass(frozen=True)
class ModelCard:
    """What a model is: method, marker set, and how it was made (free-form ``training``)."""

    method: str
    markerset: str
    n_markers: int
    image_size: int
    card: dict

    @classmethod
    def load(cls, path: Path) -> ModelCard:
        """Read a card; raises ModelError naming the file and the missing key."""
        try:
            data = json.loads(path.read_text())
            return cls(data["method"], data["markerset"], int(data["n_markers"]),
                       int(data["image_size"]), data)
        except FileNotFoundError:
            raise ModelError(f"no model card {path}") from None
        except (KeyError, ValueError) as exc:
            raise ModelError(f"model card {path} is invalid: {exc}") from None


class LabelModel:
    """One ONNX Runtime session; ``predict`` runs a whole batch of images in one call."""

    def __init__(self, onnx_path: Path, threads: int = 1) -> None:
        onnx_path = Path(onnx_path)
        self.card = ModelCard.load(onnx_path.with_suffix(".json"))
        if self.card.image_size != SIZE:
            raise ModelError(f"{onnx_path}: image size {self.card.image_size}, expected {SIZE}")
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = threads
        opts.inter_op_num_threads = 1
        opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
        opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        try:
            self.session = ort.InferenceSession(
                str(onnx_path), opts, providers=["CPUExecutionProvider"]
            )
        except Exception as exc:  # onnxruntime raises its own exception types
            raise ModelError(f"cannot load {onnx_path}: {exc}") from None
        self.path = onnx_path
        self._input = self.session.get_inputs()[0].name

    def predict(self, images: np.ndarray) -> np.ndarray:
        """(B, 1, 52, 52) float32 -> (B, M, 3) float32 normalized marker coordinates."""
        out = self.session.run(None, {self._input: np.ascontiguousarray(images, np.float32)})[0]
        return out.reshape(len(images), self.card.n_markers, 3)
