from fwav_client.v1 import common_pb2 as _common_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class RecordedSample(_message.Message):
    __slots__ = ("time_s", "position_m")
    TIME_S_FIELD_NUMBER: _ClassVar[int]
    POSITION_M_FIELD_NUMBER: _ClassVar[int]
    time_s: float
    position_m: _common_pb2.Vector3
    def __init__(self, time_s: _Optional[float] = ..., position_m: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ...) -> None: ...

class EvaluateTrackingRequest(_message.Message):
    __slots__ = ("trajectory", "samples", "start_s", "end_s", "origin_policy", "origin_m", "drop_duplicate_times")
    TRAJECTORY_FIELD_NUMBER: _ClassVar[int]
    SAMPLES_FIELD_NUMBER: _ClassVar[int]
    START_S_FIELD_NUMBER: _ClassVar[int]
    END_S_FIELD_NUMBER: _ClassVar[int]
    ORIGIN_POLICY_FIELD_NUMBER: _ClassVar[int]
    ORIGIN_M_FIELD_NUMBER: _ClassVar[int]
    DROP_DUPLICATE_TIMES_FIELD_NUMBER: _ClassVar[int]
    trajectory: _common_pb2.Trajectory
    samples: _containers.RepeatedCompositeFieldContainer[RecordedSample]
    start_s: float
    end_s: float
    origin_policy: _common_pb2.OriginPolicy
    origin_m: _common_pb2.Vector3
    drop_duplicate_times: bool
    def __init__(self, trajectory: _Optional[_Union[_common_pb2.Trajectory, _Mapping]] = ..., samples: _Optional[_Iterable[_Union[RecordedSample, _Mapping]]] = ..., start_s: _Optional[float] = ..., end_s: _Optional[float] = ..., origin_policy: _Optional[_Union[_common_pb2.OriginPolicy, str]] = ..., origin_m: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., drop_duplicate_times: _Optional[bool] = ...) -> None: ...

class EvaluateTrackingResponse(_message.Message):
    __slots__ = ("report",)
    REPORT_FIELD_NUMBER: _ClassVar[int]
    report: _common_pb2.TrackingReport
    def __init__(self, report: _Optional[_Union[_common_pb2.TrackingReport, _Mapping]] = ...) -> None: ...
