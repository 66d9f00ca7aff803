"""HandTracker on the shipped han2018 User 4 recording, with a labeler that answers from truth."""

from __future__ import annotations

import re

import numpy as np
import pytest

from bridge.errors import TrackerConfigError
from bridge.markerset import default_markerset
from bridge.tracking.tracker import HandTracker, TrackerConfig, _median_rows

DT_NS = 8_333_333  # 120 Hz


def cloud(frame, rng, ghosts=None):
    """Shuffled finite points of a (19, 3) frame plus ghosts; returns (points, truth)."""
    ghosts = np.empty((0, 3)) if ghosts is None else ghosts
    vis = np.flatnonzero(np.isfinite(frame[:, 0]))
    pts = np.concatenate([frame[vis], ghosts])
    truth = np.concatenate([vis, np.full(len(ghosts), -1)])
    order = rng.permutation(len(pts))
    return pts[order], truth[order]


def run(tracker, labeler, frames, rng, ghosts=None, t0=0):
    """Track frames; returns (fraction of frames with every point right, results)."""
    good, results = 0, []
    for f, frame in enumerate(frames):
        g = ghosts[f] if ghosts is not None else np.empty((0, 3))
        pts, truth = cloud(frame, rng, g)
        labeler.truth, labeler.points = truth, pts
        res = tracker.update(pts, t0 + f * DT_NS)
        good += bool(np.array_equal(res.labels, truth))
        results.append(res)
    return good / len(frames), results


def test_clean_recording_is_tracked_after_one_relabel(truth_labeler, demo_frames):
    tracker = HandTracker(truth_labeler.label, "right", 19)
    acc, results = run(tracker, truth_labeler, demo_frames["right"], np.random.default_rng(0))
    assert results[0].state == "relabeled" and results[0].relabeled == 19
    assert truth_labeler.calls[0][2] is None  # the first frame is a full relabel
    tracked = sum(r.state == "tracked" and r.cnn_calls == 0 for r in results)
    assert tracked >= 0.95 * len(results)
    assert acc >= 0.99


def test_learnt_shape_fixes_swaps_that_prediction_alone_makes(truth_labeler, demo_frames):
    def swaps(config):
        # a labeler that cannot fix anything: only tracking decides the labels after frame 0
        tracker = HandTracker(truth_labeler.label, "right", 19, config)
        _, results = run(tracker, truth_labeler, demo_frames["right"], np.random.default_rng(1))
        return results

    def errors(results):
        truth = demo_frames["right"]
        return sum(
            not np.allclose(np.nan_to_num(r.markers_mm), np.nan_to_num(t)) for r, t in
            zip(results, truth, strict=True)
        )

    plain = errors(swaps(TrackerConfig(shape_weight_mm2=0.0, suspect_z2=0.0)))
    shaped = errors(swaps(TrackerConfig()))
    assert shaped < plain


def test_reappearing_markers_go_to_the_labeler_with_the_tracked_labels_known(
    truth_labeler, demo_frames
):
    frames = demo_frames["right"][:60].copy()
    frames[20:30, [3, 6, 9]] = np.nan  # three fingertips occluded for 10 frames
    tracker = HandTracker(truth_labeler.label, "right", 19)
    acc, results = run(tracker, truth_labeler, frames, np.random.default_rng(2))
    assert acc == 1.0
    assert [r.state for r in results[20:30]] == ["tracked"] * 10
    back = results[30]
    assert back.state == "relabeled" and back.relabeled == 3 and back.cnn_calls == 1
    method, side, known = truth_labeler.calls[-1]
    assert (method, side) == ("palmp", "right")
    assert known is not None and (known >= 0).sum() == 16  # the carried labels were passed
    assert set(range(19)) - set(known[known >= 0].tolist()) == {3, 6, 9}


def test_empty_frame_loses_the_hand_and_the_next_frame_is_a_full_relabel(
    truth_labeler, demo_frames
):
    frames = demo_frames["right"][:20].copy()
    frames[10] = np.nan
    tracker = HandTracker(truth_labeler.label, "right", 19)
    _, results = run(tracker, truth_labeler, frames, np.random.default_rng(3))
    assert results[10].state == "lost" and len(results[10].labels) == 0
    assert results[11].state == "relabeled" and results[11].relabeled == 19
    assert truth_labeler.calls[-1][2] is None


def test_too_few_carried_labels_is_a_full_relabel(truth_labeler, demo_frames):
    frames = demo_frames["right"][:12].copy()
    frames[10, 4:] = np.nan  # 4 markers left: fewer than min_tracked = 5
    tracker = HandTracker(truth_labeler.label, "right", 19)
    _, results = run(tracker, truth_labeler, frames, np.random.default_rng(4))
    assert truth_labeler.calls[-2][2] is None and results[10].state == "relabeled"


def test_a_time_gap_is_a_full_relabel(truth_labeler, demo_frames):
    tracker = HandTracker(truth_labeler.label, "right", 19, TrackerConfig(max_gap_s=0.1))
    frames = demo_frames["right"]
    rng = np.random.default_rng(5)
    run(tracker, truth_labeler, frames[:5], rng)
    n = len(truth_labeler.calls)
    run(tracker, truth_labeler, frames[5:6], rng, t0=int(0.5e9))
    assert len(truth_labeler.calls) == n + 1 and truth_labeler.calls[-1][2] is None


def test_a_label_only_the_shape_doubts_goes_to_the_check_not_to_the_cnn(truth_labeler,
                                                                        demo_frames):
    frames = demo_frames["right"][:30].copy()
    frames[25, 15] += [12.0, 0.0, 0.0]  # PinkyTip off the learnt shape, still in the gate
    tracker = HandTracker(truth_labeler.label, "right", 19)
    acc, results = run(tracker, truth_labeler, frames, np.random.default_rng(22))
    assert acc == 1.0
    assert results[25].state == "tracked" and results[25].cnn_calls == 0


