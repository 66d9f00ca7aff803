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

from .labeler import METHODS, Labeler, LabelResult
from .triad import TriadMatch, find_triad, find_triads

__all__ = ["METHODS", "LabelResult", "Labeler", "TriadMatch", "find_triad", "find_triads"]
