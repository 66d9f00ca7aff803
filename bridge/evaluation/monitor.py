"""A subscriber that scores the bridge live: poses against the replay's ground truth, latency.

It listens to the markers (for the points' positions), the truth (label and hand of each
point) and the poses of one source, and scores a frame once all three have arrived (in any
order: they come over different links). A pose frame is **correct** when, for every hand of the
truth, the pose hand of the same side marks exactly the truth's visible markers as valid, each
at the position of its point (within 0.01 mm; ghosts must stay unlabeled). Latency: end to end
is the subscriber's wall clock at receipt minus the publisher's ``sent_timestamp_ns`` (one
machine, one clock); bridge time is ``bridge_publish_ns - bridge_receive_ns``.
"""

from __future__ import annotations

import threading
import time
from collections import OrderedDict
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import zenoh

from ..errors import MalformedFrame
from ..keys import markers_key, poses_key, truth_key
from ..wire.convert import (
    MarkerTruthOut,
    PoseFrame,
    decode_marker_frame,
    decode_pose_frame,
    decode_truth,
)

TOL_MM = 0.01
_KEEP = 4096


def frame_correct(points_mm: np.ndarray, truth: MarkerTruthOut, poses: PoseFrame) -> bool:
    """Whether every visible marker of every truth hand is labeled right (and nothing else)."""
    by_side = {h.side: h for h in poses.hands}
    for h, side in enumerate(truth.hand_sides):
        mine = truth.hand_index == h
        labels = truth.labels[mine]
        pts = points_mm[mine]
        keep = labels >= 0
        labels, pts = labels[keep], pts[keep]
        hand = by_side.get(side)
        if hand is None:
            if len(labels):
                return False
            continue
        if len(hand.marker_valid) == 0:
            if len(labels):
                return False
            continue
        valid = np.flatnonzero(hand.marker_valid)
        if len(valid) != len(labels) or set(valid.tolist()) != set(labels.tolist()):
            return False
        got = hand.marker_positions_m[labels] * 1e3
        if not np.all(np.abs(got - pts) <= TOL_MM + 1e-6 * np.abs(pts)):
            return False
    return True


@dataclass(frozen=True)
class MonitorSummary:
    """What the monitor saw: counts, accuracy, latency percentiles (ms)."""

    frames_received: int
    frames_scored: int
    frames_correct: int
    frame_label_accuracy: float
    e2e_ms_p50: float
    e2e_ms_p99: float
    e2e_ms_p99_tracking: float
    """e2e p99 over the frames in which every hand was tracked (no CNN call)."""
    bridge_ms_p50_tracking: float
    bridge_ms_p50_relabel: float
    bridge_ms_p99: float
    bridge_ms_mean: float
    wire_in_ms_p50: float
    """Publisher's send to the bridge's receive (the marker frame's hop), median."""
    wire_out_ms_p50: float
    """The bridge's publish stamp to this subscriber's receive (pose encode + hop), median."""
    frames_tracking: int
    frames_relabel: int
    states: dict[str, int]


class Mark(NamedTuple):
    """Where the monitor stood (``PoseMonitor.mark``): a summary since it covers what came
    after.
    """

    received: int
    scored: int
    states: dict[str, int]


