from fwav_client.v1 import common_pb2 as _common_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class EvaluationOrigin(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    EVALUATION_ORIGIN_UNSPECIFIED: _ClassVar[EvaluationOrigin]
    EVALUATION_ORIGIN_FIRST_SAMPLE: _ClassVar[EvaluationOrigin]
    EVALUATION_ORIGIN_ABSOLUTE: _ClassVar[EvaluationOrigin]
    EVALUATION_ORIGIN_FIXED: _ClassVar[EvaluationOrigin]
EVALUATION_ORIGIN_UNSPECIFIED: EvaluationOrigin
EVALUATION_ORIGIN_FIRST_SAMPLE: EvaluationOrigin
EVALUATION_ORIGIN_ABSOLUTE: EvaluationOrigin
EVALUATION_ORIGIN_FIXED: EvaluationOrigin

class RecordedSample(_message.Message):
    __slots__ = ("time_s", "position_m")
    TIME_S_FIELD_NUMBER: _ClassVar[int]
    POSITION_M_FIELD_NUMBER: _ClassVar[int]
    time_s: float
    position_m: _common_pb2.Vector3
    def __init__(self, time_s: _Optional[float] = ..., position_m: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ...) -> None: ...

class EvaluateTrackingRequest(_message.Message):
    __slots__ = ("trajectory", "samples", "from_s", "to_s", "origin", "origin_m", "drop_duplicate_times")
    TRAJECTORY_FIELD_NUMBER: _ClassVar[int]
    SAMPLES_FIELD_NUMBER: _ClassVar[int]
    FROM_S_FIELD_NUMBER: _ClassVar[int]
    TO_S_FIELD_NUMBER: _ClassVar[int]
    ORIGIN_FIELD_NUMBER: _ClassVar[int]
    ORIGIN_M_FIELD_NUMBER: _ClassVar[int]
    DROP_DUPLICATE_TIMES_FIELD_NUMBER: _ClassVar[int]
    trajectory: _common_pb2.Trajectory
    samples: _containers.RepeatedCompositeFieldContainer[RecordedSample]
    from_s: float
    to_s: float
    origin: EvaluationOrigin
    origin_m: _common_pb2.Vector3
    drop_duplicate_times: bool
    def __init__(self, trajectory: _Optional[_Union[_common_pb2.Trajectory, _Mapping]] = ..., samples: _Optional[_Iterable[_Union[RecordedSample, _Mapping]]] = ..., from_s: _Optional[float] = ..., to_s: _Optional[float] = ..., origin: _Optional[_Union[EvaluationOrigin, str]] = ..., origin_m: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., drop_duplicate_times: _Optional[bool] = ...) -> None: ...

class EvaluateTrackingResponse(_message.Message):
    __slots__ = ("report",)
    REPORT_FIELD_NUMBER: _ClassVar[int]
    report: _common_pb2.TrackingReport
    def __init__(self, report: _Optional[_Union[_common_pb2.TrackingReport, _Mapping]] = ...) -> None: ...
