//! Route front end (issue 15, item 3): a polyline from start to goal that
//! keeps a required clearance from every obstacle, found by a deterministic
//! grid search inside a box, then shortcut to few corners. `plan` calls it
//! when a "start, goal, obstacles" request (no waypoints, allocated
//! durations) is blocked: the route's corners become the waypoints (see
//! [`super::plan`]).
//!
//! # Principal types
//!
//! - [`RouteQuery`]: start, goal, the obstacles (as [`Body`]), the required
//!   clearance `c`, the [`Workspace`] box, the grid resolution and the cap on
//!   the number of grid nodes. [`RouteQuery::new`] fills in the defaults.
//! - [`find_route`]: the entry point, with an optional [`Budget`].
//! - [`RouteOutcome`]: the answer, [`RouteOutcome::Route`] (the polyline
//!   `start, corners.., goal`) or [`RouteOutcome::NoRoute`] with a reason such
//!   as "no route with clearance 0.05 m between start and goal within the
//!   workspace [-1, -1, -1]..[3, 1, 1] m at resolution 0.05 m". An absent
//!   route is an answer, not an error.
//! - [`segment_clear`]: the certified test "every point of a segment has
//!   signed distance >= c from every obstacle".
//!
//! Errors ([`WorkError`]) are bad input only ([`WorkError::Invalid`]: a
//! non-finite number, a negative clearance, an empty workspace or one that
//! does not hold start and goal, start or goal within the clearance of an
//! obstacle, which is named by its index `obstacles[i]`) and interruption by
//! the budget ([`WorkError::Interrupted`]).
//!
//! Units and frames: metres, the inertial frame (z up), as in the rest of the
//! planner. The workspace is an axis-aligned box of that frame.
//!
//! # Method
//!
//! 1. If the straight segment start-goal is clear ([`segment_clear`]), the
//!    route is `[start, goal]`.
//! 2. Otherwise a lattice of nodes spans the workspace box, corners
//!    included: `n_i = ceil(extent_i / h)` intervals on axis `i`, spacing
//!    `s_i = extent_i / n_i <= h` (`h` the resolution). A node is usable when
//!    its signed distance to every obstacle is `>= c`. Edges join each node
//!    to its 26 neighbours (the edges, face diagonals and body diagonals of
//!    the lattice cells), with Euclidean length as cost; an edge is used
//!    only when it is clear. Start and goal are joined to the usable nodes of
//!    the 4 x 4 x 4 block around their cell by clear segments. A* with the
//!    Euclidean distance to the goal as heuristic (consistent) finds the
//!    shortest path in this graph; ties are broken by the node index, so the
//!    same input gives the same route (no randomness anywhere).
//! 3. Shortcutting: collinear runs are merged, then from each corner the
//!    farthest later point that it sees by a clear segment is taken (greedy
//!    string pulling); then a few rounds move each corner towards the
//!    midpoint of its neighbours while both its segments stay clear (each
//!    accepted move shortens the polyline), and string pulling again.
//!
//! # Claims
//!
//! *Soundness.* Every segment of a returned polyline is proved clear, so
//! every point of it (not only samples) has signed distance `>= c` from
//! every obstacle, and it lies in the workspace (a convex box holding every
//! node, start and goal). A segment is proved clear by [`segment_clear`], or
//! it is a union of collinear lattice edges each proved so by
//! [`segment_clear`] or by the end-ball test (an edge of length `L` with an
//! end at distance `>= c + L`). [`segment_clear`] proves
//! a piece `[p, q]` of length `L` clear when the distance at its midpoint is
//! `>= c + L/2`: the signed distance is 1-Lipschitz and every point of the
//! piece is within `L/2` of the midpoint. Pieces that are not proved are
//! bisected; a piece shorter than the tolerance that is not proved, or a
//! midpoint with distance `< c`, makes the segment "not clear".
//! (Floating-point rounding of the distance is covered by an extra
//! `1e-12 (1 + |p|_inf + |q|_inf)` m.)
//!
//! *Completeness.* Let `s = max_i s_i <= h` be the largest spacing. If some
//! path from start to goal inside the workspace keeps signed distance
//! `>= c + (sqrt(3) + 1/128) s` (less than `c + 1.75 h`; plus the rounding
//! allowance) from every obstacle, [`find_route`] returns a route. In
//! particular start and goal themselves need that distance: one exactly at
//! distance `c` is valid input but may get `NoRoute`. Reason: every point of a lattice
//! cell is within the cell diameter `sqrt(3) s` of any point of the path
//! inside that cell, so all edges of every cell the path meets, and the
//! segments from start and goal to the corners of their cells, have true
//! clearance `>= c + s/128`, which [`segment_clear`] (tolerance `s/64`)
//! always accepts; consecutive cells met by the path share a corner, so the
//! graph holds a path. Conversely [`RouteOutcome::NoRoute`] says only that no
//! route with that larger clearance exists in the workspace; a route with
//! clearance between `c` and `c + 1.75 h` may exist (a finer resolution may
//! find it). When no route with clearance `c` exists at all (e.g. the only
//! gap is narrower than `2 c`), soundness guarantees `NoRoute`.
//!
//! *Optimality.* None beyond the grid: the graph path is shortest among
//! lattice paths, and the shortcut polyline is no longer than it.
//!
//! # Bounded work
//!
//! The lattice has at most [`RouteQuery::max_nodes`] nodes (default
//! [`DEFAULT_MAX_NODES`] = 2^20, about 21 MB of search state; at most
//! [`MAX_NODES_LIMIT`]). With the default resolution (`None`) the spacing
//! starts at [`DEFAULT_RESOLUTION`] and is coarsened until the lattice fits
//! the cap; an explicit resolution that needs more nodes is an input error.
//! The search visits each node at most once, and looks at 26 edges per
//! visit; one [`segment_clear`] costs at most about `4 L / tol` distance
//! evaluations per obstacle (usually one). The budget is checked every
//! [`CHECK_EVERY`] node expansions and during shortcutting.
//!
//! # Example
//!
//! ```
//! use fwav::planner::geometry::Body;
//! use fwav::planner::route::{find_route, RouteOutcome, RouteQuery};
//! use fwav::planner::Shape;
//! use nalgebra::Vector3;
//!
//! let ball = Body::new(Shape::Sphere { center: Vector3::new(1.0, 0.0, 0.0), radius: 0.3 });
//! let obstacles = [ball];
//! let (start, goal) = (Vector3::zeros(), Vector3::new(2.0, 0.0, 0.0));
//! let mut query = RouteQuery::new(start, goal, &obstacles, 0.05);
//! query.resolution = Some(0.1);
//! let points = match find_route(&query, None).unwrap() {
//!     RouteOutcome::Route { points } => points,
//!     RouteOutcome::NoRoute { reason } => panic!("{reason}"),
//! };
//! assert_eq!((points[0], *points.last().unwrap()), (start, goal));
//! for w in points.windows(2) {
//!     for k in 0..=100 {
//!         let p = w[0] + (w[1] - w[0]) * (k as f64 / 100.0);
//!         assert!(obstacles[0].signed_distance(&p).0 >= 0.05);
//!     }
//! }
//!
//! // A clearance larger than any gap: no route, and the reason says why.
//! let wall = [
//!     Body::new(Shape::Box { min: Vector3::new(0.9, -9.0, -9.0), max: Vector3::new(1.1, -0.04, 9.0) }),
//!     Body::new(Shape::Box { min: Vector3::new(0.9, 0.04, -9.0), max: Vector3::new(1.1, 9.0, 9.0) }),
//! ];
//! let mut query = RouteQuery::new(start, goal, &wall, 0.05);
//! query.resolution = Some(0.2);
//! match find_route(&query, None).unwrap() {
//!     RouteOutcome::NoRoute { reason } => assert!(reason.contains("clearance 0.05 m")),
//!     RouteOutcome::Route { .. } => panic!("the gap is 0.08 m wide"),
//! }
//! ```

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use nalgebra::Vector3;

