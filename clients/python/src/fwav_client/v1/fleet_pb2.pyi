from fwav_client.v1 import common_pb2 as _common_pb2
from fwav_client.v1 import control_pb2 as _control_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class CommandSessionStatus(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    COMMAND_SESSION_STATUS_UNSPECIFIED: _ClassVar[CommandSessionStatus]
    COMMAND_SESSION_STATUS_ACCEPTED: _ClassVar[CommandSessionStatus]
    COMMAND_SESSION_STATUS_REJECTED: _ClassVar[CommandSessionStatus]
    COMMAND_SESSION_STATUS_IGNORED: _ClassVar[CommandSessionStatus]
COMMAND_SESSION_STATUS_UNSPECIFIED: CommandSessionStatus
COMMAND_SESSION_STATUS_ACCEPTED: CommandSessionStatus
COMMAND_SESSION_STATUS_REJECTED: CommandSessionStatus
COMMAND_SESSION_STATUS_IGNORED: CommandSessionStatus

class ListSessionsRequest(_message.Message):
    __slots__ = ()
    def __init__(self) -> None: ...

class ListSessionsResponse(_message.Message):
    __slots__ = ("sessions", "server_unix_time_s")
    SESSIONS_FIELD_NUMBER: _ClassVar[int]
    SERVER_UNIX_TIME_S_FIELD_NUMBER: _ClassVar[int]
    sessions: _containers.RepeatedCompositeFieldContainer[SessionRecord]
    server_unix_time_s: float
    def __init__(self, sessions: _Optional[_Iterable[_Union[SessionRecord, _Mapping]]] = ..., server_unix_time_s: _Optional[float] = ...) -> None: ...

class SessionRecord(_message.Message):
    __slots__ = ("session_id", "session_label", "owner", "start_unix_time_s", "mode", "trajectory_time_s", "trajectory_duration_s", "position_m", "along_track_error_m", "cross_track_error_m", "altitude_error_m", "failsafe_count", "commands_sent", "states_received", "last_failsafe_reason", "heading_rad")
    SESSION_ID_FIELD_NUMBER: _ClassVar[int]
    SESSION_LABEL_FIELD_NUMBER: _ClassVar[int]
    OWNER_FIELD_NUMBER: _ClassVar[int]
    START_UNIX_TIME_S_FIELD_NUMBER: _ClassVar[int]
    MODE_FIELD_NUMBER: _ClassVar[int]
    TRAJECTORY_TIME_S_FIELD_NUMBER: _ClassVar[int]
    TRAJECTORY_DURATION_S_FIELD_NUMBER: _ClassVar[int]
    POSITION_M_FIELD_NUMBER: _ClassVar[int]
    ALONG_TRACK_ERROR_M_FIELD_NUMBER: _ClassVar[int]
    CROSS_TRACK_ERROR_M_FIELD_NUMBER: _ClassVar[int]
    ALTITUDE_ERROR_M_FIELD_NUMBER: _ClassVar[int]
    FAILSAFE_COUNT_FIELD_NUMBER: _ClassVar[int]
    COMMANDS_SENT_FIELD_NUMBER: _ClassVar[int]
    STATES_RECEIVED_FIELD_NUMBER: _ClassVar[int]
    LAST_FAILSAFE_REASON_FIELD_NUMBER: _ClassVar[int]
    HEADING_RAD_FIELD_NUMBER: _ClassVar[int]
    session_id: str
    session_label: str
    owner: str
    start_unix_time_s: float
    mode: _control_pb2.ControlMode
    trajectory_time_s: float
    trajectory_duration_s: float
    position_m: _common_pb2.Vector3
    along_track_error_m: float
    cross_track_error_m: float
    altitude_error_m: float
    failsafe_count: int
    commands_sent: int
    states_received: int
    last_failsafe_reason: str
    heading_rad: float
    def __init__(self, session_id: _Optional[str] = ..., session_label: _Optional[str] = ..., owner: _Optional[str] = ..., start_unix_time_s: _Optional[float] = ..., mode: _Optional[_Union[_control_pb2.ControlMode, str]] = ..., trajectory_time_s: _Optional[float] = ..., trajectory_duration_s: _Optional[float] = ..., position_m: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., along_track_error_m: _Optional[float] = ..., cross_track_error_m: _Optional[float] = ..., altitude_error_m: _Optional[float] = ..., failsafe_count: _Optional[int] = ..., commands_sent: _Optional[int] = ..., states_received: _Optional[int] = ..., last_failsafe_reason: _Optional[str] = ..., heading_rad: _Optional[float] = ...) -> None: ...

class WatchSessionsRequest(_message.Message):
    __slots__ = ("rate_hz",)
    RATE_HZ_FIELD_NUMBER: _ClassVar[int]
    rate_hz: float
    def __init__(self, rate_hz: _Optional[float] = ...) -> None: ...

class WatchSessionsResponse(_message.Message):
    __slots__ = ("snapshot", "event", "missed")
    SNAPSHOT_FIELD_NUMBER: _ClassVar[int]
    EVENT_FIELD_NUMBER: _ClassVar[int]
    MISSED_FIELD_NUMBER: _ClassVar[int]
    snapshot: ListSessionsResponse
    event: FleetEvent
    missed: MissedUpdates
    def __init__(self, snapshot: _Optional[_Union[ListSessionsResponse, _Mapping]] = ..., event: _Optional[_Union[FleetEvent, _Mapping]] = ..., missed: _Optional[_Union[MissedUpdates, _Mapping]] = ...) -> None: ...

class MissedUpdates(_message.Message):
    __slots__ = ("events", "snapshots")
    EVENTS_FIELD_NUMBER: _ClassVar[int]
    SNAPSHOTS_FIELD_NUMBER: _ClassVar[int]
    events: int
    snapshots: int
    def __init__(self, events: _Optional[int] = ..., snapshots: _Optional[int] = ...) -> None: ...

class FailsafeEntered(_message.Message):
    __slots__ = ("cause", "reason")
    CAUSE_FIELD_NUMBER: _ClassVar[int]
    REASON_FIELD_NUMBER: _ClassVar[int]
    cause: _control_pb2.FailsafeCause
    reason: str
    def __init__(self, cause: _Optional[_Union[_control_pb2.FailsafeCause, str]] = ..., reason: _Optional[str] = ...) -> None: ...

class SessionStarted(_message.Message):
    __slots__ = ("session",)
    SESSION_FIELD_NUMBER: _ClassVar[int]
    session: SessionRecord
    def __init__(self, session: _Optional[_Union[SessionRecord, _Mapping]] = ...) -> None: ...

class SessionEnded(_message.Message):
    __slots__ = ("reason", "message")
    REASON_FIELD_NUMBER: _ClassVar[int]
    MESSAGE_FIELD_NUMBER: _ClassVar[int]
    reason: _control_pb2.SessionEndReason
    message: str
    def __init__(self, reason: _Optional[_Union[_control_pb2.SessionEndReason, str]] = ..., message: _Optional[str] = ...) -> None: ...

class ModeChanged(_message.Message):
    __slots__ = ("to",)
    FROM_FIELD_NUMBER: _ClassVar[int]
    TO_FIELD_NUMBER: _ClassVar[int]
    to: _control_pb2.ControlMode
    def __init__(self, to: _Optional[_Union[_control_pb2.ControlMode, str]] = ..., **kwargs) -> None: ...

class WatchdogExpired(_message.Message):
    __slots__ = ("gap_s",)
    GAP_S_FIELD_NUMBER: _ClassVar[int]
    gap_s: float
    def __init__(self, gap_s: _Optional[float] = ...) -> None: ...

class OperatorCommand(_message.Message):
    __slots__ = ("action", "reason", "operator", "status")
    ACTION_FIELD_NUMBER: _ClassVar[int]
    REASON_FIELD_NUMBER: _ClassVar[int]
    OPERATOR_FIELD_NUMBER: _ClassVar[int]
    STATUS_FIELD_NUMBER: _ClassVar[int]
    action: _control_pb2.OperatorAction
    reason: str
    operator: str
    status: CommandSessionStatus
    def __init__(self, action: _Optional[_Union[_control_pb2.OperatorAction, str]] = ..., reason: _Optional[str] = ..., operator: _Optional[str] = ..., status: _Optional[_Union[CommandSessionStatus, str]] = ...) -> None: ...

class FleetEvent(_message.Message):
    __slots__ = ("session_id", "session_label", "server_unix_time_s", "started", "ended", "mode_changed", "failsafe", "watchdog", "operator_command")
    SESSION_ID_FIELD_NUMBER: _ClassVar[int]
    SESSION_LABEL_FIELD_NUMBER: _ClassVar[int]
    SERVER_UNIX_TIME_S_FIELD_NUMBER: _ClassVar[int]
    STARTED_FIELD_NUMBER: _ClassVar[int]
    ENDED_FIELD_NUMBER: _ClassVar[int]
    MODE_CHANGED_FIELD_NUMBER: _ClassVar[int]
    FAILSAFE_FIELD_NUMBER: _ClassVar[int]
    WATCHDOG_FIELD_NUMBER: _ClassVar[int]
    OPERATOR_COMMAND_FIELD_NUMBER: _ClassVar[int]
    session_id: str
    session_label: str
    server_unix_time_s: float
    started: SessionStarted
    ended: SessionEnded
    mode_changed: ModeChanged
    failsafe: FailsafeEntered
    watchdog: WatchdogExpired
    operator_command: OperatorCommand
    def __init__(self, session_id: _Optional[str] = ..., session_label: _Optional[str] = ..., server_unix_time_s: _Optional[float] = ..., started: _Optional[_Union[SessionStarted, _Mapping]] = ..., ended: _Optional[_Union[SessionEnded, _Mapping]] = ..., mode_changed: _Optional[_Union[ModeChanged, _Mapping]] = ..., failsafe: _Optional[_Union[FailsafeEntered, _Mapping]] = ..., watchdog: _Optional[_Union[WatchdogExpired, _Mapping]] = ..., operator_command: _Optional[_Union[OperatorCommand, _Mapping]] = ...) -> None: ...

class CommandSessionRequest(_message.Message):
    __slots__ = ("session_id", "action", "reason")
    SESSION_ID_FIELD_NUMBER: _ClassVar[int]
    ACTION_FIELD_NUMBER: _ClassVar[int]
    REASON_FIELD_NUMBER: _ClassVar[int]
    session_id: str
    action: _control_pb2.OperatorAction
    reason: str
    def __init__(self, session_id: _Optional[str] = ..., action: _Optional[_Union[_control_pb2.OperatorAction, str]] = ..., reason: _Optional[str] = ...) -> None: ...

class CommandSessionResponse(_message.Message):
    __slots__ = ("status", "reason", "mode")
    STATUS_FIELD_NUMBER: _ClassVar[int]
    REASON_FIELD_NUMBER: _ClassVar[int]
    MODE_FIELD_NUMBER: _ClassVar[int]
    status: CommandSessionStatus
    reason: str
    mode: _control_pb2.ControlMode
    def __init__(self, status: _Optional[_Union[CommandSessionStatus, str]] = ..., reason: _Optional[str] = ..., mode: _Optional[_Union[_control_pb2.ControlMode, str]] = ...) -> None: ...

class GetSessionTrajectoryRequest(_message.Message):
    __slots__ = ("session_id",)
    SESSION_ID_FIELD_NUMBER: _ClassVar[int]
    session_id: str
    def __init__(self, session_id: _Optional[str] = ...) -> None: ...

class GetSessionTrajectoryResponse(_message.Message):
    __slots__ = ("session_id", "trajectory", "origin_m")
    SESSION_ID_FIELD_NUMBER: _ClassVar[int]
    TRAJECTORY_FIELD_NUMBER: _ClassVar[int]
    ORIGIN_M_FIELD_NUMBER: _ClassVar[int]
    session_id: str
    trajectory: _common_pb2.Trajectory
    origin_m: _common_pb2.Vector3
    def __init__(self, session_id: _Optional[str] = ..., trajectory: _Optional[_Union[_common_pb2.Trajectory, _Mapping]] = ..., origin_m: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ...) -> None: ...
