"""All hands of one marker source: split the cloud, then track each hand (positions in mm).

A tracked hand the split finds again as a new hand (it jumped away from its track,
``SplitConfig.jump_mm``) is reset before it is tracked: its track is stale.
"""

from __future__ import annotations

import logging
from typing import NamedTuple

import numpy as np

from ..errors import HandbridgeError
from .hands import HandSplitter
from .tracker import HandTracker, TrackResult

log = logging.getLogger(__name__)


class HandFrame(NamedTuple):
    """One hand in one frame: its side, the cloud indices of its points, the tracker's result."""

    side: str
    indices: np.ndarray
    result: TrackResult


class SceneTracker:
    """Splits each cloud into the configured hands and runs one HandTracker per hand.

    trackers: one per side of ``splitter.config.sides``.
    """

    def __init__(self, splitter: HandSplitter, trackers: dict[str, HandTracker]) -> None:
        missing = set(splitter.config.sides) ^ set(trackers)
        if missing:
            raise ValueError(
                f"one tracker per configured side {splitter.config.sides} needed, got "
                f"{sorted(trackers)}"
            )
        self.splitter, self.trackers = splitter, trackers
        self.errors = 0
        """Hand-frames whose labeling raised a HandbridgeError (the hand is lost that frame)."""

    @property
    def sides(self) -> tuple[str, ...]:
        """The configured sides, in hand order."""
        return self.splitter.config.sides

    def reset(self) -> None:
        """Forget every hand's tracked labels (e.g. after the source restarted)."""
        for t in self.trackers.values():
            t.reset()

    def anchors(self, t_ns: int) -> dict[str, np.ndarray]:
        """For each tracked hand: predicted positions of carried labels, last seen of others."""
        out = {}
        for side, tr in self.trackers.items():
            if tr.is_tracking:
                pred = tr.predict(t_ns)
                out[side] = np.where(np.isfinite(pred), pred, tr.last_seen_mm)
        return out

    def last_seen(self) -> dict[str, np.ndarray]:
        """For each hand seen before: the centroid (3,) mm of its markers' last positions."""
        out = {}
        for side, tr in self.trackers.items():
            seen = tr.last_seen_mm[np.isfinite(tr.last_seen_mm[:, 0])]
            if len(seen):
                out[side] = seen.mean(axis=0)
        return out

    def update(self, points_mm: np.ndarray, t_ns: int) -> list[HandFrame]:
        """Track every configured hand in this frame's cloud (N, 3) mm; one HandFrame per side."""
        clusters = self.splitter.split(points_mm, self.anchors(t_ns), self.last_seen)
        frames = []
        for side in self.sides:
            cluster = clusters.get(side)
            idx = cluster.indices if cluster is not None else np.empty(0, dtype=np.int64)
            tracker = self.trackers[side]
            if cluster is not None and cluster.new and tracker.is_tracking:
                tracker.reset()  # found again away from its track
            try:
                result = tracker.update(points_mm[idx], t_ns)
            except HandbridgeError as exc:  # e.g. a hand cloud the labeler refuses
                self._failed(side, exc)
                result = TrackResult(np.full(len(idx), -1, dtype=np.int64),
                                     np.full((tracker.n_labels, 3), np.nan), "lost", "tracking",
                                     0, 0, None)
            frames.append(HandFrame(side, idx, result))
        return frames

    def confirm(self) -> dict[str, TrackResult | None]:
        """Run every hand's deferred relabel (``HandTracker.confirm``): {side: its outcome} for
        each hand that had one; None where the labeler raised (that hand is reset and counted
        in ``errors``).
        """
        out: dict[str, TrackResult | None] = {}
        for side, tracker in self.trackers.items():
            try:
                result = tracker.confirm()
            except HandbridgeError as exc:
                self._failed(side, exc)
                out[side] = None
                continue
            if result is not None:
                out[side] = result
        return out

    def _failed(self, side: str, exc: HandbridgeError) -> None:
        log.debug("%s hand: %s", side, exc)
        self.errors += 1
        self.trackers[side].reset()
