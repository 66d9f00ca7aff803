"""Fusion of Multi-n's views into one labeling: weighted votes, then one assignment.

The paper's Multi-n keeps the single view of lowest matching cost. Every view is a full
labeling of the same points, though, and they disagree mostly where one view is wrong, so a
vote over all views is more robust than any one of them: each view votes for the labels its
matching gave, with weight exp(-(cost - best) / (TEMPERATURE * (median - best))) (a view as
good as the best counts 1, a median one e^-2), and one minimum-cost assignment on the negated
vote matrix gives the labels. Costs are in mm^2 (bridge.labeling.matching).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.optimize import linear_sum_assignment

from .matching import Match

TEMPERATURE = 0.5
"""Vote weight fall-off, in units of (median - best) view cost (measured best of 0.25-2)."""
_TIE = 1e-3
"""Vote bonus of the best view's labels: it breaks ties between equally voted labels."""


class View(NamedTuple):
    """One view's matching: labels (N,) of the points (-1 none) and its total cost, mm^2;
    d2 (N, M): squared distances (mm^2) from every point to every predicted marker.
    """

    labels: np.ndarray
    cost_mm2: float
    d2: np.ndarray


def vote(views: list[View], gate_mm: float, known: np.ndarray | None = None) -> Match:
    """The labeling (N,) most views agree on, weighted by view cost, and its cost: the lowest
    cost (mm^2, gated as in matching.match) of these labels in any one view, so that it
    compares with single-view costs. known (N,) pins labels as in matching.match.
    """
    costs = np.array([v.cost_mm2 for v in views])
    n, m = views[0].d2.shape
    best = int(np.argmin(costs))
    spread = max(float(np.median(costs) - costs[best]), 1.0)
    weights = np.exp(-(costs - costs[best]) / (TEMPERATURE * spread))
    votes = np.zeros((n, m))
    weights[best] += _TIE
    for v, w in zip(views, weights):
        ok = np.flatnonzero(v.labels >= 0)
        votes[ok, v.labels[ok]] += w
    if known is not None:
        pinned = np.flatnonzero(known >= 0)
        votes[pinned] = 0.0
        votes[pinned, known[pinned]] = len(views) + 1.0
    rows, cols = linear_sum_assignment(-votes)
    ok = votes[rows, cols] > 0
    labels = np.full(n, -1, dtype=np.int64)
    labels[rows[ok]] = cols[ok]
    return Match(labels, _best_view_cost(views, labels, gate_mm))


def _best_view_cost(views: list[View], labels: np.ndarray, gate_mm: float) -> float:
    """Lowest gated cost (mm^2) of labels in any view; each pair a matching would have made
    but these labels leave out costs gate^2, as in matching.match.
    """
    gate2 = gate_mm**2
    rows = np.flatnonzero(labels >= 0)
    d2 = np.stack([v.d2[rows, labels[rows]] for v in views])  # (views, labeled)
    n, m = views[0].d2.shape
    unpaired = min(n, m) - len(rows)
    return float((np.minimum(d2, gate2).sum(axis=1) + unpaired * gate2).min())
