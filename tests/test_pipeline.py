"""Pipeline (no Zenoh): two hands of the shipped recording through split, track, label, pose."""

from __future__ import annotations

import numpy as np

from bridge.errors import InvalidFrame
from bridge.evaluation.monitor import frame_correct
from bridge.pipeline import Pipeline
from bridge.settings import BridgeSettings
from bridge.wire.convert import MarkerTruthOut, RawMarkerFrame

BOTH = BridgeSettings(sides=("left", "right"), ik=False)


def raw_frames(demo_frames, n, rng, occlude=None):
    """(RawMarkerFrame, MarkerTruthOut) for frames 0..n-1 of both hands, shuffled."""
    out = []
    for f in range(n):
        pts, labels, hand = [], [], []
        for h, side in enumerate(("left", "right")):
            frame = demo_frames[side][f].copy()
            if occlude is not None:
                frame[occlude(f, side)] = np.nan
            vis = np.flatnonzero(np.isfinite(frame[:, 0]))
            pts.append(frame[vis])
            labels.append(vis)
            hand.append(np.full(len(vis), h))
        pts, labels, hand = map(np.concatenate, (pts, labels, hand))
        order = rng.permutation(len(pts))
        raw = RawMarkerFrame(pts[order], "t", f, f * 8_333_333, 0)
        out.append((raw, MarkerTruthOut("t", f, labels[order], hand[order], ("left", "right"))))
    return out


def test_two_hands_are_labeled_right_through_the_pipeline(reference_labeler, demo_frames):
    pipe = Pipeline(BOTH, reference_labeler.label)
    frames = raw_frames(demo_frames, 300, np.random.default_rng(0))
    correct = []
    for raw, truth in frames:
        pose, info = pipe.process(raw, 0)
        correct.append(frame_correct(raw.points_mm, truth, pose))
    assert np.mean(correct) >= 0.99
    assert reference_labeler.calls < 30  # tracking, not relabeling, carries the labels


def test_each_hands_tracker_knows_the_fingers_of_the_marker_set(reference_labeler,
                                                               demo_frames):
    pipe = Pipeline(BOTH, reference_labeler.label)
    raw, _ = raw_frames(demo_frames, 1, np.random.default_rng(0))[0]
    pipe.process(raw, 0)
    trackers = pipe._sources["t"].scene.trackers
    assert set(trackers) == {"left", "right"}
    for tracker in trackers.values():
        assert tuple(tracker.groups) == pipe.markerset.finger_groups


def test_points_no_hand_labels_are_counted(reference_labeler, demo_frames):
    pipe = Pipeline(BOTH, reference_labeler.label)
    frames = raw_frames(demo_frames, 20, np.random.default_rng(1))
    far = np.array([[5000.0, 5000.0, 5000.0]])  # a reflection far from both hands
    for k, (raw, _) in enumerate(frames):
        pts = np.concatenate([raw.points_mm, far]) if k >= 10 else raw.points_mm
        _, info = pipe.process(RawMarkerFrame(pts, "t", k, k * 8_333_333, 0), 0)
        assert info.unlabeled_points == (1 if k >= 10 else 0)
        assert type(info.unlabeled_points) is int  # it goes into the status JSON


