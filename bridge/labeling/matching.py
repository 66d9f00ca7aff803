"""Minimum-cost bipartite matching of predicted marker positions to observed points.

Rectangular assignment (scipy's linear_sum_assignment) handles missing markers (fewer points
than labels) and ghosts (more points than labels: the unmatched points stay unlabeled). A
gate rejects absurd matches: a pair farther apart than gate_mm leaves the point unlabeled.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.optimize import linear_sum_assignment

from . import compiled

DEFAULT_GATE_MM = 40.0
"""match()'s gate (the Labeler scales its gate with the hand: DEFAULT_GATE_RADII). Costs are
capped at the gate, so a prediction farther than this from every point is indifferent
between them. Measured on 1500 User 4 frames (gate 30 / 40 / 50 mm): Multi-20
97.95 / 98.32 / 97.78 % markers, PCA 97.84 / 98.51 / -, PalmP with 2 ghosts 96.69 / 97.02 /
96.72; at 30 mm the hands 1.2x larger lost more (PCA 97.07 %): the cap bites sooner."""
DEFAULT_GATE_RADII = 0.9
"""The Labeler's gate in hand radii (hand_radius_mm; User 4's median radius is 44.5 mm, so
about 40 mm). The networks predict in image units, so their errors in mm grow with the hand:
a gate fixed in mm made hands 0.8x / 1.0x / 1.2x as large look like gates of 50 / 40 / 33 mm
(1500 User 4 frames, Multi-20 97.78 / 98.32 / 98.16 % markers, PCA 98.68 / 98.51 / 98.08).
In hand radii every size gets the same labels: 0.85 / 0.9 / 0.95 radii gave Multi-20 98.34 /
98.24 / 98.16, PCA 98.42 / 98.54 / 98.56, PalmP with 2 ghosts (seeds 0, 1) 96.98, 96.71 /
96.98, 96.85 / 97.03, 96.94 (PalmP 99.56 / 96.13 % frames at 0.9)."""
_FORBIDDEN = 1e12


def squared_norms(d: np.ndarray) -> np.ndarray:
    """(...,) the squared lengths (x^2 + y^2) + z^2 of vectors d (..., 3), elementwise (not
    einsum, whose order varies with the machine): the kernel's sums.
    """
    return (d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1]) + d[..., 2] * d[..., 2]


def hand_radius_mm(points_mm: np.ndarray) -> float:
    """Median distance (mm) of points (N, 3) mm from their coordinate-wise median (upper
    medians for even N), at least 1 mm: a hand's size that a few ghosts hardly move.
    """
    if len(points_mm) == 0:
        return 1.0
    if (compiled.kernel is not None and compiled.float64(points_mm)
            and np.isfinite(points_mm).all()):
        return compiled.kernel.hand_radius_mm(points_mm)
    return _hand_radius_numpy(points_mm)


def _hand_radius_numpy(points_mm: np.ndarray) -> float:
    """``hand_radius_mm`` in numpy, N >= 1 (the kernel's reference)."""
    half = len(points_mm) // 2
    d2 = squared_norms(points_mm - np.sort(points_mm, axis=0)[half])
    return max(float(np.sqrt(np.partition(d2, half)[half])), 1.0)


def distances_mm(targets_mm: np.ndarray, points_mm: np.ndarray) -> np.ndarray:
    """(T, N) mm from each target (T, 3) mm to each point (N, 3) mm; sqrt((dx^2 + dy^2) +
    dz^2) elementwise (not einsum). Compiled (``_view_kernel.distances_mm``, the same bits)
    when built.
    """
    if compiled.kernel is not None and compiled.float64(targets_mm, points_mm):
        return compiled.kernel.distances_mm(targets_mm, points_mm)
    return _distances_numpy(targets_mm, points_mm)


def _distances_numpy(targets_mm: np.ndarray, points_mm: np.ndarray) -> np.ndarray:
    """``distances_mm`` in numpy (the kernel's reference)."""
    return np.sqrt(squared_norms(points_mm[None] - targets_mm[:, None]))


def view_sqdist(coords: np.ndarray, predicted: np.ndarray, mm_per_unit: np.ndarray
                ) -> np.ndarray:
    """Squared distances (V, P, M) mm^2 from each view's points to its predicted markers,
    both in the view's normalized image frame: coords (V, P, 3) float64 (NaN rows for absent
    points), predicted (V, M, 3) (the network's float32), mm_per_unit (V, 3)
    (``image.Normalization.mm_per_unit``). Each distance is (dx^2 + dy^2) + dz^2 of the
    differences in mm, elementwise (not einsum, whose order varies); compiled
    (``_view_kernel.view_sqdist``, the same values) when built.
    """
    if (compiled.kernel is not None and compiled.float64(coords, mm_per_unit)
            and getattr(predicted, "dtype", None) == np.float32):
        return compiled.kernel.view_sqdist(coords, predicted, mm_per_unit)
    return _view_sqdist_numpy(coords, predicted, mm_per_unit)


def _view_sqdist_numpy(coords: np.ndarray, predicted: np.ndarray, mm_per_unit: np.ndarray
                       ) -> np.ndarray:
    """``view_sqdist`` in numpy (the kernel's reference)."""
    scale = mm_per_unit[:, None]
    return squared_norms((coords * scale)[:, :, None] - (predicted * scale)[:, None])


class Match(NamedTuple):
    """labels (N,) int: label per point, -1 unlabeled; cost_mm2: total gated squared distance."""

    labels: np.ndarray
    cost_mm2: float


def match(
    predicted_mm: np.ndarray,
    points_mm: np.ndarray,
    gate_mm: float = DEFAULT_GATE_MM,
    known: np.ndarray | None = None,
) -> Match:
    """Label points (N, 3) by matching them to predicted marker positions (M, 3), both in mm in
    one frame. known (N,) int, -1 where unknown, pins points to labels they already have.

    The cost counts each matched pair's squared distance, capped at gate_mm^2, so that costs of
    one cloud seen through different views compare (Multi keeps the lowest).
    """
    if len(points_mm) == 0:
        return Match(np.full(0, -1, dtype=np.int64), 0.0)
    return assign(((points_mm[:, None, :] - predicted_mm[None, :, :]) ** 2).sum(-1), gate_mm, known)


def assign(d2: np.ndarray, gate_mm: float = DEFAULT_GATE_MM,
           known: np.ndarray | None = None) -> Match:
    """match() on precomputed squared distances d2 (N, M) mm^2 from points to predictions.

    Compiled when built (``_view_kernel.assignment``, scipy's labels and cost to the bit):
    where every point's cheapest marker is strict and unshared (the markers' cheapest points,
    with more points than markers), that choice is the one optimal assignment and scipy is
    not asked; otherwise only scipy's linear_sum_assignment runs outside the kernel.
    """
    if len(d2) == 0:
        return Match(np.full(0, -1, dtype=np.int64), 0.0)
    gate2 = gate_mm**2
    if compiled.kernel is None or not compiled.float64(d2):
        return _assign_scipy(d2, gate2, known)
    labels, cost = compiled.kernel.assignment(d2, gate2, known)
    if labels is None:
        rows, cols = linear_sum_assignment(cost)
        labels, cost = compiled.kernel.assignment_of(d2, cost, rows, cols, gate2, known)
    return Match(labels, cost)


def _assign_scipy(d2: np.ndarray, gate2: float, known: np.ndarray | None) -> Match:
    """``assign`` by scipy's linear_sum_assignment (gate2 mm^2; the kernel's reference)."""
    labels = np.full(len(d2), -1, dtype=np.int64)
    cost = np.minimum(d2, gate2)
    if known is not None:
        pinned = np.flatnonzero(known >= 0)
        cost[:, known[pinned]] = _FORBIDDEN  # a pinned label is taken
        cost[pinned] = _FORBIDDEN
        cost[pinned, known[pinned]] = 0.0
    rows, cols = linear_sum_assignment(cost)
    ok = d2[rows, cols] <= gate2
    if known is not None:
        ok |= known[rows] >= 0
    labels[rows[ok]] = cols[ok]
    return Match(labels, float(cost[rows, cols].sum()))
