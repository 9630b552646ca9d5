from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class ErrorReason(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    ERROR_REASON_UNSPECIFIED: _ClassVar[ErrorReason]
    ERROR_REASON_INVALID_FIELD: _ClassVar[ErrorReason]
    ERROR_REASON_LIMIT_EXCEEDED: _ClassVar[ErrorReason]
    ERROR_REASON_UNDECODABLE_MESSAGE: _ClassVar[ErrorReason]
    ERROR_REASON_UNKNOWN_FEATURE: _ClassVar[ErrorReason]
    ERROR_REASON_PROTOCOL_VIOLATION: _ClassVar[ErrorReason]
    ERROR_REASON_BAD_STATES: _ClassVar[ErrorReason]
    ERROR_REASON_CALL_DEADLINE: _ClassVar[ErrorReason]
    ERROR_REASON_SESSION_START_TIMEOUT: _ClassVar[ErrorReason]
    ERROR_REASON_WATCHDOG: _ClassVar[ErrorReason]
    ERROR_REASON_WORK_QUEUE_FULL: _ClassVar[ErrorReason]
    ERROR_REASON_SESSION_LIMIT: _ClassVar[ErrorReason]
    ERROR_REASON_CALLER_SESSION_LIMIT: _ClassVar[ErrorReason]
    ERROR_REASON_SHUTTING_DOWN: _ClassVar[ErrorReason]
    ERROR_REASON_UNAUTHENTICATED: _ClassVar[ErrorReason]
    ERROR_REASON_SCOPE_MISSING: _ClassVar[ErrorReason]
    ERROR_REASON_NOT_IMPLEMENTED: _ClassVar[ErrorReason]
    ERROR_REASON_CANCELLED: _ClassVar[ErrorReason]
    ERROR_REASON_INTERNAL: _ClassVar[ErrorReason]
    ERROR_REASON_CONNECTION_CLOSING: _ClassVar[ErrorReason]
    ERROR_REASON_SESSION_NOT_FOUND: _ClassVar[ErrorReason]
    ERROR_REASON_WATCHER_LIMIT: _ClassVar[ErrorReason]

class Feature(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    FEATURE_UNSPECIFIED: _ClassVar[Feature]
    FEATURE_STATE_ESTIMATION: _ClassVar[Feature]
    FEATURE_ACTION_ACK: _ClassVar[Feature]
    FEATURE_SERVER_TIMING: _ClassVar[Feature]
    FEATURE_FAILSAFE_CAUSE: _ClassVar[Feature]
    FEATURE_STREAMING_ANSWERS: _ClassVar[Feature]
    FEATURE_DRAIN_COMMAND: _ClassVar[Feature]
    FEATURE_OPERATOR_OVERRIDE: _ClassVar[Feature]

class OriginPolicy(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    ORIGIN_POLICY_UNSPECIFIED: _ClassVar[OriginPolicy]
    ORIGIN_POLICY_CURRENT_POSITION: _ClassVar[OriginPolicy]
    ORIGIN_POLICY_ABSOLUTE: _ClassVar[OriginPolicy]
    ORIGIN_POLICY_FIXED: _ClassVar[OriginPolicy]
ERROR_REASON_UNSPECIFIED: ErrorReason
ERROR_REASON_INVALID_FIELD: ErrorReason
ERROR_REASON_LIMIT_EXCEEDED: ErrorReason
ERROR_REASON_UNDECODABLE_MESSAGE: ErrorReason
ERROR_REASON_UNKNOWN_FEATURE: ErrorReason
ERROR_REASON_PROTOCOL_VIOLATION: ErrorReason
ERROR_REASON_BAD_STATES: ErrorReason
ERROR_REASON_CALL_DEADLINE: ErrorReason
ERROR_REASON_SESSION_START_TIMEOUT: ErrorReason
ERROR_REASON_WATCHDOG: ErrorReason
ERROR_REASON_WORK_QUEUE_FULL: ErrorReason
ERROR_REASON_SESSION_LIMIT: ErrorReason
ERROR_REASON_CALLER_SESSION_LIMIT: ErrorReason
ERROR_REASON_SHUTTING_DOWN: ErrorReason
ERROR_REASON_UNAUTHENTICATED: ErrorReason
ERROR_REASON_SCOPE_MISSING: ErrorReason
ERROR_REASON_NOT_IMPLEMENTED: ErrorReason
ERROR_REASON_CANCELLED: ErrorReason
ERROR_REASON_INTERNAL: ErrorReason
ERROR_REASON_CONNECTION_CLOSING: ErrorReason
ERROR_REASON_SESSION_NOT_FOUND: ErrorReason
ERROR_REASON_WATCHER_LIMIT: ErrorReason
FEATURE_UNSPECIFIED: Feature
FEATURE_STATE_ESTIMATION: Feature
FEATURE_ACTION_ACK: Feature
FEATURE_SERVER_TIMING: Feature
FEATURE_FAILSAFE_CAUSE: Feature
FEATURE_STREAMING_ANSWERS: Feature
FEATURE_DRAIN_COMMAND: Feature
FEATURE_OPERATOR_OVERRIDE: Feature
ORIGIN_POLICY_UNSPECIFIED: OriginPolicy
ORIGIN_POLICY_CURRENT_POSITION: OriginPolicy
ORIGIN_POLICY_ABSOLUTE: OriginPolicy
ORIGIN_POLICY_FIXED: OriginPolicy

class Vector3(_message.Message):
    __slots__ = ("x", "y", "z")
    X_FIELD_NUMBER: _ClassVar[int]
    Y_FIELD_NUMBER: _ClassVar[int]
    Z_FIELD_NUMBER: _ClassVar[int]
    x: float
    y: float
    z: float
    def __init__(self, x: _Optional[float] = ..., y: _Optional[float] = ..., z: _Optional[float] = ...) -> None: ...

class Quaternion(_message.Message):
    __slots__ = ("w", "x", "y", "z")
    W_FIELD_NUMBER: _ClassVar[int]
    X_FIELD_NUMBER: _ClassVar[int]
    Y_FIELD_NUMBER: _ClassVar[int]
    Z_FIELD_NUMBER: _ClassVar[int]
    w: float
    x: float
    y: float
    z: float
    def __init__(self, w: _Optional[float] = ..., x: _Optional[float] = ..., y: _Optional[float] = ..., z: _Optional[float] = ...) -> None: ...

class PolynomialSegment(_message.Message):
    __slots__ = ("duration_s", "x", "y", "z")
    DURATION_S_FIELD_NUMBER: _ClassVar[int]
    X_FIELD_NUMBER: _ClassVar[int]
    Y_FIELD_NUMBER: _ClassVar[int]
    Z_FIELD_NUMBER: _ClassVar[int]
    duration_s: float
    x: _containers.RepeatedScalarFieldContainer[float]
    y: _containers.RepeatedScalarFieldContainer[float]
    z: _containers.RepeatedScalarFieldContainer[float]
    def __init__(self, duration_s: _Optional[float] = ..., x: _Optional[_Iterable[float]] = ..., y: _Optional[_Iterable[float]] = ..., z: _Optional[_Iterable[float]] = ...) -> None: ...

class Trajectory(_message.Message):
    __slots__ = ("segments",)
    SEGMENTS_FIELD_NUMBER: _ClassVar[int]
    segments: _containers.RepeatedCompositeFieldContainer[PolynomialSegment]
    def __init__(self, segments: _Optional[_Iterable[_Union[PolynomialSegment, _Mapping]]] = ...) -> None: ...

class VehicleParameters(_message.Message):
    __slots__ = ("mass_kg", "gravity_m_per_s2", "inertia_kg_m2", "thrust_coefficient_n_per_hz2", "body_drag_n_s2_per_m2", "vertical_drag_n_s2_per_m2", "tail_velocity_torque_n_m_s2_per_m2_rad", "tail_flap_torque_n_m_per_hz2_rad", "wind_vane_n_m_s2_per_m2_rad", "rate_damping_n_m_s_per_rad", "flap_time_constant_s", "rudder_time_constant_s", "elevator_time_constant_s", "flap_frequency_min_hz", "flap_frequency_max_hz", "rudder_max_rad", "elevator_max_rad")
    MASS_KG_FIELD_NUMBER: _ClassVar[int]
    GRAVITY_M_PER_S2_FIELD_NUMBER: _ClassVar[int]
    INERTIA_KG_M2_FIELD_NUMBER: _ClassVar[int]
    THRUST_COEFFICIENT_N_PER_HZ2_FIELD_NUMBER: _ClassVar[int]
    BODY_DRAG_N_S2_PER_M2_FIELD_NUMBER: _ClassVar[int]
    VERTICAL_DRAG_N_S2_PER_M2_FIELD_NUMBER: _ClassVar[int]
    TAIL_VELOCITY_TORQUE_N_M_S2_PER_M2_RAD_FIELD_NUMBER: _ClassVar[int]
    TAIL_FLAP_TORQUE_N_M_PER_HZ2_RAD_FIELD_NUMBER: _ClassVar[int]
    WIND_VANE_N_M_S2_PER_M2_RAD_FIELD_NUMBER: _ClassVar[int]
    RATE_DAMPING_N_M_S_PER_RAD_FIELD_NUMBER: _ClassVar[int]
    FLAP_TIME_CONSTANT_S_FIELD_NUMBER: _ClassVar[int]
    RUDDER_TIME_CONSTANT_S_FIELD_NUMBER: _ClassVar[int]
    ELEVATOR_TIME_CONSTANT_S_FIELD_NUMBER: _ClassVar[int]
    FLAP_FREQUENCY_MIN_HZ_FIELD_NUMBER: _ClassVar[int]
    FLAP_FREQUENCY_MAX_HZ_FIELD_NUMBER: _ClassVar[int]
    RUDDER_MAX_RAD_FIELD_NUMBER: _ClassVar[int]
    ELEVATOR_MAX_RAD_FIELD_NUMBER: _ClassVar[int]
    mass_kg: float
    gravity_m_per_s2: float
    inertia_kg_m2: Vector3
    thrust_coefficient_n_per_hz2: float
    body_drag_n_s2_per_m2: Vector3
    vertical_drag_n_s2_per_m2: Vector3
    tail_velocity_torque_n_m_s2_per_m2_rad: Vector3
    tail_flap_torque_n_m_per_hz2_rad: Vector3
    wind_vane_n_m_s2_per_m2_rad: float
    rate_damping_n_m_s_per_rad: Vector3
    flap_time_constant_s: float
    rudder_time_constant_s: float
    elevator_time_constant_s: float
    flap_frequency_min_hz: float
    flap_frequency_max_hz: float
    rudder_max_rad: float
    elevator_max_rad: float
    def __init__(self, mass_kg: _Optional[float] = ..., gravity_m_per_s2: _Optional[float] = ..., inertia_kg_m2: _Optional[_Union[Vector3, _Mapping]] = ..., thrust_coefficient_n_per_hz2: _Optional[float] = ..., body_drag_n_s2_per_m2: _Optional[_Union[Vector3, _Mapping]] = ..., vertical_drag_n_s2_per_m2: _Optional[_Union[Vector3, _Mapping]] = ..., tail_velocity_torque_n_m_s2_per_m2_rad: _Optional[_Union[Vector3, _Mapping]] = ..., tail_flap_torque_n_m_per_hz2_rad: _Optional[_Union[Vector3, _Mapping]] = ..., wind_vane_n_m_s2_per_m2_rad: _Optional[float] = ..., rate_damping_n_m_s_per_rad: _Optional[_Union[Vector3, _Mapping]] = ..., flap_time_constant_s: _Optional[float] = ..., rudder_time_constant_s: _Optional[float] = ..., elevator_time_constant_s: _Optional[float] = ..., flap_frequency_min_hz: _Optional[float] = ..., flap_frequency_max_hz: _Optional[float] = ..., rudder_max_rad: _Optional[float] = ..., elevator_max_rad: _Optional[float] = ...) -> None: ...

class ErrorStats(_message.Message):
    __slots__ = ("max_m", "rms_m")
    MAX_M_FIELD_NUMBER: _ClassVar[int]
    RMS_M_FIELD_NUMBER: _ClassVar[int]
    max_m: float
    rms_m: float
    def __init__(self, max_m: _Optional[float] = ..., rms_m: _Optional[float] = ...) -> None: ...

class TrackingReport(_message.Message):
    __slots__ = ("along_track", "cross_track", "altitude", "position", "sample_count", "duration_s")
    ALONG_TRACK_FIELD_NUMBER: _ClassVar[int]
    CROSS_TRACK_FIELD_NUMBER: _ClassVar[int]
    ALTITUDE_FIELD_NUMBER: _ClassVar[int]
    POSITION_FIELD_NUMBER: _ClassVar[int]
    SAMPLE_COUNT_FIELD_NUMBER: _ClassVar[int]
    DURATION_S_FIELD_NUMBER: _ClassVar[int]
    along_track: ErrorStats
    cross_track: ErrorStats
    altitude: ErrorStats
    position: ErrorStats
    sample_count: int
    duration_s: float
    def __init__(self, along_track: _Optional[_Union[ErrorStats, _Mapping]] = ..., cross_track: _Optional[_Union[ErrorStats, _Mapping]] = ..., altitude: _Optional[_Union[ErrorStats, _Mapping]] = ..., position: _Optional[_Union[ErrorStats, _Mapping]] = ..., sample_count: _Optional[int] = ..., duration_s: _Optional[float] = ...) -> None: ...
