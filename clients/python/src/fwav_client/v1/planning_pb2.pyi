from fwav_client.v1 import common_pb2 as _common_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class TimeAllocation(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    TIME_ALLOCATION_UNSPECIFIED: _ClassVar[TimeAllocation]
    TIME_ALLOCATION_TRAPEZOIDAL: _ClassVar[TimeAllocation]
    TIME_ALLOCATION_TOTAL_DURATION: _ClassVar[TimeAllocation]
    TIME_ALLOCATION_REFINED: _ClassVar[TimeAllocation]
    TIME_ALLOCATION_FASTEST: _ClassVar[TimeAllocation]
    TIME_ALLOCATION_TIME_REGULARISED: _ClassVar[TimeAllocation]

class PlanStatus(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    PLAN_STATUS_UNSPECIFIED: _ClassVar[PlanStatus]
    PLAN_STATUS_OK: _ClassVar[PlanStatus]
    PLAN_STATUS_INFEASIBLE: _ClassVar[PlanStatus]
    PLAN_STATUS_NOT_CONVERGED: _ClassVar[PlanStatus]
    PLAN_STATUS_SOLVER_FAILURE: _ClassVar[PlanStatus]

class ConstraintKind(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    CONSTRAINT_KIND_UNSPECIFIED: _ClassVar[ConstraintKind]
    CONSTRAINT_KIND_HORIZONTAL_SPEED: _ClassVar[ConstraintKind]
    CONSTRAINT_KIND_VERTICAL_SPEED: _ClassVar[ConstraintKind]
    CONSTRAINT_KIND_HEADING_RATE: _ClassVar[ConstraintKind]
    CONSTRAINT_KIND_ACCELERATION: _ClassVar[ConstraintKind]
    CONSTRAINT_KIND_OBSTACLE: _ClassVar[ConstraintKind]
    CONSTRAINT_KIND_EQUALITY: _ClassVar[ConstraintKind]
TIME_ALLOCATION_UNSPECIFIED: TimeAllocation
TIME_ALLOCATION_TRAPEZOIDAL: TimeAllocation
TIME_ALLOCATION_TOTAL_DURATION: TimeAllocation
TIME_ALLOCATION_REFINED: TimeAllocation
TIME_ALLOCATION_FASTEST: TimeAllocation
TIME_ALLOCATION_TIME_REGULARISED: TimeAllocation
PLAN_STATUS_UNSPECIFIED: PlanStatus
PLAN_STATUS_OK: PlanStatus
PLAN_STATUS_INFEASIBLE: PlanStatus
PLAN_STATUS_NOT_CONVERGED: PlanStatus
PLAN_STATUS_SOLVER_FAILURE: PlanStatus
CONSTRAINT_KIND_UNSPECIFIED: ConstraintKind
CONSTRAINT_KIND_HORIZONTAL_SPEED: ConstraintKind
CONSTRAINT_KIND_VERTICAL_SPEED: ConstraintKind
CONSTRAINT_KIND_HEADING_RATE: ConstraintKind
CONSTRAINT_KIND_ACCELERATION: ConstraintKind
CONSTRAINT_KIND_OBSTACLE: ConstraintKind
CONSTRAINT_KIND_EQUALITY: ConstraintKind

class Free(_message.Message):
    __slots__ = ()
    def __init__(self) -> None: ...

class BoundaryState(_message.Message):
    __slots__ = ("position_m", "velocity_m_per_s", "free_velocity", "acceleration_m_per_s2", "free_acceleration", "jerk_m_per_s3", "free_jerk")
    POSITION_M_FIELD_NUMBER: _ClassVar[int]
    VELOCITY_M_PER_S_FIELD_NUMBER: _ClassVar[int]
    FREE_VELOCITY_FIELD_NUMBER: _ClassVar[int]
    ACCELERATION_M_PER_S2_FIELD_NUMBER: _ClassVar[int]
    FREE_ACCELERATION_FIELD_NUMBER: _ClassVar[int]
    JERK_M_PER_S3_FIELD_NUMBER: _ClassVar[int]
    FREE_JERK_FIELD_NUMBER: _ClassVar[int]
    position_m: _common_pb2.Vector3
    velocity_m_per_s: _common_pb2.Vector3
    free_velocity: Free
    acceleration_m_per_s2: _common_pb2.Vector3
    free_acceleration: Free
    jerk_m_per_s3: _common_pb2.Vector3
    free_jerk: Free
    def __init__(self, position_m: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., velocity_m_per_s: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., free_velocity: _Optional[_Union[Free, _Mapping]] = ..., acceleration_m_per_s2: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., free_acceleration: _Optional[_Union[Free, _Mapping]] = ..., jerk_m_per_s3: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., free_jerk: _Optional[_Union[Free, _Mapping]] = ...) -> None: ...

class Waypoint(_message.Message):
    __slots__ = ("position_m", "time_s")
    POSITION_M_FIELD_NUMBER: _ClassVar[int]
    TIME_S_FIELD_NUMBER: _ClassVar[int]
    position_m: _common_pb2.Vector3
    time_s: float
    def __init__(self, position_m: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., time_s: _Optional[float] = ...) -> None: ...

class Sphere(_message.Message):
    __slots__ = ("center_m", "radius_m")
    CENTER_M_FIELD_NUMBER: _ClassVar[int]
    RADIUS_M_FIELD_NUMBER: _ClassVar[int]
    center_m: _common_pb2.Vector3
    radius_m: float
    def __init__(self, center_m: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., radius_m: _Optional[float] = ...) -> None: ...

class Cylinder(_message.Message):
    __slots__ = ("point_m", "axis", "radius_m", "length_m")
    POINT_M_FIELD_NUMBER: _ClassVar[int]
    AXIS_FIELD_NUMBER: _ClassVar[int]
    RADIUS_M_FIELD_NUMBER: _ClassVar[int]
    LENGTH_M_FIELD_NUMBER: _ClassVar[int]
    point_m: _common_pb2.Vector3
    axis: _common_pb2.Vector3
    radius_m: float
    length_m: float
    def __init__(self, point_m: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., axis: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., radius_m: _Optional[float] = ..., length_m: _Optional[float] = ...) -> None: ...

class Box(_message.Message):
    __slots__ = ("min_m", "max_m")
    MIN_M_FIELD_NUMBER: _ClassVar[int]
    MAX_M_FIELD_NUMBER: _ClassVar[int]
    min_m: _common_pb2.Vector3
    max_m: _common_pb2.Vector3
    def __init__(self, min_m: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., max_m: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ...) -> None: ...

class HalfSpace(_message.Message):
    __slots__ = ("normal", "offset_m")
    NORMAL_FIELD_NUMBER: _ClassVar[int]
    OFFSET_M_FIELD_NUMBER: _ClassVar[int]
    normal: _common_pb2.Vector3
    offset_m: float
    def __init__(self, normal: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., offset_m: _Optional[float] = ...) -> None: ...

class ConvexPolyhedron(_message.Message):
    __slots__ = ("half_spaces",)
    HALF_SPACES_FIELD_NUMBER: _ClassVar[int]
    half_spaces: _containers.RepeatedCompositeFieldContainer[HalfSpace]
    def __init__(self, half_spaces: _Optional[_Iterable[_Union[HalfSpace, _Mapping]]] = ...) -> None: ...

class Obstacle(_message.Message):
    __slots__ = ("sphere", "cylinder", "box", "polyhedron", "name")
    SPHERE_FIELD_NUMBER: _ClassVar[int]
    CYLINDER_FIELD_NUMBER: _ClassVar[int]
    BOX_FIELD_NUMBER: _ClassVar[int]
    POLYHEDRON_FIELD_NUMBER: _ClassVar[int]
    NAME_FIELD_NUMBER: _ClassVar[int]
    sphere: Sphere
    cylinder: Cylinder
    box: Box
    polyhedron: ConvexPolyhedron
    name: str
    def __init__(self, sphere: _Optional[_Union[Sphere, _Mapping]] = ..., cylinder: _Optional[_Union[Cylinder, _Mapping]] = ..., box: _Optional[_Union[Box, _Mapping]] = ..., polyhedron: _Optional[_Union[ConvexPolyhedron, _Mapping]] = ..., name: _Optional[str] = ...) -> None: ...

class PlanLimits(_message.Message):
    __slots__ = ("max_horizontal_speed_m_per_s", "max_vertical_speed_m_per_s", "max_heading_rate_rad_per_s", "heading_rate_min_speed_m_per_s", "max_acceleration_m_per_s2")
    MAX_HORIZONTAL_SPEED_M_PER_S_FIELD_NUMBER: _ClassVar[int]
    MAX_VERTICAL_SPEED_M_PER_S_FIELD_NUMBER: _ClassVar[int]
    MAX_HEADING_RATE_RAD_PER_S_FIELD_NUMBER: _ClassVar[int]
    HEADING_RATE_MIN_SPEED_M_PER_S_FIELD_NUMBER: _ClassVar[int]
    MAX_ACCELERATION_M_PER_S2_FIELD_NUMBER: _ClassVar[int]
    max_horizontal_speed_m_per_s: float
    max_vertical_speed_m_per_s: float
    max_heading_rate_rad_per_s: float
    heading_rate_min_speed_m_per_s: float
    max_acceleration_m_per_s2: float
    def __init__(self, max_horizontal_speed_m_per_s: _Optional[float] = ..., max_vertical_speed_m_per_s: _Optional[float] = ..., max_heading_rate_rad_per_s: _Optional[float] = ..., heading_rate_min_speed_m_per_s: _Optional[float] = ..., max_acceleration_m_per_s2: _Optional[float] = ...) -> None: ...

class PlanOptions(_message.Message):
    __slots__ = ("degree", "continuity_order", "snap_weight", "velocity_weight", "safety_margin_m", "time_allocation", "total_duration_s", "time_weight", "max_iterations")
    DEGREE_FIELD_NUMBER: _ClassVar[int]
    CONTINUITY_ORDER_FIELD_NUMBER: _ClassVar[int]
    SNAP_WEIGHT_FIELD_NUMBER: _ClassVar[int]
    VELOCITY_WEIGHT_FIELD_NUMBER: _ClassVar[int]
    SAFETY_MARGIN_M_FIELD_NUMBER: _ClassVar[int]
    TIME_ALLOCATION_FIELD_NUMBER: _ClassVar[int]
    TOTAL_DURATION_S_FIELD_NUMBER: _ClassVar[int]
    TIME_WEIGHT_FIELD_NUMBER: _ClassVar[int]
    MAX_ITERATIONS_FIELD_NUMBER: _ClassVar[int]
    degree: int
    continuity_order: int
    snap_weight: float
    velocity_weight: float
    safety_margin_m: float
    time_allocation: TimeAllocation
    total_duration_s: float
    time_weight: float
    max_iterations: int
    def __init__(self, degree: _Optional[int] = ..., continuity_order: _Optional[int] = ..., snap_weight: _Optional[float] = ..., velocity_weight: _Optional[float] = ..., safety_margin_m: _Optional[float] = ..., time_allocation: _Optional[_Union[TimeAllocation, str]] = ..., total_duration_s: _Optional[float] = ..., time_weight: _Optional[float] = ..., max_iterations: _Optional[int] = ...) -> None: ...

class PlanTrajectoryRequest(_message.Message):
    __slots__ = ("start", "goal", "waypoints", "segment_durations_s", "obstacles", "limits", "options")
    START_FIELD_NUMBER: _ClassVar[int]
    GOAL_FIELD_NUMBER: _ClassVar[int]
    WAYPOINTS_FIELD_NUMBER: _ClassVar[int]
    SEGMENT_DURATIONS_S_FIELD_NUMBER: _ClassVar[int]
    OBSTACLES_FIELD_NUMBER: _ClassVar[int]
    LIMITS_FIELD_NUMBER: _ClassVar[int]
    OPTIONS_FIELD_NUMBER: _ClassVar[int]
    start: BoundaryState
    goal: BoundaryState
    waypoints: _containers.RepeatedCompositeFieldContainer[Waypoint]
    segment_durations_s: _containers.RepeatedScalarFieldContainer[float]
    obstacles: _containers.RepeatedCompositeFieldContainer[Obstacle]
    limits: PlanLimits
    options: PlanOptions
    def __init__(self, start: _Optional[_Union[BoundaryState, _Mapping]] = ..., goal: _Optional[_Union[BoundaryState, _Mapping]] = ..., waypoints: _Optional[_Iterable[_Union[Waypoint, _Mapping]]] = ..., segment_durations_s: _Optional[_Iterable[float]] = ..., obstacles: _Optional[_Iterable[_Union[Obstacle, _Mapping]]] = ..., limits: _Optional[_Union[PlanLimits, _Mapping]] = ..., options: _Optional[_Union[PlanOptions, _Mapping]] = ...) -> None: ...

class ConstraintViolation(_message.Message):
    __slots__ = ("kind", "obstacle_index", "time_s", "segment_index", "excess_m_per_s", "excess_rad_per_s", "excess_m_per_s2", "excess_m", "excess_relative")
    KIND_FIELD_NUMBER: _ClassVar[int]
    OBSTACLE_INDEX_FIELD_NUMBER: _ClassVar[int]
    TIME_S_FIELD_NUMBER: _ClassVar[int]
    SEGMENT_INDEX_FIELD_NUMBER: _ClassVar[int]
    EXCESS_M_PER_S_FIELD_NUMBER: _ClassVar[int]
    EXCESS_RAD_PER_S_FIELD_NUMBER: _ClassVar[int]
    EXCESS_M_PER_S2_FIELD_NUMBER: _ClassVar[int]
    EXCESS_M_FIELD_NUMBER: _ClassVar[int]
    EXCESS_RELATIVE_FIELD_NUMBER: _ClassVar[int]
    kind: ConstraintKind
    obstacle_index: int
    time_s: float
    segment_index: int
    excess_m_per_s: float
    excess_rad_per_s: float
    excess_m_per_s2: float
    excess_m: float
    excess_relative: float
    def __init__(self, kind: _Optional[_Union[ConstraintKind, str]] = ..., obstacle_index: _Optional[int] = ..., time_s: _Optional[float] = ..., segment_index: _Optional[int] = ..., excess_m_per_s: _Optional[float] = ..., excess_rad_per_s: _Optional[float] = ..., excess_m_per_s2: _Optional[float] = ..., excess_m: _Optional[float] = ..., excess_relative: _Optional[float] = ...) -> None: ...

class ObstacleClearance(_message.Message):
    __slots__ = ("obstacle_index", "name", "min_clearance_m", "time_s", "lower_bound_m")
    OBSTACLE_INDEX_FIELD_NUMBER: _ClassVar[int]
    NAME_FIELD_NUMBER: _ClassVar[int]
    MIN_CLEARANCE_M_FIELD_NUMBER: _ClassVar[int]
    TIME_S_FIELD_NUMBER: _ClassVar[int]
    LOWER_BOUND_M_FIELD_NUMBER: _ClassVar[int]
    obstacle_index: int
    name: str
    min_clearance_m: float
    time_s: float
    lower_bound_m: float
    def __init__(self, obstacle_index: _Optional[int] = ..., name: _Optional[str] = ..., min_clearance_m: _Optional[float] = ..., time_s: _Optional[float] = ..., lower_bound_m: _Optional[float] = ...) -> None: ...

class PlanReport(_message.Message):
    __slots__ = ("cost", "snap_energy_m2_per_s7", "iterations", "max_horizontal_speed_m_per_s", "max_vertical_speed_m_per_s", "max_heading_rate_rad_per_s", "max_acceleration_m_per_s2", "clearances", "segment_durations_s", "total_duration_s")
    COST_FIELD_NUMBER: _ClassVar[int]
    SNAP_ENERGY_M2_PER_S7_FIELD_NUMBER: _ClassVar[int]
    ITERATIONS_FIELD_NUMBER: _ClassVar[int]
    MAX_HORIZONTAL_SPEED_M_PER_S_FIELD_NUMBER: _ClassVar[int]
    MAX_VERTICAL_SPEED_M_PER_S_FIELD_NUMBER: _ClassVar[int]
    MAX_HEADING_RATE_RAD_PER_S_FIELD_NUMBER: _ClassVar[int]
    MAX_ACCELERATION_M_PER_S2_FIELD_NUMBER: _ClassVar[int]
    CLEARANCES_FIELD_NUMBER: _ClassVar[int]
    SEGMENT_DURATIONS_S_FIELD_NUMBER: _ClassVar[int]
    TOTAL_DURATION_S_FIELD_NUMBER: _ClassVar[int]
    cost: float
    snap_energy_m2_per_s7: float
    iterations: int
    max_horizontal_speed_m_per_s: float
    max_vertical_speed_m_per_s: float
    max_heading_rate_rad_per_s: float
    max_acceleration_m_per_s2: float
    clearances: _containers.RepeatedCompositeFieldContainer[ObstacleClearance]
    segment_durations_s: _containers.RepeatedScalarFieldContainer[float]
    total_duration_s: float
    def __init__(self, cost: _Optional[float] = ..., snap_energy_m2_per_s7: _Optional[float] = ..., iterations: _Optional[int] = ..., max_horizontal_speed_m_per_s: _Optional[float] = ..., max_vertical_speed_m_per_s: _Optional[float] = ..., max_heading_rate_rad_per_s: _Optional[float] = ..., max_acceleration_m_per_s2: _Optional[float] = ..., clearances: _Optional[_Iterable[_Union[ObstacleClearance, _Mapping]]] = ..., segment_durations_s: _Optional[_Iterable[float]] = ..., total_duration_s: _Optional[float] = ...) -> None: ...

class PlanTrajectoryResponse(_message.Message):
    __slots__ = ("status", "reason", "trajectory", "report", "violations", "best_attempt")
    STATUS_FIELD_NUMBER: _ClassVar[int]
    REASON_FIELD_NUMBER: _ClassVar[int]
    TRAJECTORY_FIELD_NUMBER: _ClassVar[int]
    REPORT_FIELD_NUMBER: _ClassVar[int]
    VIOLATIONS_FIELD_NUMBER: _ClassVar[int]
    BEST_ATTEMPT_FIELD_NUMBER: _ClassVar[int]
    status: PlanStatus
    reason: str
    trajectory: _common_pb2.Trajectory
    report: PlanReport
    violations: _containers.RepeatedCompositeFieldContainer[ConstraintViolation]
    best_attempt: _common_pb2.Trajectory
    def __init__(self, status: _Optional[_Union[PlanStatus, str]] = ..., reason: _Optional[str] = ..., trajectory: _Optional[_Union[_common_pb2.Trajectory, _Mapping]] = ..., report: _Optional[_Union[PlanReport, _Mapping]] = ..., violations: _Optional[_Iterable[_Union[ConstraintViolation, _Mapping]]] = ..., best_attempt: _Optional[_Union[_common_pb2.Trajectory, _Mapping]] = ...) -> None: ...
