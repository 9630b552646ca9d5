from fwav_client.v1 import common_pb2 as _common_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class FeasibilityKind(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    FEASIBILITY_KIND_UNSPECIFIED: _ClassVar[FeasibilityKind]
    FEASIBILITY_KIND_FLAP_FREQUENCY_LOW: _ClassVar[FeasibilityKind]
    FEASIBILITY_KIND_FLAP_FREQUENCY_HIGH: _ClassVar[FeasibilityKind]
    FEASIBILITY_KIND_RUDDER: _ClassVar[FeasibilityKind]
    FEASIBILITY_KIND_ELEVATOR: _ClassVar[FeasibilityKind]
    FEASIBILITY_KIND_NON_POSITIVE_THRUST: _ClassVar[FeasibilityKind]

class FlatnessStatus(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    FLATNESS_STATUS_UNSPECIFIED: _ClassVar[FlatnessStatus]
    FLATNESS_STATUS_FEASIBLE: _ClassVar[FlatnessStatus]
    FLATNESS_STATUS_INFEASIBLE: _ClassVar[FlatnessStatus]
FEASIBILITY_KIND_UNSPECIFIED: FeasibilityKind
FEASIBILITY_KIND_FLAP_FREQUENCY_LOW: FeasibilityKind
FEASIBILITY_KIND_FLAP_FREQUENCY_HIGH: FeasibilityKind
FEASIBILITY_KIND_RUDDER: FeasibilityKind
FEASIBILITY_KIND_ELEVATOR: FeasibilityKind
FEASIBILITY_KIND_NON_POSITIVE_THRUST: FeasibilityKind
FLATNESS_STATUS_UNSPECIFIED: FlatnessStatus
FLATNESS_STATUS_FEASIBLE: FlatnessStatus
FLATNESS_STATUS_INFEASIBLE: FlatnessStatus

class Sampling(_message.Message):
    __slots__ = ("rate_hz", "start_s", "end_s")
    RATE_HZ_FIELD_NUMBER: _ClassVar[int]
    START_S_FIELD_NUMBER: _ClassVar[int]
    END_S_FIELD_NUMBER: _ClassVar[int]
    rate_hz: float
    start_s: float
    end_s: float
    def __init__(self, rate_hz: _Optional[float] = ..., start_s: _Optional[float] = ..., end_s: _Optional[float] = ...) -> None: ...

class EvaluateFlatnessRequest(_message.Message):
    __slots__ = ("trajectory", "sampling", "vehicle", "initial_heading_rad", "heading_hold_speed_m_per_s")
    TRAJECTORY_FIELD_NUMBER: _ClassVar[int]
    SAMPLING_FIELD_NUMBER: _ClassVar[int]
    VEHICLE_FIELD_NUMBER: _ClassVar[int]
    INITIAL_HEADING_RAD_FIELD_NUMBER: _ClassVar[int]
    HEADING_HOLD_SPEED_M_PER_S_FIELD_NUMBER: _ClassVar[int]
    trajectory: _common_pb2.Trajectory
    sampling: Sampling
    vehicle: _common_pb2.VehicleParameters
    initial_heading_rad: float
    heading_hold_speed_m_per_s: float
    def __init__(self, trajectory: _Optional[_Union[_common_pb2.Trajectory, _Mapping]] = ..., sampling: _Optional[_Union[Sampling, _Mapping]] = ..., vehicle: _Optional[_Union[_common_pb2.VehicleParameters, _Mapping]] = ..., initial_heading_rad: _Optional[float] = ..., heading_hold_speed_m_per_s: _Optional[float] = ...) -> None: ...

class FlatnessSample(_message.Message):
    __slots__ = ("time_s", "position_m", "velocity_m_per_s", "acceleration_m_per_s2", "jerk_m_per_s3", "snap_m_per_s4", "vertical_velocity_m_per_s", "vertical_acceleration_m_per_s2", "heading_rad", "heading_rate_rad_per_s", "heading_acceleration_rad_per_s2", "heading_held", "reduced_attitude", "attitude", "angular_velocity_rad_per_s", "angular_acceleration_rad_per_s2", "thrust_n", "flap_frequency_hz", "rudder_rad", "elevator_rad")
    TIME_S_FIELD_NUMBER: _ClassVar[int]
    POSITION_M_FIELD_NUMBER: _ClassVar[int]
    VELOCITY_M_PER_S_FIELD_NUMBER: _ClassVar[int]
    ACCELERATION_M_PER_S2_FIELD_NUMBER: _ClassVar[int]
    JERK_M_PER_S3_FIELD_NUMBER: _ClassVar[int]
    SNAP_M_PER_S4_FIELD_NUMBER: _ClassVar[int]
    VERTICAL_VELOCITY_M_PER_S_FIELD_NUMBER: _ClassVar[int]
    VERTICAL_ACCELERATION_M_PER_S2_FIELD_NUMBER: _ClassVar[int]
    HEADING_RAD_FIELD_NUMBER: _ClassVar[int]
    HEADING_RATE_RAD_PER_S_FIELD_NUMBER: _ClassVar[int]
    HEADING_ACCELERATION_RAD_PER_S2_FIELD_NUMBER: _ClassVar[int]
    HEADING_HELD_FIELD_NUMBER: _ClassVar[int]
    REDUCED_ATTITUDE_FIELD_NUMBER: _ClassVar[int]
    ATTITUDE_FIELD_NUMBER: _ClassVar[int]
    ANGULAR_VELOCITY_RAD_PER_S_FIELD_NUMBER: _ClassVar[int]
    ANGULAR_ACCELERATION_RAD_PER_S2_FIELD_NUMBER: _ClassVar[int]
    THRUST_N_FIELD_NUMBER: _ClassVar[int]
    FLAP_FREQUENCY_HZ_FIELD_NUMBER: _ClassVar[int]
    RUDDER_RAD_FIELD_NUMBER: _ClassVar[int]
    ELEVATOR_RAD_FIELD_NUMBER: _ClassVar[int]
    time_s: float
    position_m: _common_pb2.Vector3
    velocity_m_per_s: _common_pb2.Vector3
    acceleration_m_per_s2: _common_pb2.Vector3
    jerk_m_per_s3: _common_pb2.Vector3
    snap_m_per_s4: _common_pb2.Vector3
    vertical_velocity_m_per_s: _common_pb2.Vector3
    vertical_acceleration_m_per_s2: _common_pb2.Vector3
    heading_rad: float
    heading_rate_rad_per_s: float
    heading_acceleration_rad_per_s2: float
    heading_held: bool
    reduced_attitude: _common_pb2.Vector3
    attitude: _common_pb2.Quaternion
    angular_velocity_rad_per_s: _common_pb2.Vector3
    angular_acceleration_rad_per_s2: _common_pb2.Vector3
    thrust_n: float
    flap_frequency_hz: float
    rudder_rad: float
    elevator_rad: float
    def __init__(self, time_s: _Optional[float] = ..., position_m: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., velocity_m_per_s: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., acceleration_m_per_s2: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., jerk_m_per_s3: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., snap_m_per_s4: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., vertical_velocity_m_per_s: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., vertical_acceleration_m_per_s2: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., heading_rad: _Optional[float] = ..., heading_rate_rad_per_s: _Optional[float] = ..., heading_acceleration_rad_per_s2: _Optional[float] = ..., heading_held: _Optional[bool] = ..., reduced_attitude: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., attitude: _Optional[_Union[_common_pb2.Quaternion, _Mapping]] = ..., angular_velocity_rad_per_s: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., angular_acceleration_rad_per_s2: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., thrust_n: _Optional[float] = ..., flap_frequency_hz: _Optional[float] = ..., rudder_rad: _Optional[float] = ..., elevator_rad: _Optional[float] = ...) -> None: ...

class FeasibilityInterval(_message.Message):
    __slots__ = ("kind", "start_s", "end_s", "max_excess_time_s", "max_excess_hz", "max_excess_rad", "max_excess_n", "no_torque_authority")
    KIND_FIELD_NUMBER: _ClassVar[int]
    START_S_FIELD_NUMBER: _ClassVar[int]
    END_S_FIELD_NUMBER: _ClassVar[int]
    MAX_EXCESS_TIME_S_FIELD_NUMBER: _ClassVar[int]
    MAX_EXCESS_HZ_FIELD_NUMBER: _ClassVar[int]
    MAX_EXCESS_RAD_FIELD_NUMBER: _ClassVar[int]
    MAX_EXCESS_N_FIELD_NUMBER: _ClassVar[int]
    NO_TORQUE_AUTHORITY_FIELD_NUMBER: _ClassVar[int]
    kind: FeasibilityKind
    start_s: float
    end_s: float
    max_excess_time_s: float
    max_excess_hz: float
    max_excess_rad: float
    max_excess_n: float
    no_torque_authority: bool
    def __init__(self, kind: _Optional[_Union[FeasibilityKind, str]] = ..., start_s: _Optional[float] = ..., end_s: _Optional[float] = ..., max_excess_time_s: _Optional[float] = ..., max_excess_hz: _Optional[float] = ..., max_excess_rad: _Optional[float] = ..., max_excess_n: _Optional[float] = ..., no_torque_authority: _Optional[bool] = ...) -> None: ...

class FeasibilitySummary(_message.Message):
    __slots__ = ("intervals", "max_heading_rate_rad_per_s", "min_flap_frequency_hz", "max_flap_frequency_hz", "max_abs_rudder_rad", "max_abs_elevator_rad")
    INTERVALS_FIELD_NUMBER: _ClassVar[int]
    MAX_HEADING_RATE_RAD_PER_S_FIELD_NUMBER: _ClassVar[int]
    MIN_FLAP_FREQUENCY_HZ_FIELD_NUMBER: _ClassVar[int]
    MAX_FLAP_FREQUENCY_HZ_FIELD_NUMBER: _ClassVar[int]
    MAX_ABS_RUDDER_RAD_FIELD_NUMBER: _ClassVar[int]
    MAX_ABS_ELEVATOR_RAD_FIELD_NUMBER: _ClassVar[int]
    intervals: _containers.RepeatedCompositeFieldContainer[FeasibilityInterval]
    max_heading_rate_rad_per_s: float
    min_flap_frequency_hz: float
    max_flap_frequency_hz: float
    max_abs_rudder_rad: float
    max_abs_elevator_rad: float
    def __init__(self, intervals: _Optional[_Iterable[_Union[FeasibilityInterval, _Mapping]]] = ..., max_heading_rate_rad_per_s: _Optional[float] = ..., min_flap_frequency_hz: _Optional[float] = ..., max_flap_frequency_hz: _Optional[float] = ..., max_abs_rudder_rad: _Optional[float] = ..., max_abs_elevator_rad: _Optional[float] = ...) -> None: ...

class EvaluateFlatnessResponse(_message.Message):
    __slots__ = ("samples", "feasibility", "status", "reason")
    SAMPLES_FIELD_NUMBER: _ClassVar[int]
    FEASIBILITY_FIELD_NUMBER: _ClassVar[int]
    STATUS_FIELD_NUMBER: _ClassVar[int]
    REASON_FIELD_NUMBER: _ClassVar[int]
    samples: _containers.RepeatedCompositeFieldContainer[FlatnessSample]
    feasibility: FeasibilitySummary
    status: FlatnessStatus
    reason: str
    def __init__(self, samples: _Optional[_Iterable[_Union[FlatnessSample, _Mapping]]] = ..., feasibility: _Optional[_Union[FeasibilitySummary, _Mapping]] = ..., status: _Optional[_Union[FlatnessStatus, str]] = ..., reason: _Optional[str] = ...) -> None: ...

class StreamFlatnessRequest(_message.Message):
    __slots__ = ("request", "samples_per_chunk")
    REQUEST_FIELD_NUMBER: _ClassVar[int]
    SAMPLES_PER_CHUNK_FIELD_NUMBER: _ClassVar[int]
    request: EvaluateFlatnessRequest
    samples_per_chunk: int
    def __init__(self, request: _Optional[_Union[EvaluateFlatnessRequest, _Mapping]] = ..., samples_per_chunk: _Optional[int] = ...) -> None: ...

class FlatnessChunk(_message.Message):
    __slots__ = ("first_index", "samples")
    FIRST_INDEX_FIELD_NUMBER: _ClassVar[int]
    SAMPLES_FIELD_NUMBER: _ClassVar[int]
    first_index: int
    samples: _containers.RepeatedCompositeFieldContainer[FlatnessSample]
    def __init__(self, first_index: _Optional[int] = ..., samples: _Optional[_Iterable[_Union[FlatnessSample, _Mapping]]] = ...) -> None: ...

class FlatnessSummary(_message.Message):
    __slots__ = ("status", "reason", "feasibility", "sample_count")
    STATUS_FIELD_NUMBER: _ClassVar[int]
    REASON_FIELD_NUMBER: _ClassVar[int]
    FEASIBILITY_FIELD_NUMBER: _ClassVar[int]
    SAMPLE_COUNT_FIELD_NUMBER: _ClassVar[int]
    status: FlatnessStatus
    reason: str
    feasibility: FeasibilitySummary
    sample_count: int
    def __init__(self, status: _Optional[_Union[FlatnessStatus, str]] = ..., reason: _Optional[str] = ..., feasibility: _Optional[_Union[FeasibilitySummary, _Mapping]] = ..., sample_count: _Optional[int] = ...) -> None: ...

class StreamFlatnessResponse(_message.Message):
    __slots__ = ("chunk", "summary")
    CHUNK_FIELD_NUMBER: _ClassVar[int]
    SUMMARY_FIELD_NUMBER: _ClassVar[int]
    chunk: FlatnessChunk
    summary: FlatnessSummary
    def __init__(self, chunk: _Optional[_Union[FlatnessChunk, _Mapping]] = ..., summary: _Optional[_Union[FlatnessSummary, _Mapping]] = ...) -> None: ...
