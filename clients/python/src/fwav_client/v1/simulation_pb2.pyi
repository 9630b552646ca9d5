from fwav_client.v1 import common_pb2 as _common_pb2
from fwav_client.v1 import control_pb2 as _control_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class Disturbances(_message.Message):
    __slots__ = ("wind_mps", "gust_amplitude_mps", "gust_time_constant_s", "parameter_mismatch", "position_noise_m", "attitude_noise_rad", "latency_s")
    WIND_MPS_FIELD_NUMBER: _ClassVar[int]
    GUST_AMPLITUDE_MPS_FIELD_NUMBER: _ClassVar[int]
    GUST_TIME_CONSTANT_S_FIELD_NUMBER: _ClassVar[int]
    PARAMETER_MISMATCH_FIELD_NUMBER: _ClassVar[int]
    POSITION_NOISE_M_FIELD_NUMBER: _ClassVar[int]
    ATTITUDE_NOISE_RAD_FIELD_NUMBER: _ClassVar[int]
    LATENCY_S_FIELD_NUMBER: _ClassVar[int]
    wind_mps: _common_pb2.Vector3
    gust_amplitude_mps: float
    gust_time_constant_s: float
    parameter_mismatch: float
    position_noise_m: float
    attitude_noise_rad: float
    latency_s: float
    def __init__(self, wind_mps: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., gust_amplitude_mps: _Optional[float] = ..., gust_time_constant_s: _Optional[float] = ..., parameter_mismatch: _Optional[float] = ..., position_noise_m: _Optional[float] = ..., attitude_noise_rad: _Optional[float] = ..., latency_s: _Optional[float] = ...) -> None: ...

class SimulationRates(_message.Message):
    __slots__ = ("simulator_hz", "control_hz", "motion_capture_hz")
    SIMULATOR_HZ_FIELD_NUMBER: _ClassVar[int]
    CONTROL_HZ_FIELD_NUMBER: _ClassVar[int]
    MOTION_CAPTURE_HZ_FIELD_NUMBER: _ClassVar[int]
    simulator_hz: float
    control_hz: float
    motion_capture_hz: float
    def __init__(self, simulator_hz: _Optional[float] = ..., control_hz: _Optional[float] = ..., motion_capture_hz: _Optional[float] = ...) -> None: ...

class SimulateFlightRequest(_message.Message):
    __slots__ = ("trajectory", "gains", "vehicle", "simulated_vehicle", "disturbances", "rates", "seed", "stabilise_duration_s", "hold_duration_s", "initial_position_m", "initial_velocity_mps", "origin_policy", "trace_rate_hz")
    TRAJECTORY_FIELD_NUMBER: _ClassVar[int]
    GAINS_FIELD_NUMBER: _ClassVar[int]
    VEHICLE_FIELD_NUMBER: _ClassVar[int]
    SIMULATED_VEHICLE_FIELD_NUMBER: _ClassVar[int]
    DISTURBANCES_FIELD_NUMBER: _ClassVar[int]
    RATES_FIELD_NUMBER: _ClassVar[int]
    SEED_FIELD_NUMBER: _ClassVar[int]
    STABILISE_DURATION_S_FIELD_NUMBER: _ClassVar[int]
    HOLD_DURATION_S_FIELD_NUMBER: _ClassVar[int]
    INITIAL_POSITION_M_FIELD_NUMBER: _ClassVar[int]
    INITIAL_VELOCITY_MPS_FIELD_NUMBER: _ClassVar[int]
    ORIGIN_POLICY_FIELD_NUMBER: _ClassVar[int]
    TRACE_RATE_HZ_FIELD_NUMBER: _ClassVar[int]
    trajectory: _common_pb2.Trajectory
    gains: _control_pb2.ControllerGains
    vehicle: _common_pb2.VehicleParameters
    simulated_vehicle: _common_pb2.VehicleParameters
    disturbances: Disturbances
    rates: SimulationRates
    seed: int
    stabilise_duration_s: float
    hold_duration_s: float
    initial_position_m: _common_pb2.Vector3
    initial_velocity_mps: _common_pb2.Vector3
    origin_policy: _control_pb2.OriginPolicy
    trace_rate_hz: float
    def __init__(self, trajectory: _Optional[_Union[_common_pb2.Trajectory, _Mapping]] = ..., gains: _Optional[_Union[_control_pb2.ControllerGains, _Mapping]] = ..., vehicle: _Optional[_Union[_common_pb2.VehicleParameters, _Mapping]] = ..., simulated_vehicle: _Optional[_Union[_common_pb2.VehicleParameters, _Mapping]] = ..., disturbances: _Optional[_Union[Disturbances, _Mapping]] = ..., rates: _Optional[_Union[SimulationRates, _Mapping]] = ..., seed: _Optional[int] = ..., stabilise_duration_s: _Optional[float] = ..., hold_duration_s: _Optional[float] = ..., initial_position_m: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., initial_velocity_mps: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., origin_policy: _Optional[_Union[_control_pb2.OriginPolicy, str]] = ..., trace_rate_hz: _Optional[float] = ...) -> None: ...

class TraceSample(_message.Message):
    __slots__ = ("time_s", "position_m", "reference_m", "attitude", "mode", "flap_frequency_hz", "rudder_rad", "elevator_rad")
    TIME_S_FIELD_NUMBER: _ClassVar[int]
    POSITION_M_FIELD_NUMBER: _ClassVar[int]
    REFERENCE_M_FIELD_NUMBER: _ClassVar[int]
    ATTITUDE_FIELD_NUMBER: _ClassVar[int]
    MODE_FIELD_NUMBER: _ClassVar[int]
    FLAP_FREQUENCY_HZ_FIELD_NUMBER: _ClassVar[int]
    RUDDER_RAD_FIELD_NUMBER: _ClassVar[int]
    ELEVATOR_RAD_FIELD_NUMBER: _ClassVar[int]
    time_s: float
    position_m: _common_pb2.Vector3
    reference_m: _common_pb2.Vector3
    attitude: _common_pb2.Quaternion
    mode: _control_pb2.ControlMode
    flap_frequency_hz: float
    rudder_rad: float
    elevator_rad: float
    def __init__(self, time_s: _Optional[float] = ..., position_m: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., reference_m: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., attitude: _Optional[_Union[_common_pb2.Quaternion, _Mapping]] = ..., mode: _Optional[_Union[_control_pb2.ControlMode, str]] = ..., flap_frequency_hz: _Optional[float] = ..., rudder_rad: _Optional[float] = ..., elevator_rad: _Optional[float] = ...) -> None: ...

class SimulateFlightResponse(_message.Message):
    __slots__ = ("report", "trace", "diverged", "reason", "wall_time_s")
    REPORT_FIELD_NUMBER: _ClassVar[int]
    TRACE_FIELD_NUMBER: _ClassVar[int]
    DIVERGED_FIELD_NUMBER: _ClassVar[int]
    REASON_FIELD_NUMBER: _ClassVar[int]
    WALL_TIME_S_FIELD_NUMBER: _ClassVar[int]
    report: _common_pb2.TrackingReport
    trace: _containers.RepeatedCompositeFieldContainer[TraceSample]
    diverged: bool
    reason: str
    wall_time_s: float
    def __init__(self, report: _Optional[_Union[_common_pb2.TrackingReport, _Mapping]] = ..., trace: _Optional[_Iterable[_Union[TraceSample, _Mapping]]] = ..., diverged: _Optional[bool] = ..., reason: _Optional[str] = ..., wall_time_s: _Optional[float] = ...) -> None: ...
