from bridge.wire.handtrack.v1 import pose_pb2 as _pose_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class LengthUnit(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    LENGTH_UNIT_UNSPECIFIED: _ClassVar[LengthUnit]
    LENGTH_UNIT_MILLIMETRE: _ClassVar[LengthUnit]
    LENGTH_UNIT_CENTIMETRE: _ClassVar[LengthUnit]
    LENGTH_UNIT_METRE: _ClassVar[LengthUnit]
LENGTH_UNIT_UNSPECIFIED: LengthUnit
LENGTH_UNIT_MILLIMETRE: LengthUnit
LENGTH_UNIT_CENTIMETRE: LengthUnit
LENGTH_UNIT_METRE: LengthUnit

class MarkerFrame(_message.Message):
    __slots__ = ("schema_version", "source_id", "frame_number", "tracker_timestamp_ns", "sent_timestamp_ns", "unit", "points", "marker_ids")
    SCHEMA_VERSION_FIELD_NUMBER: _ClassVar[int]
    SOURCE_ID_FIELD_NUMBER: _ClassVar[int]
    FRAME_NUMBER_FIELD_NUMBER: _ClassVar[int]
    TRACKER_TIMESTAMP_NS_FIELD_NUMBER: _ClassVar[int]
    SENT_TIMESTAMP_NS_FIELD_NUMBER: _ClassVar[int]
    UNIT_FIELD_NUMBER: _ClassVar[int]
    POINTS_FIELD_NUMBER: _ClassVar[int]
    MARKER_IDS_FIELD_NUMBER: _ClassVar[int]
    schema_version: int
    source_id: str
    frame_number: int
    tracker_timestamp_ns: int
    sent_timestamp_ns: int
    unit: LengthUnit
    points: _containers.RepeatedScalarFieldContainer[float]
    marker_ids: _containers.RepeatedScalarFieldContainer[int]
    def __init__(self, schema_version: _Optional[int] = ..., source_id: _Optional[str] = ..., frame_number: _Optional[int] = ..., tracker_timestamp_ns: _Optional[int] = ..., sent_timestamp_ns: _Optional[int] = ..., unit: _Optional[_Union[LengthUnit, str]] = ..., points: _Optional[_Iterable[float]] = ..., marker_ids: _Optional[_Iterable[int]] = ...) -> None: ...

class MarkerTruth(_message.Message):
    __slots__ = ("schema_version", "source_id", "frame_number", "labels", "hand_index", "hand_sides", "marker_set")
    SCHEMA_VERSION_FIELD_NUMBER: _ClassVar[int]
    SOURCE_ID_FIELD_NUMBER: _ClassVar[int]
    FRAME_NUMBER_FIELD_NUMBER: _ClassVar[int]
    LABELS_FIELD_NUMBER: _ClassVar[int]
    HAND_INDEX_FIELD_NUMBER: _ClassVar[int]
    HAND_SIDES_FIELD_NUMBER: _ClassVar[int]
    MARKER_SET_FIELD_NUMBER: _ClassVar[int]
    schema_version: int
    source_id: str
    frame_number: int
    labels: _containers.RepeatedScalarFieldContainer[int]
    hand_index: _containers.RepeatedScalarFieldContainer[int]
    hand_sides: _containers.RepeatedScalarFieldContainer[_pose_pb2.Side]
    marker_set: str
    def __init__(self, schema_version: _Optional[int] = ..., source_id: _Optional[str] = ..., frame_number: _Optional[int] = ..., labels: _Optional[_Iterable[int]] = ..., hand_index: _Optional[_Iterable[int]] = ..., hand_sides: _Optional[_Iterable[_Union[_pose_pb2.Side, str]]] = ..., marker_set: _Optional[str] = ...) -> None: ...
