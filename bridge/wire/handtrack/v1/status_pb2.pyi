from bridge.wire.handtrack.v1 import pose_pb2 as _pose_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class BridgeStatus(_message.Message):
    __slots__ = ("schema_version", "bridge_id", "software_version", "marker_set", "marker_names", "joint_names", "labeling_method", "sides", "source_ids", "started_unix_ns", "frames_received", "frames_published", "frames_malformed", "frames_skipped", "relabels", "latency_p50_ms", "latency_p99_ms")
    SCHEMA_VERSION_FIELD_NUMBER: _ClassVar[int]
    BRIDGE_ID_FIELD_NUMBER: _ClassVar[int]
    SOFTWARE_VERSION_FIELD_NUMBER: _ClassVar[int]
    MARKER_SET_FIELD_NUMBER: _ClassVar[int]
    MARKER_NAMES_FIELD_NUMBER: _ClassVar[int]
    JOINT_NAMES_FIELD_NUMBER: _ClassVar[int]
    LABELING_METHOD_FIELD_NUMBER: _ClassVar[int]
    SIDES_FIELD_NUMBER: _ClassVar[int]
    SOURCE_IDS_FIELD_NUMBER: _ClassVar[int]
    STARTED_UNIX_NS_FIELD_NUMBER: _ClassVar[int]
    FRAMES_RECEIVED_FIELD_NUMBER: _ClassVar[int]
    FRAMES_PUBLISHED_FIELD_NUMBER: _ClassVar[int]
    FRAMES_MALFORMED_FIELD_NUMBER: _ClassVar[int]
    FRAMES_SKIPPED_FIELD_NUMBER: _ClassVar[int]
    RELABELS_FIELD_NUMBER: _ClassVar[int]
    LATENCY_P50_MS_FIELD_NUMBER: _ClassVar[int]
    LATENCY_P99_MS_FIELD_NUMBER: _ClassVar[int]
    schema_version: int
    bridge_id: str
    software_version: str
    marker_set: str
    marker_names: _containers.RepeatedScalarFieldContainer[str]
    joint_names: _containers.RepeatedScalarFieldContainer[str]
    labeling_method: _pose_pb2.LabelingMethod
    sides: _containers.RepeatedScalarFieldContainer[_pose_pb2.Side]
    source_ids: _containers.RepeatedScalarFieldContainer[str]
    started_unix_ns: int
    frames_received: int
    frames_published: int
    frames_malformed: int
    frames_skipped: int
    relabels: int
    latency_p50_ms: float
    latency_p99_ms: float
    def __init__(self, schema_version: _Optional[int] = ..., bridge_id: _Optional[str] = ..., software_version: _Optional[str] = ..., marker_set: _Optional[str] = ..., marker_names: _Optional[_Iterable[str]] = ..., joint_names: _Optional[_Iterable[str]] = ..., labeling_method: _Optional[_Union[_pose_pb2.LabelingMethod, str]] = ..., sides: _Optional[_Iterable[_Union[_pose_pb2.Side, str]]] = ..., source_ids: _Optional[_Iterable[str]] = ..., started_unix_ns: _Optional[int] = ..., frames_received: _Optional[int] = ..., frames_published: _Optional[int] = ..., frames_malformed: _Optional[int] = ..., frames_skipped: _Optional[int] = ..., relabels: _Optional[int] = ..., latency_p50_ms: _Optional[float] = ..., latency_p99_ms: _Optional[float] = ...) -> None: ...
