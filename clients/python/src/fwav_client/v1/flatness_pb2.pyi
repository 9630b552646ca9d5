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
FEASIBILITY_KIND_UNSPECIFIED: FeasibilityKind
FEASIBILITY_KIND_FLAP_FREQUENCY_LOW: FeasibilityKind
FEASIBILITY_KIND_FLAP_FREQUENCY_HIGH: FeasibilityKind
FEASIBILITY_KIND_RUDDER: FeasibilityKind
FEASIBILITY_KIND_ELEVATOR: FeasibilityKind
FEASIBILITY_KIND_NON_POSITIVE_THRUST: FeasibilityKind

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
    __slots__ = ("trajectory", "sampling", "vehicle", "initial_heading_rad", "heading_hold_speed_mps")
    TRAJECTORY_FIELD_NUMBER: _ClassVar[int]
    SAMPLING_FIELD_NUMBER: _ClassVar[int]
    VEHICLE_FIELD_NUMBER: _ClassVar[int]
    INITIAL_HEADING_RAD_FIELD_NUMBER: _ClassVar[int]
    HEADING_HOLD_SPEED_MPS_FIELD_NUMBER: _ClassVar[int]
    trajectory: _common_pb2.Trajectory
    sampling: Sampling
    vehicle: _common_pb2.VehicleParameters
    initial_heading_rad: float
    heading_hold_speed_mps: float
    def __init__(self, trajectory: _Optional[_Union[_common_pb2.Trajectory, _Mapping]] = ..., sampling: _Optional[_Union[Sampling, _Mapping]] = ..., vehicle: _Optional[_Union[_common_pb2.VehicleParameters, _Mapping]] = ..., initial_heading_rad: _Optional[float] = ..., heading_hold_speed_mps: _Optional[float] = ...) -> None: ...

class FlatnessSample(_message.Message):
    __slots__ = ("time_s", "position_m", "velocity_mps", "acceleration_mps2", "jerk_mps3", "snap_mps4", "vertical_velocity_mps", "vertical_acceleration_mps2", "heading_rad", "heading_rate_radps", "heading_acceleration_radps2", "heading_held", "reduced_attitude", "attitude", "angular_velocity_radps", "angular_acceleration_radps2", "thrust_n", "flap_frequency_hz", "rudder_rad", "elevator_rad")
    TIME_S_FIELD_NUMBER: _ClassVar[int]
    POSITION_M_FIELD_NUMBER: _ClassVar[int]
    VELOCITY_MPS_FIELD_NUMBER: _ClassVar[int]
    ACCELERATION_MPS2_FIELD_NUMBER: _ClassVar[int]
    JERK_MPS3_FIELD_NUMBER: _ClassVar[int]
    SNAP_MPS4_FIELD_NUMBER: _ClassVar[int]
    VERTICAL_VELOCITY_MPS_FIELD_NUMBER: _ClassVar[int]
    VERTICAL_ACCELERATION_MPS2_FIELD_NUMBER: _ClassVar[int]
    HEADING_RAD_FIELD_NUMBER: _ClassVar[int]
    HEADING_RATE_RADPS_FIELD_NUMBER: _ClassVar[int]
    HEADING_ACCELERATION_RADPS2_FIELD_NUMBER: _ClassVar[int]
    HEADING_HELD_FIELD_NUMBER: _ClassVar[int]
    REDUCED_ATTITUDE_FIELD_NUMBER: _ClassVar[int]
    ATTITUDE_FIELD_NUMBER: _ClassVar[int]
    ANGULAR_VELOCITY_RADPS_FIELD_NUMBER: _ClassVar[int]
    ANGULAR_ACCELERATION_RADPS2_FIELD_NUMBER: _ClassVar[int]
    THRUST_N_FIELD_NUMBER: _ClassVar[int]
    FLAP_FREQUENCY_HZ_FIELD_NUMBER: _ClassVar[int]
    RUDDER_RAD_FIELD_NUMBER: _ClassVar[int]
    ELEVATOR_RAD_FIELD_NUMBER: _ClassVar[int]
    time_s: float
    position_m: _common_pb2.Vector3
    velocity_mps: _common_pb2.Vector3
    acceleration_mps2: _common_pb2.Vector3
    jerk_mps3: _common_pb2.Vector3
    snap_mps4: _common_pb2.Vector3
    vertical_velocity_mps: _common_pb2.Vector3
    vertical_acceleration_mps2: _common_pb2.Vector3
    heading_rad: float
    heading_rate_radps: float
    heading_acceleration_radps2: float
    heading_held: bool
    reduced_attitude: _common_pb2.Vector3
    attitude: _common_pb2.Quaternion
    angular_velocity_radps: _common_pb2.Vector3
    angular_acceleration_radps2: _common_pb2.Vector3
    thrust_n: float
    flap_frequency_hz: float
    rudder_rad: float
    elevator_rad: float
    def __init__(self, time_s: _Optional[float] = ..., position_m: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., velocity_mps: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., acceleration_mps2: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., jerk_mps3: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., snap_mps4: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., vertical_velocity_mps: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., vertical_acceleration_mps2: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., heading_rad: _Optional[float] = ..., heading_rate_radps: _Optional[float] = ..., heading_acceleration_radps2: _Optional[float] = ..., heading_held: _Optional[bool] = ..., reduced_attitude: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., attitude: _Optional[_Union[_common_pb2.Quaternion, _Mapping]] = ..., angular_velocity_radps: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., angular_acceleration_radps2: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., thrust_n: _Optional[float] = ..., flap_frequency_hz: _Optional[float] = ..., rudder_rad: _Optional[float] = ..., elevator_rad: _Optional[float] = ...) -> None: ...

