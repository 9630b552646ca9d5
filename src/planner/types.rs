//! Plain-Rust request and outcome types of the planner (no wire types).

use nalgebra::Vector3;

use crate::trajectory::Trajectory;

/// Why [`super::plan_budgeted`] gave no outcome: bad input
/// ([`crate::error::WorkError::Invalid`]), or the work was interrupted by
/// its [`crate::budget::Budget`] ([`crate::error::WorkError::Interrupted`]:
/// deadline or cancellation). An interruption is an error, never an outcome.
pub type PlanError = crate::error::WorkError;

/// A boundary state (start or goal), inertial frame, SI.
///
/// `None` derivatives are free (unconstrained); `Some` fixes them.
#[derive(Debug, Clone, PartialEq)]
pub struct BoundaryState {
    /// Position, m.
    pub position: Vector3<f64>,
    /// Velocity, m/s; `None` = free.
    pub velocity: Option<Vector3<f64>>,
    /// Acceleration, m/s^2; `None` = free.
    pub acceleration: Option<Vector3<f64>>,
    /// Jerk, m/s^3; `None` = free.
    pub jerk: Option<Vector3<f64>>,
}

impl BoundaryState {
    /// At rest at `position` (m): velocity, acceleration and jerk fixed to zero.
    pub fn rest(position: Vector3<f64>) -> Self {
        Self {
            position,
            velocity: Some(Vector3::zeros()),
            acceleration: Some(Vector3::zeros()),
            jerk: Some(Vector3::zeros()),
        }
    }

    /// The fixed derivatives 1..=3 (velocity, acceleration, jerk) as an array.
    pub fn derivatives(&self) -> [Option<Vector3<f64>>; 3] {
        [self.velocity, self.acceleration, self.jerk]
    }
}

/// An intermediate point, m (inertial), with an optional time from the start, s.
#[derive(Debug, Clone, PartialEq)]
pub struct Waypoint {
    /// Position, m.
    pub position: Vector3<f64>,
    /// Time from the start of the trajectory, s; `None`: a joint whose time
    /// comes from the durations or the time allocation.
    pub time: Option<f64>,
}

/// Obstacle geometry, inertial frame, metres.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// Ball with `center` and `radius` (> 0).
    Sphere {
        /// Centre, m.
        center: Vector3<f64>,
        /// Radius, m.
        radius: f64,
    },
    /// Circular cylinder around the line through `point` along unit `axis`.
    Cylinder {
        /// A point on the axis (centre of the axis for a finite cylinder), m.
        point: Vector3<f64>,
        /// Unit axis direction.
        axis: Vector3<f64>,
        /// Radius, m.
        radius: f64,
        /// Length along the axis, centred on `point`, m; `None` = infinite.
        length: Option<f64>,
    },
    /// Axis-aligned box.
    Box {
        /// Minimum corner, m.
        min: Vector3<f64>,
        /// Maximum corner, m.
        max: Vector3<f64>,
    },
    /// Bounded convex polyhedron `{p : normals[j] . p <= offsets[j]}` with unit normals.
    Polyhedron {
        /// Unit outward normals.
        normals: Vec<Vector3<f64>>,
        /// Offsets, m.
        offsets: Vec<f64>,
    },
}

/// An obstacle: a shape and a name echoed in reports.
#[derive(Debug, Clone, PartialEq)]
pub struct Obstacle {
    /// The shape.
    pub shape: Shape,
    /// Name (may be empty).
    pub name: String,
}

/// Kinodynamic limits, enforced for all t. `None` = not enforced.
#[derive(Debug, Clone, PartialEq)]
pub struct Limits {
    /// Horizontal speed limit `||(x_dot, y_dot)||`, m/s.
    pub max_horizontal_speed: Option<f64>,
    /// Vertical speed limit `|z_dot|`, m/s.
    pub max_vertical_speed: Option<f64>,
    /// Heading-rate limit `|psi_dot|`, rad/s, with `psi = atan2(y_dot, x_dot)`.
    pub max_heading_rate: Option<f64>,
    /// Horizontal speed above which the heading-rate limit applies, m/s
    /// (heading is undefined at hover). Default 0.1.
    pub heading_rate_min_speed: f64,
    /// Acceleration norm limit `||sigma_ddot||`, m/s^2.
    pub max_acceleration: Option<f64>,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            max_horizontal_speed: None,
            max_vertical_speed: None,
            max_heading_rate: None,
            heading_rate_min_speed: 0.1,
            max_acceleration: None,
        }
    }
}

impl Limits {
    /// True when any limit is set.
    pub fn any(&self) -> bool {
        self.max_horizontal_speed.is_some()
            || self.max_vertical_speed.is_some()
            || self.max_heading_rate.is_some()
            || self.max_acceleration.is_some()
    }
}

