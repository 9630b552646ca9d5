from fwav_client.v1 import common_pb2 as _common_pb2
from fwav_client.v1 import control_pb2 as _control_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class SimulationStatus(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    SIMULATION_STATUS_UNSPECIFIED: _ClassVar[SimulationStatus]
    SIMULATION_STATUS_COMPLETED: _ClassVar[SimulationStatus]
    SIMULATION_STATUS_DIVERGED: _ClassVar[SimulationStatus]
SIMULATION_STATUS_UNSPECIFIED: SimulationStatus
SIMULATION_STATUS_COMPLETED: SimulationStatus
SIMULATION_STATUS_DIVERGED: SimulationStatus

class Disturbances(_message.Message):
    __slots__ = ("wind_m_per_s", "gust_amplitude_m_per_s", "gust_time_constant_s", "parameter_mismatch", "position_noise_m", "attitude_noise_rad", "latency_s")
    WIND_M_PER_S_FIELD_NUMBER: _ClassVar[int]
    GUST_AMPLITUDE_M_PER_S_FIELD_NUMBER: _ClassVar[int]
    GUST_TIME_CONSTANT_S_FIELD_NUMBER: _ClassVar[int]
    PARAMETER_MISMATCH_FIELD_NUMBER: _ClassVar[int]
    POSITION_NOISE_M_FIELD_NUMBER: _ClassVar[int]
    ATTITUDE_NOISE_RAD_FIELD_NUMBER: _ClassVar[int]
    LATENCY_S_FIELD_NUMBER: _ClassVar[int]
    wind_m_per_s: _common_pb2.Vector3
    gust_amplitude_m_per_s: float
    gust_time_constant_s: float
    parameter_mismatch: float
    position_noise_m: float
    attitude_noise_rad: float
    latency_s: float
    def __init__(self, wind_m_per_s: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., gust_amplitude_m_per_s: _Optional[float] = ..., gust_time_constant_s: _Optional[float] = ..., parameter_mismatch: _Optional[float] = ..., position_noise_m: _Optional[float] = ..., attitude_noise_rad: _Optional[float] = ..., latency_s: _Optional[float] = ...) -> None: ...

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
    __slots__ = ("trajectory", "gains", "vehicle", "simulated_vehicle", "disturbances", "rates", "seed", "stabilise_duration_s", "hold_duration_s", "initial_position_m", "initial_velocity_m_per_s", "origin_policy", "trace_rate_hz")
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
    INITIAL_VELOCITY_M_PER_S_FIELD_NUMBER: _ClassVar[int]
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
    initial_velocity_m_per_s: _common_pb2.Vector3
    origin_policy: _common_pb2.OriginPolicy
    trace_rate_hz: float
    def __init__(self, trajectory: _Optional[_Union[_common_pb2.Trajectory, _Mapping]] = ..., gains: _Optional[_Union[_control_pb2.ControllerGains, _Mapping]] = ..., vehicle: _Optional[_Union[_common_pb2.VehicleParameters, _Mapping]] = ..., simulated_vehicle: _Optional[_Union[_common_pb2.VehicleParameters, _Mapping]] = ..., disturbances: _Optional[_Union[Disturbances, _Mapping]] = ..., rates: _Optional[_Union[SimulationRates, _Mapping]] = ..., seed: _Optional[int] = ..., stabilise_duration_s: _Optional[float] = ..., hold_duration_s: _Optional[float] = ..., initial_position_m: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., initial_velocity_m_per_s: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., origin_policy: _Optional[_Union[_common_pb2.OriginPolicy, str]] = ..., trace_rate_hz: _Optional[float] = ...) -> None: ...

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
    __slots__ = ("report", "trace", "reason", "status", "stopped_at_s")
    REPORT_FIELD_NUMBER: _ClassVar[int]
    TRACE_FIELD_NUMBER: _ClassVar[int]
    REASON_FIELD_NUMBER: _ClassVar[int]
    STATUS_FIELD_NUMBER: _ClassVar[int]
    STOPPED_AT_S_FIELD_NUMBER: _ClassVar[int]
    report: _common_pb2.TrackingReport
    trace: _containers.RepeatedCompositeFieldContainer[TraceSample]
    reason: str
    status: SimulationStatus
    stopped_at_s: float
    def __init__(self, report: _Optional[_Union[_common_pb2.TrackingReport, _Mapping]] = ..., trace: _Optional[_Iterable[_Union[TraceSample, _Mapping]]] = ..., reason: _Optional[str] = ..., status: _Optional[_Union[SimulationStatus, str]] = ..., stopped_at_s: _Optional[float] = ...) -> None: ...

class StreamSimulationRequest(_message.Message):
    __slots__ = ("request", "samples_per_chunk")
    REQUEST_FIELD_NUMBER: _ClassVar[int]
    SAMPLES_PER_CHUNK_FIELD_NUMBER: _ClassVar[int]
    request: SimulateFlightRequest
    samples_per_chunk: int
    def __init__(self, request: _Optional[_Union[SimulateFlightRequest, _Mapping]] = ..., samples_per_chunk: _Optional[int] = ...) -> None: ...

class TraceChunk(_message.Message):
    __slots__ = ("first_index", "samples")
    FIRST_INDEX_FIELD_NUMBER: _ClassVar[int]
    SAMPLES_FIELD_NUMBER: _ClassVar[int]
    first_index: int
    samples: _containers.RepeatedCompositeFieldContainer[TraceSample]
    def __init__(self, first_index: _Optional[int] = ..., samples: _Optional[_Iterable[_Union[TraceSample, _Mapping]]] = ...) -> None: ...

class SimulationSummary(_message.Message):
    __slots__ = ("status", "reason", "report", "stopped_at_s", "sample_count")
    STATUS_FIELD_NUMBER: _ClassVar[int]
    REASON_FIELD_NUMBER: _ClassVar[int]
    REPORT_FIELD_NUMBER: _ClassVar[int]
    STOPPED_AT_S_FIELD_NUMBER: _ClassVar[int]
    SAMPLE_COUNT_FIELD_NUMBER: _ClassVar[int]
    status: SimulationStatus
    reason: str
    report: _common_pb2.TrackingReport
    stopped_at_s: float
    sample_count: int
    def __init__(self, status: _Optional[_Union[SimulationStatus, str]] = ..., reason: _Optional[str] = ..., report: _Optional[_Union[_common_pb2.TrackingReport, _Mapping]] = ..., stopped_at_s: _Optional[float] = ..., sample_count: _Optional[int] = ...) -> None: ...

class StreamSimulationResponse(_message.Message):
    __slots__ = ("chunk", "summary")
    CHUNK_FIELD_NUMBER: _ClassVar[int]
    SUMMARY_FIELD_NUMBER: _ClassVar[int]
    chunk: TraceChunk
    summary: SimulationSummary
    def __init__(self, chunk: _Optional[_Union[TraceChunk, _Mapping]] = ..., summary: _Optional[_Union[SimulationSummary, _Mapping]] = ...) -> None: ...
