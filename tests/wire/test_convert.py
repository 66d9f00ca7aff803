"""Round trips and every documented failure mode of bridge.wire.convert."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bridge.errors import InvalidFrame, InvalidPose, MalformedFrame
from bridge.wire import convert
from bridge.wire.convert import (
    HandPoseOut,
    MarkerTruthOut,
    PoseFrame,
    Status,
    decode_marker_frame,
    decode_pose_frame,
    decode_status,
    decode_truth,
    encode_marker_frame,
    encode_pose_frame,
    encode_status,
    encode_truth,
)
from bridge.wire.handtrack.v1 import markers_pb2, pose_pb2

RNG = np.random.default_rng(3)


def _raw_frame(**fields: object) -> bytes:
    base = dict(schema_version=1, source_id="s", unit=markers_pb2.LENGTH_UNIT_MILLIMETRE)
    base.update(fields)
    return markers_pb2.MarkerFrame(**base).SerializeToString()


# --------------------------------------------------------------------------- markers


@pytest.mark.parametrize("unit,scale", [("mm", 1.0), ("cm", 10.0), ("m", 1000.0)])
def test_marker_frame_round_trip_in_mm(unit: str, scale: float) -> None:
    pts_mm = RNG.uniform(-1500, 1500, size=(23, 3))
    data = encode_marker_frame(
        pts_mm / scale,
        "opti",
        41,
        123_456_789,
        unit=unit,
        marker_ids=np.arange(23),
        sent_timestamp_ns=99,
    )
    f = decode_marker_frame(data)
    assert f.points_mm.dtype == np.float64 and f.points_mm.shape == (23, 3)
    np.testing.assert_allclose(f.points_mm, pts_mm, rtol=1e-6, atol=1e-3)  # float32 on the wire
    assert (f.source_id, f.frame_number, f.tracker_timestamp_ns, f.sent_timestamp_ns) == (
        "opti",
        41,
        123_456_789,
        99,
    )
    assert f.marker_ids is not None and f.marker_ids.tolist() == list(range(23))
    assert f.dropped_non_finite == 0


def test_empty_frame_is_valid_and_sent_time_defaults_to_now() -> None:
    f = decode_marker_frame(encode_marker_frame(np.zeros((0, 3)), "s", 0, 0))
    assert f.points_mm.shape == (0, 3) and f.marker_ids is None
    assert abs(f.sent_timestamp_ns / 1e9 - __import__("time").time()) < 60


@pytest.mark.parametrize(
    "data,reason",
    [
        (b"\x0a\xff\xff", "garbage"),  # a length prefix running past the end
        (b"\xff\xff\xff\xff", "garbage"),
        (markers_pb2.MarkerFrame(unit=1, points=[1, 2, 3]).SerializeToString(), "schema_version"),
        (_raw_frame(schema_version=2), "schema_version"),
        (_raw_frame(unit=markers_pb2.LENGTH_UNIT_UNSPECIFIED), "unit"),
        (_raw_frame(unit=17), "unit"),
        (_raw_frame(points=[1.0, 2.0, 3.0, 4.0]), "points_length"),
        (_raw_frame(points=[0.0] * 3 * 201), "too_many_points"),
        (_raw_frame(points=[0.0] * 6, marker_ids=[1]), "marker_ids_length"),
    ],
)
def test_malformed_marker_frames(data: bytes, reason: str) -> None:
    with pytest.raises(MalformedFrame) as info:
        decode_marker_frame(data)
    assert info.value.reason == reason and reason in str(info.value)


def test_max_points_is_configurable() -> None:
    data = _raw_frame(points=[0.0] * 3 * 10)
    assert len(decode_marker_frame(data, max_points=10).points_mm) == 10
    with pytest.raises(MalformedFrame, match="10 points, more than 9"):
        decode_marker_frame(data, max_points=9)


def test_non_finite_points_are_dropped_and_counted() -> None:
    pts = [1, 2, 3, math.nan, 0, 0, 4, 5, 6, 0, math.inf, 0, 7, 8, 9]
    f = decode_marker_frame(_raw_frame(points=pts, marker_ids=[10, 11, 12, 13, 14]))
    np.testing.assert_array_equal(f.points_mm, [[1, 2, 3], [4, 5, 6], [7, 8, 9]])
    assert f.dropped_non_finite == 2 and f.marker_ids.tolist() == [10, 12, 14]


@pytest.mark.parametrize(
    "points,kwargs,match",
    [
        (np.zeros((4, 2)), {}, r"shape \(N, 3\), got \(4, 2\)"),
        (np.array([[0, 0, np.nan]]), {}, r"non-finite coordinates in points \[0\]"),
        (np.zeros((2, 3)), {"unit": "inch"}, "unknown unit 'inch'"),
        (np.zeros((2, 3)), {"marker_ids": [1]}, "marker_ids must be 2"),
        (np.zeros((2, 3)), {"marker_ids": [1, -1]}, "non-negative"),
    ],
)
def test_encode_rejects_bad_frames(points: np.ndarray, kwargs: dict, match: str) -> None:
    with pytest.raises(InvalidFrame, match=match):
        encode_marker_frame(points, "s", 0, 0, **kwargs)


# --------------------------------------------------------------------------- truth


def test_truth_round_trip() -> None:
    t = MarkerTruthOut(
        "s", 5, labels=[3, -1, 18, 0], hand_index=[0, -1, 1, 1], hand_sides=("left", "right")
    )
    back = decode_truth(encode_truth(t))
    assert back.labels.tolist() == [3, -1, 18, 0] and back.hand_index.tolist() == [0, -1, 1, 1]
    assert back.hand_sides == ("left", "right") and back.frame_number == 5
    assert back.marker_set == "han19"


@pytest.mark.parametrize(
    "labels,hands,sides,match",
    [
        ([1, 2], [0], ("right",), "two \\(N,\\) arrays"),
        ([1, -2], [0, 0], ("right",), "labels must be >= -1"),
        ([1, 2], [0, 1], ("right",), "hand_index must lie in"),
        ([1], [0], ("up",), "unknown side 'up'"),
    ],
)
def test_truth_validation(labels: list, hands: list, sides: tuple, match: str) -> None:
    with pytest.raises(InvalidFrame, match=match):
        MarkerTruthOut("s", 0, labels, hands, sides)


def test_malformed_truth() -> None:
    bad = markers_pb2.MarkerTruth(
        schema_version=1, labels=[1, 2], hand_index=[0], hand_sides=[pose_pb2.SIDE_LEFT]
    ).SerializeToString()
    with pytest.raises(MalformedFrame) as info:
        decode_truth(bad)
    assert info.value.reason == "truth_length"
    with pytest.raises(MalformedFrame, match="garbage"):
        decode_truth(b"\x0a\xff")


# --------------------------------------------------------------------------- poses


def _quats(n: int) -> np.ndarray:
    q = RNG.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _hand(side: str = "right", state: str = "tracked", **over: object) -> HandPoseOut:
    valid = RNG.random(19) > 0.3
    markers = RNG.uniform(-1, 1, size=(19, 3))
    markers[~valid] = np.nan
    fields = dict(
        side=side,
        state=state,
        labeling_method="palmp",
        marker_positions_m=markers,
        marker_valid=valid,
        joint_angles_rad=RNG.uniform(-1, 1, 21),
        wrist_position_m=RNG.uniform(-1, 1, 3),
        wrist_orientation_xyzw=_quats(1)[0],
        openxr_positions_m=RNG.uniform(-1, 1, (26, 3)),
        openxr_orientations_xyzw=_quats(26),
        ik_residual_mm=1.25,
        ik_iterations=7,
    )
    fields.update(over)
    return HandPoseOut(**fields)  # type: ignore[arg-type]


def _assert_hand_equal(a: HandPoseOut, b: HandPoseOut) -> None:
    assert (a.side, a.state, a.labeling_method, a.ik_iterations) == (
        b.side,
        b.state,
        b.labeling_method,
        b.ik_iterations,
    )
    np.testing.assert_array_equal(a.marker_valid, b.marker_valid)
    for name in (
        "marker_positions_m",
        "joint_angles_rad",
        "wrist_position_m",
        "wrist_orientation_xyzw",
        "openxr_positions_m",
        "openxr_orientations_xyzw",
    ):
        x, y = getattr(a, name), getattr(b, name)
        assert x.shape == y.shape, name
        np.testing.assert_allclose(x, y, rtol=1e-6, atol=1e-7, err_msg=name)  # NaN == NaN
    assert b.ik_residual_mm == pytest.approx(a.ik_residual_mm, rel=1e-6)


def test_pose_frame_round_trip() -> None:
    frame = PoseFrame(
        "opti",
        9,
        tracker_timestamp_ns=1,
        sent_timestamp_ns=2,
        bridge_receive_ns=3,
        bridge_publish_ns=4,
        hands=(_hand("left"), _hand("right", "relabeled"), HandPoseOut.lost("left")),
    )
    back = decode_pose_frame(encode_pose_frame(frame))
    assert (
        back.source_id,
        back.frame_number,
        back.tracker_timestamp_ns,
        back.sent_timestamp_ns,
        back.bridge_receive_ns,
        back.bridge_publish_ns,
    ) == ("opti", 9, 1, 2, 3, 4)
    assert len(back.hands) == 3
    for a, b in zip(frame.hands, back.hands, strict=True):
        _assert_hand_equal(a, b)
    assert back.hands[2].state == "lost" and back.hands[2].openxr_positions_m.shape == (0, 3)


def test_the_publish_time_given_to_the_encoder_replaces_the_frames() -> None:
    frame = PoseFrame("opti", 9, bridge_receive_ns=3, bridge_publish_ns=4, hands=(_hand(),))
    back = decode_pose_frame(encode_pose_frame(frame, bridge_publish_ns=17))
    assert (back.bridge_receive_ns, back.bridge_publish_ns) == (3, 17)
    assert decode_pose_frame(encode_pose_frame(frame)).bridge_publish_ns == 4


def test_no_nan_on_the_pose_wire() -> None:
    h = _hand()
    assert np.isnan(h.marker_positions_m).any()
    msg = pose_pb2.HandPoseFrame.FromString(encode_pose_frame(PoseFrame("s", 0, hands=(h,))))
    values = np.array(msg.hands[0].marker_positions_m).reshape(-1, 3)
    assert np.isfinite(values).all()
    assert (values[~h.marker_valid] == 0).all()


def test_arrays_are_read_only_copies() -> None:
    angles = np.zeros(21)
    h = _hand(joint_angles_rad=angles)
    angles[0] = 5.0
    assert h.joint_angles_rad[0] == 0.0
    with pytest.raises(ValueError):
        h.joint_angles_rad[0] = 1.0


@pytest.mark.parametrize(
    "over,match",
    [
        ({"side": "up"}, "unknown side 'up'"),
        ({"state": "fine"}, "unknown state 'fine'"),
        ({"labeling_method": "cnn"}, "unknown labeling_method 'cnn'"),
        ({"joint_angles_rad": np.full(21, np.nan)}, "non-finite value in joint_angles_rad"),
        ({"marker_valid": np.ones(19, bool)}, "marker_valid True"),
        ({"marker_valid": np.ones(18, bool)}, "19 markers, marker_valid 18"),
        ({"marker_positions_m": np.zeros((19, 4))}, r"shape \(M, 3\)"),
        ({"openxr_positions_m": np.zeros((25, 3))}, r"shape \(26, 3\)"),
        ({"wrist_orientation_xyzw": np.array([0, 0, 0, 2.0])}, "has a norm that is not 1"),
        ({"wrist_position_m": np.zeros(0)}, "both or neither"),
        ({"ik_residual_mm": math.nan}, "ik_residual_mm"),
        ({"ik_iterations": -1}, "ik_iterations"),
    ],
)
def test_invalid_poses_are_rejected(over: dict, match: str) -> None:
    if "marker_valid" in over and "marker_positions_m" not in over:
        over["marker_positions_m"] = np.full((19, 3), np.nan)
    with pytest.raises(InvalidPose, match=match):
        _hand(**over)


def _raw_pose(**hand: object) -> bytes:
    base = dict(side=pose_pb2.SIDE_RIGHT, state=pose_pb2.TRACKING_STATE_TRACKED)
    base.update(hand)
    return pose_pb2.HandPoseFrame(
        schema_version=1, hands=[pose_pb2.HandPose(**base)]
    ).SerializeToString()


@pytest.mark.parametrize(
    "data,reason",
    [
        (b"\x42\x05\x08", "garbage"),
        (pose_pb2.HandPoseFrame(schema_version=3).SerializeToString(), "schema_version"),
        (_raw_pose(side=pose_pb2.SIDE_UNSPECIFIED), "enum"),
        (_raw_pose(state=42), "enum"),
        (_raw_pose(marker_positions_m=[0.0] * 6, marker_valid=[True]), "shape"),
        (_raw_pose(joint_positions_m=[0.0] * 5), "shape"),
        (_raw_pose(joint_angles_rad=[0.0, math.nan]), "non_finite"),
    ],
)
def test_malformed_pose_frames(data: bytes, reason: str) -> None:
    with pytest.raises(MalformedFrame) as info:
        decode_pose_frame(data)
    assert info.value.reason == reason


# --------------------------------------------------------------------------- status


def test_status_round_trip() -> None:
    s = Status(
        "b1",
        "0.1.0",
        "han19",
        ("ThumbCMC", "ThumbMCP"),
        ("j0",),
        "palmp",
        ("left", "right"),
        ("opti",),
        5,
        10,
        9,
        1,
        0,
        2,
        1.5,
        3.25,
    )
    assert decode_status(encode_status(s)) == s
    with pytest.raises(InvalidPose, match="unknown side"):
        Status("b1", sides=("middle",))
    with pytest.raises(MalformedFrame, match="schema_version"):
        decode_status(b"")


def test_enum_tables_cover_the_schema() -> None:
    assert set(convert.STATES.values()) == set(pose_pb2.TrackingState.values()) - {0}
    assert set(convert.METHODS.values()) == set(pose_pb2.LabelingMethod.values())
    assert set(convert.SIDES.values()) == set(pose_pb2.Side.values()) - {0}
    assert set(convert.UNITS.values()) == set(markers_pb2.LengthUnit.values()) - {0}


def _owned_fields(**over: object) -> dict:
    h = _hand()
    fields = {name: (np.array(value) if isinstance(value, np.ndarray) else value)
              for name, value in vars(h).items()}
    fields.update(over)
    return fields


def test_an_owned_pose_is_the_checked_one_without_copies() -> None:
    fields = _owned_fields()
    checked = HandPoseOut(**fields)
    owned = HandPoseOut.owned(**fields)
    _assert_hand_equal(owned, checked)
    frame = PoseFrame("s", 1, hands=(owned,))
    assert encode_pose_frame(frame) == encode_pose_frame(PoseFrame("s", 1, hands=(checked,)))
    assert owned.joint_angles_rad is fields["joint_angles_rad"]  # handed over, not copied
    with pytest.raises(ValueError):
        fields["joint_angles_rad"][0] = 1.0  # and read-only now
    empty = np.zeros(0)
    lost_like = _owned_fields(state="too_few_markers", joint_angles_rad=empty,
                              wrist_position_m=empty, wrist_orientation_xyzw=empty,
                              openxr_positions_m=empty, openxr_orientations_xyzw=empty)
    assert HandPoseOut.owned(**lost_like).wrist_position_m.size == 0


@pytest.mark.parametrize(
    "over,match",
    [
        ({"state": "fine"}, "unknown state 'fine'"),
        ({"joint_angles_rad": np.full(21, np.nan)}, "non-finite"),
        ({"ik_residual_mm": math.inf}, "non-finite"),
        ({"openxr_positions_m": np.zeros((25, 3))}, "wrong shapes"),
        ({"wrist_position_m": np.zeros(0)}, "wrong shapes"),
        ({"marker_valid": np.ones(19, dtype=np.int64)}, "wrong shapes or types"),
        ({"joint_angles_rad": np.zeros(21, dtype=np.float32)}, "wrong shapes or types"),
    ],
)
def test_a_bad_owned_pose_is_refused(over: dict, match: str) -> None:
    with pytest.raises(InvalidPose, match=match):
        HandPoseOut.owned(**_owned_fields(**over))
