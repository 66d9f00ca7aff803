"""numpy <-> wire messages, validated at the boundary (schema: ``proto/handtrack/v1``).

Marker side (tracker -> bridge)::

    data = encode_marker_frame(points_mm, "optitrack", frame_number=7, tracker_timestamp_ns=t)
    frame = decode_marker_frame(data)          # RawMarkerFrame, points_mm (N, 3) float64, mm

``decode_marker_frame`` raises ``MalformedFrame(reason)`` for: bytes that do not parse
(``garbage``); schema_version missing (0) or newer than 1 (``schema_version``); unit unspecified
or unknown (``unit``); a points length that is not a multiple of 3 (``points_length``); more
than ``max_points`` points (``too_many_points``); marker_ids neither empty nor one per point
(``marker_ids_length``). Points with a NaN or infinite coordinate are **dropped and counted**
(``RawMarkerFrame.dropped_non_finite``), not rejected: a tracker that writes NaN for an
unreconstructed marker still delivers the rest of its frame. Zero points is a valid, empty frame.

Truth side (replay -> demo/bench): ``encode_truth`` / ``decode_truth`` <-> ``MarkerTruthOut``.

Pose side (bridge -> clients): ``HandPoseOut`` (metres, right-handed tracker frame, quaternions
x, y, z, w) and ``PoseFrame``; ``encode_pose_frame(PoseFrame) -> bytes`` and
``decode_pose_frame(bytes) -> PoseFrame`` round-trip. **No NaN goes on the pose wire**:
HandPoseOut rejects (``InvalidPose``) any non-finite value except in the positions of markers
whose ``marker_valid`` is False; those are sent as 0 and decoded back as NaN. A hand in state
``lost`` has empty pose arrays (``HandPoseOut.lost(side)``).

Status (bridge queryable): ``Status`` <-> ``encode_status`` / ``decode_status``.

Repeated fields are filled from ``ndarray.tolist()`` and read with ``np.array(container)``
(both loops run in C); ``python -m bridge.wire.bench`` prints the cost per message.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from google.protobuf.message import DecodeError

from ..errors import InvalidFrame, InvalidPose, MalformedFrame
from .handtrack.v1 import markers_pb2, pose_pb2, status_pb2

SCHEMA_VERSION = 1
DEFAULT_MAX_POINTS = 200

UNITS: dict[str, int] = {
    "mm": markers_pb2.LENGTH_UNIT_MILLIMETRE,
    "cm": markers_pb2.LENGTH_UNIT_CENTIMETRE,
    "m": markers_pb2.LENGTH_UNIT_METRE,
}
_UNIT_TO_MM: dict[int, float] = {
    markers_pb2.LENGTH_UNIT_MILLIMETRE: 1.0,
    markers_pb2.LENGTH_UNIT_CENTIMETRE: 10.0,
    markers_pb2.LENGTH_UNIT_METRE: 1000.0,
}
SIDES: dict[str, int] = {"left": pose_pb2.SIDE_LEFT, "right": pose_pb2.SIDE_RIGHT}
STATES: dict[str, int] = {
    "tracked": pose_pb2.TRACKING_STATE_TRACKED,
    "relabeled": pose_pb2.TRACKING_STATE_RELABELED,
    "implausible": pose_pb2.TRACKING_STATE_IMPLAUSIBLE,
    "too_few_markers": pose_pb2.TRACKING_STATE_TOO_FEW_MARKERS,
    "lost": pose_pb2.TRACKING_STATE_LOST,
}
METHODS: dict[str, int] = {
    "unspecified": pose_pb2.LABELING_METHOD_UNSPECIFIED,
    "tracking": pose_pb2.LABELING_METHOD_TRACKING,
    "rpa": pose_pb2.LABELING_METHOD_RPA,
    "pca": pose_pb2.LABELING_METHOD_PCA,
    "palmp": pose_pb2.LABELING_METHOD_PALMP,
    "multi": pose_pb2.LABELING_METHOD_MULTI,
}
_SIDE_NAMES = {v: k for k, v in SIDES.items()}
_STATE_NAMES = {v: k for k, v in STATES.items()}
_METHOD_NAMES = {v: k for k, v in METHODS.items()}
OPENXR_JOINTS = 26
_POSE_SHAPES: dict[str, tuple[int, ...]] = {  # HandPoseOut float arrays; -1: any length
    "joint_angles_rad": (-1,),
    "wrist_position_m": (3,),
    "wrist_orientation_xyzw": (4,),
    "openxr_positions_m": (OPENXR_JOINTS, 3),
    "openxr_orientations_xyzw": (OPENXR_JOINTS, 4),
}


# --------------------------------------------------------------------------- markers


@dataclass(frozen=True)
class RawMarkerFrame:
    """A decoded MarkerFrame: finite points in millimetres, tracker frame (right-handed).

    points_mm: (N, 3) float64. marker_ids: (N,) uint32, or None when the frame carried none.
    dropped_non_finite: points of the message left out for a NaN/inf coordinate.
    """

    points_mm: np.ndarray
    source_id: str
    frame_number: int
    tracker_timestamp_ns: int
    sent_timestamp_ns: int
    marker_ids: np.ndarray | None = None
    dropped_non_finite: int = 0


def encode_marker_frame(
    points: Any,
    source_id: str,
    frame_number: int,
    tracker_timestamp_ns: int,
    unit: str = "mm",
    marker_ids: Any = None,
    sent_timestamp_ns: int | None = None,
) -> bytes:
    """Serialize one MarkerFrame.

    points: (N, 3) in ``unit`` ("mm", "cm" or "m"), all finite (else InvalidFrame).
    marker_ids: optional (N,) non-negative ints. sent_timestamp_ns: Unix ns, default now.
    """
    if unit not in UNITS:
        raise InvalidFrame(f"unknown unit {unit!r}; known: {list(UNITS)}")
    pts = np.asarray(points, dtype=np.float64)
    if pts.size == 0:
        pts = pts.reshape(0, 3)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InvalidFrame(f"points must have shape (N, 3), got {pts.shape}")
    if not np.isfinite(pts).all():
        bad = np.flatnonzero(~np.isfinite(pts).all(axis=1))
        raise InvalidFrame(f"non-finite coordinates in points {bad.tolist()}; drop them first")
    msg = markers_pb2.MarkerFrame(
        schema_version=SCHEMA_VERSION,
        source_id=source_id,
        frame_number=int(frame_number),
        tracker_timestamp_ns=int(tracker_timestamp_ns),
        sent_timestamp_ns=time.time_ns() if sent_timestamp_ns is None else int(sent_timestamp_ns),
        unit=UNITS[unit],
        points=pts.ravel().tolist(),
    )
    if marker_ids is not None:
        ids = np.asarray(marker_ids)
        if ids.shape != (len(pts),) or (ids.size and ids.min() < 0):
            raise InvalidFrame(
                f"marker_ids must be {len(pts)} non-negative ints, got shape {ids.shape}"
            )
        msg.marker_ids.extend(ids.astype(np.uint32).tolist())
    return msg.SerializeToString()


def _parse(cls: Any, data: bytes) -> Any:
    try:
        msg = cls.FromString(bytes(data))
    except (DecodeError, TypeError, ValueError) as exc:
        raise MalformedFrame("garbage", f"not a {cls.__name__}: {exc}") from None
    if msg.schema_version != SCHEMA_VERSION:
        what = "missing" if msg.schema_version == 0 else f"{msg.schema_version}, newer than"
        raise MalformedFrame(
            "schema_version",
            f"{cls.__name__} schema version {what} {SCHEMA_VERSION} "
            f"(this bridge reads version {SCHEMA_VERSION})",
        )
    return msg


def decode_marker_frame(data: bytes, max_points: int = DEFAULT_MAX_POINTS) -> RawMarkerFrame:
    """Parse and validate a MarkerFrame; raises MalformedFrame (see the module docstring)."""
    msg = _parse(markers_pb2.MarkerFrame, data)
    scale = _UNIT_TO_MM.get(msg.unit)
    if scale is None:
        raise MalformedFrame("unit", f"length unit {msg.unit} is unspecified or unknown")
    n_values = len(msg.points)
    if n_values % 3:
        raise MalformedFrame("points_length", f"{n_values} coordinates, not a multiple of 3")
    n = n_values // 3
    if n > max_points:
        raise MalformedFrame("too_many_points", f"{n} points, more than {max_points}")
    n_ids = len(msg.marker_ids)
    if n_ids not in (0, n):
        raise MalformedFrame("marker_ids_length", f"{n_ids} marker ids for {n} points")
    pts = np.array(msg.points, dtype=np.float64).reshape(n, 3)
    if scale != 1.0:
        pts *= scale
    ids = np.array(msg.marker_ids, dtype=np.uint32) if n_ids else None
    finite = np.isfinite(pts).all(axis=1)
    dropped = int(n - np.count_nonzero(finite))
    if dropped:
        pts = pts[finite]
        ids = ids[finite] if ids is not None else None
    return RawMarkerFrame(
        points_mm=pts,
        source_id=msg.source_id,
        frame_number=msg.frame_number,
        tracker_timestamp_ns=msg.tracker_timestamp_ns,
        sent_timestamp_ns=msg.sent_timestamp_ns,
        marker_ids=ids,
        dropped_non_finite=dropped,
    )


# --------------------------------------------------------------------------- truth


@dataclass(frozen=True)
class MarkerTruthOut:
    """Ground truth of one MarkerFrame: per point, its marker-set label and hand (-1: ghost).

    labels, hand_index: (N,) int64, in the order of the MarkerFrame's points.
    hand_sides: side of hand 0, 1, ... ("left"/"right").
    """

    source_id: str
    frame_number: int
    labels: np.ndarray
    hand_index: np.ndarray
    hand_sides: tuple[str, ...]
    marker_set: str = "han19"

    def __post_init__(self) -> None:
        labels = _readonly(self.labels, np.int64)
        hands = _readonly(self.hand_index, np.int64)
        if labels.ndim != 1 or hands.shape != labels.shape:
            raise InvalidFrame(
                f"labels and hand_index must be two (N,) arrays, got {labels.shape}, {hands.shape}"
            )
        for s in self.hand_sides:
            if s not in SIDES:
                raise InvalidFrame(f"unknown side {s!r}; known: {list(SIDES)}")
        if labels.size and labels.min() < -1:
            raise InvalidFrame(f"labels must be >= -1, got {labels.min()}")
        if hands.size and not (-1 <= hands.min() and hands.max() < len(self.hand_sides)):
            raise InvalidFrame(
                f"hand_index must lie in [-1, {len(self.hand_sides)}), got "
                f"[{hands.min()}, {hands.max()}]"
            )
        object.__setattr__(self, "labels", labels)
        object.__setattr__(self, "hand_index", hands)
        object.__setattr__(self, "hand_sides", tuple(self.hand_sides))


def encode_truth(truth: MarkerTruthOut) -> bytes:
    """Serialize a MarkerTruth."""
    return markers_pb2.MarkerTruth(
        schema_version=SCHEMA_VERSION,
        source_id=truth.source_id,
        frame_number=truth.frame_number,
        labels=truth.labels.tolist(),
        hand_index=truth.hand_index.tolist(),
        hand_sides=[SIDES[s] for s in truth.hand_sides],
        marker_set=truth.marker_set,
    ).SerializeToString()


def decode_truth(data: bytes) -> MarkerTruthOut:
    """Parse a MarkerTruth.

    Raises MalformedFrame: ``garbage``, ``schema_version``, ``enum`` (unknown side),
    ``truth_length`` (labels and hand_index of different lengths or out of range).
    """
    msg = _parse(markers_pb2.MarkerTruth, data)
    sides = []
    for s in msg.hand_sides:
        if s not in _SIDE_NAMES:
            raise MalformedFrame("enum", f"unknown side {s} in MarkerTruth.hand_sides")
        sides.append(_SIDE_NAMES[s])
    try:
        return MarkerTruthOut(
            source_id=msg.source_id,
            frame_number=msg.frame_number,
            labels=np.array(msg.labels, dtype=np.int64),
            hand_index=np.array(msg.hand_index, dtype=np.int64),
            hand_sides=tuple(sides),
            marker_set=msg.marker_set,
        )
    except InvalidFrame as exc:
        raise MalformedFrame("truth_length", str(exc)) from None


# --------------------------------------------------------------------------- poses


def _readonly(value: Any, dtype: Any) -> np.ndarray:
    arr = np.array(value, dtype=dtype)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class HandPoseOut:
    """One hand as the bridge publishes it. Metres, the tracker's right-handed world frame.

    marker_positions_m: (M, 3), marker-set order; NaN allowed (and sent as 0) where
    marker_valid (M,) is False. joint_angles_rad: (J,), order of bridge.ik.JOINT_NAMES.
    wrist_position_m (3,), wrist_orientation_xyzw (4,) unit quaternion. openxr_positions_m
    (26, 3) and openxr_orientations_xyzw (26, 4): XR_EXT_hand_tracking joints. In state "lost"
    every array may be empty (size 0). side: "left"/"right"; state: a key of STATES;
    labeling_method: a key of METHODS. ik_residual_mm: RMS marker residual after IK, mm.
    """

    side: str
    state: str
    labeling_method: str
    marker_positions_m: np.ndarray
    marker_valid: np.ndarray
    joint_angles_rad: np.ndarray
    wrist_position_m: np.ndarray
    wrist_orientation_xyzw: np.ndarray
    openxr_positions_m: np.ndarray
    openxr_orientations_xyzw: np.ndarray
    ik_residual_mm: float = 0.0
    ik_iterations: int = 0

    def __post_init__(self) -> None:
        for name, table in (("side", SIDES), ("state", STATES), ("labeling_method", METHODS)):
            if getattr(self, name) not in table:
                raise InvalidPose(f"unknown {name} {getattr(self, name)!r}; known: {list(table)}")
        valid = np.array(self.marker_valid, dtype=bool).reshape(-1)
        markers = np.array(self.marker_positions_m, dtype=np.float64)
        if markers.size == 0:
            markers = markers.reshape(0, 3)
        if markers.ndim != 2 or markers.shape[1] != 3:
            raise InvalidPose(f"marker_positions_m must have shape (M, 3), got {markers.shape}")
        if len(markers) != len(valid):
            raise InvalidPose(
                f"marker_positions_m has {len(markers)} markers, marker_valid {len(valid)}"
            )
        arrays = {"marker_positions_m": markers, "marker_valid": valid}
        for name, shape in _POSE_SHAPES.items():
            arr = np.array(getattr(self, name), dtype=np.float64)
            if arr.size == 0:
                arr = arr.reshape((0,) + shape[1:])
            elif arr.ndim != len(shape) or (shape[0] != -1 and arr.shape != shape):
                raise InvalidPose(f"{name} must have shape {shape} (or be empty), got {arr.shape}")
            arrays[name] = arr
        # one finite check over every value that goes on the wire (the error path says where)
        floats = [markers[valid].ravel()] + [arrays[n].ravel() for n in _POSE_SHAPES]
        if not np.isfinite(np.concatenate(floats)).all():
            if not np.isfinite(markers[valid]).all():
                raise InvalidPose("non-finite position of a marker with marker_valid True")
            bad = next(n for n in _POSE_SHAPES if not np.isfinite(arrays[n]).all())
            raise InvalidPose(f"non-finite value in {bad}")
        quats = np.concatenate(
            [arrays["wrist_orientation_xyzw"].reshape(-1, 4), arrays["openxr_orientations_xyzw"]]
        )
        if len(quats) and np.abs(np.einsum("ij,ij->i", quats, quats) - 1.0).max() > 2e-3:
            raise InvalidPose(
                "a quaternion of wrist_orientation_xyzw or "
                "openxr_orientations_xyzw has a norm that is not 1"
            )
        markers[~valid] = np.nan
        for name, arr in arrays.items():
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if (self.wrist_position_m.size == 0) != (self.wrist_orientation_xyzw.size == 0):
            raise InvalidPose("wrist_position_m and wrist_orientation_xyzw: both or neither")
        if (self.openxr_positions_m.size == 0) != (self.openxr_orientations_xyzw.size == 0):
            raise InvalidPose("openxr_positions_m and openxr_orientations_xyzw: both or neither")
        if not np.isfinite(self.ik_residual_mm) or self.ik_residual_mm < 0:
            raise InvalidPose(f"ik_residual_mm must be finite and >= 0, got {self.ik_residual_mm}")
        if int(self.ik_iterations) < 0:
            raise InvalidPose(f"ik_iterations must be >= 0, got {self.ik_iterations}")
        object.__setattr__(self, "ik_residual_mm", float(self.ik_residual_mm))
        object.__setattr__(self, "ik_iterations", int(self.ik_iterations))

    @classmethod
    def owned(cls, side: str, state: str, labeling_method: str, marker_positions_m: np.ndarray,
              marker_valid: np.ndarray, joint_angles_rad: np.ndarray,
              wrist_position_m: np.ndarray, wrist_orientation_xyzw: np.ndarray,
              openxr_positions_m: np.ndarray, openxr_orientations_xyzw: np.ndarray,
              ik_residual_mm: float = 0.0, ik_iterations: int = 0) -> HandPoseOut:
        """A HandPoseOut from float64 arrays the caller hands over (the bridge's own poses):
        they become read-only in place instead of being copied, and the markers must already
        be NaN where not valid. Checks the names, the shapes and that every value on the wire
        is finite (InvalidPose), not the quaternions' norms (the IK's are unit by
        construction); about half the constructor's time (25 against 48 us on the AMD EPYC VM).
        """
        for value, table, name in ((side, SIDES, "side"), (state, STATES, "state"),
                                   (labeling_method, METHODS, "labeling_method")):
            if value not in table:
                raise InvalidPose(f"unknown {name} {value!r}; known: {list(table)}")
        n = len(marker_valid)
        pose = (joint_angles_rad, wrist_position_m, wrist_orientation_xyzw, openxr_positions_m,
                openxr_orientations_xyzw)
        if (marker_positions_m.shape != (n, 3) or marker_valid.dtype != np.bool_
                or joint_angles_rad.ndim != 1
                or any(a.dtype != np.float64 for a in (marker_positions_m, *pose))
                or not (wrist_position_m.shape == (3,) and wrist_orientation_xyzw.shape == (4,)
                        or wrist_position_m.size == wrist_orientation_xyzw.size == 0)
                or not (openxr_positions_m.shape == (OPENXR_JOINTS, 3)
                        and openxr_orientations_xyzw.shape == (OPENXR_JOINTS, 4)
                        or openxr_positions_m.size == openxr_orientations_xyzw.size == 0)):
            raise InvalidPose("owned pose arrays of the wrong shapes or types; use HandPoseOut()")
        values = np.concatenate([marker_positions_m[marker_valid].ravel()]
                                + [a.ravel() for a in pose])
        if not np.isfinite(values).all() or not (math.isfinite(ik_residual_mm)
                                                  and ik_residual_mm >= 0):
            raise InvalidPose("a non-finite value in an owned pose")
        out = object.__new__(cls)
        for name, value in (("side", side), ("state", state),
                            ("labeling_method", labeling_method),
                            ("marker_positions_m", marker_positions_m),
                            ("marker_valid", marker_valid),
                            ("joint_angles_rad", joint_angles_rad),
                            ("wrist_position_m", wrist_position_m),
                            ("wrist_orientation_xyzw", wrist_orientation_xyzw),
                            ("openxr_positions_m", openxr_positions_m),
                            ("openxr_orientations_xyzw", openxr_orientations_xyzw),
                            ("ik_residual_mm", float(ik_residual_mm)),
                            ("ik_iterations", int(ik_iterations))):
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
            object.__setattr__(out, name, value)
        return out

    @classmethod
    def lost(cls, side: str, n_markers: int = 0) -> HandPoseOut:
        """A hand that is not found: state "lost", no pose (empty arrays), markers invalid."""
        e = np.zeros(0)
        return cls(
            side=side,
            state="lost",
            labeling_method="unspecified",
            marker_positions_m=np.full((n_markers, 3), np.nan),
            marker_valid=np.zeros(n_markers, bool),
            joint_angles_rad=e,
            wrist_position_m=e,
            wrist_orientation_xyzw=e,
            openxr_positions_m=e,
            openxr_orientations_xyzw=e,
        )


@dataclass(frozen=True)
class PoseFrame:
    """One HandPoseFrame: the hands found in one MarkerFrame, with its timestamps (ns).

    tracker_timestamp_ns / sent_timestamp_ns / frame_number are copied from the MarkerFrame;
    bridge_receive_ns / bridge_publish_ns are the bridge's wall clock (Unix epoch ns).
    """

    source_id: str
    frame_number: int
    tracker_timestamp_ns: int = 0
    sent_timestamp_ns: int = 0
    bridge_receive_ns: int = 0
    bridge_publish_ns: int = 0
    hands: tuple[HandPoseOut, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        object.__setattr__(self, "hands", tuple(self.hands))
        for h in self.hands:
            if not isinstance(h, HandPoseOut):
                raise InvalidPose(f"hands must be HandPoseOut, got {type(h).__name__}")


def _add_hand(frame: pose_pb2.HandPoseFrame, h: HandPoseOut) -> None:
    """Append h to frame.hands, built in place (a HandPose built apart is copied in)."""
    markers = np.where(h.marker_valid[:, None], h.marker_positions_m, 0.0)
    msg = frame.hands.add(
        side=SIDES[h.side],
        state=STATES[h.state],
        labeling_method=METHODS[h.labeling_method],
        marker_positions_m=markers.ravel().tolist(),
        marker_valid=h.marker_valid.tolist(),
        joint_angles_rad=h.joint_angles_rad.tolist(),
        joint_positions_m=h.openxr_positions_m.ravel().tolist(),
        joint_orientations_xyzw=h.openxr_orientations_xyzw.ravel().tolist(),
        ik_residual_mm=h.ik_residual_mm,
        ik_iterations=h.ik_iterations,
    )
    if h.wrist_position_m.size:
        msg.wrist.position_m.extend(h.wrist_position_m.tolist())
        msg.wrist.orientation_xyzw.extend(h.wrist_orientation_xyzw.tolist())


def encode_pose_frame(frame: PoseFrame, bridge_publish_ns: int | None = None) -> bytes:
    """Serialize a PoseFrame to HandPoseFrame bytes (float32 on the wire); bridge_publish_ns
    (Unix epoch ns) in place of the frame's own, as the bridge stamps it just before sending.
    """
    msg = pose_pb2.HandPoseFrame(
        schema_version=SCHEMA_VERSION,
        source_id=frame.source_id,
        frame_number=frame.frame_number,
        tracker_timestamp_ns=frame.tracker_timestamp_ns,
        sent_timestamp_ns=frame.sent_timestamp_ns,
        bridge_receive_ns=frame.bridge_receive_ns,
        bridge_publish_ns=(frame.bridge_publish_ns if bridge_publish_ns is None
                           else bridge_publish_ns),
    )
    for h in frame.hands:
        _add_hand(msg, h)
    return msg.SerializeToString()


def _hand_from_message(m: pose_pb2.HandPose) -> HandPoseOut:
    names = []
    for value, table, what in (
        (m.side, _SIDE_NAMES, "side"),
        (m.state, _STATE_NAMES, "state"),
        (m.labeling_method, _METHOD_NAMES, "labeling_method"),
    ):
        if value not in table:
            raise MalformedFrame("enum", f"unknown {what} {value}")
        names.append(table[value])
    valid = np.array(m.marker_valid, dtype=bool)
    n_pos = len(m.marker_positions_m)
    if n_pos != 3 * len(valid):
        raise MalformedFrame("shape", f"{n_pos} marker coordinates for {len(valid)} markers")
    markers = np.array(m.marker_positions_m, dtype=np.float64).reshape(-1, 3)
    markers[~valid] = np.nan
    try:
        return HandPoseOut(
            side=names[0],
            state=names[1],
            labeling_method=names[2],
            marker_positions_m=markers,
            marker_valid=valid,
            joint_angles_rad=np.array(m.joint_angles_rad, dtype=np.float64),
            wrist_position_m=np.array(m.wrist.position_m, dtype=np.float64),
            wrist_orientation_xyzw=np.array(m.wrist.orientation_xyzw, dtype=np.float64),
            openxr_positions_m=_reshape(m.joint_positions_m, 3),
            openxr_orientations_xyzw=_reshape(m.joint_orientations_xyzw, 4),
            ik_residual_mm=m.ik_residual_mm,
            ik_iterations=m.ik_iterations,
        )
    except InvalidPose as exc:
        reason = "non_finite" if "non-finite" in str(exc) else "shape"
        raise MalformedFrame(reason, str(exc)) from None


def _reshape(values: Any, width: int) -> np.ndarray:
    if len(values) % width:
        raise MalformedFrame("shape", f"{len(values)} values, not a multiple of {width}")
    return np.array(values, dtype=np.float64).reshape(-1, width)


def decode_pose_frame(data: bytes) -> PoseFrame:
    """Parse a HandPoseFrame; invalid markers' positions come back as NaN.

    Raises MalformedFrame: ``garbage``, ``schema_version``, ``enum``, ``shape``, ``non_finite``.
    """
    msg = _parse(pose_pb2.HandPoseFrame, data)
    return PoseFrame(
        source_id=msg.source_id,
        frame_number=msg.frame_number,
        tracker_timestamp_ns=msg.tracker_timestamp_ns,
        sent_timestamp_ns=msg.sent_timestamp_ns,
        bridge_receive_ns=msg.bridge_receive_ns,
        bridge_publish_ns=msg.bridge_publish_ns,
        hands=tuple(_hand_from_message(h) for h in msg.hands),
    )


# --------------------------------------------------------------------------- status


@dataclass(frozen=True)
class Status:
    """The bridge's status (reply of ``handtrack/v1/status/<bridge_id>``); see status.proto."""

    bridge_id: str
    software_version: str = ""
    marker_set: str = ""
    marker_names: tuple[str, ...] = ()
    joint_names: tuple[str, ...] = ()
    labeling_method: str = "unspecified"
    sides: tuple[str, ...] = ()
    source_ids: tuple[str, ...] = ()
    started_unix_ns: int = 0
    frames_received: int = 0
    frames_published: int = 0
    frames_malformed: int = 0
    frames_skipped: int = 0
    relabels: int = 0
    latency_p50_ms: float = 0.0
    latency_p99_ms: float = 0.0

    def __post_init__(self) -> None:
        if self.labeling_method not in METHODS:
            raise InvalidPose(f"unknown labeling method {self.labeling_method!r}")
        for s in self.sides:
            if s not in SIDES:
                raise InvalidPose(f"unknown side {s!r}; known: {list(SIDES)}")
        for name in ("marker_names", "joint_names", "sides", "source_ids"):
            object.__setattr__(self, name, tuple(getattr(self, name)))