def ghost_in_place_of(marker, frames):
    """frames[:26] with `marker` hidden in the last one and a ghost 12 mm from it; the ghosts
    of each frame; a check that rejects the marker's label on the ghost (the IK cannot reach
    it there).
    """
    frames = frames[:26].copy()
    ghost = frames[25, marker] + [12.0, 0.0, 0.0]
    frames[25, marker] = np.nan
    ghosts = [np.empty((0, 3))] * 25 + [ghost[None]]

    def check(markers):
        return not np.allclose(markers[marker], ghost), 1.0, None

    return frames, ghosts, check


def test_a_doubted_label_the_check_rejects_is_relabeled_in_one_cnn_call(truth_labeler,
                                                                        demo_frames):
    frames, ghosts, check = ghost_in_place_of(15, demo_frames["right"])  # PinkyTip
    tracker = HandTracker(truth_labeler.label, "right", 19, check=check, anchors=(16, 17, 18))
    acc, results = run(tracker, truth_labeler, frames, np.random.default_rng(23), ghosts=ghosts)
    assert acc == 1.0  # the ghost unlabeled, every sure label kept
    assert results[25].state == "relabeled" and results[25].cnn_calls == 1
    assert results[25].relabeled == 0  # no point got a new label
    method, _, known = truth_labeler.calls[-1]
    assert sorted(known[known >= 0].tolist()) == [16, 17, 18]  # one anchored relabel


def test_a_doubted_anchor_is_not_kept_for_the_relabel(truth_labeler, demo_frames):
    frames, ghosts, check = ghost_in_place_of(17, demo_frames["right"])  # a triad marker
    tracker = HandTracker(truth_labeler.label, "right", 19, check=check, anchors=(16, 17, 18))
    acc, results = run(tracker, truth_labeler, frames, np.random.default_rng(24), ghosts=ghosts)
    assert acc == 1.0 and results[25].cnn_calls == 1
    _, _, known = truth_labeler.calls[-1]
    assert sorted(known[known >= 0].tolist()) == [16, 18]


def test_timestamps_going_backwards_predict_the_last_positions(truth_labeler, demo_frames):
    tracker = HandTracker(truth_labeler.label, "right", 19)
    frames = demo_frames["right"]
    rng = np.random.default_rng(6)
    run(tracker, truth_labeler, frames[:5], rng, t0=10 * DT_NS)
    last = tracker.predict(10**9)
    np.testing.assert_allclose(tracker.predict(0), tracker._pos)  # no extrapolation backwards
    assert np.isfinite(last).all()
    pts, truth = cloud(frames[5], rng)
    truth_labeler.truth = truth
    res = tracker.update(pts, 3 * DT_NS)  # earlier than the last frame
    assert np.array_equal(res.labels, truth)


def test_failed_check_relabels_then_retries_with_multi(truth_labeler, demo_frames):
    verdicts = iter([True] * 5 + [False, False, True])
    tracker = HandTracker(truth_labeler.label, "right", 19,
                          check=lambda markers: (next(verdicts), 1.0, "ik"))
    rng = np.random.default_rng(7)
    run(tracker, truth_labeler, demo_frames["right"][:5], rng)
    # frame 5: tracking rejected, palmp from scratch (wrong here) rejected, multi accepted
    truth_labeler.wrong = lambda labels, method: np.roll(labels, 1) if method == "multi" else \
        labels[::-1].copy()
    _, results = run(tracker, truth_labeler, demo_frames["right"][5:6], rng, t0=5 * DT_NS)
    assert [(m, k is None) for m, _, k in truth_labeler.calls[-2:]] == [
        ("palmp", True), ("multi", True)]
    assert results[0].state == "relabeled" and results[0].method == "multi"
    assert results[0].check == "ik" and results[0].cnn_calls == 2


def test_no_multi_retry_when_palmp_already_answered_with_multi(truth_labeler, demo_frames):
    class FellBack:  # PalmP without a triad answers with Multi's vote, as the Labeler does
        def __init__(self, result):
            self.labels, self.cost_mm2, self.method = result.labels, result.cost_mm2, "multi"

    def label(points_mm, **kwargs):
        return FellBack(truth_labeler.label(points_mm, **kwargs))

    tracker = HandTracker(label, "right", 19, TrackerConfig(scratch_method=None),
                          check=lambda markers: (False, 1.0, None))
    run(tracker, truth_labeler, demo_frames["right"][:1], np.random.default_rng(9))
    assert [m for m, _, _ in truth_labeler.calls] == ["palmp"]  # rejected, and no second Multi


def test_a_relabel_from_scratch_keeps_the_scratch_methods_labeling_when_it_passes(
        truth_labeler, demo_frames):
    tracker = HandTracker(truth_labeler.label, "right", 19, check=lambda m: (True, 1.0, None))
    _, (res,) = run(tracker, truth_labeler, demo_frames["right"][:1], np.random.default_rng(9))
    assert [m for m, _, _ in truth_labeler.calls] == ["pca"]  # the default scratch_method
    assert res.state == "relabeled" and res.method == "pca" and res.cnn_calls == 1


def test_a_rejected_scratch_labeling_is_followed_by_palmp_and_multi_outside_the_cap(
        truth_labeler, demo_frames):
    tracker = HandTracker(truth_labeler.label, "right", 19, TrackerConfig(max_cnn_calls=2),
                          check=lambda m: (False, 1.0, None))
    _, (res,) = run(tracker, truth_labeler, demo_frames["right"][:1], np.random.default_rng(9))
    assert [m for m, _, _ in truth_labeler.calls] == ["pca", "palmp", "multi"]
    assert res.state == "implausible" and res.cnn_calls == 3


def test_a_hand_behind_sheds_the_multi_retry(truth_labeler, demo_frames):
    tracker = HandTracker(truth_labeler.label, "right", 19, TrackerConfig(max_cnn_calls=2),
                          check=lambda m: (False, 1.0, None))
    tracker.behind = True  # other frames wait: the cap is max_cnn_calls_behind (1)
    _, (res,) = run(tracker, truth_labeler, demo_frames["right"][:1], np.random.default_rng(9))
    assert [m for m, _, _ in truth_labeler.calls] == ["pca", "palmp"]  # no Multi
    assert res.state == "implausible" and res.cnn_calls == 2