def test_occlusion_bursts_are_relabeled_and_stay_correct(reference_labeler, demo_frames):
    rng = np.random.default_rng(1)
    hidden = {s: rng.choice(19, size=(300 // 30, 2)) for s in ("left", "right")}

    def occlude(f, side):
        return hidden[side][f // 30] if f % 30 < 10 else []

    pipe = Pipeline(BOTH, reference_labeler.label)
    correct, states = [], []
    for raw, truth in raw_frames(demo_frames, 300, rng, occlude):
        pose, _ = pipe.process(raw, 0)
        correct.append(frame_correct(raw.points_mm, truth, pose))
        states += [h.state for h in pose.hands]
    assert np.mean(correct) >= 0.99
    assert states.count("relabeled") >= 10  # markers coming back went to the labeler


def test_empty_frame_gives_lost_hands(reference_labeler):
    pipe = Pipeline(BOTH, reference_labeler.label)
    pose, _ = pipe.process(RawMarkerFrame(np.empty((0, 3)), "t", 0, 0, 0), 5)
    assert [h.state for h in pose.hands] == ["lost", "lost"]
    assert pose.bridge_receive_ns == 5 and pose.source_id == "t"


def test_points_in_metres_labeled_as_millimetres_are_a_unit_suspect(reference_labeler,
                                                                      demo_frames):
    pipe = Pipeline(BOTH, reference_labeler.label)
    pts = demo_frames["right"][0] * 1e-3  # a hand 0.2 mm across
    pose, info = pipe.process(RawMarkerFrame(pts, "t", 0, 0, 0), 0)
    assert info.unit_suspect and [h.state for h in pose.hands] == ["lost", "lost"]
    assert reference_labeler.calls == 0


def test_a_labeler_error_loses_the_frame_not_the_bridge(demo_frames):
    def refuse(points_mm, *, method, side, known=None):
        raise InvalidFrame(f"{len(points_mm)} points")

    pipe = Pipeline(BOTH, refuse)
    raw, _ = raw_frames(demo_frames, 1, np.random.default_rng(2))[0]
    pose, info = pipe.process(raw, 0)
    assert info.labeling_errors == 2 and [h.state for h in pose.hands] == ["lost", "lost"]


def test_sources_are_tracked_apart(reference_labeler, demo_frames):
    pipe = Pipeline(BridgeSettings(sides=("right",), ik=False), reference_labeler.label)
    for f in range(3):
        for src in ("a", "b"):
            pts = demo_frames["right"][f if src == "a" else 200 + f]
            pose, _ = pipe.process(RawMarkerFrame(pts, src, f, f * 8_333_333, 0), 0)
            assert pose.source_id == src
            got = pose.hands[0].marker_positions_m * 1e3
            np.testing.assert_allclose(got, pts, atol=1e-6)
    assert reference_labeler.calls == 2  # one full relabel per source, then tracking


def test_warm_up_runs_labeler_and_prepares_the_first_source(reference_labeler, demo_frames):
    pipe = Pipeline(BOTH, reference_labeler.label)
    assert pipe.warm_up() >= 0 and reference_labeler.calls == 4  # 2 sides x palmp, multi
    raw, _ = raw_frames(demo_frames, 1, np.random.default_rng(3))[0]
    spare = pipe._spare
    pipe.process(raw, 0)
    assert pipe._spare is None and pipe._sources["t"] is spare


def test_the_ik_check_compares_each_frame_with_the_last_accepted_pose(reference_labeler,
                                                                      demo_frames):
    from importlib import resources

    from bridge.pipeline import pinocchio_ik_factory

    cal = resources.files("bridge").joinpath("data/han2018_user4_ik_calibration.json")
    settings = BridgeSettings(sides=("left", "right"), calibration=str(cal))
    pipe = Pipeline(settings, reference_labeler.label, pinocchio_ik_factory(settings))
    frames = raw_frames(demo_frames, 20, np.random.default_rng(4))
    for raw, _ in frames:
        pipe.process(raw, 0)
    last_t = frames[-1][0].tracker_timestamp_ns * 1e-9
    for ik in pipe._sources["t"].iks.values():
        assert ik.frame_time_s == last_t
        assert ik._last is not None and ik._last[1] == last_t  # the temporal tests are on
        ik.reset()
        assert ik._last is None


def test_each_hand_gets_its_own_calibration_file():
    from bridge.demo_data import demo_calibrations
    from bridge.ik import Calibration
    from bridge.markerset import default_markerset
    from bridge.pipeline import pinocchio_ik_factory

    files = demo_calibrations()
    settings = BridgeSettings(sides=("left", "right"), calibration_left=str(files["left"]),
                              calibration_right=str(files["right"]))
    factory = pinocchio_ik_factory(settings)
    for side, path in files.items():
        expected = Calibration.load(path, default_markerset())
        assert factory(side).solver.hand.calibration.source == expected.source


def test_a_hand_without_a_calibration_file_takes_its_own_after_enough_frames(demo_frames):
    import time

    from bridge.pipeline import PinocchioIK

    ik = PinocchioIK("right", None, auto_calibrate_frames=30)
    frames = demo_frames["right"]
    assert "population default" in ik.solver.hand.calibration.source
    k, t0 = 0, time.monotonic()
    while "accepted frames" not in ik.solver.hand.calibration.source:
        assert time.monotonic() - t0 < 120, "no calibration came back"
        ik.frame_time_s = k / 120
        ik.check(frames[k % len(frames)])
        k += 1
        if ik.auto.done or k > len(frames):
            time.sleep(0.02)  # the estimate runs in its own process
    assert ik.auto.done
    assert "first 30 accepted frames" in ik.solver.hand.calibration.source


def test_calibrating_is_true_while_a_hand_collects_frames_for_its_calibration(reference_labeler,
                                                                            demo_frames):
    from bridge.pipeline import pinocchio_ik_factory

    frames = raw_frames(demo_frames, 5, np.random.default_rng(1))
    for n, expected in ((200, True), (0, False)):
        settings = BridgeSettings(sides=("left", "right"), auto_calibrate_frames=n)
        pipe = Pipeline(settings, reference_labeler.label, pinocchio_ik_factory(settings))
        for raw, _ in frames:
            pipe.process(raw, 0)
        assert pipe.calibrating() is expected



class _RejectOnce:
    """A HandIK whose check rejects the labeling of one frame (tracker time reject_s)."""

    def __init__(self, reject_s: float) -> None:
        self.reject_s, self.frame_time_s = reject_s, 0.0

    def check(self, markers_mm):
        return abs(self.frame_time_s - self.reject_s) > 1e-6, 1.0, None

    def pose(self, result):
        empty = np.zeros(0)
        return {"ok": True, "joint_angles_rad": empty, "wrist_position_m": empty,
                "wrist_orientation_xyzw": empty, "openxr_positions_m": empty,
                "openxr_orientations_xyzw": empty, "ik_residual_mm": 0.0, "ik_iterations": 0}

    def reset(self) -> None:
        pass


def test_a_deferred_relabel_runs_in_confirm_after_the_frame(reference_labeler, demo_frames):
    from bridge.tracking.tracker import TrackerConfig

    settings = BridgeSettings(sides=("left", "right"),
                              tracker=TrackerConfig(defer_confirmation=True))
    frames = raw_frames(demo_frames, 10, np.random.default_rng(5))
    reject_s = frames[6][0].tracker_timestamp_ns * 1e-9
    pipe = Pipeline(settings, reference_labeler.label, lambda side: _RejectOnce(reject_s))
    for k, (raw, truth) in enumerate(frames):
        calls = reference_labeler.calls
        pose, info = pipe.process(raw, 0)
        assert frame_correct(raw.points_mm, truth, pose)
        in_frame = reference_labeler.calls - calls
        later = pipe.confirm()
        if k == 6:  # both hands' checks reject: both go out tracked, the CNN runs after
            assert info.cnn_calls == in_frame == 0 and info.deferred == 2
            assert [h.state for h in pose.hands] == ["tracked", "tracked"]
            assert later.cnn_calls == 2 and reference_labeler.calls == calls + 2
            assert later.overturned == 0  # the CNN agreed with both
        elif k > 0:
            assert later.cnn_calls == 0 and info.deferred == 0
    assert pipe.confirm().cnn_calls == 0


def test_a_relabel_left_unconfirmed_runs_before_the_next_frame(reference_labeler, demo_frames):
    from bridge.tracking.tracker import TrackerConfig

    settings = BridgeSettings(sides=("left", "right"),
                              tracker=TrackerConfig(defer_confirmation=True))
    frames = raw_frames(demo_frames, 8, np.random.default_rng(6))
    reject_s = frames[5][0].tracker_timestamp_ns * 1e-9
    iks = {}
    pipe = Pipeline(settings, reference_labeler.label,
                    lambda side: iks.setdefault(side, _RejectOnce(reject_s)))
    for raw, _ in frames[:6]:
        _, info = pipe.process(raw, 0)
    assert info.deferred == 2
    seen, confirm = [], pipe.confirm

    def spy():  # the relabel's checks must see frame 5's time, not frame 6's
        seen.extend(ik.frame_time_s for ik in iks.values())
        return confirm()

    pipe.confirm = spy
    _, info = pipe.process(frames[6][0], 0)  # nobody called confirm()
    assert info.cnn_calls == 2 and info.deferred == 0
    assert seen == [reject_s, reject_s]
