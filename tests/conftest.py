"""Shared fixtures: demo recording, a labeler answering from ground truth, a free port.

The demo recording is han2018 User 4 (see bridge/data/README.md).
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from bridge.markerset import default_markerset
from bridge.recordings import load_recording
from bridge.recordings import write_trc as write_trc_file


def require_kernel(built: bool, message: str) -> None:
    """A compiled kernel's install test: skip with message when it was not built (it is
    optional: no compiler, the Python arithmetic), fail under HANDBRIDGE_REQUIRE_KERNEL=1
    (CI, .ci/run, insists).
    """
    if built:
        return
    if os.environ.get("HANDBRIDGE_REQUIRE_KERNEL") == "1":
        pytest.fail(message)
    pytest.skip(message)


def demo_path(side: str) -> Path:
    """The shipped demo recording of one hand (300 frames, 120 Hz, mm)."""
    return Path(str(resources.files("bridge").joinpath(f"data/demo_{side}.trc")))


@pytest.fixture(scope="session")
def markerset():
    return default_markerset()


@pytest.fixture(scope="session")
def demo_frames(markerset) -> dict[str, np.ndarray]:
    """{"left", "right"}: (300, 19, 3) mm in marker-set order."""
    return {s: load_recording(demo_path(s)).in_markerset(markerset) for s in ("left", "right")}


class TruthLabeler:
    """A labeler for tests: labels every point from the ground truth the test sets first.

    ``truth`` (N,) int is the true marker index of each point of the next call (-1: ghost).
    Known labels are kept, as the real labeler does. ``wrong`` (optional callable) may corrupt
    the answer: wrong(labels, method) -> labels. Every call is recorded in ``calls`` as
    (method, side, known copy or None). With ``points`` (N, 3) set too, a call may pass a
    subset of them: each point's truth is that of the same point in ``points``.
    """

    def __init__(self) -> None:
        self.truth = np.empty(0, dtype=np.int64)
        self.points: np.ndarray | None = None
        self.calls: list[tuple[str, str, np.ndarray | None]] = []
        self.wrong = None

    def label(self, points_mm, *, method, side, known=None):
        truth = self.truth
        if self.points is not None and len(points_mm) != len(truth):
            same = (np.asarray(points_mm)[:, None, :] == self.points[None]).all(axis=2)
            assert same.any(axis=1).all(), "a point that is not in this frame's points"
            truth = truth[same.argmax(axis=1)]
        assert len(points_mm) == len(truth), "set truth for this frame first"
        self.calls.append((method, side, None if known is None else np.array(known)))
        labels = truth.copy()
        if known is not None:
            keep = known >= 0
            labels[keep] = known[keep]
            taken = set(known[keep].tolist())
            labels[~keep & np.isin(labels, list(taken))] = -1
        if self.wrong is not None:
            labels = self.wrong(labels, method)
        return _Result(labels, method)


class _Result:
    def __init__(self, labels, method):
        self.labels, self.method, self.cost_mm2 = labels, method, 0.0


@pytest.fixture
def truth_labeler() -> TruthLabeler:
    return TruthLabeler()


@pytest.fixture
def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago."""
    from bridge.zenoh_config import free_tcp_port

    return free_tcp_port()


class ReferenceLabeler:
    """A labeler for wire-level tests: the label of the nearest reference marker.

    Reference frames (F, M, 3) mm per side are the frames the test replays unchanged; a point
    farther than 0.5 mm from every reference marker is a ghost (-1). Known labels are kept.
    """

    def __init__(self, frames_by_side: dict[str, np.ndarray]) -> None:
        from scipy.spatial import cKDTree

        self.trees = {}
        for side, frames in frames_by_side.items():
            m = frames.shape[1]
            flat = frames.reshape(-1, 3)
            ok = np.isfinite(flat[:, 0])
            self.trees[side] = (cKDTree(flat[ok]), np.tile(np.arange(m), len(frames))[ok])
        self.calls = 0

    def label(self, points_mm, *, method="palmp", side="right", known=None):
        self.calls += 1
        tree, labels = self.trees[side]
        dist, idx = tree.query(np.asarray(points_mm, dtype=float))
        out = np.where(dist < 0.5, labels[idx], -1)
        if known is not None:
            keep = known >= 0
            out[~keep & np.isin(out, known[keep])] = -1
            out[keep] = known[keep]
        return _Result(out, method)


@pytest.fixture
def reference_labeler(demo_frames) -> ReferenceLabeler:
    return ReferenceLabeler(demo_frames)


@pytest.fixture
def write_trc():
    """A writer of 120 Hz TRC files in mm: (path, frames (F, M, 3) mm, marker names)."""
    return lambda path, x, names: write_trc_file(path, x, names, 120.0)
