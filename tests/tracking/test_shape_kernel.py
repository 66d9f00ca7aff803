"""The compiled shape arithmetic (bridge/tracking/_shape_kernel.cpp): built, and the Python's
to the last bit, alone and inside the tracker on the shipped han2018 User 4 recording.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

from bridge.errors import TrackerConfigError
from bridge.tracking import tracker
from bridge.tracking.tracker import HandTracker, TrackerConfig

kernel = tracker._shape_kernel
needs_kernel = pytest.mark.skipif(kernel is None, reason="bridge.tracking._shape_kernel not built")


def test_the_kernel_is_built_by_the_install():
    # pip install builds it (setup.py); it is optional (no compiler: the Python arithmetic,
    # about 0.28 ms more a two-hand frame on the development VM), so only CI (.ci/run) insists
    if kernel is None:
        message = ("bridge.tracking._shape_kernel is missing: reinstall with a C++17 compiler "
                   "(pip install -e .); the tracker's shape arithmetic runs in Python")
        if os.environ.get("HANDBRIDGE_REQUIRE_KERNEL") == "1":
            pytest.fail(message)
        pytest.skip(message)


def _frames(demo_frames, n: int, seed: int) -> np.ndarray:
    """The first n frames of the right hand, a few markers hidden (NaN) in some of them."""
    rng = np.random.default_rng(seed)
    frames = demo_frames["right"][:n].copy()
    for f in frames[::3]:
        f[rng.choice(19, rng.integers(1, 4), replace=False)] = np.nan
    return frames


@needs_kernel
def test_shape_update_is_the_pythons(demo_frames):
    python, compiled = tracker._ShapeStats(19, 60), tracker._ShapeStats(19, 60, compiled=True)
    for f in _frames(demo_frames, 120, 0):
        python.update(f)
        compiled.update(f)
    for name in ("count", "mean", "var"):
        np.testing.assert_array_equal(getattr(compiled, name), getattr(python, name),
                                      err_msg=name)
    assert python.count[~np.eye(19, dtype=bool)].min() > 60  # every pair seen, often


@needs_kernel
def test_shape_z2_is_the_pythons(demo_frames):
    stats = tracker._ShapeStats(19, 60)
    for f in demo_frames["right"][:80]:
        stats.update(f)
    w = stats.weights(5, (2.0, 6.0))
    for f in demo_frames["right"][80:120]:
        d = tracker._pairwise(f)
        np.testing.assert_array_equal(kernel.shape_z2(w, stats.mean, d),
                                      tracker._shape_z2(w, stats.mean, d))
    zero = np.zeros_like(w)  # no weights: 0, not NaN
    np.testing.assert_array_equal(kernel.shape_z2(zero, stats.mean, d), np.zeros(19))


@needs_kernel
def test_swap_search_is_the_pythons(demo_frames):
    stats = tracker._ShapeStats(19, 60)
    for f in demo_frames["right"][:80]:
        stats.update(f)
    w, mu = stats.weights(5, (2.0, 6.0)), stats.mean
    cfg = TrackerConfig()
    gate2 = cfg.gate_mm**2
    py_tracker = HandTracker(lambda *a, **k: None, "right", 19, TrackerConfig(backend="python"))
    swapped = 0
    for seed in range(12):
        rng = np.random.default_rng(seed)
        pts = demo_frames["right"][100 + seed]
        # predictions a little off, two or three labels' points exchanged: swaps to undo
        pred = pts + rng.normal(0.0, 4.0, pts.shape)
        cols = np.arange(19)
        for a, b in rng.choice(19, (int(rng.integers(2, 4)), 2), replace=False):
            cols[a], cols[b] = cols[b], cols[a]
        cost_rows = tracker._sq_dist(pred, pts)
        d = tracker._pairwise(pts[cols])
        want_cols, want_d = py_tracker._swap_search(w, mu, cols, d, cost_rows, gate2)
        got_cols, got_d = kernel.swap_search(w, mu, cols, d, cost_rows, gate2,
                                             cfg.swap_margin_mm2, cfg.shape_weight_mm2)
        np.testing.assert_array_equal(got_cols, want_cols)
        np.testing.assert_array_equal(got_d, want_d)
        swapped += want_cols.tolist() != cols.tolist()
    assert swapped >= 6  # the search did swap, not only stop at once


@needs_kernel
def test_the_tracker_labels_alike_with_either_backend(truth_labeler, demo_frames):
    def run(backend: str) -> list[tuple[list[int], str]]:
        rng = np.random.default_rng(3)
        t = HandTracker(truth_labeler.label, "right", 19, TrackerConfig(backend=backend))
        out = []
        for k, frame in enumerate(_frames(demo_frames, 300, 1)):
            vis = np.flatnonzero(np.isfinite(frame[:, 0]))
            order = rng.permutation(len(vis))
            pts, truth = frame[vis][order], vis[order]
            truth_labeler.truth, truth_labeler.points = truth, pts
            res = t.update(pts, k * 8_333_333)
            out.append((res.labels.tolist(), res.state))
        return out

    assert run("compiled") == run("python")


def test_backend_is_checked(monkeypatch):
    with pytest.raises(TrackerConfigError, match="backend must be one of"):
        TrackerConfig(backend="gpu")
    monkeypatch.setattr(tracker, "_shape_kernel", None)
    with pytest.raises(TrackerConfigError, match="was not built"):
        TrackerConfig(backend="compiled")
    assert not HandTracker(lambda *a, **k: None, "right", 19)._compiled  # auto: Python