use super::geometry::Body;
use super::types::Shape;
use crate::budget::Budget;
use crate::error::{
    Compact, InvalidInput, WorkError, require_finite, require_non_negative, require_positive,
};

type V3 = Vector3<f64>;

/// Default grid resolution, m: the starting spacing when
/// [`RouteQuery::resolution`] is `None` (the scale of the clearances the
/// planner is used with, 0.05 m, so that a gap of about `2 c + 0.18 m` is
/// always found).
pub const DEFAULT_RESOLUTION: f64 = 0.05;

/// Default cap on the number of lattice nodes (2^20).
pub const DEFAULT_MAX_NODES: usize = 1 << 20;

/// Largest accepted [`RouteQuery::max_nodes`] (2^26; node indices are `u32`).
pub const MAX_NODES_LIMIT: usize = 1 << 26;

/// The budget is checked every this many node expansions.
pub const CHECK_EVERY: usize = 512;

/// An axis-aligned box of the inertial frame that the route must stay in, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Workspace {
    /// Minimum corner, m.
    pub min: V3,
    /// Maximum corner, m.
    pub max: V3,
}

impl Workspace {
    /// The box `[min, max]`.
    pub fn new(min: V3, max: V3) -> Self {
        Self { min, max }
    }

    /// The default workspace: the bounding box of `start` and `goal` padded
    /// on every side by `max(1 m, |goal - start| / 2)`.
    ///
    /// Why: a route around an obstacle that blocks the straight segment
    /// needs sideways room of the order of the obstacle's size; obstacles up
    /// to about the start-goal distance across (half of it on each side of
    /// the line) fit, and the 1 m floor leaves room for going around
    /// furniture-sized obstacles on short hops. The padding is the same in
    /// z; a caller with a floor or ceiling sets `min.z` / `max.z`.
    pub fn around(start: &V3, goal: &V3) -> Self {
        let pad = V3::repeat((0.5 * (goal - start).norm()).max(1.0));
        Self {
            min: start.inf(goal) - pad,
            max: start.sup(goal) + pad,
        }
    }

    /// Whether `p` lies in the closed box.
    pub fn contains(&self, p: &V3) -> bool {
        (0..3).all(|i| self.min[i] <= p[i] && p[i] <= self.max[i])
    }
}

impl std::fmt::Display for Workspace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (a, b) = (self.min, self.max);
        write!(
            f,
            "[{}, {}, {}]..[{}, {}, {}] m",
            Compact(a.x),
            Compact(a.y),
            Compact(a.z),
            Compact(b.x),
            Compact(b.y),
            Compact(b.z)
        )
    }
}

/// A routing problem. Build it with [`RouteQuery::new`] and change the
/// public fields as needed.
#[derive(Debug, Clone)]
pub struct RouteQuery<'a> {
    /// Start, m (inertial frame).
    pub start: V3,
    /// Goal, m.
    pub goal: V3,
    /// The obstacles (not inflated; the clearance inflates them).
    pub obstacles: &'a [Body],
    /// Required clearance `c` (the safety margin), m, `>= 0`: every point of
    /// the route has signed distance `>= c` from every obstacle.
    pub clearance: f64,
    /// The box the route must stay in (default [`Workspace::around`]).
    pub workspace: Workspace,
    /// Grid resolution `h`, m (the largest lattice spacing). `None`
    /// (default): [`DEFAULT_RESOLUTION`], coarsened along 0.06, 0.08, 0.1,
    /// 0.12, 0.15, 0.2, .. m (steps 1, 1.2, 1.5, 2, 2.5, 3, 4, 5, 6, 8 times
    /// a power of ten) until the lattice has at most
    /// [`RouteQuery::max_nodes`] nodes.
    pub resolution: Option<f64>,
    /// Cap on the number of lattice nodes (default [`DEFAULT_MAX_NODES`],
    /// at least 8, at most [`MAX_NODES_LIMIT`]).
    pub max_nodes: usize,
}

impl<'a> RouteQuery<'a> {
    /// A query with the default workspace ([`Workspace::around`]), the
    /// default resolution and the default node cap.
    pub fn new(start: V3, goal: V3, obstacles: &'a [Body], clearance: f64) -> Self {
        Self {
            start,
            goal,
            obstacles,
            clearance,
            workspace: Workspace::around(&start, &goal),
            resolution: None,
            max_nodes: DEFAULT_MAX_NODES,
        }
    }
}

/// The answer of [`find_route`].
#[derive(Debug, Clone, PartialEq)]
pub enum RouteOutcome {
    /// A clear polyline: `points[0]` is the start, the last point the goal,
    /// the others are corners. Every segment keeps the clearance.
    Route {
        /// Start, corners, goal, m.
        points: Vec<V3>,
    },
    /// No route was found; `reason` names the clearance, the workspace and
    /// the resolution (what the completeness claim is relative to).
    NoRoute {
        /// E.g. "no route with clearance 0.05 m between start and goal
        /// within the workspace [..]..[..] m at resolution 0.05 m".
        reason: String,
    },
}

impl RouteOutcome {
    /// The polyline of a [`RouteOutcome::Route`].
    pub fn points(&self) -> Option<&[V3]> {
        match self {
            Self::Route { points } => Some(points),
            Self::NoRoute { .. } => None,
        }
    }
}

/// Minimum signed distance from `p` to the obstacles (NaN if any distance
/// is NaN; `+inf` without obstacles), m.
fn min_distance(obstacles: &[Body], p: &V3) -> f64 {
    let mut m = f64::INFINITY;
    for b in obstacles {
        let d = b.signed_distance(p).0;
        if d.is_nan() || d < m {
            m = d;
        }
    }
    m
}