def test_every_labeling_implausible_resets_the_track(truth_labeler, demo_frames):
    tracker = HandTracker(truth_labeler.label, "right", 19, check=lambda m: (False, 1.0, None))
    _, results = run(tracker, truth_labeler, demo_frames["right"][:2],
                     np.random.default_rng(8))
    assert [r.state for r in results] == ["implausible", "implausible"]
    assert not tracker.is_tracking
    assert all(k is None for _, _, k in truth_labeler.calls)  # never tracked: always full


def test_a_static_ghost_is_not_sent_to_the_labeler_every_frame(truth_labeler, demo_frames):
    frames = demo_frames["right"][:40]
    ghost = np.array([[500.0, 500.0, 500.0]])
    tracker = HandTracker(truth_labeler.label, "right", 19,
                          TrackerConfig(ghost_recheck_frames=30))
    acc, results = run(tracker, truth_labeler, frames, np.random.default_rng(9),
                       ghosts=[ghost] * len(frames))
    assert acc == 1.0
    calls = [i for i, r in enumerate(results) if r.cnn_calls]
    assert calls[0] == 0 and len(calls) <= 3  # asked again only after 30 frames


def test_new_points_while_every_label_is_carried_are_ghosts_without_the_cnn(truth_labeler,
                                                                             demo_frames):
    frames = demo_frames["right"][:20]
    rng = np.random.default_rng(12)
    moving = [rng.uniform(-300, 300, size=(2, 3)) for _ in frames]  # new ghosts every frame
    tracker = HandTracker(truth_labeler.label, "right", 19)
    acc, results = run(tracker, truth_labeler, frames, rng, ghosts=moving)
    assert acc == 1.0
    assert [i for i, r in enumerate(results) if r.cnn_calls] == [0]  # the first frame only


def test_the_relabel_after_a_rejected_tracked_labeling_keeps_the_anchors(truth_labeler,
                                                                         demo_frames):
    verdicts = iter([True] * 3 + [False, True])
    tracker = HandTracker(truth_labeler.label, "right", 19, anchors=(16, 17, 18),
                          check=lambda markers: (next(verdicts), 1.0, None))
    rng = np.random.default_rng(13)
    run(tracker, truth_labeler, demo_frames["right"][:4], rng)
    method, _, known = truth_labeler.calls[-1]
    assert method == "palmp" and sorted(known[known >= 0].tolist()) == [16, 17, 18]
    assert tracker.is_tracking


def test_a_ghost_every_labeling_takes_is_dropped_instead_of_an_implausible_frame(
        truth_labeler, demo_frames):
    frame = demo_frames["right"][0].copy()
    frame[5] = np.nan  # marker 5 hidden; the CNN gives a ghost its label
    ghost = np.array([[900.0, 900.0, 900.0]])

    def with_ghost_as_5(labels, method):
        out = labels.copy()
        out[truth_labeler.truth < 0] = 5
        return out

    def check(markers):  # the IK cannot reach the ghost: marker 5 is 50 mm off
        err = np.where(np.arange(19) == 5, 50.0, 1.0) * np.isfinite(markers[:, 0])
        return not np.isfinite(markers[5, 0]), float(err.max()), err

    truth_labeler.wrong = with_ghost_as_5
    tracker = HandTracker(truth_labeler.label, "right", 19, check=check,
                          marker_errors=lambda err: err)
    acc, results = run(tracker, truth_labeler, frame[None], np.random.default_rng(14),
                       ghosts=[ghost])
    assert acc == 1.0 and results[0].state == "relabeled"  # the ghost left unlabeled
    no_drop = HandTracker(truth_labeler.label, "right", 19,
                          TrackerConfig(drop_worst=0),
                          check=check, marker_errors=lambda err: err)
    _, results = run(no_drop, truth_labeler, frame[None], np.random.default_rng(14),
                     ghosts=[ghost])
    assert results[0].state == "implausible"


def exact_check(truth):
    """A check that accepts a labeling when every labeled marker is where `truth` (M, 3) mm
    has it (within 1 mm); its payload is each marker's error (mm, 0 where not labeled).
    """
    def check(markers):
        err = np.where(np.isfinite(markers[:, 0]),
                       np.linalg.norm(np.nan_to_num(markers - truth), axis=1), 0.0)
        return bool((err < 1.0).all()), float(err.sum()), err
    return check


@pytest.mark.parametrize("cap", [1, 2, 3])
def test_a_hand_frame_calls_the_cnn_at_most_max_cnn_calls_times(truth_labeler, demo_frames, cap):
    frames = demo_frames["right"][:4].copy()
    frames[3, 3] = np.nan  # a tracked frame with a point to relabel: the thumb tip hides,
    ghost = demo_frames["right"][3, 3] + np.array([0.0, 45.0, 0.0])  # a ghost appears
    verdict = {"ok": True}

    def check(markers):  # accepts until told not to
        return verdict["ok"], 1.0, np.ones(19)

    config = TrackerConfig(max_cnn_calls=cap, ghost_model_mm=0.0, scratch_method=None)
    lost = HandTracker(truth_labeler.label, "right", 19, config, check=check,
                       marker_errors=lambda err: err)
    verdict["ok"] = False
    _, (res,) = run(lost, truth_labeler, frames[:1], np.random.default_rng(16))
    assert res.state == "implausible" and res.cnn_calls == min(cap, 2)  # palmp, multi

    tracked = HandTracker(truth_labeler.label, "right", 19, config, check=check,
                          marker_errors=lambda err: err)
    verdict["ok"] = True
    run(tracked, truth_labeler, frames[:3], np.random.default_rng(16))
    verdict["ok"] = False
    before = len(truth_labeler.calls)

    def each_call_its_own(labels, method):  # no two answers agree: none outvotes the check
        k = len(truth_labeler.calls) - before
        out = labels.copy()
        a, b = np.flatnonzero(labels == 0), np.flatnonzero(labels == 4 + k)
        out[a], out[b] = 4 + k, 0
        return out

    truth_labeler.wrong = each_call_its_own
    _, (res,) = run(tracked, truth_labeler, frames[3:], np.random.default_rng(16),
                    ghosts=[ghost[None]], t0=3 * DT_NS)
    assert res.state == "implausible"
    assert res.cnn_calls == cap  # the partial relabel, palmp from scratch, multi