class PoseMonitor:
    """Subscribes on a session and scores every pose frame of `source_id` as it arrives."""

    def __init__(self, session: zenoh.Session, source_id: str) -> None:
        self._lock = threading.Lock()
        self._points: OrderedDict[int, np.ndarray] = OrderedDict()
        self._truth: OrderedDict[int, MarkerTruthOut] = OrderedDict()
        self._poses: OrderedDict[int, PoseFrame] = OrderedDict()
        self.e2e_ns: list[int] = []
        self.bridge_ns: list[int] = []
        self.wire_ns: list[tuple[int, int]] = []
        self.relabel: list[bool] = []
        self.correct: list[bool] = []
        self.states: dict[str, int] = {}
        self.received = 0
        self.last: PoseFrame | None = None
        self.first_arrival_ns = 0
        self._subs = [
            session.declare_subscriber(markers_key(source_id), self._on_markers),
            session.declare_subscriber(truth_key(source_id), self._on_truth),
            session.declare_subscriber(poses_key(source_id), self._on_poses),
        ]

    def close(self) -> None:
        """Stop listening."""
        for s in self._subs:
            s.undeclare()
        self._subs = []

    def reset(self) -> None:
        """Forget what was counted (e.g. between the rates of a sweep)."""
        with self._lock:
            self.e2e_ns, self.bridge_ns, self.relabel, self.correct = [], [], [], []
            self.wire_ns = []
            self.states, self.received = {}, 0
            self._points.clear()
            self._truth.clear()
            self._poses.clear()

    @staticmethod
    def _remember(store: OrderedDict, key: int, value: object) -> None:
        store[key] = value
        while len(store) > _KEEP:
            store.popitem(last=False)

    def _on_markers(self, sample: zenoh.Sample) -> None:
        try:
            raw = decode_marker_frame(sample.payload.to_bytes())
        except MalformedFrame:
            return
        with self._lock:
            self._remember(self._points, raw.frame_number, raw.points_mm)
        self._score(raw.frame_number)

    def _on_truth(self, sample: zenoh.Sample) -> None:
        try:
            truth = decode_truth(sample.payload.to_bytes())
        except MalformedFrame:
            return
        with self._lock:
            self._remember(self._truth, truth.frame_number, truth)
        self._score(truth.frame_number)

    def _on_poses(self, sample: zenoh.Sample) -> None:
        now = time.time_ns()
        try:
            frame = decode_pose_frame(sample.payload.to_bytes())
        except MalformedFrame:
            return
        relabel = any(h.state != "tracked" for h in frame.hands)
        with self._lock:
            if not self.received:
                self.first_arrival_ns = now
            self.received += 1
            self.last = frame
            self.e2e_ns.append(now - frame.sent_timestamp_ns)
            self.bridge_ns.append(frame.bridge_publish_ns - frame.bridge_receive_ns)
            self.wire_ns.append((frame.bridge_receive_ns - frame.sent_timestamp_ns,
                                 now - frame.bridge_publish_ns))
            self.relabel.append(relabel)
            for h in frame.hands:
                self.states[h.state] = self.states.get(h.state, 0) + 1
            self._remember(self._poses, frame.frame_number, frame)
        self._score(frame.frame_number)

    def _score(self, frame_number: int) -> None:
        """Score a frame once its points, truth and poses have all arrived (in any order)."""
        with self._lock:
            if not (frame_number in self._poses and frame_number in self._points
                    and frame_number in self._truth):
                return
            frame = self._poses.pop(frame_number)
            pts = self._points.pop(frame_number)
            truth = self._truth.pop(frame_number)
        if len(truth.labels) == len(pts):
            ok = frame_correct(pts, truth, frame)
            with self._lock:
                self.correct.append(ok)

    def per_frame(self) -> dict[str, list]:
        """The pose frames so far in arrival order: ``e2e_ms``, ``bridge_ms``, ``wire_in_ms``
        (publisher to bridge), ``wire_out_ms`` (bridge to here) and ``cnn`` (True where some
        hand was not tracked).
        """
        with self._lock:
            return {"e2e_ms": [t * 1e-6 for t in self.e2e_ns],
                    "bridge_ms": [t * 1e-6 for t in self.bridge_ns],
                    "wire_in_ms": [w[0] * 1e-6 for w in self.wire_ns],
                    "wire_out_ms": [w[1] * 1e-6 for w in self.wire_ns],
                    "cnn": list(self.relabel)}

    def mark(self) -> Mark:
        """Where the counts stand now, for ``summary(since=...)`` (a soak's intervals)."""
        with self._lock:
            return Mark(len(self.e2e_ns), len(self.correct), dict(self.states))

    def summary(self, since: Mark | None = None, until: Mark | None = None) -> MonitorSummary:
        """Counts and percentiles so far, or of the frames between two ``mark``s (a frame is
        counted where its pose arrived, scored where its last part did).
        """
        start = since or Mark(0, 0, {})
        with self._lock:
            end = until or Mark(len(self.e2e_ns), len(self.correct), dict(self.states))
            got = slice(start.received, end.received)
            e2e = np.array(self.e2e_ns[got], dtype=float) * 1e-6
            bridge = np.array(self.bridge_ns[got], dtype=float) * 1e-6
            rel = np.array(self.relabel[got], dtype=bool)
            wire = np.array(self.wire_ns[got], dtype=float).reshape(-1, 2) * 1e-6
            correct = self.correct[start.scored:end.scored]
            states = {k: n - start.states.get(k, 0) for k, n in end.states.items()
                      if n > start.states.get(k, 0)}
            received = len(e2e)

        def pct(a: np.ndarray, q: float) -> float:
            return float(np.percentile(a, q)) if len(a) else float("nan")

        return MonitorSummary(
            frames_received=received,
            frames_scored=len(correct),
            frames_correct=int(sum(correct)),
            frame_label_accuracy=float(np.mean(correct)) if correct else float("nan"),
            e2e_ms_p50=pct(e2e, 50),
            e2e_ms_p99=pct(e2e, 99),
            e2e_ms_p99_tracking=pct(e2e[~rel], 99) if len(rel) else float("nan"),
            bridge_ms_p50_tracking=pct(bridge[~rel], 50) if len(rel) else float("nan"),
            bridge_ms_p50_relabel=pct(bridge[rel], 50) if len(rel) else float("nan"),
            bridge_ms_p99=pct(bridge, 99),
            bridge_ms_mean=float(bridge.mean()) if len(bridge) else float("nan"),
            wire_in_ms_p50=pct(wire[:, 0], 50),
            wire_out_ms_p50=pct(wire[:, 1], 50),
            frames_tracking=int((~rel).sum()),
            frames_relabel=int(rel.sum()),
            states=states,
        )