/// Allowance for floating-point rounding in distance evaluations near `a`
/// and `b`, m.
fn rounding_slack(a: &V3, b: &V3) -> f64 {
    1e-12 * (1.0 + a.amax() + b.amax())
}

/// Whether every point of the segment `[a, b]` has signed distance `>= c`
/// from every obstacle (`c = clearance`, m).
///
/// `true` is a proof (up to the rounding allowance of the module docs): the
/// segment is covered by pieces whose midpoint distance is at least `c` plus
/// half the piece length (the signed distance is 1-Lipschitz). `false`
/// means a point with distance `< c` was found, or a piece shorter than
/// `tolerance` (m, `> 0`) could not be proved; so every segment whose true
/// clearance is `>= c + tolerance / 2` (plus the rounding allowance) is
/// accepted. Each obstacle is handled separately (far ones cost one
/// distance evaluation); the work is at most about `4 |b - a| / tolerance`
/// evaluations per obstacle.
pub fn segment_clear(a: &V3, b: &V3, obstacles: &[Body], clearance: f64, tolerance: f64) -> bool {
    let len = (b - a).norm();
    let slack = rounding_slack(a, b);
    let mut stack: Vec<(f64, f64)> = Vec::new();
    for body in obstacles {
        stack.clear();
        stack.push((0.0, 1.0));
        while let Some((t0, t1)) = stack.pop() {
            let piece = len * (t1 - t0);
            let tm = 0.5 * (t0 + t1);
            let m = a + (b - a) * tm;
            let d = body.signed_distance(&m).0;
            if d.is_nan() || d < clearance {
                return false;
            }
            if d >= clearance + 0.5 * piece + slack {
                continue;
            }
            if piece <= tolerance {
                return false;
            }
            stack.push((tm, t1));
            stack.push((t0, tm));
        }
    }
    true
}

fn shape_kind(shape: &Shape) -> &'static str {
    match shape {
        Shape::Sphere { .. } => "sphere",
        Shape::Cylinder { length: None, .. } => "infinite cylinder",
        Shape::Cylinder { .. } => "cylinder",
        Shape::Box { .. } => "box",
        Shape::Polyhedron { .. } => "polyhedron",
    }
}

fn require_point(field: &str, p: &V3) -> Result<(), InvalidInput> {
    for (i, axis) in ["x", "y", "z"].iter().enumerate() {
        require_finite(&format!("{field}.{axis}"), p[i])?;
    }
    Ok(())
}

/// The lattice over the workspace.
#[derive(Debug, Clone)]
struct Grid {
    min: V3,
    max: V3,
    /// Intervals per axis (nodes = intervals + 1).
    n: [usize; 3],
    /// Spacing per axis, m.
    s: V3,
}

/// Intervals on an axis of extent `e` at resolution `h`: `ceil(e / h)`,
/// at least 1 (a relative 1e-12 absorbs rounding of exact multiples, so the
/// spacing may exceed `h` by that much).
fn intervals(e: f64, h: f64) -> f64 {
    ((e / h) * (1.0 - 1e-12)).ceil().max(1.0)
}

impl Grid {
    fn new(ws: &Workspace, h: f64) -> Self {
        let mut n = [1usize; 3];
        let mut s = V3::zeros();
        for i in 0..3 {
            let e = ws.max[i] - ws.min[i];
            n[i] = intervals(e, h) as usize;
            s[i] = e / n[i] as f64;
        }
        Self {
            min: ws.min,
            max: ws.max,
            n,
            s,
        }
    }

    /// Node count as f64 (no overflow for absurd resolutions).
    fn count_f64(ws: &Workspace, h: f64) -> f64 {
        (0..3)
            .map(|i| intervals(ws.max[i] - ws.min[i], h) + 1.0)
            .product()
    }

    fn count(&self) -> usize {
        (self.n[0] + 1) * (self.n[1] + 1) * (self.n[2] + 1)
    }

    fn spacing(&self) -> f64 {
        self.s.max()
    }

    fn index(&self, c: [usize; 3]) -> usize {
        c[0] + (self.n[0] + 1) * (c[1] + (self.n[1] + 1) * c[2])
    }

    fn coords(&self, idx: usize) -> [usize; 3] {
        let nx = self.n[0] + 1;
        let ny = self.n[1] + 1;
        [idx % nx, (idx / nx) % ny, idx / (nx * ny)]
    }

    /// The node's position (clamped to the max corner, so rounding never
    /// puts the last node outside the box).
    fn point(&self, idx: usize) -> V3 {
        let c = self.coords(idx);
        V3::new(
            self.min.x + c[0] as f64 * self.s.x,
            self.min.y + c[1] as f64 * self.s.y,
            self.min.z + c[2] as f64 * self.s.z,
        )
        .inf(&self.max)
    }

    /// Per axis, the node range of the 4 x 4 x 4 block around the cell
    /// holding `p` (the cell's corners and one more layer).
    fn block(&self, p: &V3) -> [(usize, usize); 3] {
        let mut r = [(0, 0); 3];
        for (i, ri) in r.iter_mut().enumerate() {
            let cell = ((p[i] - self.min[i]) / self.s[i]).floor();
            let cell = cell.clamp(0.0, (self.n[i] - 1) as f64) as usize;
            *ri = (cell.saturating_sub(1), (cell + 2).min(self.n[i]));
        }
        r
    }
}

fn in_block(c: [usize; 3], b: &[(usize, usize); 3]) -> bool {
    (0..3).all(|i| b[i].0 <= c[i] && c[i] <= b[i].1)
}

/// A* heap entry: smallest `f`, then smallest `h` (deeper nodes first),
/// then smallest node index.
#[derive(Debug, Clone, Copy)]
struct Entry {
    f: f64,
    h: f64,
    node: u32,
}

impl PartialEq for Entry {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}

impl Eq for Entry {}

impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Entry {
    fn cmp(&self, other: &Self) -> Ordering {
        // Reversed: BinaryHeap pops the greatest.
        other
            .f
            .total_cmp(&self.f)
            .then(other.h.total_cmp(&self.h))
            .then(other.node.cmp(&self.node))
    }
}

const NONE: u32 = u32::MAX;
const START: u32 = u32::MAX - 1;
const GOAL: u32 = u32::MAX - 2;