def test_a_ghost_the_partial_relabel_took_is_dropped_from_it(truth_labeler, demo_frames):
    true = demo_frames["right"][:4]
    frames = true.copy()
    frames[3, 5] = np.nan  # marker 5 hides as a ghost appears beyond the gate from it
    ghost = true[3, 5] + np.array([45.0, 0.0, 0.0])
    # the relabels from scratch swap the two nearest markers (other than 5 and the triad):
    # a cheaper rejected labeling than the partial relabel's, which only the ghost spoils
    d = np.linalg.norm(true[3][:, None] - true[3][None], axis=2)
    d[np.eye(19, dtype=bool)] = np.inf
    d[[5, 16, 17, 18]] = d[:, [5, 16, 17, 18]] = np.inf
    a, b = np.unravel_index(int(np.argmin(d)), d.shape)
    assert 2 * d[a, b] < 45.0
    before = len(truth_labeler.calls)

    def answers(labels, method):
        out = labels.copy()
        if len(truth_labeler.calls) - before <= 2:  # frame 0, then frame 3's partial relabel
            out[truth_labeler.truth < 0] = 5 if 5 not in out else -1
        else:  # relabels from scratch: the ghost left out, two markers swapped
            ia, ib = (np.flatnonzero(truth_labeler.truth == m)[0] for m in (a, b))
            out[ia], out[ib] = b, a
        return out

    truth_labeler.wrong = answers
    check = {"now": None}
    tracker = HandTracker(truth_labeler.label, "right", 19, check=lambda m: check["now"](m),
                          marker_errors=lambda err: err)
    results = []
    for f, frame in enumerate(frames):
        check["now"] = exact_check(true[f])
        results.append(run(tracker, truth_labeler, frame[None], np.random.default_rng(17),
                           ghosts=[ghost[None] if f == 3 else np.empty((0, 3))], t0=f * DT_NS)
                       [1][0])
    last = results[3]
    assert last.cnn_calls == 2  # the partial relabel, one from scratch: the cap
    assert not np.isfinite(last.markers_mm[5]).any()  # the ghost left unlabeled, and
    # every other marker labeled right (dropping points of the swapped relabel loses two)
    assert np.allclose(np.delete(last.markers_mm, 5, axis=0), np.delete(frames[3], 5, axis=0))
    assert last.state == "tracked"


def test_a_point_left_out_of_the_cnn_is_not_remembered_as_a_ghost(truth_labeler, demo_frames):
    # a still hand (0.3 mm noise): a point the CNN left unlabeled would be a ghost that stays
    still = (np.repeat(demo_frames["right"][:1], 40, axis=0)
             + np.random.default_rng(0).normal(scale=0.3, size=(40, 19, 3)))
    frames = still.copy()
    frames[20:35, [3, 15]] = np.nan
    model = TruthModel(still)
    model.frames = model.frames.copy()
    model.frames[:, 3] += 23.0  # thumb tip's place 40 mm off: back, it waits a frame
    model.frames[:, 15] += 12.0  # pinky tip's place 20 mm off: back, it goes to the CNN
    results = track_with_model(model, truth_labeler, frames, {}, np.random.default_rng(18))
    back, truth = results[35]
    assert back.cnn_calls == 1 and not np.isfinite(back.markers_mm[3]).any()
    assert np.isfinite(back.markers_mm[15]).all()
    assert all(np.array_equal(r.labels, t) for r, t in results[36:])  # the frame after


@pytest.mark.parametrize("kwargs", [
    {"gate_mm": 0.0}, {"min_tracked": 0}, {"shape_weight_mm2": -1.0}, {"max_cnn_calls": 0},
    {"max_cnn_calls_behind": 0},
    {"shape_std_range_mm": (5.0, 2.0)}, {"ghost_recheck_frames": 1.5}, {"drop_worst": 5},
    {"velocity_gain": -0.1}, {"velocity_gain": 2.5}, {"velocity_gain": True},
    {"velocity_gain": "0.7"}, {"agreement_hold_s": "x"}, {"gate_mm": None},
])
def test_bad_config_is_rejected_with_the_value(kwargs):
    with pytest.raises(TrackerConfigError, match=re.escape(repr(next(iter(kwargs.values()))))):
        TrackerConfig(**kwargs)


def test_bad_side_and_bad_points_are_rejected(truth_labeler):
    with pytest.raises(TrackerConfigError, match="'up'"):
        HandTracker(truth_labeler.label, "up", 19)
    tracker = HandTracker(truth_labeler.label, "left", 19)
    with pytest.raises(ValueError, match=r"\(4, 2\)"):
        tracker.update(np.zeros((4, 2)), 0)


def test_all_labelings_implausible_returns_the_cheapest(truth_labeler, demo_frames):
    costs = iter([5.0, 9.0])

    def wrong(labels, method):
        return labels if method == "palmp" else np.roll(labels, 1)

    truth_labeler.wrong = wrong
    tracker = HandTracker(truth_labeler.label, "right", 19, TrackerConfig(scratch_method=None),
                          check=lambda m: (False, next(costs), None))
    _, results = run(tracker, truth_labeler, demo_frames["right"][:1], np.random.default_rng(10))
    assert results[0].state == "implausible" and results[0].method == "palmp"
    assert np.array_equal(results[0].labels, truth_labeler.truth)  # palmp's, the cheaper


def test_too_few_points_are_not_sent_to_the_labeler(truth_labeler, demo_frames):
    frame = demo_frames["right"][0].copy()
    frame[3:] = np.nan
    tracker = HandTracker(truth_labeler.label, "right", 19)
    _, results = run(tracker, truth_labeler, frame[None], np.random.default_rng(11))
    assert results[0].state == "too_few_markers" and truth_labeler.calls == []


def test_cnn_agreeing_with_tracking_outvotes_a_failed_check(truth_labeler, demo_frames):
    verdicts = iter([True] * 5 + [False] * 3)
    tracker = HandTracker(truth_labeler.label, "right", 19,
                          check=lambda m: (next(verdicts), 1.0, None))
    _, results = run(tracker, truth_labeler, demo_frames["right"][:6], np.random.default_rng(12))
    assert results[5].state == "tracked" and results[5].cnn_calls == 1
    assert tracker.is_tracking  # the track is kept