/// How durations are chosen when none are given.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TimeAllocation {
    /// Per leg a trapezoidal speed profile from the limits (1 m/s and
    /// 1 m/s^2 where no limit is given).
    Trapezoidal,
    /// Trapezoidal, then scaled so the total is this many seconds.
    TotalDuration(f64),
    /// Trapezoidal, then refined by gradient steps on snap energy +
    /// `time_weight` * total time (equality-only cost).
    Refined {
        /// Weight of the total time.
        time_weight: f64,
    },
    /// Fastest feasible: the trapezoidal allocation scaled uniformly by the
    /// smallest factor (to [`FASTEST_TOLERANCE`] relative) at which the plan
    /// is certified, found by bisection over certified plans. Not with
    /// timed waypoints (their times are fixed).
    Fastest,
    /// Time-regularised: minimises `cost + time_weight * total time` over
    /// the durations under every certified limit and clearance. The
    /// per-segment ratios come from [`TimeAllocation::Refined`] (the
    /// optimum without limits); when a limit or clearance binds there, the
    /// overall scale is searched (golden section over certified plans,
    /// from the fastest feasible scale up to twice it) for the lowest
    /// regularised cost. Not with timed waypoints.
    TimeRegularised {
        /// Weight of the total time, cost units per second (> 0).
        time_weight: f64,
    },
}

/// Relative tolerance of [`TimeAllocation::Fastest`]'s scale: the answer's
/// scale is within this factor of one at which no certified plan was
/// found.
pub const FASTEST_TOLERANCE: f64 = 0.005;

/// Solver options (defaults: degree 7, C3, mu_p = 1, mu_v = 0, no margin,
/// trapezoidal allocation, 30 iterations).
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    /// Polynomial degree per segment and axis, 5..=11.
    pub degree: usize,
    /// Continuity order at joints (1 = velocity, ...), 1..degree.
    pub continuity: usize,
    /// Weight of the snap energy.
    pub snap_weight: f64,
    /// Weight of the velocity energy.
    pub velocity_weight: f64,
    /// Margin added to every obstacle, m.
    pub safety_margin: f64,
    /// Time allocation mode (used when no durations are given).
    pub time_allocation: TimeAllocation,
    /// Maximum sequential convex iterations.
    pub max_iterations: usize,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            degree: 7,
            continuity: 3,
            snap_weight: 1.0,
            velocity_weight: 0.0,
            safety_margin: 0.0,
            time_allocation: TimeAllocation::Trapezoidal,
            max_iterations: 30,
        }
    }
}

/// A planning problem in core types.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanRequest {
    /// Start state.
    pub start: BoundaryState,
    /// Goal state.
    pub goal: BoundaryState,
    /// Intermediate waypoints in order.
    pub waypoints: Vec<Waypoint>,
    /// Durations of the segments between joints, s; empty = allocate (then
    /// every waypoint is a joint).
    ///
    /// With `K` durations there are `K - 1` interior joints. Untimed
    /// waypoints take the next joint in order; a waypoint timed at a
    /// joint's time takes that joint; one timed inside a segment is an
    /// interior waypoint of that segment. Every interior joint left without
    /// a waypoint is free: its position is a decision variable of the
    /// optimisation (as MINCO's intermediate points), so `K` durations and
    /// no waypoints give `K - 1` free joints. More untimed waypoints than
    /// interior joints, a waypoint timed at (or before) a joint that
    /// already has a position, and free joints in a problem above the
    /// dense KKT solve's size ([`crate::planner::qp::DENSE_MAX`]
    /// coefficients per axis: 30 segments at degree 7) are invalid.
    pub durations: Vec<f64>,
    /// Obstacles.
    pub obstacles: Vec<Obstacle>,
    /// Limits.
    pub limits: Limits,
    /// Options.
    pub options: Options,
}

impl PlanRequest {
    /// A rest-to-rest request from `start` to `goal` with default options.
    pub fn rest_to_rest(start: Vector3<f64>, goal: Vector3<f64>) -> Self {
        Self {
            start: BoundaryState::rest(start),
            goal: BoundaryState::rest(goal),
            waypoints: Vec::new(),
            durations: Vec::new(),
            obstacles: Vec::new(),
            limits: Limits::default(),
            options: Options::default(),
        }
    }
}

/// Which constraint a violation or a certificate entry refers to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ConstraintKind {
    /// Horizontal speed limit.
    HorizontalSpeed,
    /// Vertical speed limit.
    VerticalSpeed,
    /// Heading-rate limit.
    HeadingRate,
    /// Acceleration norm limit.
    Acceleration,
    /// Obstacle clearance.
    Obstacle,
    /// Boundary, waypoint or continuity equalities.
    Equality,
}

impl ConstraintKind {
    /// A short human-readable name.
    pub fn name(self) -> &'static str {
        match self {
            Self::HorizontalSpeed => "horizontal speed limit",
            Self::VerticalSpeed => "vertical speed limit",
            Self::HeadingRate => "heading-rate limit",
            Self::Acceleration => "acceleration limit",
            Self::Obstacle => "obstacle clearance",
            Self::Equality => "boundary/waypoint/continuity equalities",
        }
    }
}