/// Checks the input and chooses the lattice (or says none is needed).
fn validate(q: &RouteQuery<'_>) -> Result<f64, InvalidInput> {
    require_point("start", &q.start)?;
    require_point("goal", &q.goal)?;
    require_non_negative("clearance", q.clearance)?;
    require_point("workspace.min", &q.workspace.min)?;
    require_point("workspace.max", &q.workspace.max)?;
    for (i, axis) in ["x", "y", "z"].iter().enumerate() {
        if q.workspace.min[i] >= q.workspace.max[i] {
            return Err(InvalidInput::new(
                format!("workspace.max.{axis}"),
                format!(
                    "must exceed workspace.min.{axis} = {}, got {}",
                    Compact(q.workspace.min[i]),
                    Compact(q.workspace.max[i])
                ),
            ));
        }
    }
    for (field, p) in [("start", &q.start), ("goal", &q.goal)] {
        if !q.workspace.contains(p) {
            return Err(InvalidInput::new(
                field,
                format!("lies outside the workspace {}", q.workspace),
            ));
        }
    }
    if !(8..=MAX_NODES_LIMIT).contains(&q.max_nodes) {
        return Err(InvalidInput::new(
            "max_nodes",
            format!("must be in 8..={MAX_NODES_LIMIT}, got {}", q.max_nodes),
        ));
    }
    for (i, body) in q.obstacles.iter().enumerate() {
        for (field, p) in [("start", &q.start), ("goal", &q.goal)] {
            let d = body.signed_distance(p).0;
            if d.is_nan() {
                return Err(InvalidInput::new(
                    format!("obstacles[{i}]"),
                    "signed distance is not a number (non-finite or degenerate shape)",
                ));
            }
            if d < q.clearance {
                return Err(InvalidInput::new(
                    field,
                    format!(
                        "lies within the clearance {} m of obstacles[{i}] ({}): signed distance {} m",
                        Compact(q.clearance),
                        shape_kind(&body.shape),
                        Compact(d)
                    ),
                ));
            }
        }
    }
    let cap = q.max_nodes as f64;
    match q.resolution {
        Some(h) => {
            require_positive("resolution", h)?;
            let count = Grid::count_f64(&q.workspace, h);
            if count > cap {
                return Err(InvalidInput::new(
                    "resolution",
                    format!(
                        "{} m needs {} lattice nodes over the workspace {}, more than max_nodes = {}",
                        Compact(h),
                        Compact(count),
                        q.workspace,
                        q.max_nodes
                    ),
                ));
            }
            Ok(h)
        }
        None => {
            // DEFAULT_RESOLUTION, then 0.06, 0.08, 0.1, 0.12, .. (the
            // steps 1, 1.2, 1.5, 2, 2.5, 3, 4, 5, 6, 8 times a power of
            // ten) until the lattice fits.
            const STEPS: [f64; 10] = [1.0, 1.2, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0];
            let mut h = DEFAULT_RESOLUTION;
            let mut decade = 0.01;
            'coarsen: while Grid::count_f64(&q.workspace, h) > cap {
                for step in STEPS {
                    let next = step * decade;
                    if next > h * (1.0 + 1e-9) {
                        h = next;
                        continue 'coarsen;
                    }
                }
                decade *= 10.0;
            }
            Ok(h)
        }
    }
}

/// Finds a route from `query.start` to `query.goal` keeping
/// `query.clearance` from every obstacle inside `query.workspace` (method
/// and claims: the module docs).
///
/// Errors: [`WorkError::Invalid`] for bad input (the field, or the
/// obstacle `obstacles[i]` that start or goal is too close to);
/// [`WorkError::Interrupted`] when `budget` runs out or is cancelled.
pub fn find_route(
    query: &RouteQuery<'_>,
    budget: Option<&Budget>,
) -> Result<RouteOutcome, WorkError> {
    let h = validate(query)?;
    let (start, goal) = (query.start, query.goal);
    if start == goal {
        // Validated: the point keeps the clearance.
        return Ok(RouteOutcome::Route {
            points: vec![start, goal],
        });
    }
    let (obstacles, c) = (query.obstacles, query.clearance);
    let grid = Grid::new(&query.workspace, h);
    let tol = grid.spacing() / 64.0;
    let clear = |a: &V3, b: &V3| segment_clear(a, b, obstacles, c, tol);
    if clear(&start, &goal) {
        return Ok(RouteOutcome::Route {
            points: vec![start, goal],
        });
    }
    match search(&grid, query, tol, budget)? {
        Some(path) => {
            let points = shorten(path, &clear, budget)?;
            Ok(RouteOutcome::Route { points })
        }
        None => Ok(RouteOutcome::NoRoute {
            reason: format!(
                "no route with clearance {} m between start and goal within the workspace {} at resolution {} m",
                Compact(c),
                query.workspace,
                Compact(h)
            ),
        }),
    }
}

