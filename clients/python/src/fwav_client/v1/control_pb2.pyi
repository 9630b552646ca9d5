from fwav_client.v1 import common_pb2 as _common_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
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

class PredictionModel(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    PREDICTION_MODEL_UNSPECIFIED: _ClassVar[PredictionModel]
    PREDICTION_MODEL_VEHICLE: _ClassVar[PredictionModel]
    PREDICTION_MODEL_KINEMATIC: _ClassVar[PredictionModel]

class ClientAction(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    CLIENT_ACTION_UNSPECIFIED: _ClassVar[ClientAction]
    CLIENT_ACTION_BEGIN_TRACKING: _ClassVar[ClientAction]
    CLIENT_ACTION_HOLD: _ClassVar[ClientAction]
    CLIENT_ACTION_ABORT: _ClassVar[ClientAction]

class ActionResultCode(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    ACTION_RESULT_CODE_UNSPECIFIED: _ClassVar[ActionResultCode]
    ACTION_RESULT_CODE_ACCEPTED: _ClassVar[ActionResultCode]
    ACTION_RESULT_CODE_REJECTED: _ClassVar[ActionResultCode]
    ACTION_RESULT_CODE_IGNORED: _ClassVar[ActionResultCode]
    ACTION_RESULT_CODE_UNSUPPORTED: _ClassVar[ActionResultCode]

class CommandTrigger(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    COMMAND_TRIGGER_UNSPECIFIED: _ClassVar[CommandTrigger]
    COMMAND_TRIGGER_STATE: _ClassVar[CommandTrigger]
    COMMAND_TRIGGER_WATCHDOG: _ClassVar[CommandTrigger]
    COMMAND_TRIGGER_SHUTDOWN: _ClassVar[CommandTrigger]

class FailsafeCause(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    FAILSAFE_CAUSE_UNSPECIFIED: _ClassVar[FailsafeCause]
    FAILSAFE_CAUSE_BAD_STATE: _ClassVar[FailsafeCause]
    FAILSAFE_CAUSE_NON_FINITE_STATE: _ClassVar[FailsafeCause]
    FAILSAFE_CAUSE_UPSIDE_DOWN: _ClassVar[FailsafeCause]
    FAILSAFE_CAUSE_CLIENT_ABORT: _ClassVar[FailsafeCause]
    FAILSAFE_CAUSE_WATCHDOG: _ClassVar[FailsafeCause]
    FAILSAFE_CAUSE_SERVER_SHUTDOWN: _ClassVar[FailsafeCause]
    FAILSAFE_CAUSE_SESSION_ENDED: _ClassVar[FailsafeCause]
    FAILSAFE_CAUSE_OPERATOR_ABORT: _ClassVar[FailsafeCause]

class ControlMode(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    CONTROL_MODE_UNSPECIFIED: _ClassVar[ControlMode]
    CONTROL_MODE_STABILISING: _ClassVar[ControlMode]
    CONTROL_MODE_TRACKING: _ClassVar[ControlMode]
    CONTROL_MODE_HOLDING: _ClassVar[ControlMode]
    CONTROL_MODE_FAILSAFE: _ClassVar[ControlMode]

class OperatorAction(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    OPERATOR_ACTION_UNSPECIFIED: _ClassVar[OperatorAction]
    OPERATOR_ACTION_HOLD: _ClassVar[OperatorAction]
    OPERATOR_ACTION_RESUME: _ClassVar[OperatorAction]
    OPERATOR_ACTION_ABORT: _ClassVar[OperatorAction]

class SessionEndReason(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    SESSION_END_REASON_UNSPECIFIED: _ClassVar[SessionEndReason]
    SESSION_END_REASON_CLIENT_CLOSED: _ClassVar[SessionEndReason]
    SESSION_END_REASON_ABORTED: _ClassVar[SessionEndReason]
    SESSION_END_REASON_WATCHDOG: _ClassVar[SessionEndReason]
    SESSION_END_REASON_BAD_STATES: _ClassVar[SessionEndReason]
    SESSION_END_REASON_SERVER_SHUTDOWN: _ClassVar[SessionEndReason]
    SESSION_END_REASON_PROTOCOL_ERROR: _ClassVar[SessionEndReason]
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
PREDICTION_MODEL_UNSPECIFIED: PredictionModel
PREDICTION_MODEL_VEHICLE: PredictionModel
PREDICTION_MODEL_KINEMATIC: PredictionModel
CLIENT_ACTION_UNSPECIFIED: ClientAction
CLIENT_ACTION_BEGIN_TRACKING: ClientAction
CLIENT_ACTION_HOLD: ClientAction
CLIENT_ACTION_ABORT: ClientAction
ACTION_RESULT_CODE_UNSPECIFIED: ActionResultCode
ACTION_RESULT_CODE_ACCEPTED: ActionResultCode
ACTION_RESULT_CODE_REJECTED: ActionResultCode
ACTION_RESULT_CODE_IGNORED: ActionResultCode
ACTION_RESULT_CODE_UNSUPPORTED: ActionResultCode
COMMAND_TRIGGER_UNSPECIFIED: CommandTrigger
COMMAND_TRIGGER_STATE: CommandTrigger
COMMAND_TRIGGER_WATCHDOG: CommandTrigger
COMMAND_TRIGGER_SHUTDOWN: CommandTrigger
FAILSAFE_CAUSE_UNSPECIFIED: FailsafeCause
FAILSAFE_CAUSE_BAD_STATE: FailsafeCause
FAILSAFE_CAUSE_NON_FINITE_STATE: FailsafeCause
FAILSAFE_CAUSE_UPSIDE_DOWN: FailsafeCause
FAILSAFE_CAUSE_CLIENT_ABORT: FailsafeCause
FAILSAFE_CAUSE_WATCHDOG: FailsafeCause
FAILSAFE_CAUSE_SERVER_SHUTDOWN: FailsafeCause
FAILSAFE_CAUSE_SESSION_ENDED: FailsafeCause
FAILSAFE_CAUSE_OPERATOR_ABORT: FailsafeCause
CONTROL_MODE_UNSPECIFIED: ControlMode
CONTROL_MODE_STABILISING: ControlMode
CONTROL_MODE_TRACKING: ControlMode
CONTROL_MODE_HOLDING: ControlMode
CONTROL_MODE_FAILSAFE: ControlMode
OPERATOR_ACTION_UNSPECIFIED: OperatorAction
OPERATOR_ACTION_HOLD: OperatorAction
OPERATOR_ACTION_RESUME: OperatorAction
OPERATOR_ACTION_ABORT: OperatorAction
SESSION_END_REASON_UNSPECIFIED: SessionEndReason
SESSION_END_REASON_CLIENT_CLOSED: SessionEndReason
SESSION_END_REASON_ABORTED: SessionEndReason
SESSION_END_REASON_WATCHDOG: SessionEndReason
SESSION_END_REASON_BAD_STATES: SessionEndReason
SESSION_END_REASON_SERVER_SHUTDOWN: SessionEndReason
SESSION_END_REASON_PROTOCOL_ERROR: SessionEndReason

class ControllerGains(_message.Message):
    __slots__ = ("preset", "position_gain_per_s", "velocity_gain_per_s", "velocity_tanh_scale_per_m", "acceleration_tanh_scale_per_m", "hysteresis_delta", "heading_gain_rad_per_s", "heading_rate_gain_per_s", "gamma_bound_min", "gamma_bound_max", "gamma_y_law", "gamma_y_max", "gamma_x_min", "gamma_x_max", "rudder_gain_rad", "elevator_gain_rad", "rudder_rate_damping_s", "elevator_rate_damping_s", "filter_natural_frequency_rad_per_s", "filter_damping_ratio", "disturbance_observer_bandwidth_rad_per_s", "disturbance_observer_limit_m_per_s2", "hover_velocity_gain_per_s")
    PRESET_FIELD_NUMBER: _ClassVar[int]
    POSITION_GAIN_PER_S_FIELD_NUMBER: _ClassVar[int]
    VELOCITY_GAIN_PER_S_FIELD_NUMBER: _ClassVar[int]
    VELOCITY_TANH_SCALE_PER_M_FIELD_NUMBER: _ClassVar[int]
    ACCELERATION_TANH_SCALE_PER_M_FIELD_NUMBER: _ClassVar[int]
    HYSTERESIS_DELTA_FIELD_NUMBER: _ClassVar[int]
    HEADING_GAIN_RAD_PER_S_FIELD_NUMBER: _ClassVar[int]
    HEADING_RATE_GAIN_PER_S_FIELD_NUMBER: _ClassVar[int]
    GAMMA_BOUND_MIN_FIELD_NUMBER: _ClassVar[int]
    GAMMA_BOUND_MAX_FIELD_NUMBER: _ClassVar[int]
    GAMMA_Y_LAW_FIELD_NUMBER: _ClassVar[int]
    GAMMA_Y_MAX_FIELD_NUMBER: _ClassVar[int]
    GAMMA_X_MIN_FIELD_NUMBER: _ClassVar[int]
    GAMMA_X_MAX_FIELD_NUMBER: _ClassVar[int]
    RUDDER_GAIN_RAD_FIELD_NUMBER: _ClassVar[int]
    ELEVATOR_GAIN_RAD_FIELD_NUMBER: _ClassVar[int]
    RUDDER_RATE_DAMPING_S_FIELD_NUMBER: _ClassVar[int]
    ELEVATOR_RATE_DAMPING_S_FIELD_NUMBER: _ClassVar[int]
    FILTER_NATURAL_FREQUENCY_RAD_PER_S_FIELD_NUMBER: _ClassVar[int]
    FILTER_DAMPING_RATIO_FIELD_NUMBER: _ClassVar[int]
    DISTURBANCE_OBSERVER_BANDWIDTH_RAD_PER_S_FIELD_NUMBER: _ClassVar[int]
    DISTURBANCE_OBSERVER_LIMIT_M_PER_S2_FIELD_NUMBER: _ClassVar[int]
    HOVER_VELOCITY_GAIN_PER_S_FIELD_NUMBER: _ClassVar[int]
    preset: GainPreset
    position_gain_per_s: _common_pb2.Vector3
    velocity_gain_per_s: _common_pb2.Vector3
    velocity_tanh_scale_per_m: float
    acceleration_tanh_scale_per_m: float
    hysteresis_delta: float
    heading_gain_rad_per_s: float
    heading_rate_gain_per_s: float
    gamma_bound_min: float
    gamma_bound_max: float
    gamma_y_law: GammaYLaw
    gamma_y_max: float
    gamma_x_min: float
    gamma_x_max: float
    rudder_gain_rad: float
    elevator_gain_rad: float
    rudder_rate_damping_s: float
    elevator_rate_damping_s: float
    filter_natural_frequency_rad_per_s: float
    filter_damping_ratio: float
    disturbance_observer_bandwidth_rad_per_s: float
    disturbance_observer_limit_m_per_s2: float
    hover_velocity_gain_per_s: float
    def __init__(self, preset: _Optional[_Union[GainPreset, str]] = ..., position_gain_per_s: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., velocity_gain_per_s: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., velocity_tanh_scale_per_m: _Optional[float] = ..., acceleration_tanh_scale_per_m: _Optional[float] = ..., hysteresis_delta: _Optional[float] = ..., heading_gain_rad_per_s: _Optional[float] = ..., heading_rate_gain_per_s: _Optional[float] = ..., gamma_bound_min: _Optional[float] = ..., gamma_bound_max: _Optional[float] = ..., gamma_y_law: _Optional[_Union[GammaYLaw, str]] = ..., gamma_y_max: _Optional[float] = ..., gamma_x_min: _Optional[float] = ..., gamma_x_max: _Optional[float] = ..., rudder_gain_rad: _Optional[float] = ..., elevator_gain_rad: _Optional[float] = ..., rudder_rate_damping_s: _Optional[float] = ..., elevator_rate_damping_s: _Optional[float] = ..., filter_natural_frequency_rad_per_s: _Optional[float] = ..., filter_damping_ratio: _Optional[float] = ..., disturbance_observer_bandwidth_rad_per_s: _Optional[float] = ..., disturbance_observer_limit_m_per_s2: _Optional[float] = ..., hover_velocity_gain_per_s: _Optional[float] = ...) -> None: ...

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
    __slots__ = ("trajectory", "gains", "vehicle", "start_mode", "stabilise_duration_s", "origin_policy", "watchdog_timeout_s", "command_validity_s", "output", "max_bad_states", "quaternion_norm_tolerance", "session_label", "state_estimation", "required_features")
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
    REQUIRED_FEATURES_FIELD_NUMBER: _ClassVar[int]
    trajectory: _common_pb2.Trajectory
    gains: ControllerGains
    vehicle: _common_pb2.VehicleParameters
    start_mode: StartMode
    stabilise_duration_s: float
    origin_policy: _common_pb2.OriginPolicy
    watchdog_timeout_s: float
    command_validity_s: float
    output: OutputMapping
    max_bad_states: int
    quaternion_norm_tolerance: float
    session_label: str
    state_estimation: StateEstimation
    required_features: _containers.RepeatedScalarFieldContainer[str]
    def __init__(self, trajectory: _Optional[_Union[_common_pb2.Trajectory, _Mapping]] = ..., gains: _Optional[_Union[ControllerGains, _Mapping]] = ..., vehicle: _Optional[_Union[_common_pb2.VehicleParameters, _Mapping]] = ..., start_mode: _Optional[_Union[StartMode, str]] = ..., stabilise_duration_s: _Optional[float] = ..., origin_policy: _Optional[_Union[_common_pb2.OriginPolicy, str]] = ..., watchdog_timeout_s: _Optional[float] = ..., command_validity_s: _Optional[float] = ..., output: _Optional[_Union[OutputMapping, _Mapping]] = ..., max_bad_states: _Optional[int] = ..., quaternion_norm_tolerance: _Optional[float] = ..., session_label: _Optional[str] = ..., state_estimation: _Optional[_Union[StateEstimation, _Mapping]] = ..., required_features: _Optional[_Iterable[str]] = ...) -> None: ...

class StateEstimation(_message.Message):
    __slots__ = ("mode", "body_rate", "period_s", "position_noise_m", "acceleration_noise_m_per_s2", "attitude_noise_rad", "angular_acceleration_noise_rad_per_s2", "lead_s", "prediction_model")
    MODE_FIELD_NUMBER: _ClassVar[int]
    BODY_RATE_FIELD_NUMBER: _ClassVar[int]
    PERIOD_S_FIELD_NUMBER: _ClassVar[int]
    POSITION_NOISE_M_FIELD_NUMBER: _ClassVar[int]
    ACCELERATION_NOISE_M_PER_S2_FIELD_NUMBER: _ClassVar[int]
    ATTITUDE_NOISE_RAD_FIELD_NUMBER: _ClassVar[int]
    ANGULAR_ACCELERATION_NOISE_RAD_PER_S2_FIELD_NUMBER: _ClassVar[int]
    LEAD_S_FIELD_NUMBER: _ClassVar[int]
    PREDICTION_MODEL_FIELD_NUMBER: _ClassVar[int]
    mode: StateEstimationMode
    body_rate: BodyRateSource
    period_s: float
    position_noise_m: float
    acceleration_noise_m_per_s2: float
    attitude_noise_rad: float
    angular_acceleration_noise_rad_per_s2: float
    lead_s: float
    prediction_model: PredictionModel
    def __init__(self, mode: _Optional[_Union[StateEstimationMode, str]] = ..., body_rate: _Optional[_Union[BodyRateSource, str]] = ..., period_s: _Optional[float] = ..., position_noise_m: _Optional[float] = ..., acceleration_noise_m_per_s2: _Optional[float] = ..., attitude_noise_rad: _Optional[float] = ..., angular_acceleration_noise_rad_per_s2: _Optional[float] = ..., lead_s: _Optional[float] = ..., prediction_model: _Optional[_Union[PredictionModel, str]] = ...) -> None: ...

class VehicleState(_message.Message):
    __slots__ = ("sequence", "sample_time_s", "position_m", "velocity_m_per_s", "attitude", "angular_velocity_rad_per_s")
    SEQUENCE_FIELD_NUMBER: _ClassVar[int]
    SAMPLE_TIME_S_FIELD_NUMBER: _ClassVar[int]
    POSITION_M_FIELD_NUMBER: _ClassVar[int]
    VELOCITY_M_PER_S_FIELD_NUMBER: _ClassVar[int]
    ATTITUDE_FIELD_NUMBER: _ClassVar[int]
    ANGULAR_VELOCITY_RAD_PER_S_FIELD_NUMBER: _ClassVar[int]
    sequence: int
    sample_time_s: float
    position_m: _common_pb2.Vector3
    velocity_m_per_s: _common_pb2.Vector3
    attitude: _common_pb2.Quaternion
    angular_velocity_rad_per_s: _common_pb2.Vector3
    def __init__(self, sequence: _Optional[int] = ..., sample_time_s: _Optional[float] = ..., position_m: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., velocity_m_per_s: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., attitude: _Optional[_Union[_common_pb2.Quaternion, _Mapping]] = ..., angular_velocity_rad_per_s: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ...) -> None: ...

class ClientCommand(_message.Message):
    __slots__ = ("action", "command_id")
    ACTION_FIELD_NUMBER: _ClassVar[int]
    COMMAND_ID_FIELD_NUMBER: _ClassVar[int]
    action: ClientAction
    command_id: int
    def __init__(self, action: _Optional[_Union[ClientAction, str]] = ..., command_id: _Optional[int] = ...) -> None: ...

class ActionResult(_message.Message):
    __slots__ = ("command_id", "action", "result", "message")
    COMMAND_ID_FIELD_NUMBER: _ClassVar[int]
    ACTION_FIELD_NUMBER: _ClassVar[int]
    RESULT_FIELD_NUMBER: _ClassVar[int]
    MESSAGE_FIELD_NUMBER: _ClassVar[int]
    command_id: int
    action: ClientAction
    result: ActionResultCode
    message: str
    def __init__(self, command_id: _Optional[int] = ..., action: _Optional[_Union[ClientAction, str]] = ..., result: _Optional[_Union[ActionResultCode, str]] = ..., message: _Optional[str] = ...) -> None: ...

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
    __slots__ = ("trajectory_time_s", "position_m", "velocity_m_per_s", "heading_rad", "reduced_attitude")
    TRAJECTORY_TIME_S_FIELD_NUMBER: _ClassVar[int]
    POSITION_M_FIELD_NUMBER: _ClassVar[int]
    VELOCITY_M_PER_S_FIELD_NUMBER: _ClassVar[int]
    HEADING_RAD_FIELD_NUMBER: _ClassVar[int]
    REDUCED_ATTITUDE_FIELD_NUMBER: _ClassVar[int]
    trajectory_time_s: float
    position_m: _common_pb2.Vector3
    velocity_m_per_s: _common_pb2.Vector3
    heading_rad: float
    reduced_attitude: _common_pb2.Vector3
    def __init__(self, trajectory_time_s: _Optional[float] = ..., position_m: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., velocity_m_per_s: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., heading_rad: _Optional[float] = ..., reduced_attitude: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ...) -> None: ...

class TrackingErrors(_message.Message):
    __slots__ = ("position_m", "velocity_m_per_s", "along_track_m", "cross_track_m", "altitude_m", "heading_rad")
    POSITION_M_FIELD_NUMBER: _ClassVar[int]
    VELOCITY_M_PER_S_FIELD_NUMBER: _ClassVar[int]
    ALONG_TRACK_M_FIELD_NUMBER: _ClassVar[int]
    CROSS_TRACK_M_FIELD_NUMBER: _ClassVar[int]
    ALTITUDE_M_FIELD_NUMBER: _ClassVar[int]
    HEADING_RAD_FIELD_NUMBER: _ClassVar[int]
    position_m: _common_pb2.Vector3
    velocity_m_per_s: _common_pb2.Vector3
    along_track_m: float
    cross_track_m: float
    altitude_m: float
    heading_rad: float
    def __init__(self, position_m: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., velocity_m_per_s: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., along_track_m: _Optional[float] = ..., cross_track_m: _Optional[float] = ..., altitude_m: _Optional[float] = ..., heading_rad: _Optional[float] = ...) -> None: ...

class ActuatorCommand(_message.Message):
    __slots__ = ("sequence", "sample_time_s", "valid_until_s", "mode", "flap_frequency_hz", "rudder_rad", "elevator_rad", "normalized", "pwm", "reference", "errors", "failsafe_reason", "failsafe_cause", "trigger", "action_results", "server_received_s", "server_sent_s", "operator_override")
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
    FAILSAFE_CAUSE_FIELD_NUMBER: _ClassVar[int]
    TRIGGER_FIELD_NUMBER: _ClassVar[int]
    ACTION_RESULTS_FIELD_NUMBER: _ClassVar[int]
    SERVER_RECEIVED_S_FIELD_NUMBER: _ClassVar[int]
    SERVER_SENT_S_FIELD_NUMBER: _ClassVar[int]
    OPERATOR_OVERRIDE_FIELD_NUMBER: _ClassVar[int]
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
    failsafe_cause: FailsafeCause
    trigger: CommandTrigger
    action_results: _containers.RepeatedCompositeFieldContainer[ActionResult]
    server_received_s: float
    server_sent_s: float
    operator_override: OperatorOverride
    def __init__(self, sequence: _Optional[int] = ..., sample_time_s: _Optional[float] = ..., valid_until_s: _Optional[float] = ..., mode: _Optional[_Union[ControlMode, str]] = ..., flap_frequency_hz: _Optional[float] = ..., rudder_rad: _Optional[float] = ..., elevator_rad: _Optional[float] = ..., normalized: _Optional[_Union[NormalizedCommand, _Mapping]] = ..., pwm: _Optional[_Union[PwmCommand, _Mapping]] = ..., reference: _Optional[_Union[ReferenceState, _Mapping]] = ..., errors: _Optional[_Union[TrackingErrors, _Mapping]] = ..., failsafe_reason: _Optional[str] = ..., failsafe_cause: _Optional[_Union[FailsafeCause, str]] = ..., trigger: _Optional[_Union[CommandTrigger, str]] = ..., action_results: _Optional[_Iterable[_Union[ActionResult, _Mapping]]] = ..., server_received_s: _Optional[float] = ..., server_sent_s: _Optional[float] = ..., operator_override: _Optional[_Union[OperatorOverride, _Mapping]] = ...) -> None: ...

class OperatorOverride(_message.Message):
    __slots__ = ("action", "reason", "operator")
    ACTION_FIELD_NUMBER: _ClassVar[int]
    REASON_FIELD_NUMBER: _ClassVar[int]
    OPERATOR_FIELD_NUMBER: _ClassVar[int]
    action: OperatorAction
    reason: str
    operator: str
    def __init__(self, action: _Optional[_Union[OperatorAction, str]] = ..., reason: _Optional[str] = ..., operator: _Optional[str] = ...) -> None: ...

class SessionAccepted(_message.Message):
    __slots__ = ("session_id", "trajectory_duration_s", "supported_features", "server_unix_time_s")
    SESSION_ID_FIELD_NUMBER: _ClassVar[int]
    TRAJECTORY_DURATION_S_FIELD_NUMBER: _ClassVar[int]
    SUPPORTED_FEATURES_FIELD_NUMBER: _ClassVar[int]
    SERVER_UNIX_TIME_S_FIELD_NUMBER: _ClassVar[int]
    session_id: str
    trajectory_duration_s: float
    supported_features: _containers.RepeatedScalarFieldContainer[str]
    server_unix_time_s: float
    def __init__(self, session_id: _Optional[str] = ..., trajectory_duration_s: _Optional[float] = ..., supported_features: _Optional[_Iterable[str]] = ..., server_unix_time_s: _Optional[float] = ...) -> None: ...

class SessionEnd(_message.Message):
    __slots__ = ("reason", "message", "report", "states_received", "commands_sent", "bad_states", "action_results")
    REASON_FIELD_NUMBER: _ClassVar[int]
    MESSAGE_FIELD_NUMBER: _ClassVar[int]
    REPORT_FIELD_NUMBER: _ClassVar[int]
    STATES_RECEIVED_FIELD_NUMBER: _ClassVar[int]
    COMMANDS_SENT_FIELD_NUMBER: _ClassVar[int]
    BAD_STATES_FIELD_NUMBER: _ClassVar[int]
    ACTION_RESULTS_FIELD_NUMBER: _ClassVar[int]
    reason: SessionEndReason
    message: str
    report: _common_pb2.TrackingReport
    states_received: int
    commands_sent: int
    bad_states: int
    action_results: _containers.RepeatedCompositeFieldContainer[ActionResult]
    def __init__(self, reason: _Optional[_Union[SessionEndReason, str]] = ..., message: _Optional[str] = ..., report: _Optional[_Union[_common_pb2.TrackingReport, _Mapping]] = ..., states_received: _Optional[int] = ..., commands_sent: _Optional[int] = ..., bad_states: _Optional[int] = ..., action_results: _Optional[_Iterable[_Union[ActionResult, _Mapping]]] = ...) -> None: ...

class TrackControlResponse(_message.Message):
    __slots__ = ("accepted", "command", "end")
    ACCEPTED_FIELD_NUMBER: _ClassVar[int]
    COMMAND_FIELD_NUMBER: _ClassVar[int]
    END_FIELD_NUMBER: _ClassVar[int]
    accepted: SessionAccepted
    command: ActuatorCommand
    end: SessionEnd
    def __init__(self, accepted: _Optional[_Union[SessionAccepted, _Mapping]] = ..., command: _Optional[_Union[ActuatorCommand, _Mapping]] = ..., end: _Optional[_Union[SessionEnd, _Mapping]] = ...) -> None: ...