def test_a_rejected_swap_is_repaired_from_the_marker_errors_without_the_cnn(
    truth_labeler, demo_frames
):
    frames = demo_frames["right"][:3]
    state = {"f": 0}

    def check(markers):  # plausible iff right; from frame 1 on (frame 0 takes anything)
        err = np.linalg.norm(np.nan_to_num(markers - frames[state["f"]]), axis=1)
        return state["f"] == 0 or bool(err.max() < 1e-9), float(err.sum()), err

    def swap_tips(labels, method):  # frame 0: the CNN swaps IndexPIP and IndexTip (19 mm apart)
        out = labels.copy()
        out[labels == 5], out[labels == 6] = 6, 5
        return out

    truth_labeler.wrong = swap_tips
    tracker = HandTracker(truth_labeler.label, "right", 19, TrackerConfig(repair_markers=3),
                          check=check, marker_errors=lambda err: err)
    rng = np.random.default_rng(13)
    run(tracker, truth_labeler, frames[:1], rng)
    truth_labeler.wrong = None
    for f in (1, 2):
        state["f"] = f
        _, (res,) = run(tracker, truth_labeler, frames[f:f + 1], rng, t0=f * DT_NS)
        assert np.array_equal(res.labels, truth_labeler.truth)
        assert res.state == "tracked" and res.cnn_calls == 0


def test_a_tracked_hand_down_to_three_points_is_too_few_not_an_error(truth_labeler,
                                                                      demo_frames):
    frames = demo_frames["right"][:3].copy()
    frames[2, 3:] = np.nan
    tracker = HandTracker(truth_labeler.label, "right", 19)
    _, results = run(tracker, truth_labeler, frames, np.random.default_rng(14))
    assert results[2].state == "too_few_markers" and len(truth_labeler.calls) == 1


def test_a_labeler_answer_is_checked(truth_labeler, demo_frames):
    from bridge.errors import InvalidFrame

    tracker = HandTracker(truth_labeler.label, "right", 19)
    truth_labeler.wrong = lambda labels, method: np.full_like(labels, 3)  # one label for all
    _, (res,) = run(tracker, truth_labeler, demo_frames["right"][:1], np.random.default_rng(15))
    assert (res.labels == 3).sum() == 1 and (res.labels == -1).sum() == 18
    truth_labeler.wrong = lambda labels, method: labels + 19  # out of range
    tracker.reset()
    with pytest.raises(InvalidFrame, match="outside"):
        run(tracker, truth_labeler, demo_frames["right"][:1], np.random.default_rng(15))


class TruthModel:
    """A plausibility check whose payload is the frame's true markers: a perfect hand model."""

    def __init__(self, frames, offset_mm=0.0):
        self.frames, self.offset, self.frame = frames, offset_mm, 0

    def check(self, markers):
        return True, 0.0, self.frames[self.frame] + self.offset

    @staticmethod
    def model_markers(payload):
        return payload


def run_with_model(model, truth_labeler, frames, rng):
    tracker = HandTracker(truth_labeler.label, "right", 19, check=model.check,
                          model_markers=model.model_markers)
    results = []
    for f, frame in enumerate(frames):
        model.frame = f
        pts, truth = cloud(frame, rng)
        truth_labeler.truth = truth
        results.append((tracker.update(pts, f * DT_NS), truth))
    return results


def test_reappearing_markers_near_the_solved_hand_model_are_reacquired_without_the_cnn(
    truth_labeler, demo_frames
):
    frames = demo_frames["right"][:60].copy()
    frames[20:30, [3, 6, 9]] = np.nan
    results = run_with_model(TruthModel(demo_frames["right"][:60]), truth_labeler, frames,
                             np.random.default_rng(3))
    assert all(np.array_equal(r.labels, t) for r, t in results)
    back, _ = results[30]
    assert back.state == "tracked" and back.cnn_calls == 0
    assert sum(r.cnn_calls for r, _ in results) == 1  # the first frame only


def test_a_model_too_far_from_the_reappearing_markers_leaves_them_to_the_cnn(
    truth_labeler, demo_frames
):
    frames = demo_frames["right"][:40].copy()
    frames[20:30, [3]] = np.nan
    model = TruthModel(demo_frames["right"][:40])
    model.frames = model.frames.copy()
    model.frames[:, 3] += 15.0  # the model puts the thumb tip 26 mm off: beyond the gate
    results = run_with_model(model, truth_labeler, frames, np.random.default_rng(4))
    back, truth = results[30]
    assert back.cnn_calls == 1 and np.array_equal(back.labels, truth)


def test_a_marker_the_cnn_took_for_a_ghost_is_reacquired_once_the_model_places_it(
    truth_labeler, demo_frames
):
    frames = demo_frames["right"][250:290].copy()
    frames[16:26, [15]] = np.nan  # the pinky tip hidden, back at frame 26
    assert np.linalg.norm(frames[27, 15] - frames[26, 15]) < TrackerConfig().ghost_gate_mm
    model = TruthModel(demo_frames["right"][250:290])
    model.frames = model.frames.copy()
    model.frames[:26, 15] += 12.0  # its place 21 mm off until it is back: the CNN decides
    tracker = HandTracker(truth_labeler.label, "right", 19, check=model.check,
                          model_markers=model.model_markers)
    rng = np.random.default_rng(4)
    results = []
    for f, frame in enumerate(frames):
        model.frame = f
        truth_labeler.wrong = (lambda labels, method: np.where(labels == 15, -1, labels)
                               ) if f == 26 else None  # the CNN takes it for a ghost
        pts, truth = cloud(frame, rng)
        truth_labeler.truth, truth_labeler.points = truth, pts
        results.append((tracker.update(pts, f * DT_NS), truth))
    assert all(np.array_equal(r.labels, t) for r, t in results[:26])
    back, truth = results[26]
    assert back.cnn_calls == 1 and np.count_nonzero(back.labels < 0) == 1  # taken for a ghost
    assert results[27][0].cnn_calls == 0  # within the ghost gate: the CNN is not asked again
    assert all(np.array_equal(r.labels, t) for r, t in results[27:])  # the model places it


