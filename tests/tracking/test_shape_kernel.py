"""The compiled shape arithmetic (bridge/tracking/_shape_kernel.cpp): built, and the Python's
to the last bit, alone and inside the tracker on the shipped han2018 User 4 recording.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from bridge.errors import TrackerConfigError
from bridge.tracking import hands, tracker
from bridge.tracking.tracker import HandTracker, TrackerConfig
from tests.conftest import require_kernel

kernel = tracker._shape_kernel
needs_kernel = pytest.mark.skipif(kernel is None, reason="bridge.tracking._shape_kernel not built")


def test_the_kernel_is_built_by_the_install():
    # pip install builds it (setup.py); without it about 0.36 ms more a two-hand frame
    require_kernel(kernel is not None,
                   "bridge.tracking._shape_kernel is missing: reinstall with a C++17 compiler "
                   "(pip install -e .); the tracker's shape arithmetic runs in Python")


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


def _python_tracker() -> HandTracker:
    return HandTracker(lambda *a, **k: None, "right", 19, TrackerConfig(backend="python"))


def _moving(demo_frames, frame: int, hidden: list[int]) -> HandTracker:
    """A Python tracker that carried frames frame-1 and frame (labels hidden: unseen)."""
    t = _python_tracker()
    for k in (frame - 1, frame):
        markers = demo_frames["right"][k].copy()
        markers[hidden] = np.nan
        seen = np.flatnonzero(np.isfinite(markers[:, 0]))
        t._accept(markers[seen], k * 8_333_333, seen, "tracked", "tracking", 0, 0, None)
    return t


@needs_kernel
def test_gated_match_is_scipys_where_it_answers(demo_frames):
    gate2 = TrackerConfig().gate_mm ** 2
    answered = 0
    for seed in range(20):
        rng = np.random.default_rng(seed)
        t = _moving(demo_frames, 40 + seed, list(rng.choice(19, seed % 4, replace=False)))
        now = (41 + seed) * 8_333_333
        pts = demo_frames["right"][41 + seed][rng.permutation(19)[: 19 - seed % 3]]
        if seed % 5 == 0:  # a ghost next to a marker
            pts = np.vstack([pts, pts[0] + rng.normal(0.0, 3.0, 3)])
        rows = t.tracked.nonzero()[0]
        want_cost = tracker._sq_dist(t.predict(now)[rows], pts)
        gated = np.where(want_cost <= gate2, want_cost, tracker._BIG)
        want_r, want_c = linear_sum_assignment(np.hstack([gated, tracker._missing(len(rows),
                                                                                  gate2)]))
        keep = want_c < len(pts)
        dt = (now - t._t_ns) * 1e-9 * t.config.velocity_gain  # the tracker's damped step
        got = kernel.gated_match(t._pos, t._vel, dt, pts, gate2)
        np.testing.assert_array_equal(got.rows, rows)
        np.testing.assert_array_equal(got.cost, want_cost)
        if got.unique:
            answered += 1
            np.testing.assert_array_equal(got.r, want_r[keep])
            np.testing.assert_array_equal(got.c, want_c[keep])
    # the kernel answered for the clean frames, scipy where points were missing or a ghost
    # sat next to a marker (in the demo replay the kernel answers 96 % of the hands' frames)
    assert 5 <= answered < 20


@needs_kernel
def test_gated_match_leaves_ties_and_shared_points_to_scipy():
    pos = np.array([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [np.nan, np.nan, np.nan]])
    vel = np.zeros((3, 3))
    shared = kernel.gated_match(pos, vel, 0.01, np.array([[5.0, 1.0, 0.0]]), 400.0)
    assert not shared.unique and shared.r.size == shared.c.size == 0
    np.testing.assert_array_equal(shared.rows, [0, 1])
    tie = kernel.gated_match(pos[:1], vel[:1], 0.01, np.array([[1.0, 0, 0], [-1.0, 0, 0]]),
                             400.0)
    assert not tie.unique
    moved = kernel.gated_match(pos[:2], np.array([[100.0, 0, 0], [0, 0, 0]]), 0.1,
                               np.array([[10.5, 0, 0], [30.0, 0, 0]]), 16.0)
    # label 0 predicted at x = 10 shares nothing: label 1's cheapest is the same point
    assert not moved.unique
    far = kernel.gated_match(pos[:1], vel[:1], 0.0, np.array([[30.0, 0, 0]]), 400.0)
    assert far.unique and far.r.size == 0  # beyond the gate: unmatched
    with pytest.raises(ValueError, match=r"\(M, 3\)"):
        kernel.gated_match(pos[:, :2], vel, 0.0, pos, 1.0)


@needs_kernel
def test_a_gate_beyond_the_unmatched_cost_leaves_the_match_to_scipy():
    # gate2 >= _BIG: a point in the gate costs as much as an unmatched label's own column, so
    # the kernel's obvious answer need not be scipy's; the tracker asks scipy
    pos = np.array([[0.0, 0.0, 0.0], [1e7, 0.0, 0.0], [np.nan, np.nan, np.nan]])
    pts = np.array([[2e6, 0.0, 0.0], [1e7 + 1.0, 0.0, 0.0]])
    for gate_mm in (1e6, 1e7):
        t = HandTracker(lambda *a, **k: None, "right", 3,
                        TrackerConfig(backend="compiled", gate_mm=gate_mm))
        t._pos, t._t_ns = pos.copy(), 0
        gate2 = gate_mm * gate_mm
        assert kernel.gated_match(t._pos, t._vel, 0.0, pts, gate2).unique  # but not scipy's
        cost = tracker._sq_dist(pos[:2], pts)
        r, c = linear_sum_assignment(np.hstack([np.where(cost <= gate2, cost, tracker._BIG),
                                                tracker._missing(2, gate2)]))
        _, _, got_r, got_c = t._gated_match(pts, 0, gate2)
        np.testing.assert_array_equal(got_r, r[c < 2])
        np.testing.assert_array_equal(got_c, c[c < 2])


@needs_kernel
def test_carry_shape_is_the_pythons_shape_stage(demo_frames):
    cfg = TrackerConfig()
    gate2 = cfg.gate_mm**2
    t = _python_tracker()
    for k in range(60):
        markers = demo_frames["right"][k]
        t._accept(markers, k * 8_333_333, np.arange(19), "tracked", "tracking", 0, 0, None)
    w_all, mu_all = t._shape.weights(cfg.shape_min_frames, cfg.shape_std_range_mm), t._shape.mean
    changed = released = 0
    for seed in range(16):
        rng = np.random.default_rng(seed)
        pts = demo_frames["right"][70 + seed][rng.permutation(19)]
        if seed % 2:  # ghosts near markers: the unmatched search's case
            pts = np.vstack([pts, pts[:2] + rng.normal(0.0, 4.0, (2, 3))])
        rows = np.sort(rng.choice(19, 19 - seed % 4, replace=False))  # labels carried
        pred = demo_frames["right"][70 + seed][rows] + rng.normal(0.0, 5.0, (len(rows), 3))
        if seed % 3 == 0:  # a marker 12 mm off its place: the z-score test doubts it
            pts[0] += 12.0 / np.sqrt(3.0)
        cost = tracker._sq_dist(pred, pts)
        r, c = linear_sum_assignment(np.where(cost <= gate2, cost, tracker._BIG))
        for a, b in rng.choice(len(r), (2, 2), replace=False):  # two swaps to undo
            c[a], c[b] = c[b], c[a]
        want_released = tracker._unlabeled(len(pts))
        want_r, want_c = t._shape_stage(w_all, mu_all, rows, r, c, pts, cost, gate2,
                                        want_released)
        got_r, got_c, got_released = kernel.carry_shape(
            w_all, mu_all, rows, r, c, pts, cost, gate2, cfg.swap_margin_mm2,
            cfg.shape_weight_mm2, cfg.suspect_z2)
        np.testing.assert_array_equal(got_r, want_r)
        np.testing.assert_array_equal(got_c, want_c)
        np.testing.assert_array_equal(got_released, want_released)
        changed += dict(zip(want_r.tolist(), want_c.tolist())) != dict(zip(r.tolist(),
                                                                           c.tolist()))
        released += int((want_released >= 0).sum())
    assert changed >= 8 and released >= 1  # the searches moved points and the test doubted
    with pytest.raises(ValueError, match="out of range"):
        kernel.carry_shape(w_all, mu_all, rows, r, c + 30, pts, cost, gate2, 1.0, 1.0, 1.0)


@needs_kernel
def test_markers_and_motion_are_the_pythons(demo_frames):
    rng = np.random.default_rng(5)
    pts = demo_frames["right"][70][rng.permutation(19)]
    py = _moving(demo_frames, 80, [3, 7])
    labels = rng.permutation(np.r_[np.arange(17), -1, 5])  # one point unlabeled, 5 twice
    np.testing.assert_array_equal(kernel.markers_of(labels, pts, 19), py._markers(labels, pts))
    with pytest.raises(ValueError, match="beyond the marker set"):
        kernel.markers_of(labels + 3, pts, 19)

    compiled = _moving(demo_frames, 80, [3, 7])
    compiled._compiled = True
    for k, hide in ((81, [2]), (81, [2]), (84, [])):  # the second: no time passed
        markers = demo_frames["right"][k].copy()
        markers[hide] = np.nan
        seen = np.flatnonzero(np.isfinite(markers[:, 0]))
        for t in (py, compiled):
            t._accept(markers[seen], k * 8_333_333, seen, "tracked", "tracking", 0, 0, None)
        for name in ("_pos", "_vel", "_last_seen"):
            np.testing.assert_array_equal(getattr(compiled, name), getattr(py, name),
                                          err_msg=name)


@needs_kernel
def test_nearest_sets_is_the_pythons(demo_frames, monkeypatch):
    rng = np.random.default_rng(9)
    left, right = demo_frames["left"][10].copy(), demo_frames["right"][10].copy()
    right[[2, 5]] = np.nan  # not carried, never seen: left out
    right[7, 1] = np.inf
    cloud = np.vstack([left, right[np.isfinite(right).all(axis=1)]])
    cloud = cloud[rng.permutation(len(cloud))]
    cases = [(cloud, [left, right]), (cloud, [right, left]), (cloud[:3], [right]),
             (cloud, [np.full((19, 3), np.nan), right]), (cloud[:0], [left, right]),
             (cloud, []), (cloud, [left[:0]])]
    compiled = [hands._nearest(p, a) for p, a in cases]
    monkeypatch.setattr(hands, "_shape_kernel", None)
    python = [hands._nearest(p, a) for p, a in cases]
    for (w_c, d_c, t_c), (w_p, d_p, t_p) in zip(compiled, python, strict=True):
        np.testing.assert_array_equal(w_c, w_p)
        np.testing.assert_array_equal(d_c, d_p)
        assert len(t_c) == len(t_p)
        for a, b in zip(t_c, t_p, strict=True):
            np.testing.assert_array_equal(a, b)
    which, _, to_points = compiled[0]
    assert set(which.tolist()) == {0, 1} and [len(t) for t in to_points] == [19, 16]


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
