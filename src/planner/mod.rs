//! Certified minimum-snap trajectory planning (paper section III-B, V-B).
//!
//! Principal types: [`PlanRequest`] (the problem), [`PlanOutcome`] (the
//! answer: [`PlanOutcome::Ok`] with a certified [`Plan`], or
//! infeasible/not converged/solver failure with reasons), [`PlanReport`]
//! and [`Certificate`]. Entry point: [`plan`].
//!
//! Formulation: `M` segments of degree `n` (5..=11, default 7) per axis,
//! continuity `C^k` at joints (default 3), boundary states with optional
//! derivatives, waypoints at joints or at instants inside segments, and,
//! with given durations, free joints (interior joints without a waypoint,
//! whose positions are optimised: see [`PlanRequest::durations`]),
//! objective `mu_p int ||snap||^2 + mu_v int ||velocity||^2`. Limits on
//! horizontal speed, vertical speed and acceleration are second-order-cone /
//! box constraints on the Bernstein control points of the derivative
//! polynomials of sub-intervals (pieces) of each segment, so they hold for
//! all t by the convex-hull property. Obstacles are avoided by sequential
//! convex steps with separating half-spaces on the position control points
//! of each piece. A "start, goal, obstacles" request (no waypoints,
//! allocated durations) whose straight problem is blocked is routed
//! ([`route`]: a polyline keeping the margin, found by a grid search in a
//! box around start and goal) and planned through the route's corners;
//! when no route exists the answer is INFEASIBLE naming the clearance. The
//! heading-rate limit (non-convex) is linearised at
//! sample times and checked exactly. Every `Ok` answer carries a
//! [`Certificate`] computed independently of the QP: exact extrema by
//! root finding on derivative polynomials, clearances by branch and bound.
//!
//! Equality-only problems (no limits, no obstacles), and the first iterate
//! of the convex loop, are solved by the family of [`equality`]: O(M)
//! closed forms, then dense or sparse KKT solves, in the one chain
//! documented there.
//!
//! ```
//! use fwav::planner::{plan, PlanRequest, Limits};
//! use nalgebra::Vector3;
//! let mut req = PlanRequest::rest_to_rest(Vector3::zeros(), Vector3::new(2.0, 0.0, 0.0));
//! req.durations = vec![3.0];
//! // degree 7 with rest (v, a, j = 0) at both ends leaves no freedom in one
//! // segment; degree 9 leaves two coefficients per axis for the limit.
//! req.options.degree = 9;
//! req.limits.max_horizontal_speed = Some(1.2);
//! let out = plan(&req).unwrap();
//! let p = out.ok().expect("feasible");
//! assert!(p.report.certificate.max_horizontal_speed.value <= 1.2);
//! ```

pub mod alloc;
mod answer;
pub mod basis;
pub mod certify;
pub mod dual;
pub mod equality;
pub mod geometry;
pub mod problem;
pub mod qp;
pub mod roots;
pub mod route;
mod scp;
mod solve;
pub mod types;
pub mod validate;

pub use solve::{plan, plan_budgeted};

/// Deterministic pseudo-random numbers in [0, 1) for the module tests
/// (xorshift64 from `seed`, 53-bit mantissa).
#[cfg(test)]
pub(crate) fn xorshift_unit(seed: u64) -> impl FnMut() -> f64 {
    let mut state = seed;
    move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    }
}
pub use types::*;