class FeasibilityInterval(_message.Message):
    __slots__ = ("kind", "start_s", "end_s", "max_excess", "max_excess_time_s")
    KIND_FIELD_NUMBER: _ClassVar[int]
    START_S_FIELD_NUMBER: _ClassVar[int]
    END_S_FIELD_NUMBER: _ClassVar[int]
    MAX_EXCESS_FIELD_NUMBER: _ClassVar[int]
    MAX_EXCESS_TIME_S_FIELD_NUMBER: _ClassVar[int]
    kind: FeasibilityKind
    start_s: float
    end_s: float
    max_excess: float
    max_excess_time_s: float
    def __init__(self, kind: _Optional[_Union[FeasibilityKind, str]] = ..., start_s: _Optional[float] = ..., end_s: _Optional[float] = ..., max_excess: _Optional[float] = ..., max_excess_time_s: _Optional[float] = ...) -> None: ...

class FeasibilitySummary(_message.Message):
    __slots__ = ("feasible", "intervals", "max_heading_rate_radps", "min_flap_frequency_hz", "max_flap_frequency_hz", "max_abs_rudder_rad", "max_abs_elevator_rad")
    FEASIBLE_FIELD_NUMBER: _ClassVar[int]
    INTERVALS_FIELD_NUMBER: _ClassVar[int]
    MAX_HEADING_RATE_RADPS_FIELD_NUMBER: _ClassVar[int]
    MIN_FLAP_FREQUENCY_HZ_FIELD_NUMBER: _ClassVar[int]
    MAX_FLAP_FREQUENCY_HZ_FIELD_NUMBER: _ClassVar[int]
    MAX_ABS_RUDDER_RAD_FIELD_NUMBER: _ClassVar[int]
    MAX_ABS_ELEVATOR_RAD_FIELD_NUMBER: _ClassVar[int]
    feasible: bool
    intervals: _containers.RepeatedCompositeFieldContainer[FeasibilityInterval]
    max_heading_rate_radps: float
    min_flap_frequency_hz: float
    max_flap_frequency_hz: float
    max_abs_rudder_rad: float
    max_abs_elevator_rad: float
    def __init__(self, feasible: _Optional[bool] = ..., intervals: _Optional[_Iterable[_Union[FeasibilityInterval, _Mapping]]] = ..., max_heading_rate_radps: _Optional[float] = ..., min_flap_frequency_hz: _Optional[float] = ..., max_flap_frequency_hz: _Optional[float] = ..., max_abs_rudder_rad: _Optional[float] = ..., max_abs_elevator_rad: _Optional[float] = ...) -> None: ...

class EvaluateFlatnessResponse(_message.Message):
    __slots__ = ("samples", "feasibility")
    SAMPLES_FIELD_NUMBER: _ClassVar[int]
    FEASIBILITY_FIELD_NUMBER: _ClassVar[int]
    samples: _containers.RepeatedCompositeFieldContainer[FlatnessSample]
    feasibility: FeasibilitySummary
    def __init__(self, samples: _Optional[_Iterable[_Union[FlatnessSample, _Mapping]]] = ..., feasibility: _Optional[_Union[FeasibilitySummary, _Mapping]] = ...) -> None: ...