/// Where a constraint binds or is violated.
#[derive(Debug, Clone, PartialEq)]
pub struct Violation {
    /// The constraint.
    pub kind: ConstraintKind,
    /// Obstacle index for [`ConstraintKind::Obstacle`].
    pub obstacle_index: Option<usize>,
    /// Global time where it binds, s.
    pub time: f64,
    /// Segment index where it binds.
    pub segment: usize,
    /// Amount exceeded, in the constraint's unit (0 for a binding constraint
    /// named by an infeasibility certificate).
    pub excess: f64,
}

/// Minimum clearance to one obstacle.
#[derive(Debug, Clone, PartialEq)]
pub struct Clearance {
    /// Index of the obstacle in the request.
    pub obstacle_index: usize,
    /// Its name.
    pub name: String,
    /// Minimum signed distance to the (uninflated) obstacle surface, m;
    /// attained at `time` (an upper estimate, exact up to the search tolerance).
    pub min_clearance: f64,
    /// Rigorous lower bound on the signed distance over the whole trajectory, m.
    pub lower_bound: f64,
    /// Time of the minimum, s.
    pub time: f64,
}

/// A maximum over the whole trajectory and where it occurs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Extremum {
    /// The value.
    pub value: f64,
    /// Global time, s.
    pub time: f64,
    /// Segment index.
    pub segment: usize,
}

/// Exact extrema of the trajectory over all t (root finding on derivative
/// polynomials) and clearances (branch and bound on Bernstein hulls).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Certificate {
    /// Maximum horizontal speed, m/s.
    pub max_horizontal_speed: Extremum,
    /// Maximum vertical speed `|z_dot|`, m/s.
    pub max_vertical_speed: Extremum,
    /// Maximum `|psi_dot|` where the horizontal speed exceeds the threshold, rad/s.
    pub max_heading_rate: Extremum,
    /// Maximum acceleration norm, m/s^2.
    pub max_acceleration: Extremum,
    /// Minimum clearance per obstacle, in request order.
    pub clearances: Vec<Clearance>,
}

/// Solver figures and the certificate.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanReport {
    /// mu_p * snap energy + mu_v * velocity energy.
    pub cost: f64,
    /// Sum over axes of the integral of snap^2, m^2/s^7.
    pub snap_energy: f64,
    /// Wall-clock solve time, s (with the two times in [`PlanReport::work`],
    /// the only non-deterministic figures).
    pub solve_time_s: f64,
    /// Sequential convex iterations (0 for a closed-form solve).
    pub iterations: usize,
    /// The certificate of the returned trajectory.
    pub certificate: Certificate,
    /// Segment durations used, s.
    pub durations: Vec<f64>,
    /// Total duration, s.
    pub total_duration: f64,
    /// What the QP solvers did for the whole plan (all SCP iterations and
    /// duration stretches; zero for a closed-form solve).
    pub work: SolverWork,
}

/// The QP solvers' work for one plan ([`PlanReport::work`]). The counts
/// are deterministic; the two times are wall clock.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SolverWork {
    /// QPs solved (one per SCP iteration).
    pub qps: u64,
    /// clarabel solves (working-set rounds and tolerance retries).
    pub clarabel_solves: u64,
    /// Interior-point iterations over those solves.
    pub ipm_iterations: u64,
    /// Wall time inside clarabel (set-up and solve), s.
    pub clarabel_time_s: f64,
    /// Working-set rounds answered by the dual active-set solver
    /// ([`crate::planner::dual`]) without clarabel.
    pub dual_solves: u64,
    /// Active-set steps (additions plus drops) over those rounds.
    pub dual_steps: u64,
    /// Wall time inside the dual active-set solver, including the attempts
    /// that fell back to clarabel, s.
    pub dual_time_s: f64,
}

/// A trajectory with its report.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// The trajectory.
    pub trajectory: Trajectory,
    /// Its report.
    pub report: PlanReport,
}

/// The answer of the planner (bad input is an `InvalidInput` error instead).
#[derive(Debug, Clone, PartialEq)]
pub enum PlanOutcome {
    /// Certified: every limit and clearance holds for all t.
    Ok(Plan),
    /// No trajectory satisfies the constraints with this timing and
    /// parametrisation (for obstacles: none found by the sequential convex
    /// method at a stationary point, see the reason).
    Infeasible {
        /// Which constraint, where, and why.
        reason: String,
        /// The binding or violated constraints.
        violations: Vec<Violation>,
        /// The best iterate, if any.
        best: Option<Plan>,
    },
    /// Iteration limit reached without a certified iterate.
    NotConverged {
        /// What was still violated.
        reason: String,
        /// The violated constraints of the last iterate.
        violations: Vec<Violation>,
        /// The last iterate.
        best: Option<Plan>,
    },
    /// The numerical solver failed.
    SolverFailure {
        /// How.
        reason: String,
        /// The best iterate, if any.
        best: Option<Plan>,
    },
}

impl PlanOutcome {
    /// The certified plan, if OK.
    pub fn ok(&self) -> Option<&Plan> {
        match self {
            Self::Ok(p) => Some(p),
            _ => None,
        }
    }
}
