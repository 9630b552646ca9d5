from fwav_client.v1 import common_pb2 as _common_pb2
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class GainPreset(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    GAIN_PRESET_UNSPECIFIED: _ClassVar[GainPreset]
    GAIN_PRESET_PAPER: _ClassVar[GainPreset]
    GAIN_PRESET_FLOWN: _ClassVar[GainPreset]

class GammaYLaw(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    GAMMA_Y_LAW_UNSPECIFIED: _ClassVar[GammaYLaw]
    GAMMA_Y_LAW_ROBUST: _ClassVar[GammaYLaw]
    GAMMA_Y_LAW_HEADING_ERROR: _ClassVar[GammaYLaw]

class StartMode(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    START_MODE_UNSPECIFIED: _ClassVar[StartMode]
    START_MODE_STABILISE_THEN_TRACK: _ClassVar[StartMode]
    START_MODE_TRACK_IMMEDIATELY: _ClassVar[StartMode]
    START_MODE_WAIT_FOR_BEGIN: _ClassVar[StartMode]

class OriginPolicy(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    ORIGIN_POLICY_UNSPECIFIED: _ClassVar[OriginPolicy]
    ORIGIN_POLICY_CURRENT_POSITION: _ClassVar[OriginPolicy]
    ORIGIN_POLICY_ABSOLUTE: _ClassVar[OriginPolicy]

class OutputKind(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    OUTPUT_KIND_UNSPECIFIED: _ClassVar[OutputKind]
    OUTPUT_KIND_PHYSICAL: _ClassVar[OutputKind]
    OUTPUT_KIND_NORMALIZED: _ClassVar[OutputKind]
    OUTPUT_KIND_PWM: _ClassVar[OutputKind]

class StateEstimationMode(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    STATE_ESTIMATION_MODE_UNSPECIFIED: _ClassVar[StateEstimationMode]
    STATE_ESTIMATION_MODE_NONE: _ClassVar[StateEstimationMode]
    STATE_ESTIMATION_MODE_ESTIMATOR: _ClassVar[StateEstimationMode]

class BodyRateSource(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    BODY_RATE_SOURCE_UNSPECIFIED: _ClassVar[BodyRateSource]
    BODY_RATE_SOURCE_ESTIMATED: _ClassVar[BodyRateSource]
    BODY_RATE_SOURCE_STATE: _ClassVar[BodyRateSource]

class ClientAction(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    CLIENT_ACTION_UNSPECIFIED: _ClassVar[ClientAction]
    CLIENT_ACTION_BEGIN_TRACKING: _ClassVar[ClientAction]
    CLIENT_ACTION_HOLD: _ClassVar[ClientAction]
    CLIENT_ACTION_ABORT: _ClassVar[ClientAction]

class ControlMode(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    CONTROL_MODE_UNSPECIFIED: _ClassVar[ControlMode]
    CONTROL_MODE_STABILISING: _ClassVar[ControlMode]
    CONTROL_MODE_TRACKING: _ClassVar[ControlMode]
    CONTROL_MODE_HOLDING: _ClassVar[ControlMode]
    CONTROL_MODE_FAILSAFE: _ClassVar[ControlMode]

class SessionEndReason(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    SESSION_END_REASON_UNSPECIFIED: _ClassVar[SessionEndReason]
    SESSION_END_REASON_CLIENT_CLOSED: _ClassVar[SessionEndReason]
    SESSION_END_REASON_ABORTED: _ClassVar[SessionEndReason]
    SESSION_END_REASON_WATCHDOG: _ClassVar[SessionEndReason]
    SESSION_END_REASON_BAD_STATES: _ClassVar[SessionEndReason]
    SESSION_END_REASON_SERVER_SHUTDOWN: _ClassVar[SessionEndReason]
GAIN_PRESET_UNSPECIFIED: GainPreset
GAIN_PRESET_PAPER: GainPreset
GAIN_PRESET_FLOWN: GainPreset
GAMMA_Y_LAW_UNSPECIFIED: GammaYLaw
GAMMA_Y_LAW_ROBUST: GammaYLaw
GAMMA_Y_LAW_HEADING_ERROR: GammaYLaw
START_MODE_UNSPECIFIED: StartMode
START_MODE_STABILISE_THEN_TRACK: StartMode
START_MODE_TRACK_IMMEDIATELY: StartMode
START_MODE_WAIT_FOR_BEGIN: StartMode
ORIGIN_POLICY_UNSPECIFIED: OriginPolicy
ORIGIN_POLICY_CURRENT_POSITION: OriginPolicy
ORIGIN_POLICY_ABSOLUTE: OriginPolicy
OUTPUT_KIND_UNSPECIFIED: OutputKind
OUTPUT_KIND_PHYSICAL: OutputKind
OUTPUT_KIND_NORMALIZED: OutputKind
OUTPUT_KIND_PWM: OutputKind
STATE_ESTIMATION_MODE_UNSPECIFIED: StateEstimationMode
STATE_ESTIMATION_MODE_NONE: StateEstimationMode
STATE_ESTIMATION_MODE_ESTIMATOR: StateEstimationMode
BODY_RATE_SOURCE_UNSPECIFIED: BodyRateSource
BODY_RATE_SOURCE_ESTIMATED: BodyRateSource
BODY_RATE_SOURCE_STATE: BodyRateSource
CLIENT_ACTION_UNSPECIFIED: ClientAction
CLIENT_ACTION_BEGIN_TRACKING: ClientAction
CLIENT_ACTION_HOLD: ClientAction
CLIENT_ACTION_ABORT: ClientAction
CONTROL_MODE_UNSPECIFIED: ControlMode
CONTROL_MODE_STABILISING: ControlMode
CONTROL_MODE_TRACKING: ControlMode
CONTROL_MODE_HOLDING: ControlMode
CONTROL_MODE_FAILSAFE: ControlMode
SESSION_END_REASON_UNSPECIFIED: SessionEndReason
SESSION_END_REASON_CLIENT_CLOSED: SessionEndReason
SESSION_END_REASON_ABORTED: SessionEndReason
SESSION_END_REASON_WATCHDOG: SessionEndReason
SESSION_END_REASON_BAD_STATES: SessionEndReason
SESSION_END_REASON_SERVER_SHUTDOWN: SessionEndReason

class ControllerGains(_message.Message):
    __slots__ = ("preset", "position_gain", "velocity_gain", "velocity_tanh_scale_per_m", "acceleration_tanh_scale_per_m", "hysteresis_delta", "heading_gain", "heading_rate_gain", "gamma_bound_min", "gamma_bound_max", "gamma_y_law", "gamma_y_max", "gamma_x_min", "gamma_x_max", "rudder_gain", "elevator_gain", "rudder_rate_damping", "elevator_rate_damping", "filter_natural_frequency_radps", "filter_damping", "disturbance_observer_bandwidth_radps", "disturbance_observer_limit_mps2", "hover_velocity_gain")
    PRESET_FIELD_NUMBER: _ClassVar[int]
    POSITION_GAIN_FIELD_NUMBER: _ClassVar[int]
    VELOCITY_GAIN_FIELD_NUMBER: _ClassVar[int]
    VELOCITY_TANH_SCALE_PER_M_FIELD_NUMBER: _ClassVar[int]
    ACCELERATION_TANH_SCALE_PER_M_FIELD_NUMBER: _ClassVar[int]
    HYSTERESIS_DELTA_FIELD_NUMBER: _ClassVar[int]
    HEADING_GAIN_FIELD_NUMBER: _ClassVar[int]
    HEADING_RATE_GAIN_FIELD_NUMBER: _ClassVar[int]
    GAMMA_BOUND_MIN_FIELD_NUMBER: _ClassVar[int]
    GAMMA_BOUND_MAX_FIELD_NUMBER: _ClassVar[int]
    GAMMA_Y_LAW_FIELD_NUMBER: _ClassVar[int]
    GAMMA_Y_MAX_FIELD_NUMBER: _ClassVar[int]
    GAMMA_X_MIN_FIELD_NUMBER: _ClassVar[int]
    GAMMA_X_MAX_FIELD_NUMBER: _ClassVar[int]
    RUDDER_GAIN_FIELD_NUMBER: _ClassVar[int]
    ELEVATOR_GAIN_FIELD_NUMBER: _ClassVar[int]
    RUDDER_RATE_DAMPING_FIELD_NUMBER: _ClassVar[int]
    ELEVATOR_RATE_DAMPING_FIELD_NUMBER: _ClassVar[int]
    FILTER_NATURAL_FREQUENCY_RADPS_FIELD_NUMBER: _ClassVar[int]
    FILTER_DAMPING_FIELD_NUMBER: _ClassVar[int]
    DISTURBANCE_OBSERVER_BANDWIDTH_RADPS_FIELD_NUMBER: _ClassVar[int]
    DISTURBANCE_OBSERVER_LIMIT_MPS2_FIELD_NUMBER: _ClassVar[int]
    HOVER_VELOCITY_GAIN_FIELD_NUMBER: _ClassVar[int]
    preset: GainPreset
    position_gain: _common_pb2.Vector3
    velocity_gain: _common_pb2.Vector3
    velocity_tanh_scale_per_m: float
    acceleration_tanh_scale_per_m: float
    hysteresis_delta: float
    heading_gain: float
    heading_rate_gain: float
    gamma_bound_min: float
    gamma_bound_max: float
    gamma_y_law: GammaYLaw
    gamma_y_max: float
    gamma_x_min: float
    gamma_x_max: float
    rudder_gain: float
    elevator_gain: float
    rudder_rate_damping: float
    elevator_rate_damping: float
    filter_natural_frequency_radps: float
    filter_damping: float
    disturbance_observer_bandwidth_radps: float
    disturbance_observer_limit_mps2: float
    hover_velocity_gain: float
    def __init__(self, preset: _Optional[_Union[GainPreset, str]] = ..., position_gain: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., velocity_gain: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., velocity_tanh_scale_per_m: _Optional[float] = ..., acceleration_tanh_scale_per_m: _Optional[float] = ..., hysteresis_delta: _Optional[float] = ..., heading_gain: _Optional[float] = ..., heading_rate_gain: _Optional[float] = ..., gamma_bound_min: _Optional[float] = ..., gamma_bound_max: _Optional[float] = ..., gamma_y_law: _Optional[_Union[GammaYLaw, str]] = ..., gamma_y_max: _Optional[float] = ..., gamma_x_min: _Optional[float] = ..., gamma_x_max: _Optional[float] = ..., rudder_gain: _Optional[float] = ..., elevator_gain: _Optional[float] = ..., rudder_rate_damping: _Optional[float] = ..., elevator_rate_damping: _Optional[float] = ..., filter_natural_frequency_radps: _Optional[float] = ..., filter_damping: _Optional[float] = ..., disturbance_observer_bandwidth_radps: _Optional[float] = ..., disturbance_observer_limit_mps2: _Optional[float] = ..., hover_velocity_gain: _Optional[float] = ...) -> None: ...

class OutputMapping(_message.Message):
    __slots__ = ("kind", "channel_limit", "pwm_min_us", "pwm_max_us", "invert_roll", "invert_pitch")
    KIND_FIELD_NUMBER: _ClassVar[int]
    CHANNEL_LIMIT_FIELD_NUMBER: _ClassVar[int]
    PWM_MIN_US_FIELD_NUMBER: _ClassVar[int]
    PWM_MAX_US_FIELD_NUMBER: _ClassVar[int]
    INVERT_ROLL_FIELD_NUMBER: _ClassVar[int]
    INVERT_PITCH_FIELD_NUMBER: _ClassVar[int]
    kind: OutputKind
    channel_limit: float
    pwm_min_us: float
    pwm_max_us: float
    invert_roll: bool
    invert_pitch: bool
    def __init__(self, kind: _Optional[_Union[OutputKind, str]] = ..., channel_limit: _Optional[float] = ..., pwm_min_us: _Optional[float] = ..., pwm_max_us: _Optional[float] = ..., invert_roll: _Optional[bool] = ..., invert_pitch: _Optional[bool] = ...) -> None: ...

class SessionStart(_message.Message):
    __slots__ = ("trajectory", "gains", "vehicle", "start_mode", "stabilise_duration_s", "origin_policy", "watchdog_timeout_s", "command_validity_s", "output", "max_bad_states", "quaternion_norm_tolerance", "session_label", "state_estimation")
    TRAJECTORY_FIELD_NUMBER: _ClassVar[int]
    GAINS_FIELD_NUMBER: _ClassVar[int]
    VEHICLE_FIELD_NUMBER: _ClassVar[int]
    START_MODE_FIELD_NUMBER: _ClassVar[int]
    STABILISE_DURATION_S_FIELD_NUMBER: _ClassVar[int]
    ORIGIN_POLICY_FIELD_NUMBER: _ClassVar[int]
    WATCHDOG_TIMEOUT_S_FIELD_NUMBER: _ClassVar[int]
    COMMAND_VALIDITY_S_FIELD_NUMBER: _ClassVar[int]
    OUTPUT_FIELD_NUMBER: _ClassVar[int]
    MAX_BAD_STATES_FIELD_NUMBER: _ClassVar[int]
    QUATERNION_NORM_TOLERANCE_FIELD_NUMBER: _ClassVar[int]
    SESSION_LABEL_FIELD_NUMBER: _ClassVar[int]
    STATE_ESTIMATION_FIELD_NUMBER: _ClassVar[int]
    trajectory: _common_pb2.Trajectory
    gains: ControllerGains
    vehicle: _common_pb2.VehicleParameters
    start_mode: StartMode
    stabilise_duration_s: float
    origin_policy: OriginPolicy
    watchdog_timeout_s: float
    command_validity_s: float
    output: OutputMapping
    max_bad_states: int
    quaternion_norm_tolerance: float
    session_label: str
    state_estimation: StateEstimation
    def __init__(self, trajectory: _Optional[_Union[_common_pb2.Trajectory, _Mapping]] = ..., gains: _Optional[_Union[ControllerGains, _Mapping]] = ..., vehicle: _Optional[_Union[_common_pb2.VehicleParameters, _Mapping]] = ..., start_mode: _Optional[_Union[StartMode, str]] = ..., stabilise_duration_s: _Optional[float] = ..., origin_policy: _Optional[_Union[OriginPolicy, str]] = ..., watchdog_timeout_s: _Optional[float] = ..., command_validity_s: _Optional[float] = ..., output: _Optional[_Union[OutputMapping, _Mapping]] = ..., max_bad_states: _Optional[int] = ..., quaternion_norm_tolerance: _Optional[float] = ..., session_label: _Optional[str] = ..., state_estimation: _Optional[_Union[StateEstimation, _Mapping]] = ...) -> None: ...

class StateEstimation(_message.Message):
    __slots__ = ("mode", "body_rate", "period_s", "position_noise_m", "acceleration_noise_mps2", "attitude_noise_rad", "angular_acceleration_noise_radps2", "lead_s", "model_aided")
    MODE_FIELD_NUMBER: _ClassVar[int]
    BODY_RATE_FIELD_NUMBER: _ClassVar[int]
    PERIOD_S_FIELD_NUMBER: _ClassVar[int]
    POSITION_NOISE_M_FIELD_NUMBER: _ClassVar[int]
    ACCELERATION_NOISE_MPS2_FIELD_NUMBER: _ClassVar[int]
    ATTITUDE_NOISE_RAD_FIELD_NUMBER: _ClassVar[int]
    ANGULAR_ACCELERATION_NOISE_RADPS2_FIELD_NUMBER: _ClassVar[int]
    LEAD_S_FIELD_NUMBER: _ClassVar[int]
    MODEL_AIDED_FIELD_NUMBER: _ClassVar[int]
    mode: StateEstimationMode
    body_rate: BodyRateSource
    period_s: float
    position_noise_m: float
    acceleration_noise_mps2: float
    attitude_noise_rad: float
    angular_acceleration_noise_radps2: float
    lead_s: float
    model_aided: bool
    def __init__(self, mode: _Optional[_Union[StateEstimationMode, str]] = ..., body_rate: _Optional[_Union[BodyRateSource, str]] = ..., period_s: _Optional[float] = ..., position_noise_m: _Optional[float] = ..., acceleration_noise_mps2: _Optional[float] = ..., attitude_noise_rad: _Optional[float] = ..., angular_acceleration_noise_radps2: _Optional[float] = ..., lead_s: _Optional[float] = ..., model_aided: _Optional[bool] = ...) -> None: ...

class VehicleState(_message.Message):
    __slots__ = ("sequence", "sample_time_s", "position_m", "velocity_mps", "attitude", "angular_velocity_radps")
    SEQUENCE_FIELD_NUMBER: _ClassVar[int]
    SAMPLE_TIME_S_FIELD_NUMBER: _ClassVar[int]
    POSITION_M_FIELD_NUMBER: _ClassVar[int]
    VELOCITY_MPS_FIELD_NUMBER: _ClassVar[int]
    ATTITUDE_FIELD_NUMBER: _ClassVar[int]
    ANGULAR_VELOCITY_RADPS_FIELD_NUMBER: _ClassVar[int]
    sequence: int
    sample_time_s: float
    position_m: _common_pb2.Vector3
    velocity_mps: _common_pb2.Vector3
    attitude: _common_pb2.Quaternion
    angular_velocity_radps: _common_pb2.Vector3
    def __init__(self, sequence: _Optional[int] = ..., sample_time_s: _Optional[float] = ..., position_m: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., velocity_mps: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., attitude: _Optional[_Union[_common_pb2.Quaternion, _Mapping]] = ..., angular_velocity_radps: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ...) -> None: ...

class ClientCommand(_message.Message):
    __slots__ = ("action",)
    ACTION_FIELD_NUMBER: _ClassVar[int]
    action: ClientAction
    def __init__(self, action: _Optional[_Union[ClientAction, str]] = ...) -> None: ...

class TrackControlRequest(_message.Message):
    __slots__ = ("start", "state", "command")
    START_FIELD_NUMBER: _ClassVar[int]
    STATE_FIELD_NUMBER: _ClassVar[int]
    COMMAND_FIELD_NUMBER: _ClassVar[int]
    start: SessionStart
    state: VehicleState
    command: ClientCommand
    def __init__(self, start: _Optional[_Union[SessionStart, _Mapping]] = ..., state: _Optional[_Union[VehicleState, _Mapping]] = ..., command: _Optional[_Union[ClientCommand, _Mapping]] = ...) -> None: ...

class NormalizedCommand(_message.Message):
    __slots__ = ("throttle", "roll", "pitch", "yaw")
    THROTTLE_FIELD_NUMBER: _ClassVar[int]
    ROLL_FIELD_NUMBER: _ClassVar[int]
    PITCH_FIELD_NUMBER: _ClassVar[int]
    YAW_FIELD_NUMBER: _ClassVar[int]
    throttle: float
    roll: float
    pitch: float
    yaw: float
    def __init__(self, throttle: _Optional[float] = ..., roll: _Optional[float] = ..., pitch: _Optional[float] = ..., yaw: _Optional[float] = ...) -> None: ...

class PwmCommand(_message.Message):
    __slots__ = ("throttle_us", "roll_us", "pitch_us", "yaw_us")
    THROTTLE_US_FIELD_NUMBER: _ClassVar[int]
    ROLL_US_FIELD_NUMBER: _ClassVar[int]
    PITCH_US_FIELD_NUMBER: _ClassVar[int]
    YAW_US_FIELD_NUMBER: _ClassVar[int]
    throttle_us: float
    roll_us: float
    pitch_us: float
    yaw_us: float
    def __init__(self, throttle_us: _Optional[float] = ..., roll_us: _Optional[float] = ..., pitch_us: _Optional[float] = ..., yaw_us: _Optional[float] = ...) -> None: ...

class ReferenceState(_message.Message):
    __slots__ = ("trajectory_time_s", "position_m", "velocity_mps", "heading_rad", "reduced_attitude")
    TRAJECTORY_TIME_S_FIELD_NUMBER: _ClassVar[int]
    POSITION_M_FIELD_NUMBER: _ClassVar[int]
    VELOCITY_MPS_FIELD_NUMBER: _ClassVar[int]
    HEADING_RAD_FIELD_NUMBER: _ClassVar[int]
    REDUCED_ATTITUDE_FIELD_NUMBER: _ClassVar[int]
    trajectory_time_s: float
    position_m: _common_pb2.Vector3
    velocity_mps: _common_pb2.Vector3
    heading_rad: float
    reduced_attitude: _common_pb2.Vector3
    def __init__(self, trajectory_time_s: _Optional[float] = ..., position_m: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., velocity_mps: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., heading_rad: _Optional[float] = ..., reduced_attitude: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ...) -> None: ...

class TrackingErrors(_message.Message):
    __slots__ = ("position_m", "velocity_mps", "along_track_m", "cross_track_m", "altitude_m", "heading_rad")
    POSITION_M_FIELD_NUMBER: _ClassVar[int]
    VELOCITY_MPS_FIELD_NUMBER: _ClassVar[int]
    ALONG_TRACK_M_FIELD_NUMBER: _ClassVar[int]
    CROSS_TRACK_M_FIELD_NUMBER: _ClassVar[int]
    ALTITUDE_M_FIELD_NUMBER: _ClassVar[int]
    HEADING_RAD_FIELD_NUMBER: _ClassVar[int]
    position_m: _common_pb2.Vector3
    velocity_mps: _common_pb2.Vector3
    along_track_m: float
    cross_track_m: float
    altitude_m: float
    heading_rad: float
    def __init__(self, position_m: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., velocity_mps: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., along_track_m: _Optional[float] = ..., cross_track_m: _Optional[float] = ..., altitude_m: _Optional[float] = ..., heading_rad: _Optional[float] = ...) -> None: ...

class ActuatorCommand(_message.Message):
    __slots__ = ("sequence", "sample_time_s", "valid_until_s", "mode", "flap_frequency_hz", "rudder_rad", "elevator_rad", "normalized", "pwm", "reference", "errors", "failsafe_reason")
    SEQUENCE_FIELD_NUMBER: _ClassVar[int]
    SAMPLE_TIME_S_FIELD_NUMBER: _ClassVar[int]
    VALID_UNTIL_S_FIELD_NUMBER: _ClassVar[int]
    MODE_FIELD_NUMBER: _ClassVar[int]
    FLAP_FREQUENCY_HZ_FIELD_NUMBER: _ClassVar[int]
    RUDDER_RAD_FIELD_NUMBER: _ClassVar[int]
    ELEVATOR_RAD_FIELD_NUMBER: _ClassVar[int]
    NORMALIZED_FIELD_NUMBER: _ClassVar[int]
    PWM_FIELD_NUMBER: _ClassVar[int]
    REFERENCE_FIELD_NUMBER: _ClassVar[int]
    ERRORS_FIELD_NUMBER: _ClassVar[int]
    FAILSAFE_REASON_FIELD_NUMBER: _ClassVar[int]
    sequence: int
    sample_time_s: float
    valid_until_s: float
    mode: ControlMode
    flap_frequency_hz: float
    rudder_rad: float
    elevator_rad: float
    normalized: NormalizedCommand
    pwm: PwmCommand
    reference: ReferenceState
    errors: TrackingErrors
    failsafe_reason: str
    def __init__(self, sequence: _Optional[int] = ..., sample_time_s: _Optional[float] = ..., valid_until_s: _Optional[float] = ..., mode: _Optional[_Union[ControlMode, str]] = ..., flap_frequency_hz: _Optional[float] = ..., rudder_rad: _Optional[float] = ..., elevator_rad: _Optional[float] = ..., normalized: _Optional[_Union[NormalizedCommand, _Mapping]] = ..., pwm: _Optional[_Union[PwmCommand, _Mapping]] = ..., reference: _Optional[_Union[ReferenceState, _Mapping]] = ..., errors: _Optional[_Union[TrackingErrors, _Mapping]] = ..., failsafe_reason: _Optional[str] = ...) -> None: ...

class SessionAccepted(_message.Message):
    __slots__ = ("session_id", "trajectory_duration_s")
    SESSION_ID_FIELD_NUMBER: _ClassVar[int]
    TRAJECTORY_DURATION_S_FIELD_NUMBER: _ClassVar[int]
    session_id: str
    trajectory_duration_s: float
    def __init__(self, session_id: _Optional[str] = ..., trajectory_duration_s: _Optional[float] = ...) -> None: ...

class SessionEnd(_message.Message):
    __slots__ = ("reason", "message", "report", "states_received", "commands_sent", "bad_states")
    REASON_FIELD_NUMBER: _ClassVar[int]
    MESSAGE_FIELD_NUMBER: _ClassVar[int]
    REPORT_FIELD_NUMBER: _ClassVar[int]
    STATES_RECEIVED_FIELD_NUMBER: _ClassVar[int]
    COMMANDS_SENT_FIELD_NUMBER: _ClassVar[int]
    BAD_STATES_FIELD_NUMBER: _ClassVar[int]
    reason: SessionEndReason
    message: str
    report: _common_pb2.TrackingReport
    states_received: int
    commands_sent: int
    bad_states: int
    def __init__(self, reason: _Optional[_Union[SessionEndReason, str]] = ..., message: _Optional[str] = ..., report: _Optional[_Union[_common_pb2.TrackingReport, _Mapping]] = ..., states_received: _Optional[int] = ..., commands_sent: _Optional[int] = ..., bad_states: _Optional[int] = ...) -> None: ...

class TrackControlResponse(_message.Message):
    __slots__ = ("accepted", "command", "end")
    ACCEPTED_FIELD_NUMBER: _ClassVar[int]
    COMMAND_FIELD_NUMBER: _ClassVar[int]
    END_FIELD_NUMBER: _ClassVar[int]
    accepted: SessionAccepted
    command: ActuatorCommand
    end: SessionEnd
    def __init__(self, accepted: _Optional[_Union[SessionAccepted, _Mapping]] = ..., command: _Optional[_Union[ActuatorCommand, _Mapping]] = ..., end: _Optional[_Union[SessionEnd, _Mapping]] = ...) -> None: ...