/// A* over the lattice; the path start, nodes.., goal (collinear runs of
/// lattice steps merged), or `None` when the goal is unreachable.
fn search(
    grid: &Grid,
    q: &RouteQuery<'_>,
    tol: f64,
    budget: Option<&Budget>,
) -> Result<Option<Vec<V3>>, WorkError> {
    let (start, goal, obstacles, c) = (q.start, q.goal, q.obstacles, q.clearance);
    let total = grid.count();
    let mut g = vec![f64::INFINITY; total];
    let mut parent = vec![NONE; total];
    let mut closed = vec![false; total];
    let mut dist = vec![f64::NAN; total];
    let mut heap = BinaryHeap::new();
    let node_distance = |dist: &mut [f64], idx: usize| -> f64 {
        if dist[idx].is_nan() {
            let d = min_distance(obstacles, &grid.point(idx));
            // NaN distances (degenerate shapes) count as blocked.
            dist[idx] = if d.is_nan() { f64::NEG_INFINITY } else { d };
        }
        dist[idx]
    };
    let usable = |d: f64| d >= c;

    let sb = grid.block(&start);
    for k in sb[2].0..=sb[2].1 {
        for j in sb[1].0..=sb[1].1 {
            for i in sb[0].0..=sb[0].1 {
                let idx = grid.index([i, j, k]);
                let p = grid.point(idx);
                if !usable(node_distance(&mut dist, idx))
                    || !segment_clear(&start, &p, obstacles, c, tol)
                {
                    continue;
                }
                let gg = (p - start).norm();
                if gg < g[idx] {
                    g[idx] = gg;
                    parent[idx] = START;
                    let hh = (goal - p).norm();
                    heap.push(Entry {
                        f: gg + hh,
                        h: hh,
                        node: idx as u32,
                    });
                }
            }
        }
    }

    let gb = grid.block(&goal);
    let mut offsets: Vec<([isize; 3], f64)> = Vec::with_capacity(26);
    for dk in -1isize..=1 {
        for dj in -1isize..=1 {
            for di in -1isize..=1 {
                if (di, dj, dk) != (0, 0, 0) {
                    let v = V3::new(
                        di as f64 * grid.s.x,
                        dj as f64 * grid.s.y,
                        dk as f64 * grid.s.z,
                    );
                    offsets.push(([di, dj, dk], v.norm()));
                }
            }
        }
    }
    let mut g_goal = f64::INFINITY;
    let mut goal_parent = NONE;
    let mut pops = 0usize;
    let mut found = false;
    while let Some(e) = heap.pop() {
        if pops.is_multiple_of(CHECK_EVERY)
            && let Some(b) = budget
        {
            b.check()?;
        }
        pops += 1;
        if e.node == GOAL {
            found = true;
            break;
        }
        let u = e.node as usize;
        if closed[u] {
            continue;
        }
        closed[u] = true;
        let pu = grid.point(u);
        let cu = grid.coords(u);
        let du = node_distance(&mut dist, u);
        if in_block(cu, &gb) {
            let gg = g[u] + (goal - pu).norm();
            if gg < g_goal && segment_clear(&pu, &goal, obstacles, c, tol) {
                g_goal = gg;
                goal_parent = u as u32;
                heap.push(Entry {
                    f: gg,
                    h: 0.0,
                    node: GOAL,
                });
            }
        }
        for &(d, len) in &offsets {
            let mut cv = [0usize; 3];
            let mut inside = true;
            for i in 0..3 {
                let x = cu[i] as isize + d[i];
                if x < 0 || x > grid.n[i] as isize {
                    inside = false;
                    break;
                }
                cv[i] = x as usize;
            }
            if !inside {
                continue;
            }
            let v = grid.index(cv);
            if closed[v] {
                continue;
            }
            let ng = g[u] + len;
            if ng >= g[v] {
                continue;
            }
            let dv = node_distance(&mut dist, v);
            if !usable(dv) {
                closed[v] = true;
                continue;
            }
            let pv = grid.point(v);
            // Every point of the edge is within `len` of either end.
            let far = c + len + rounding_slack(&pu, &pv);
            if !(du >= far || dv >= far || segment_clear(&pu, &pv, obstacles, c, tol)) {
                continue;
            }
            g[v] = ng;
            parent[v] = u as u32;
            let hh = (goal - pv).norm();
            heap.push(Entry {
                f: ng + hh,
                h: hh,
                node: v as u32,
            });
        }
    }
    if !found {
        return Ok(None);
    }
    // Walk back, keeping only the nodes where the lattice direction changes.
    let mut nodes = vec![goal_parent as usize];
    while parent[*nodes.last().unwrap()] != START {
        nodes.push(parent[*nodes.last().unwrap()] as usize);
    }
    nodes.reverse();
    let mut path = vec![start];
    let step = |a: usize, b: usize| {
        let (ca, cb) = (grid.coords(a), grid.coords(b));
        [0, 1, 2].map(|i| cb[i] as isize - ca[i] as isize)
    };
    for w in 0..nodes.len() {
        let keep = w == 0 || w + 1 == nodes.len() || {
            step(nodes[w - 1], nodes[w]) != step(nodes[w], nodes[w + 1])
        };
        if keep {
            path.push(grid.point(nodes[w]));
        }
    }
    path.push(goal);
    Ok(Some(path))
}

/// Greedy string pulling: from each kept point, the farthest later point
/// it sees. Consecutive input points must see each other.
fn pull(
    path: &[V3],
    clear: &impl Fn(&V3, &V3) -> bool,
    budget: Option<&Budget>,
) -> Result<Vec<V3>, WorkError> {
    let mut out = vec![path[0]];
    let mut i = 0;
    let mut checks = 0usize;
    while i + 1 < path.len() {
        let mut j = path.len() - 1;
        while j > i + 1 {
            if checks.is_multiple_of(CHECK_EVERY)
                && let Some(b) = budget
            {
                b.check()?;
            }
            checks += 1;
            if clear(&path[i], &path[j]) {
                break;
            }
            j -= 1;
        }
        out.push(path[j]);
        i = j;
    }
    Ok(out)
}

/// Rounds of corner relaxation in [`shorten`].
const RELAX_ROUNDS: usize = 8;

