from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class Side(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    SIDE_UNSPECIFIED: _ClassVar[Side]
    SIDE_LEFT: _ClassVar[Side]
    SIDE_RIGHT: _ClassVar[Side]

class TrackingState(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    TRACKING_STATE_UNSPECIFIED: _ClassVar[TrackingState]
    TRACKING_STATE_TRACKED: _ClassVar[TrackingState]
    TRACKING_STATE_RELABELED: _ClassVar[TrackingState]
    TRACKING_STATE_IMPLAUSIBLE: _ClassVar[TrackingState]
    TRACKING_STATE_TOO_FEW_MARKERS: _ClassVar[TrackingState]
    TRACKING_STATE_LOST: _ClassVar[TrackingState]

class LabelingMethod(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    LABELING_METHOD_UNSPECIFIED: _ClassVar[LabelingMethod]
    LABELING_METHOD_TRACKING: _ClassVar[LabelingMethod]
    LABELING_METHOD_RPA: _ClassVar[LabelingMethod]
    LABELING_METHOD_PCA: _ClassVar[LabelingMethod]
    LABELING_METHOD_PALMP: _ClassVar[LabelingMethod]
    LABELING_METHOD_MULTI: _ClassVar[LabelingMethod]
SIDE_UNSPECIFIED: Side
SIDE_LEFT: Side
SIDE_RIGHT: Side
TRACKING_STATE_UNSPECIFIED: TrackingState
TRACKING_STATE_TRACKED: TrackingState
TRACKING_STATE_RELABELED: TrackingState
TRACKING_STATE_IMPLAUSIBLE: TrackingState
TRACKING_STATE_TOO_FEW_MARKERS: TrackingState
TRACKING_STATE_LOST: TrackingState
LABELING_METHOD_UNSPECIFIED: LabelingMethod
LABELING_METHOD_TRACKING: LabelingMethod
LABELING_METHOD_RPA: LabelingMethod
LABELING_METHOD_PCA: LabelingMethod
LABELING_METHOD_PALMP: LabelingMethod
LABELING_METHOD_MULTI: LabelingMethod

class Pose(_message.Message):
    __slots__ = ("position_m", "orientation_xyzw")
    POSITION_M_FIELD_NUMBER: _ClassVar[int]
    ORIENTATION_XYZW_FIELD_NUMBER: _ClassVar[int]
    position_m: _containers.RepeatedScalarFieldContainer[float]
    orientation_xyzw: _containers.RepeatedScalarFieldContainer[float]
    def __init__(self, position_m: _Optional[_Iterable[float]] = ..., orientation_xyzw: _Optional[_Iterable[float]] = ...) -> None: ...

class HandPose(_message.Message):
    __slots__ = ("side", "state", "labeling_method", "marker_positions_m", "marker_valid", "joint_angles_rad", "wrist", "joint_positions_m", "joint_orientations_xyzw", "ik_residual_mm", "ik_iterations")
    SIDE_FIELD_NUMBER: _ClassVar[int]
    STATE_FIELD_NUMBER: _ClassVar[int]
    LABELING_METHOD_FIELD_NUMBER: _ClassVar[int]
    MARKER_POSITIONS_M_FIELD_NUMBER: _ClassVar[int]
    MARKER_VALID_FIELD_NUMBER: _ClassVar[int]
    JOINT_ANGLES_RAD_FIELD_NUMBER: _ClassVar[int]
    WRIST_FIELD_NUMBER: _ClassVar[int]
    JOINT_POSITIONS_M_FIELD_NUMBER: _ClassVar[int]
    JOINT_ORIENTATIONS_XYZW_FIELD_NUMBER: _ClassVar[int]
    IK_RESIDUAL_MM_FIELD_NUMBER: _ClassVar[int]
    IK_ITERATIONS_FIELD_NUMBER: _ClassVar[int]
    side: Side
    state: TrackingState
    labeling_method: LabelingMethod
    marker_positions_m: _containers.RepeatedScalarFieldContainer[float]
    marker_valid: _containers.RepeatedScalarFieldContainer[bool]
    joint_angles_rad: _containers.RepeatedScalarFieldContainer[float]
    wrist: Pose
    joint_positions_m: _containers.RepeatedScalarFieldContainer[float]
    joint_orientations_xyzw: _containers.RepeatedScalarFieldContainer[float]
    ik_residual_mm: float
    ik_iterations: int
    def __init__(self, side: _Optional[_Union[Side, str]] = ..., state: _Optional[_Union[TrackingState, str]] = ..., labeling_method: _Optional[_Union[LabelingMethod, str]] = ..., marker_positions_m: _Optional[_Iterable[float]] = ..., marker_valid: _Optional[_Iterable[bool]] = ..., joint_angles_rad: _Optional[_Iterable[float]] = ..., wrist: _Optional[_Union[Pose, _Mapping]] = ..., joint_positions_m: _Optional[_Iterable[float]] = ..., joint_orientations_xyzw: _Optional[_Iterable[float]] = ..., ik_residual_mm: _Optional[float] = ..., ik_iterations: _Optional[int] = ...) -> None: ...

class HandPoseFrame(_message.Message):
    __slots__ = ("schema_version", "source_id", "frame_number", "tracker_timestamp_ns", "sent_timestamp_ns", "bridge_receive_ns", "bridge_publish_ns", "hands")
    SCHEMA_VERSION_FIELD_NUMBER: _ClassVar[int]
    SOURCE_ID_FIELD_NUMBER: _ClassVar[int]
    FRAME_NUMBER_FIELD_NUMBER: _ClassVar[int]
    TRACKER_TIMESTAMP_NS_FIELD_NUMBER: _ClassVar[int]
    SENT_TIMESTAMP_NS_FIELD_NUMBER: _ClassVar[int]
    BRIDGE_RECEIVE_NS_FIELD_NUMBER: _ClassVar[int]
    BRIDGE_PUBLISH_NS_FIELD_NUMBER: _ClassVar[int]
    HANDS_FIELD_NUMBER: _ClassVar[int]
    schema_version: int
    source_id: str
    frame_number: int
    tracker_timestamp_ns: int
    sent_timestamp_ns: int
    bridge_receive_ns: int
    bridge_publish_ns: int
    hands: _containers.RepeatedCompositeFieldContainer[HandPose]
    def __init__(self, schema_version: _Optional[int] = ..., source_id: _Optional[str] = ..., frame_number: _Optional[int] = ..., tracker_timestamp_ns: _Optional[int] = ..., sent_timestamp_ns: _Optional[int] = ..., bridge_receive_ns: _Optional[int] = ..., bridge_publish_ns: _Optional[int] = ..., hands: _Optional[_Iterable[_Union[HandPose, _Mapping]]] = ...) -> None: ...
