"""Marker labeling (Rosskamp et al. 2020, after Han et al. 2018).

Unlabeled points (N, 3) in mm -> a label index per point (-1: unlabeled), by projecting the
points to a 52x52 depth image along one or more axes, regressing the marker positions with a
CNN (ONNX Runtime) and matching predictions to points with a minimum-cost assignment.

Public API::

    labeler = Labeler.from_models("models")          # one ONNX session per projection kind
    result = labeler.label(points_mm, method="palmp", side="right")
    result.labels      # (N,) int: marker-set index per point, -1 for ghosts / unmatched
    result.cost_mm2    # total squared matching distance of the matched points, mm^2
    result.method      # the method that produced the labels ("palmp" may fall back to "multi")

``known`` (N,) int, -1 where unknown, keeps labels a tracker already trusts: those points keep
their label and only the others are assigned, among the labels not in use.
"""

from importlib import import_module
from typing import Any

_EXPORTS = {
    "METHODS": "labeler", "LabelResult": "labeler", "Labeler": "labeler",
    "TriadMatch": "triad", "find_triad": "triad", "find_triads": "triad",
}
__all__ = list(_EXPORTS)


def __getattr__(name: str) -> Any:
    """Import lazily, so that bridge.labeling.corruption does not load ONNX Runtime."""
    if name in _EXPORTS:
        return getattr(import_module(f".{_EXPORTS[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