def test_a_reappearing_marker_takes_its_label_before_a_remembered_ghost_does(
    truth_labeler, demo_frames
):
    frames = demo_frames["right"][250:290].copy()
    frames[16:26, [15]] = np.nan  # the pinky tip hidden, back at frame 26
    back = demo_frames["right"][276, 15]
    away = np.array([0.0, 0.0, 1.0])
    ghost = back + 14.0 * away  # a static ghost from frame 18 on, remembered from frame 19
    model = TruthModel(demo_frames["right"][250:290])
    model.frames = model.frames.copy()
    model.frames[:25, 15] += 60.0  # nowhere near until frame 25, then 10 mm off the marker,
    model.frames[25, 15] = back + 10.0 * away  # 4 mm off the ghost
    results = track_with_model(model, truth_labeler, frames,
                               {f: ghost[None] for f in range(18, 40)},
                               np.random.default_rng(8))
    assert all(np.array_equal(r.labels, t) for r, t in results[:26])
    assert results[19][0].cnn_calls == 1  # the ghost persisted: the CNN left it unlabeled
    got, truth = results[26]
    assert got.cnn_calls == 0 and np.array_equal(got.labels, truth)  # the marker, not the ghost


def far_ghost(frame, mm=70.0):
    """(1, 3) mm: a point `mm` off the hand's centroid along its thinnest axis (off the palm
    or the back of the hand), more than 40 mm from every marker.
    """
    pts = frame[np.isfinite(frame[:, 0])]
    centre = pts.mean(axis=0)
    normal = np.linalg.eigh(np.cov((pts - centre).T))[1][:, 0]
    ghost = max((centre + s * mm * normal for s in (1.0, -1.0)),
                key=lambda g: np.linalg.norm(pts - g, axis=1).min())
    assert np.linalg.norm(pts - ghost, axis=1).min() > 40.0
    return ghost[None]


def track_with_model(model, labeler, frames, ghosts, rng, config=None):
    """Track frames (ghosts: {frame: (G, 3) mm}) with the model; [(result, truth)]."""
    tracker = HandTracker(labeler.label, "right", 19, config, check=model.check,
                          model_markers=model.model_markers)
    out = []
    for f, frame in enumerate(frames):
        model.frame = f
        pts, truth = cloud(frame, rng, ghosts.get(f))
        labeler.truth, labeler.points = truth, pts
        out.append((tracker.update(pts, f * DT_NS), truth))
    return out


def test_a_point_the_hand_model_cannot_explain_waits_until_it_persists(
    truth_labeler, demo_frames
):
    frames = demo_frames["right"][:40].copy()
    frames[20:35, [3, 6, 9]] = np.nan  # hidden: the ghost could be one of them
    flicker = {25: far_ghost(demo_frames["right"][25])}
    steady = {f: far_ghost(demo_frames["right"][25]) for f in (25, 26, 27)}
    for ghosts in (flicker, steady):
        results = track_with_model(TruthModel(demo_frames["right"][:40]), truth_labeler,
                                   frames, ghosts, np.random.default_rng(5))
        assert all(np.array_equal(r.labels, t) for r, t in results)
        assert results[25][0].cnn_calls == 0  # new and unexplained: left out
    assert [r.cnn_calls for r, _ in results[25:28]] == [0, 1, 0]  # asked once it persists

    results = track_with_model(TruthModel(demo_frames["right"][:40]), truth_labeler, frames,
                               flicker, np.random.default_rng(5),
                               TrackerConfig(ghost_model_mm=0.0))
    assert results[25][0].cnn_calls == 1  # the test off: the CNN is asked at once


def test_the_cnn_relabels_what_the_model_cannot_place_without_the_unexplained_points(
    truth_labeler, demo_frames
):
    frames = demo_frames["right"][:40].copy()
    frames[20:30, [3, 6]] = np.nan
    model = TruthModel(demo_frames["right"][:40])
    model.frames = model.frames.copy()
    model.frames[:, 3] += 12.0  # the thumb tip's place 15-25 mm off: the CNN decides
    results = track_with_model(model, truth_labeler, frames,
                               {30: far_ghost(demo_frames["right"][30])},
                               np.random.default_rng(6))
    back, truth = results[30]
    assert np.array_equal(back.labels, truth)
    assert back.cnn_calls == 1 and back.relabeled == 1  # index tip re-acquired from the model
    _, _, known = truth_labeler.calls[-1]
    assert len(known) == len(truth) - 1  # the ghost was not shown to the CNN
    assert (known >= 0).sum() == len(truth) - 2  # all but the thumb tip known


def test_a_hidden_marker_next_to_a_ghost_stays_unmatched_rather_than_shift_every_label(
    truth_labeler
):
    line = np.array([[20.0 * i, 0.0, 0.0] for i in range(6)])  # six markers 20 mm apart
    tracker = HandTracker(truth_labeler.label, "right", 6, TrackerConfig(min_tracked=3))
    for f in range(3):
        truth_labeler.truth = np.arange(6)
        tracker.update(line, f * DT_NS)
    pts = np.concatenate([line[:5], [[-15.0, 0.0, 0.0]]])  # the last hidden, a ghost first
    truth_labeler.truth = np.array([0, 1, 2, 3, 4, -1])
    res = tracker.update(pts, 3 * DT_NS)
    # shifting every label one place (all within the 35 mm gate) would give each a point
    assert res.labels.tolist() == [0, 1, 2, 3, 4, -1]