_STATUS_SCALARS = (
    "bridge_id", "software_version", "marker_set", "started_unix_ns", "frames_received",
    "frames_published", "frames_malformed", "frames_skipped", "relabels", "latency_p50_ms",
    "latency_p99_ms",
)  # fmt: skip


def encode_status(status: Status) -> bytes:
    """Serialize a BridgeStatus."""
    return status_pb2.BridgeStatus(
        schema_version=SCHEMA_VERSION,
        marker_names=list(status.marker_names),
        joint_names=list(status.joint_names),
        labeling_method=METHODS[status.labeling_method],
        sides=[SIDES[s] for s in status.sides],
        source_ids=list(status.source_ids),
        **{k: getattr(status, k) for k in _STATUS_SCALARS},
    ).SerializeToString()


def decode_status(data: bytes) -> Status:
    """Parse a BridgeStatus; raises MalformedFrame (``garbage``, ``schema_version``, ``enum``)."""
    msg = _parse(status_pb2.BridgeStatus, data)
    if msg.labeling_method not in _METHOD_NAMES or any(s not in _SIDE_NAMES for s in msg.sides):
        raise MalformedFrame("enum", "unknown labeling method or side in BridgeStatus")
    return Status(
        marker_names=tuple(msg.marker_names),
        joint_names=tuple(msg.joint_names),
        labeling_method=_METHOD_NAMES[msg.labeling_method],
        sides=tuple(_SIDE_NAMES[s] for s in msg.sides),
        source_ids=tuple(msg.source_ids),
        **{k: getattr(msg, k) for k in _STATUS_SCALARS},
    )


__all__ = [
    "DEFAULT_MAX_POINTS",
    "METHODS",
    "SCHEMA_VERSION",
    "SIDES",
    "STATES",
    "UNITS",
    "HandPoseOut",
    "MarkerTruthOut",
    "PoseFrame",
    "RawMarkerFrame",
    "Status",
    "decode_marker_frame",
    "decode_pose_frame",
    "decode_status",
    "decode_truth",
    "encode_marker_frame",
    "encode_pose_frame",
    "encode_status",
    "encode_truth",
]