/// String pulling, corner relaxation, string pulling (every segment of the
/// input must be clear; every segment of the output is).
fn shorten(
    path: Vec<V3>,
    clear: &impl Fn(&V3, &V3) -> bool,
    budget: Option<&Budget>,
) -> Result<Vec<V3>, WorkError> {
    let mut p = pull(&path, clear, budget)?;
    for _ in 0..RELAX_ROUNDS {
        if let Some(b) = budget {
            b.check()?;
        }
        let mut moved = false;
        for i in 1..p.len().saturating_sub(1) {
            let mid = 0.5 * (p[i - 1] + p[i + 1]);
            let mut s = 1.0;
            for _ in 0..4 {
                let cand = p[i] + (mid - p[i]) * s;
                if clear(&p[i - 1], &cand) && clear(&cand, &p[i + 1]) {
                    moved |= cand != p[i];
                    p[i] = cand;
                    break;
                }
                s *= 0.5;
            }
        }
        if !moved {
            break;
        }
    }
    pull(&p, clear, budget)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::budget::Interrupted;
    use std::time::Instant;

    fn v(x: f64, y: f64, z: f64) -> V3 {
        V3::new(x, y, z)
    }

    fn sphere(center: V3, radius: f64) -> Body {
        Body::new(Shape::Sphere { center, radius })
    }

    fn cuboid(min: V3, max: V3) -> Body {
        Body::new(Shape::Box { min, max })
    }

    /// The octahedron `|x - c.x| + |y - c.y| + |z - c.z| <= r`.
    fn octahedron(center: V3, r: f64) -> Body {
        let mut normals = Vec::new();
        let mut offsets = Vec::new();
        for sx in [-1.0, 1.0] {
            for sy in [-1.0, 1.0] {
                for sz in [-1.0, 1.0] {
                    let n = v(sx, sy, sz) / 3f64.sqrt();
                    offsets.push(n.dot(&center) + r / 3f64.sqrt());
                    normals.push(n);
                }
            }
        }
        Body::new(Shape::Polyhedron { normals, offsets })
    }

    /// Smallest signed distance to the obstacles over `samples + 1` evenly
    /// spaced points of every segment (independent of `segment_clear`).
    fn sampled_clearance(points: &[V3], obstacles: &[Body], samples: usize) -> f64 {
        let mut m = f64::INFINITY;
        for w in points.windows(2) {
            for k in 0..=samples {
                let p = w[0] + (w[1] - w[0]) * (k as f64 / samples as f64);
                for b in obstacles {
                    m = m.min(b.signed_distance(&p).0);
                }
            }
        }
        m
    }

    fn length(points: &[V3]) -> f64 {
        points.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
    }

    /// Runs the query, times it, and returns the outcome.
    fn timed(name: &str, q: &RouteQuery<'_>) -> RouteOutcome {
        let t = Instant::now();
        let out = find_route(q, None).unwrap();
        eprintln!(
            "scene {name}: {:.1} ms, {}",
            t.elapsed().as_secs_f64() * 1e3,
            match &out {
                RouteOutcome::Route { points } =>
                    format!("{} points, length {:.4} m", points.len(), length(points)),
                RouteOutcome::NoRoute { reason } => reason.clone(),
            }
        );
        out
    }

    fn expect_route(name: &str, q: &RouteQuery<'_>) -> Vec<V3> {
        match timed(name, q) {
            RouteOutcome::Route { points } => {
                assert_eq!(points[0], q.start);
                assert_eq!(*points.last().unwrap(), q.goal);
                assert!(points.iter().all(|p| q.workspace.contains(p)));
                let m = sampled_clearance(&points, q.obstacles, 10_000);
                eprintln!(
                    "scene {name}: sampled clearance {m:.5} m (required {})",
                    q.clearance
                );
                assert!(
                    m >= q.clearance,
                    "{name}: sampled clearance {m} < {}",
                    q.clearance
                );
                points
            }
            RouteOutcome::NoRoute { reason } => panic!("{name}: {reason}"),
        }
    }

    /// Shortest path from `a` to `b` outside the open ball `(o, r)` when
    /// the segment crosses it: two tangents and a great-circle arc.
    fn around_ball(a: &V3, b: &V3, o: &V3, r: f64) -> f64 {
        let (da, db) = ((a - o).norm(), (b - o).norm());
        let angle = (a - o).angle(&(b - o));
        let arc = angle - (r / da).acos() - (r / db).acos();
        assert!(arc > 0.0, "the segment must cross the ball");
        (da * da - r * r).sqrt() + (db * db - r * r).sqrt() + r * arc
    }

    #[test]
    fn route_around_a_sphere_is_clear_and_short() {
        let (o, r, c) = (v(1.0, 0.0, 0.0), 0.4, 0.05);
        let obstacles = [sphere(o, r)];
        let (a, b) = (v(0.0, 0.0, 0.0), v(2.0, 0.0, 0.0));
        let q = RouteQuery::new(a, b, &obstacles, c);
        let points = expect_route("sphere", &q);
        let best = around_ball(&a, &b, &o, r + c);
        let len = length(&points);
        eprintln!(
            "sphere: length {len:.4} m, shortest {best:.4} m, ratio {:.4}",
            len / best
        );
        // Soundness makes it no shorter than the shortest clear path.
        assert!(len >= best * (1.0 - 1e-9));
        assert!(len <= 1.2 * best, "length {len} vs shortest {best}");
        assert!(points.len() <= 12, "{} points", points.len());
    }

    /// A wall `x in [0.9, 1.1]` across the workspace with a slot
    /// `|y| < w/2` over its full height.
    fn wall(w: f64) -> [Body; 2] {
        [
            cuboid(v(0.9, -9.0, -9.0), v(1.1, -0.5 * w, 9.0)),
            cuboid(v(0.9, 0.5 * w, -9.0), v(1.1, 9.0, 9.0)),
        ]
    }

    fn wall_query(obstacles: &[Body], c: f64) -> RouteQuery<'_> {
        let mut q = RouteQuery::new(v(0.0, 0.5, 0.0), v(2.0, 0.5, 0.0), obstacles, c);
        q.workspace = Workspace::new(v(-0.5, -1.0, -0.5), v(2.5, 1.0, 0.5));
        q.resolution = Some(0.05);
        q
    }

    /// The y of the polyline where it crosses the plane x = 1.
    fn crossing_y(points: &[V3]) -> Vec<f64> {
        points
            .windows(2)
            .filter(|w| (w[0].x - 1.0) * (w[1].x - 1.0) <= 0.0 && w[0].x != w[1].x)
            .map(|w| {
                let t = (1.0 - w[0].x) / (w[1].x - w[0].x);
                w[0].y + t * (w[1].y - w[0].y)
            })
            .collect()
    }

    #[test]
    fn a_gap_wider_than_the_clearance_needs_is_used() {
        let w = 0.4;
        let obstacles = wall(w);
        // c = 0.05, and c = 0.11 < w/2 - 1.75 h (the completeness claim).
        for c in [0.05, 0.11] {
            let q = wall_query(&obstacles, c);
            let points = expect_route(&format!("gap 0.4 m, clearance {c} m"), &q);
            let ys = crossing_y(&points);
            assert!(!ys.is_empty());
            for y in ys {
                assert!(y.abs() <= 0.5 * w - c + 1e-9, "crosses at y = {y}");
            }
        }
    }

    #[test]
    fn a_gap_narrower_than_twice_the_clearance_is_no_route() {
        for (w, c, says) in [
            (
                0.08,
                0.05,
                "no route with clearance 0.05 m between start and goal",
            ),
            (
                0.4,
                0.21,
                "no route with clearance 0.21 m between start and goal",
            ),
        ] {
            let obstacles = wall(w);
            let q = wall_query(&obstacles, c);
            match timed(&format!("gap {w} m, clearance {c} m"), &q) {
                RouteOutcome::NoRoute { reason } => {
                    assert!(reason.contains(says), "{reason}");
                    assert!(reason.contains("at resolution 0.05 m"), "{reason}");
                    assert!(
                        reason.contains("within the workspace [-0.5, -1, -0.5]..[2.5, 1, 0.5] m"),
                        "{reason}"
                    );
                }
                RouteOutcome::Route { points } => panic!("{w} m gap, {c} m: {points:?}"),
            }
        }
    }

    fn mixed() -> Vec<Body> {
        vec![
            sphere(v(0.6, 0.05, 0.0), 0.25),
            Body::new(Shape::Cylinder {
                point: v(1.1, 0.0, 0.1),
                axis: v(0.0, 0.6, 0.8),
                radius: 0.15,
                length: Some(0.8),
            }),
            cuboid(v(1.3, -0.3, -0.3), v(1.5, 0.3, 0.3)),
            octahedron(v(1.8, 0.4, 0.0), 0.3),
        ]
    }

    #[test]
    fn infinite_cylinder_polyhedron_and_mixed_shapes() {
        let (a, b) = (v(0.0, 0.0, 0.0), v(2.0, 0.0, 0.0));
        let c = 0.05;
        let pole = [Body::new(Shape::Cylinder {
            point: v(1.0, 0.0, 0.0),
            axis: v(0.0, 0.0, 1.0),
            radius: 0.3,
            length: None,
        })];
        let mut q = RouteQuery::new(a, b, &pole, c);
        q.resolution = Some(0.1);
        let points = expect_route("infinite cylinder", &q);
        // Around the pole, not over it (it is infinite).
        assert!(points.iter().any(|p| p.y.abs() >= 0.3));

        let oct = [octahedron(v(1.0, 0.0, 0.0), 0.5)];
        let mut q = RouteQuery::new(a, b, &oct, c);
        q.resolution = Some(0.1);
        let points = expect_route("polyhedron", &q);
        assert!(points.len() >= 3);

        let obstacles = mixed();
        let mut q = RouteQuery::new(a, b, &obstacles, c);
        q.resolution = Some(0.1);
        let points = expect_route("mixed", &q);
        assert!(points.len() >= 3);
    }

    #[test]
    fn start_or_goal_within_the_clearance_is_an_input_error_naming_the_obstacle() {
        let c = 0.05;
        let obstacles = [
            sphere(v(5.0, 5.0, 5.0), 0.5),
            cuboid(v(-0.5, -0.5, -0.5), v(-0.02, 0.5, 0.5)),
            sphere(v(2.0, 0.0, 0.1), 0.07),
        ];
        let q = RouteQuery::new(v(0.0, 0.0, 0.0), v(2.0, 0.0, 0.0), &obstacles, c);
        match find_route(&q, None) {
            Err(WorkError::Invalid(e)) => {
                assert_eq!(e.field, "start");
                assert!(e.message.contains("obstacles[1] (box)"), "{e}");
                assert!(e.message.contains("clearance 0.05 m"), "{e}");
            }
            other => panic!("{other:?}"),
        }
        let q = RouteQuery::new(v(0.0, 1.0, 0.0), v(2.0, 0.0, 0.0), &obstacles, c);
        match find_route(&q, None) {
            Err(WorkError::Invalid(e)) => {
                assert_eq!(e.field, "goal");
                assert!(e.message.contains("obstacles[2] (sphere)"), "{e}");
            }
            other => panic!("{other:?}"),
        }
        // Other bad input.
        let none: [Body; 0] = [];
        let mut q = RouteQuery::new(v(f64::NAN, 0.0, 0.0), v(1.0, 0.0, 0.0), &none, c);
        q.workspace = Workspace::new(v(-1.0, -1.0, -1.0), v(2.0, 1.0, 1.0));
        assert!(matches!(find_route(&q, None), Err(WorkError::Invalid(e)) if e.field == "start.x"));
        let mut q = RouteQuery::new(v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), &none, -0.1);
        assert!(
            matches!(find_route(&q, None), Err(WorkError::Invalid(e)) if e.field == "clearance")
        );
        q.clearance = 0.05;
        q.workspace = Workspace::new(v(0.5, -1.0, -1.0), v(2.0, 1.0, 1.0));
        assert!(matches!(find_route(&q, None), Err(WorkError::Invalid(e)) if e.field == "start"));
        q.workspace = Workspace::around(&q.start, &q.goal);
        q.resolution = Some(1e-3);
        assert!(
            matches!(find_route(&q, None), Err(WorkError::Invalid(e)) if e.field == "resolution")
        );
    }

    #[test]
    fn a_window_in_a_wall_is_found_in_3d() {
        // A wall x in [0.9, 1.1] across the workspace with one square
        // window y, z in [0.3, 0.7]: the route must climb and turn.
        let (lo, hi) = (0.3, 0.7);
        let obstacles = [
            cuboid(v(0.9, -9.0, -9.0), v(1.1, lo, 9.0)),
            cuboid(v(0.9, hi, -9.0), v(1.1, 9.0, 9.0)),
            cuboid(v(0.9, lo, -9.0), v(1.1, hi, lo)),
            cuboid(v(0.9, lo, hi), v(1.1, hi, 9.0)),
        ];
        let c = 0.05;
        let (a, b) = (v(0.0, 0.0, 0.0), v(2.0, 0.0, 0.0));
        let q = RouteQuery::new(a, b, &obstacles, c);
        let points = expect_route("window", &q);
        let through = points
            .windows(2)
            .filter(|w| (w[0].x - 1.0) * (w[1].x - 1.0) <= 0.0 && w[0].x != w[1].x)
            .map(|w| w[0] + (w[1] - w[0]) * ((1.0 - w[0].x) / (w[1].x - w[0].x)))
            .collect::<Vec<_>>();
        assert!(!through.is_empty());
        for p in through {
            assert!(p.y >= lo + c - 1e-9 && p.y <= hi - c + 1e-9, "{p:?}");
            assert!(p.z >= lo + c - 1e-9 && p.z <= hi - c + 1e-9, "{p:?}");
        }
        // The window is too small for clearance 0.21 m.
        let q = RouteQuery::new(a, b, &obstacles, 0.21);
        assert!(timed("window, clearance 0.21 m", &q).points().is_none());
    }

    #[test]
    fn an_enclosed_goal_is_no_route_over_the_whole_default_workspace() {
        // The goal inside a closed hollow cube: the search exhausts the
        // default workspace (4 x 2 x 2 m at 0.05 m: 81 x 41 x 41 nodes).
        let (g, r, t) = (v(2.0, 0.0, 0.0), 0.3, 0.05);
        let mut shell = Vec::new();
        for axis in 0..3 {
            for side in [-1.0, 1.0] {
                let (mut min, mut max) = (g - V3::repeat(r), g + V3::repeat(r));
                if side > 0.0 {
                    min[axis] = g[axis] + r - t;
                } else {
                    max[axis] = g[axis] - r + t;
                }
                shell.push(cuboid(min, max));
            }
        }
        let q = RouteQuery::new(v(0.0, 0.0, 0.0), g, &shell, 0.05);
        assert_eq!(
            q.workspace,
            Workspace::new(v(-1.0, -1.0, -1.0), v(3.0, 1.0, 1.0))
        );
        match timed("enclosed goal, default workspace", &q) {
            RouteOutcome::NoRoute { reason } => assert_eq!(
                reason,
                "no route with clearance 0.05 m between start and goal within the \
                 workspace [-1, -1, -1]..[3, 1, 1] m at resolution 0.05 m"
            ),
            RouteOutcome::Route { points } => panic!("{points:?}"),
        }
    }

    #[test]
    fn a_deadline_stops_the_search_promptly() {
        fn wall_clock() -> std::time::Duration {
            static T0: std::sync::OnceLock<Instant> = std::sync::OnceLock::new();
            T0.get_or_init(Instant::now).elapsed()
        }
        let shell = [
            cuboid(v(1.7, -0.3, -0.3), v(1.75, 0.3, 0.3)),
            cuboid(v(2.25, -0.3, -0.3), v(2.3, 0.3, 0.3)),
            cuboid(v(1.7, -0.3, -0.3), v(2.3, -0.25, 0.3)),
            cuboid(v(1.7, 0.25, -0.3), v(2.3, 0.3, 0.3)),
            cuboid(v(1.7, -0.3, -0.3), v(2.3, 0.3, -0.25)),
            cuboid(v(1.7, -0.3, 0.25), v(2.3, 0.3, 0.3)),
        ];
        let q = RouteQuery::new(v(0.0, 0.0, 0.0), v(2.0, 0.0, 0.0), &shell, 0.05);
        let budget =
            Budget::unlimited().with_deadline(Instant::now() + std::time::Duration::from_millis(2));
        let probe = crate::budget::GapProbe::start(wall_clock);
        let t = Instant::now();
        let out = find_route(&q, Some(&budget));
        let (elapsed, gap) = (t.elapsed(), probe.longest());
        eprintln!(
            "deadline 2 ms: stopped after {:.2} ms, longest stretch between checks {:.3} ms",
            elapsed.as_secs_f64() * 1e3,
            gap.as_secs_f64() * 1e3
        );
        assert_eq!(
            out,
            Err(WorkError::Interrupted(Interrupted::DeadlineExceeded))
        );
    }

    #[test]
    fn the_default_workspace_pads_by_a_metre_or_half_the_distance() {
        let w = Workspace::around(&v(0.0, 0.0, 0.0), &v(1.0, 0.0, 0.0));
        assert_eq!(w, Workspace::new(v(-1.0, -1.0, -1.0), v(2.0, 1.0, 1.0)));
        let w = Workspace::around(&v(0.0, 4.0, 1.0), &v(6.0, 0.0, 1.0));
        let pad = 0.5 * 52f64.sqrt();
        assert_eq!(w.min, v(-pad, -pad, 1.0 - pad));
        assert_eq!(w.max, v(6.0 + pad, 4.0 + pad, 1.0 + pad));
        let q = RouteQuery::new(v(1.0, 1.0, 1.0), v(1.0, 1.0, 1.0), &[], 0.1);
        assert_eq!(
            find_route(&q, None).unwrap().points(),
            Some(&[v(1.0, 1.0, 1.0); 2][..])
        );
    }

    #[test]
    fn a_clear_straight_line_is_the_route() {
        let obstacles = [
            sphere(v(1.0, 0.5, 0.0), 0.4),
            cuboid(v(0.0, -1.0, -1.0), v(2.0, -0.06, 1.0)),
        ];
        let (a, b) = (v(0.0, 0.0, 0.0), v(2.0, 0.0, 0.0));
        let q = RouteQuery::new(a, b, &obstacles, 0.05);
        assert_eq!(timed("straight", &q).points(), Some(&[a, b][..]));
    }

    #[test]
    fn the_same_input_gives_the_same_route() {
        let obstacles = mixed();
        let mut q = RouteQuery::new(v(0.0, 0.0, 0.0), v(2.0, 0.0, 0.0), &obstacles, 0.05);
        q.resolution = Some(0.1);
        let first = find_route(&q, None).unwrap();
        assert!(first.points().is_some());
        assert_eq!(first, find_route(&q, None).unwrap());
        assert_eq!(first, find_route(&q.clone(), None).unwrap());
    }

    #[test]
    fn segment_clear_accepts_within_tolerance_and_never_a_violation() {
        let obstacles = [sphere(v(0.0, 0.0, 0.0), 1.0)];
        let c = 0.1;
        let tol = 1e-3;
        // Passing the sphere at distance exactly c + gap.
        let seg = |gap: f64| (v(-3.0, 1.0 + c + gap, 0.0), v(3.0, 1.0 + c + gap, 0.0));
        let (a, b) = seg(0.5 * tol + 1e-9);
        assert!(segment_clear(&a, &b, &obstacles, c, tol));
        let (a, b) = seg(-1e-7);
        assert!(!segment_clear(&a, &b, &obstacles, c, tol));
        let (a, b) = seg(0.0);
        assert!(
            !segment_clear(&a, &b, &obstacles, c, 1e-12)
                || sampled_clearance(&[a, b], &obstacles, 10_000) >= c
        );
        // Through the obstacle; endpoints far away.
        assert!(!segment_clear(
            &v(-3.0, 0.0, 0.0),
            &v(3.0, 0.0, 0.0),
            &obstacles,
            c,
            tol
        ));
        // An endpoint too close.
        assert!(!segment_clear(
            &v(1.05, 0.0, 0.0),
            &v(3.0, 0.0, 0.0),
            &obstacles,
            c,
            tol
        ));
        // No obstacles: always clear.
        assert!(segment_clear(&a, &b, &[], c, tol));
    }

    #[test]
    fn a_cancelled_budget_interrupts_the_search() {
        let obstacles = [sphere(v(1.0, 0.0, 0.0), 0.4)];
        let q = RouteQuery::new(v(0.0, 0.0, 0.0), v(2.0, 0.0, 0.0), &obstacles, 0.05);
        let (budget, canceller) = Budget::new(None);
        canceller.cancel();
        assert_eq!(
            find_route(&q, Some(&budget)),
            Err(WorkError::Interrupted(Interrupted::Cancelled))
        );
    }

    #[test]
    fn the_default_resolution_is_coarsened_to_the_node_cap() {
        let obstacles = wall(0.08);
        let mut q = wall_query(&obstacles, 0.05);
        q.resolution = None;
        q.max_nodes = 5_000;
        match timed("gap 0.08 m, 5000-node cap", &q) {
            RouteOutcome::NoRoute { reason } => {
                assert!(reason.contains("clearance 0.05 m"), "{reason}");
                // 0.1 m needs 31 x 21 x 11 = 7161 nodes; 0.12 m 26 x 18 x 10.
                assert!(reason.contains("at resolution 0.12 m"), "{reason}");
            }
            RouteOutcome::Route { points } => panic!("{points:?}"),
        }
        let h = validate(&q).unwrap();
        assert!(Grid::new(&q.workspace, h).count() <= 5_000);
    }

    #[test]
    fn random_scenes_keep_every_clearance() {
        let mut rnd = super::super::xorshift_unit(15);
        let t = Instant::now();
        let (mut routes, mut none) = (0, 0);
        let c = 0.05;
        for _ in 0..12 {
            let mut obstacles = Vec::new();
            for _ in 0..5 {
                let center = v(0.3 + 1.4 * rnd(), rnd() - 0.5, rnd() - 0.5);
                let size = 0.1 + 0.3 * rnd();
                obstacles.push(if rnd() < 0.5 {
                    sphere(center, size)
                } else {
                    let h = V3::new(size, size * (0.5 + rnd()), size * (0.5 + rnd()));
                    cuboid(center - h, center + h)
                });
            }
            let mut q = RouteQuery::new(v(0.0, 0.0, 0.0), v(2.0, 0.0, 0.0), &obstacles, c);
            q.resolution = Some(0.1);
            match find_route(&q, None) {
                Ok(RouteOutcome::Route { points }) => {
                    routes += 1;
                    assert!(sampled_clearance(&points, &obstacles, 2_000) >= c);
                }
                Ok(RouteOutcome::NoRoute { .. }) => none += 1,
                Err(WorkError::Invalid(_)) => {} // start or goal covered
                Err(e) => panic!("{e}"),
            }
        }
        eprintln!(
            "random scenes: {routes} routes, {none} without, {:.1} ms",
            t.elapsed().as_secs_f64() * 1e3
        );
        assert!(routes >= 6);
    }
}