def test_a_ghost_nearer_the_prediction_than_its_marker_loses_to_the_learnt_shape(
    truth_labeler, demo_frames
):
    frames = demo_frames["right"][:80]
    pred = 2 * frames[1:-1] - frames[:-2]  # constant velocity: pred[t - 2] is frame t's
    err = np.linalg.norm(frames[2:] - pred, axis=2)
    err[:40] = 0.0  # leave the shape time to learn
    err[:, [16, 17, 18]] = 0.0  # not a triad marker
    t, label = np.unravel_index(int(np.argmax(err)), err.shape)
    t += 2
    assert err[t - 2, label] > 5.0
    real, p = frames[t, label], pred[t - 2, label]
    ghosts = {t: (p - 0.5 * (real - p))[None]}  # half as far from the prediction, other side

    def result(config):
        tracker = HandTracker(truth_labeler.label, "right", 19, config)
        _, results = run(tracker, truth_labeler, frames[: t + 1], np.random.default_rng(7),
                         ghosts=[ghosts.get(f) for f in range(t + 1)])
        return results[t]

    good = result(TrackerConfig())
    assert np.allclose(good.markers_mm[label], real)
    assert good.cnn_calls == 0  # settled in tracking
    fooled = result(TrackerConfig(shape_weight_mm2=0.0, suspect_z2=0.0))  # prediction alone
    assert not np.allclose(fooled.markers_mm[label], real)


@pytest.mark.parametrize("kwargs", [{"reacquire_ratio": 0.5}, {"reacquire_gate_mm": -1.0},
                                    {"ghost_model_mm": -1.0}, {"ghost_persist_mm": 0.0},
                                    {"ghost_model_mm": 10.0},  # inside the gate
                                    {"agreement_hold_s": -0.1},
                                    {"agreement_hold_s": float("inf")},
                                    {"agreement_hold_s": float("nan")},
                                    {"agreement_hold_s": True}])
def test_bad_reacquire_and_hold_settings_are_rejected(kwargs):
    with pytest.raises(TrackerConfigError):
        TrackerConfig(**kwargs)



DEFER = TrackerConfig(defer_confirmation=True)


def test_a_rejected_tracked_labeling_goes_out_at_once_and_is_confirmed_after(truth_labeler,
                                                                             demo_frames):
    verdicts = iter([True] * 5 + [False])
    tracker = HandTracker(truth_labeler.label, "right", 19, DEFER,
                          check=lambda m: (next(verdicts), 1.0, None))
    acc, results = run(tracker, truth_labeler, demo_frames["right"][:6],
                       np.random.default_rng(12))
    assert acc == 1.0 and len(truth_labeler.calls) == 1  # the first frame's relabel only
    assert results[5].deferred and results[5].state == "tracked" and results[5].cnn_calls == 0
    confirmed = tracker.confirm()
    assert len(truth_labeler.calls) == 2 and confirmed.cnn_calls == 1
    assert confirmed.state == "tracked" and tracker.is_tracking  # the CNN agreed: kept
    assert tracker.confirm() is None  # nothing left to confirm
    assert not any(r.deferred for r in results[:5])


def test_a_confirmation_that_relabels_is_what_the_next_frame_tracks(truth_labeler, demo_frames):
    verdicts = iter([True] * 5 + [False, True] + [True] * 5)
    tracker = HandTracker(truth_labeler.label, "right", 19, DEFER,
                          check=lambda m: (next(verdicts), 1.0, None))
    rng = np.random.default_rng(13)
    run(tracker, truth_labeler, demo_frames["right"][:6], rng)
    truth_labeler.wrong = lambda labels, method: np.where(labels == 6, -1, labels)  # IndexTip?
    confirmed = tracker.confirm()
    truth_labeler.wrong = None
    assert confirmed.state == "relabeled" and confirmed.cnn_calls == 1
    assert not tracker.tracked[6]  # the CNN's labels are the track now
    _, later = run(tracker, truth_labeler, demo_frames["right"][6:7], rng, t0=6 * DT_NS)
    # the next frame carries the other 18 labels; the point the CNN left out stays out (a
    # ghost to the tracker, as any point a relabel leaves unlabeled)
    assert later[0].state == "tracked" and 6 not in later[0].labels
    assert (later[0].labels >= 0).sum() == 18


def test_a_frame_after_an_unconfirmed_one_confirms_it_first(truth_labeler, demo_frames):
    verdicts = iter([True] * 5 + [False] + [True] * 5)
    tracker = HandTracker(truth_labeler.label, "right", 19, DEFER,
                          check=lambda m: (next(verdicts), 1.0, None))
    rng = np.random.default_rng(14)
    _, results = run(tracker, truth_labeler, demo_frames["right"][:6], rng)
    assert results[5].deferred and len(truth_labeler.calls) == 1
    p5, t5 = truth_labeler.points, truth_labeler.truth
    p6, t6 = cloud(demo_frames["right"][6], rng)
    truth_labeler.points, truth_labeler.truth = np.concatenate([p5, p6]), np.concatenate([t5, t6])
    res = tracker.update(p6, 6 * DT_NS)
    assert len(truth_labeler.calls) == 2  # frame 5's relabel, on frame 5's points, first
    assert not res.deferred and res.state == "tracked" and np.array_equal(res.labels, t6)


def test_without_deferral_the_relabel_runs_in_the_frame(truth_labeler, demo_frames):
    verdicts = iter([True] * 5 + [False])
    tracker = HandTracker(truth_labeler.label, "right", 19,
                          check=lambda m: (next(verdicts), 1.0, None))
    _, results = run(tracker, truth_labeler, demo_frames["right"][:6], np.random.default_rng(12))
    assert not results[5].deferred and results[5].cnn_calls == 1
    assert tracker.confirm() is None


FINGERS = default_markerset().finger_groups


def misfit_check(verdicts):
    """A check that answers (ok, worst-fitting label) from verdicts: the payload is the
    per-marker error (mm), 10 mm on that label and 1 mm elsewhere.
    """
    def check(markers):
        ok, worst = next(verdicts)
        err = np.ones(19)
        err[worst] = 10.0
        return ok, 1.0, err
    return check


def held_tracker(truth_labeler, verdicts, config=None):
    return HandTracker(truth_labeler.label, "right", 19, config, check=misfit_check(verdicts),
                       marker_errors=lambda err: err, anchors=(16, 17, 18), groups=FINGERS)


PINKY_TIP, PINKY_PIP, THUMB_TIP = 15, 14, 3


