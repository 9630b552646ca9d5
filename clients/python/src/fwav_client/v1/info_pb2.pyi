from fwav_client.v1 import common_pb2 as _common_pb2
from fwav_client.v1 import control_pb2 as _control_pb2
from fwav_client.v1 import planning_pb2 as _planning_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class GetServerInfoRequest(_message.Message):
    __slots__ = ()
    def __init__(self) -> None: ...

class ServerLimits(_message.Message):
    __slots__ = ("max_segments", "max_waypoints", "max_obstacles", "max_flatness_samples", "max_control_sessions", "max_simulation_duration_s", "max_recorded_samples", "max_message_bytes", "max_coefficients_per_segment", "max_plan_constraint_units", "call_timeout_s", "max_concurrent_work", "max_queued_work", "max_unary_response_bytes", "max_stream_message_bytes", "max_trace_samples", "max_fleet_watchers")
    MAX_SEGMENTS_FIELD_NUMBER: _ClassVar[int]
    MAX_WAYPOINTS_FIELD_NUMBER: _ClassVar[int]
    MAX_OBSTACLES_FIELD_NUMBER: _ClassVar[int]
    MAX_FLATNESS_SAMPLES_FIELD_NUMBER: _ClassVar[int]
    MAX_CONTROL_SESSIONS_FIELD_NUMBER: _ClassVar[int]
    MAX_SIMULATION_DURATION_S_FIELD_NUMBER: _ClassVar[int]
    MAX_RECORDED_SAMPLES_FIELD_NUMBER: _ClassVar[int]
    MAX_MESSAGE_BYTES_FIELD_NUMBER: _ClassVar[int]
    MAX_COEFFICIENTS_PER_SEGMENT_FIELD_NUMBER: _ClassVar[int]
    MAX_PLAN_CONSTRAINT_UNITS_FIELD_NUMBER: _ClassVar[int]
    CALL_TIMEOUT_S_FIELD_NUMBER: _ClassVar[int]
    MAX_CONCURRENT_WORK_FIELD_NUMBER: _ClassVar[int]
    MAX_QUEUED_WORK_FIELD_NUMBER: _ClassVar[int]
    MAX_UNARY_RESPONSE_BYTES_FIELD_NUMBER: _ClassVar[int]
    MAX_STREAM_MESSAGE_BYTES_FIELD_NUMBER: _ClassVar[int]
    MAX_TRACE_SAMPLES_FIELD_NUMBER: _ClassVar[int]
    MAX_FLEET_WATCHERS_FIELD_NUMBER: _ClassVar[int]
    max_segments: int
    max_waypoints: int
    max_obstacles: int
    max_flatness_samples: int
    max_control_sessions: int
    max_simulation_duration_s: float
    max_recorded_samples: int
    max_message_bytes: int
    max_coefficients_per_segment: int
    max_plan_constraint_units: int
    call_timeout_s: float
    max_concurrent_work: int
    max_queued_work: int
    max_unary_response_bytes: int
    max_stream_message_bytes: int
    max_trace_samples: int
    max_fleet_watchers: int
    def __init__(self, max_segments: _Optional[int] = ..., max_waypoints: _Optional[int] = ..., max_obstacles: _Optional[int] = ..., max_flatness_samples: _Optional[int] = ..., max_control_sessions: _Optional[int] = ..., max_simulation_duration_s: _Optional[float] = ..., max_recorded_samples: _Optional[int] = ..., max_message_bytes: _Optional[int] = ..., max_coefficients_per_segment: _Optional[int] = ..., max_plan_constraint_units: _Optional[int] = ..., call_timeout_s: _Optional[float] = ..., max_concurrent_work: _Optional[int] = ..., max_queued_work: _Optional[int] = ..., max_unary_response_bytes: _Optional[int] = ..., max_stream_message_bytes: _Optional[int] = ..., max_trace_samples: _Optional[int] = ..., max_fleet_watchers: _Optional[int] = ...) -> None: ...

class GetServerInfoResponse(_message.Message):
    __slots__ = ("server_version", "api_version", "build", "default_vehicle", "default_gains", "limits", "implemented_rpcs", "supported_features", "default_session_start", "default_plan_options", "default_heading_rate_min_speed_m_per_s")
    SERVER_VERSION_FIELD_NUMBER: _ClassVar[int]
    API_VERSION_FIELD_NUMBER: _ClassVar[int]
    BUILD_FIELD_NUMBER: _ClassVar[int]
    DEFAULT_VEHICLE_FIELD_NUMBER: _ClassVar[int]
    DEFAULT_GAINS_FIELD_NUMBER: _ClassVar[int]
    LIMITS_FIELD_NUMBER: _ClassVar[int]
    IMPLEMENTED_RPCS_FIELD_NUMBER: _ClassVar[int]
    SUPPORTED_FEATURES_FIELD_NUMBER: _ClassVar[int]
    DEFAULT_SESSION_START_FIELD_NUMBER: _ClassVar[int]
    DEFAULT_PLAN_OPTIONS_FIELD_NUMBER: _ClassVar[int]
    DEFAULT_HEADING_RATE_MIN_SPEED_M_PER_S_FIELD_NUMBER: _ClassVar[int]
    server_version: str
    api_version: str
    build: str
    default_vehicle: _common_pb2.VehicleParameters
    default_gains: _control_pb2.ControllerGains
    limits: ServerLimits
    implemented_rpcs: _containers.RepeatedScalarFieldContainer[str]
    supported_features: _containers.RepeatedScalarFieldContainer[str]
    default_session_start: _control_pb2.SessionStart
    default_plan_options: _planning_pb2.PlanOptions
    default_heading_rate_min_speed_m_per_s: float
    def __init__(self, server_version: _Optional[str] = ..., api_version: _Optional[str] = ..., build: _Optional[str] = ..., default_vehicle: _Optional[_Union[_common_pb2.VehicleParameters, _Mapping]] = ..., default_gains: _Optional[_Union[_control_pb2.ControllerGains, _Mapping]] = ..., limits: _Optional[_Union[ServerLimits, _Mapping]] = ..., implemented_rpcs: _Optional[_Iterable[str]] = ..., supported_features: _Optional[_Iterable[str]] = ..., default_session_start: _Optional[_Union[_control_pb2.SessionStart, _Mapping]] = ..., default_plan_options: _Optional[_Union[_planning_pb2.PlanOptions, _Mapping]] = ..., default_heading_rate_min_speed_m_per_s: _Optional[float] = ...) -> None: ...