def test_after_the_cnn_outvotes_the_check_the_same_finger_misfit_waits_for_it(truth_labeler,
                                                                               demo_frames):
    # frame 5: rejected, the CNN agrees (in the frame); frame 6: the same finger misfits
    verdicts = iter([(True, 0)] * 5 + [(False, PINKY_TIP), (False, PINKY_PIP)])
    tracker = held_tracker(truth_labeler, verdicts)
    acc, results = run(tracker, truth_labeler, demo_frames["right"][:7],
                       np.random.default_rng(21))
    assert acc == 1.0
    assert not results[5].deferred and results[5].cnn_calls == 1  # the agreement
    assert results[6].deferred and results[6].cnn_calls == 0  # published before the CNN
    assert len(truth_labeler.calls) == 2
    confirmed = tracker.confirm()
    assert confirmed.cnn_calls == 1 and confirmed.state == "tracked"


BACK_HAND_1, BACK_HAND_2 = 16, 17  # anchors: the relabel keeps them, so it cannot disagree


@pytest.mark.parametrize(("first", "second", "config"), [
    ((False, PINKY_TIP), (False, THUMB_TIP), None),  # another finger misfits
    ((False, PINKY_TIP), (False, PINKY_PIP), TrackerConfig(agreement_hold_s=0.0)),  # no hold
    ((False, PINKY_TIP), (False, PINKY_PIP), TrackerConfig(agreement_hold_s=0.005)),  # < a frame
    ((False, BACK_HAND_1), (False, BACK_HAND_2), None),  # the agreement was forced
])
def test_a_misfit_the_cnn_did_not_outvote_is_relabeled_in_the_frame(truth_labeler, demo_frames,
                                                                      first, second, config):
    verdicts = iter([(True, 0)] * 5 + [first, second])
    tracker = held_tracker(truth_labeler, verdicts, config)
    _, results = run(tracker, truth_labeler, demo_frames["right"][:7], np.random.default_rng(22))
    assert not results[6].deferred and results[6].cnn_calls == 1
    assert tracker.confirm() is None


def test_groups_need_one_group_per_label(truth_labeler):
    with pytest.raises(TrackerConfigError, match="one group per label"):
        HandTracker(truth_labeler.label, "right", 19, groups=(0, 1, 2))


def test_a_confirmation_that_disagrees_does_not_renew_the_hold(truth_labeler, demo_frames):
    # held 12 ms from frame 5; frame 6's confirmation leaves IndexTip out (plausible): frame 7,
    # 17 ms after the agreement, is relabeled in the frame
    verdicts = iter([(True, 0)] * 5 + [(False, PINKY_TIP), (False, PINKY_PIP), (True, 0),
                                       (False, PINKY_TIP), (True, 0)])
    tracker = held_tracker(truth_labeler, verdicts, TrackerConfig(agreement_hold_s=0.012))
    rng = np.random.default_rng(24)
    _, results = run(tracker, truth_labeler, demo_frames["right"][:7], rng)
    assert results[6].deferred
    truth_labeler.wrong = lambda labels, method: np.where(labels == 6, -1, labels)
    assert tracker.confirm().state == "relabeled"
    truth_labeler.wrong = None
    _, later = run(tracker, truth_labeler, demo_frames["right"][7:8], rng, t0=7 * DT_NS)
    assert not later[0].deferred and later[0].cnn_calls == 1


@pytest.mark.parametrize("end", ["reset", "gap", "clock back"])
def test_the_hold_ends_with_the_track_or_its_clock(truth_labeler, demo_frames, end):
    # held 1 s from frame 5; frame 9's same-finger misfit is not held after a reset, a gap
    # (0.5 s, over max_gap_s) or a clock that went back 0.1 s
    verdicts = iter([(True, 0)] * 5 + [(False, PINKY_TIP)] + [(True, 0)] * 3
                    + [(False, PINKY_TIP)])
    tracker = held_tracker(truth_labeler, verdicts, TrackerConfig(agreement_hold_s=1.0))
    rng = np.random.default_rng(25)
    run(tracker, truth_labeler, demo_frames["right"][:6], rng)
    if end == "reset":
        tracker.reset()
    shift = {"reset": 0, "gap": 500_000_000, "clock back": -100_000_000}[end]
    _, later = run(tracker, truth_labeler, demo_frames["right"][6:10], rng,
                   t0=6 * DT_NS + shift)
    assert not later[3].deferred and later[3].cnn_calls == 1


def test_each_confirmation_that_agrees_renews_the_hold(truth_labeler, demo_frames):
    # held 12 ms: frame 7 (17 ms after the agreement in frame 5) is held from frame 6's
    verdicts = iter([(True, 0)] * 5 + [(False, PINKY_TIP), (False, PINKY_PIP),
                                       (False, PINKY_TIP)])
    tracker = held_tracker(truth_labeler, verdicts, TrackerConfig(agreement_hold_s=0.012))
    rng = np.random.default_rng(23)
    _, results = run(tracker, truth_labeler, demo_frames["right"][:7], rng)
    assert results[6].deferred and tracker.confirm().state == "tracked"  # the CNN agrees
    _, later = run(tracker, truth_labeler, demo_frames["right"][7:8], rng, t0=7 * DT_NS)
    assert later[0].deferred and later[0].cnn_calls == 0
    assert len(truth_labeler.calls) == 3  # frame 0, frame 5, frame 6's confirmation


@pytest.mark.parametrize("k", [1, 2, 7, 18, 19])
def test_the_row_median_is_numpys(k):
    rng = np.random.default_rng(k)
    for _ in range(50):
        x = np.round(rng.normal(size=(k, 3)) * 20, 1)  # ties too
        assert np.array_equal(_median_rows(x), np.median(x, axis=0))


def test_the_prediction_takes_velocity_gain_of_the_last_step(truth_labeler, demo_frames):
    frames = demo_frames["right"]
    rng = np.random.default_rng(7)
    full = HandTracker(truth_labeler.label, "right", 19, TrackerConfig(velocity_gain=1.0))
    damped = HandTracker(truth_labeler.label, "right", 19, TrackerConfig(velocity_gain=0.5))
    for tracker in (full, damped):
        run(tracker, truth_labeler, frames[:2], rng)
    step = frames[1] - frames[0]  # mm a frame
    np.testing.assert_allclose(full.predict(2 * DT_NS), frames[1] + step, atol=1e-9)
    np.testing.assert_allclose(damped.predict(2 * DT_NS), frames[1] + 0.5 * step, atol=1e-9)
