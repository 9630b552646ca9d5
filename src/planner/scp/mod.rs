//! The sequential convex loop for fixed durations ([`Scp`]) and its stop
//! rules ([`StopRules`]).
//!
//! Principal types: [`Scp`] (one loop over QPs from an equality-only
//! seed), [`StopRules`] (when a certified iterate ends it) and
//! [`Stationary`] (which rule did). Separating planes are built in
//! [`planes`], heading-rate rows in [`heading`].
//!
//! With hull constraints the loop starts at 32 pieces per segment (64 after
//! an infeasible QP); each iteration builds one separating plane per (piece,
//! obstacle) at the nearest point of the reference piece, solves the
//! working-set QP ([`super::qp`]) over the free variables only (the
//! equality rows are eliminated by a null-space basis computed once per
//! form, [`super::qp::NullSpace`]) and certifies the answer exactly. A
//! certified iterate becomes the next reference undamped (a fixed-point
//! iteration; after [`FULL_STEPS`] such steps, or while violations remain,
//! the reference is damped by 0.5). The stop rules are [`StopRules`]'s.
//! The answer is the lowest-cost certified iterate: a fixed point can cost
//! more than an earlier iterate whose planes did not reproduce themselves,
//! and both keep every limit and clearance. Every accepted iterate is
//! certified for all t; OK is only ever given with the exact certificate.
//!
//! Units and frames as in [`super`]: SI, inertial frame (z up); the
//! coefficient vectors are in normalised segment time (see
//! [`super::problem::Form`]).
//!
//! ```
//! // The loop is internal; `plan` runs it when the equality-only optimum
//! // violates a limit. Here a speed limit binds, so the answer iterates.
//! use fwav::planner::{plan, PlanRequest};
//! use nalgebra::Vector3;
//! let mut req = PlanRequest::rest_to_rest(Vector3::zeros(), Vector3::new(2.0, 0.0, 0.0));
//! req.durations = vec![3.0];
//! req.options.degree = 11;
//! req.limits.max_horizontal_speed = Some(1.05);
//! let p = plan(&req).unwrap().ok().cloned().expect("feasible");
//! assert!(p.report.iterations >= 1 && p.report.work.qps >= 1);
//! assert!(p.report.certificate.max_horizontal_speed.value <= 1.05);
//! ```

pub(super) mod heading;
pub(super) mod planes;

use super::answer::{describe, make_plan, plan_violations};
use super::geometry::Body;
use super::problem::Form;
use super::qp::{NullSpace, QpCache, QpResult, QpSpec, RowTag, WorkTally, solve_qp};
use super::types::{ConstraintKind, Plan, PlanError, PlanOutcome, PlanRequest, Violation};
use crate::budget::Budget;

/// Internal shrink of the limits so the certificate holds despite solver
/// tolerances (relative). The QP's own tolerances sit well inside it (the
/// dual active-set solver meets cones to 1e-9 of their limit, clarabel's
/// working-set solves stop at 1e-8); OK is still decided only by the
/// exact certificate.
const LIMIT_BUFFER: f64 = 1e-6;
/// Internal growth of the safety margin around obstacles, metres (the
/// clearance counterpart of [`LIMIT_BUFFER`]).
const MARGIN_BUFFER: f64 = 1e-6;
/// Pieces per segment limit for the hull constraints. With given
/// durations an infeasible QP is retried at up to this many pieces
/// (the hull restriction is less conservative on shorter pieces).
pub(super) const MAX_PIECES: usize = 64;
/// Pieces per segment up to which a certified stationary iterate is refined.
/// The loop starts here when there are hull constraints (not 8 -> 16 -> 32:
/// each restart cost iterations); with allocated durations that may still
/// be stretched by 1.5x, an infeasible QP at this count stretches the
/// durations at once instead of retrying at [`MAX_PIECES`] (the retry is
/// kept for given durations, anchored windows and the last stretch).
pub(super) const REFINE_PIECES: usize = 32;
/// Undamped steps from certified iterates before the loop damps by 0.5.
const FULL_STEPS: usize = 10;
/// Certified iterations (at one piece count) without the best certified
/// cost dropping by more than [`STALL_TOL`] (relative) after which the loop
/// stops with that best iterate: every certified iterate keeps all limits
/// and clearances for all t, and a stationary iterate can cost more than an
/// earlier one whose planes did not reproduce themselves (case (b): 10.8223
/// at iteration 3, against 10.8360 at the fixed point, iteration 10).
const STALL_ITERATIONS: usize = 3;
/// Relative cost drop that counts as progress for [`STALL_ITERATIONS`].
const STALL_TOL: f64 = 1e-7;

/// Which stop rule a certified iterate met (the loop then refines the
/// pieces or answers).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Stationary {
    /// The cost changed by at most 1e-7 (relative) with a step of at most
    /// 1e-3 x the problem size.
    Converged,
    /// No plane binds and no heading row is in: the QP answer is the
    /// optimum of the obstacle-free hull restriction, and collision-free,
    /// hence optimal.
    PlanesFree,
    /// The step was below 1e-9 x the problem size.
    NoStep,
    /// [`STALL_ITERATIONS`] certified iterations without the best cost
    /// dropping by more than [`STALL_TOL`].
    Stalled,
    /// The rise rule: from a certified iterate whose pieces' hulls clear
    /// the obstacles the next QP contains that iterate, so its cost cannot
    /// rise; a rise (by over [`STALL_TOL`] relative) just after the lowest
    /// certified cost means the planes no longer reproduce the iterate and
    /// the loop drifts (case (b): 10.8223 at iteration 3, then 10.8268,
    /// 10.8309, 10.8354), which the stall rule only notices 3 iterations
    /// later.
    Rose,
}

/// The state of the stop rules over one loop.
#[derive(Debug, Clone)]
pub(super) struct StopRules {
    /// Cost of the previous iterate at this piece count (`INFINITY` after
    /// a refinement).
    last_cost: f64,
    /// Undamped steps taken from certified iterates.
    full_steps: usize,
    /// Certified iterations at this piece count since the best cost dropped.
    stall: usize,
    /// The previous iteration was certified and set the lowest cost.
    last_was_best: bool,
}

impl StopRules {
    fn new() -> Self {
        Self {
            last_cost: f64::INFINITY,
            full_steps: 0,
            stall: 0,
            last_was_best: false,
        }
    }

    /// Whether the iterate before this one set the lowest cost (read once
    /// per iteration, before the QP).
    fn take_was_best(&mut self) -> bool {
        std::mem::replace(&mut self.last_was_best, false)
    }

    /// The convergence test on an iterate of cost `cost` and step `step`
    /// (m, largest coefficient change) in a problem of size `scale` (m).
    fn converged(&self, cost: f64, step: f64, scale: f64) -> bool {
        (cost - self.last_cost).abs() <= 1e-7 * cost.abs().max(1e-12) && step <= 1e-3 * scale
    }

    /// A certified iterate of cost `cost`: updates the stall count against
    /// the best certified cost so far (`best`, before this iterate) and
    /// says whether this iterate is the new best and which rule, if any,
    /// makes it stationary. `was_best`: [`Self::take_was_best`] of this
    /// iteration; `planes_free`: no plane binds and no heading row is in.
    fn certified(
        &mut self,
        cost: f64,
        step: f64,
        scale: f64,
        planes_free: bool,
        best: Option<f64>,
        was_best: bool,
    ) -> (bool, Option<Stationary>) {
        let converged = self.converged(cost, step, scale);
        let rose = was_best && best.is_some_and(|b| cost > b * (1.0 + STALL_TOL));
        if best.is_none_or(|b| cost < b * (1.0 - STALL_TOL)) {
            self.stall = 0;
        } else {
            self.stall += 1;
        }
        let new_best = best.is_none_or(|b| cost < b);
        if new_best {
            self.last_was_best = true;
        }
        let stalled = self.stall >= STALL_ITERATIONS;
        let stop = if converged {
            Some(Stationary::Converged)
        } else if planes_free {
            Some(Stationary::PlanesFree)
        } else if step <= 1e-9 * scale {
            Some(Stationary::NoStep)
        } else if stalled {
            Some(Stationary::Stalled)
        } else if rose {
            Some(Stationary::Rose)
        } else {
            None
        };
        (new_best, stop)
    }

    /// The pieces were refined: the rules start over at the new count.
    fn refined(&mut self) {
        self.stall = 0;
        self.last_was_best = false;
        self.last_cost = f64::INFINITY;
    }

    /// Whether the next reference is the iterate itself (`true`) or damped
    /// by 0.5: the first iterate, and certified ones up to [`FULL_STEPS`]
    /// after it (an undamped step from a certified, collision-free iterate
    /// is a fixed-point iteration; damping after that in case it cycles).
    /// Records the cost for the next convergence test.
    fn undamped(&mut self, it: usize, certified: bool, cost: f64) -> bool {
        self.last_cost = cost;
        if it == 1 || (certified && self.full_steps < FULL_STEPS) {
            if it > 1 {
                self.full_steps += 1;
            }
            true
        } else {
            false
        }
    }
}

/// What one solved QP does to the loop.
enum Flow {
    /// Go on with the next iteration.
    Next,
    /// Stationary and refined as far as it goes: answer with the best.
    Done,
    /// Not certified and no longer moving: a local answer.
    Stuck,
    /// The answer, now.
    Answer(Box<PlanOutcome>),
}

/// One sequential convex loop for fixed durations, from the equality-only
/// seed; an infeasible QP doubles the pieces per segment up to
/// `max_pieces` before it is the answer.
pub(super) struct Scp<'a> {
    form: &'a Form,
    req: &'a PlanRequest,
    bodies: &'a [(Body, String)],
    budget: &'a Budget,
    work: &'a WorkTally,
    max_pieces: usize,
    /// Safety margin with its buffer, m.
    margin: f64,
    /// Limits are shrunk by this factor (see [`LIMIT_BUFFER`]).
    shrink: f64,
    /// Hull constraints exist (obstacles, speed or acceleration limits).
    hull: bool,
    /// Size of the problem: diagonal of the fixed joints' bounding box, m
    /// ([`Form::fixed_joint_scale`]).
    scale: f64,
    /// Cost of the seed (at least 1e-12).
    j0: f64,
    plane_penalty: f64,
    heading_penalty: f64,
    nullspace: Option<NullSpace>,
    qp_cache: QpCache,
    pieces: usize,
    /// Linearisation point (normalised coefficients).
    reference: Vec<f64>,
    /// The lowest-cost certified iterate.
    best: Option<Plan>,
    /// The last iterate.
    last: Option<Plan>,
    /// Heading-rate sample points (segment, normalised time).
    heading_samples: Vec<(usize, f64)>,
    it: usize,
    last_violations: Vec<Violation>,
    rules: StopRules,
}

impl<'a> Scp<'a> {
    /// A loop from `seed` (coefficients of the equality-only optimum,
    /// certified as `seed_plan` with violations `v0`, not empty).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn new(
        form: &'a Form,
        req: &'a PlanRequest,
        bodies: &'a [(Body, String)],
        max_pieces: usize,
        budget: &'a Budget,
        work: &'a WorkTally,
        seed: Vec<f64>,
        seed_plan: &Plan,
        v0: Vec<Violation>,
    ) -> Self {
        let l = &req.limits;
        let hull = !bodies.is_empty()
            || l.max_horizontal_speed.is_some()
            || l.max_vertical_speed.is_some()
            || l.max_acceleration.is_some();
        let scale = form.fixed_joint_scale();
        let j0 = seed_plan.report.cost.max(1e-12);
        Self {
            form,
            req,
            bodies,
            budget,
            work,
            max_pieces,
            margin: req.options.safety_margin + MARGIN_BUFFER,
            shrink: 1.0 - LIMIT_BUFFER,
            hull,
            scale,
            j0,
            plane_penalty: 1e3 * j0 / scale,
            heading_penalty: l.max_heading_rate.map_or(0.0, |p| 1e3 * j0 / p),
            nullspace: NullSpace::new(form),
            qp_cache: QpCache::default(),
            // (without hull constraints there are no bodies either)
            pieces: if hull { REFINE_PIECES } else { 4 },
            reference: seed,
            best: None,
            last: None,
            heading_samples: Vec::new(),
            it: 0,
            last_violations: v0,
            rules: StopRules::new(),
        }
    }

    /// Runs the loop to its answer (an interruption of the budget is the
    /// error).
    pub(super) fn run(mut self) -> Result<PlanOutcome, PlanError> {
        let mut stuck = false;
        while self.it < self.req.options.max_iterations {
            self.budget.check()?;
            self.it += 1;
            let was_best = self.rules.take_was_best();
            let qp = self.solve_step()?;
            match qp {
                QpResult::Interrupted(i) => return Err(i.into()),
                QpResult::Infeasible(tags) => {
                    if self.pieces < self.max_pieces {
                        self.pieces *= 2;
                        continue;
                    }
                    return Ok(self.infeasible_qp(tags));
                }
                QpResult::Failed(s) => {
                    return Ok(match self.best {
                        Some(b) => PlanOutcome::Ok(b),
                        None => PlanOutcome::SolverFailure {
                            reason: s,
                            best: self.last,
                        },
                    });
                }
                QpResult::Solved {
                    a, binding_planes, ..
                } => {
                    self.budget.check()?;
                    match self.accept(a, binding_planes, was_best) {
                        Flow::Next => {}
                        Flow::Done => break,
                        Flow::Stuck => {
                            stuck = true;
                            break;
                        }
                        Flow::Answer(o) => return Ok(*o),
                    }
                }
            }
        }
        Ok(self.finish(stuck))
    }

    /// Builds this iteration's planes and heading rows and solves its QP.
    fn solve_step(&mut self) -> Result<QpResult, PlanError> {
        let (form, l) = (self.form, &self.req.limits);
        let planes = planes::build_planes(
            form,
            &self.reference,
            self.pieces,
            self.bodies,
            self.margin,
            self.budget,
        )?;
        if l.max_heading_rate.is_some() {
            heading::add_samples(form, &self.last_violations, &mut self.heading_samples);
        }
        let heading = l.max_heading_rate.map_or(Vec::new(), |psi| {
            heading::heading_rows(
                form,
                &self.reference,
                &self.heading_samples,
                psi * self.shrink * 0.98,
                l.heading_rate_min_speed,
            )
        });
        let spec = QpSpec {
            form,
            pieces: self.pieces,
            vh: l.max_horizontal_speed.map(|v| v * self.shrink),
            vv: l.max_vertical_speed.map(|v| v * self.shrink),
            amax: l.max_acceleration.map(|v| v * self.shrink),
            planes,
            plane_penalty: self.plane_penalty,
            heading,
            heading_penalty: self.heading_penalty,
            proximal: if self.heading_samples.is_empty() {
                None
            } else {
                Some((1e-3 * self.j0 / (self.scale * self.scale), &self.reference))
            },
            reference: Some(&self.reference),
            lazy: true,
            nullspace: self.nullspace.as_ref(),
            dual: true,
            cache: Some(&self.qp_cache),
            budget: Some(self.budget),
            work: Some(self.work),
        };
        let qp = solve_qp(&spec);
        tracing::debug!(
            iteration = self.it,
            pieces = self.pieces,
            planes = spec.planes.len(),
            heading_rows = spec.heading.len(),
            result = match &qp {
                QpResult::Solved {
                    plane_slack,
                    heading_slack,
                    by_dual,
                    ..
                } => format!(
                    "solved ({}), slack {plane_slack:.3e} m / {heading_slack:.3e} rad/s",
                    if *by_dual {
                        "dual active set"
                    } else {
                        "clarabel"
                    }
                ),
                QpResult::Infeasible(_) => "infeasible".to_string(),
                QpResult::Failed(s) => s.clone(),
                QpResult::Interrupted(i) => i.to_string(),
            },
            "planner SCP step"
        );
        Ok(qp)
    }

    /// A solved QP's coefficients `a`: certify, apply the stop rules, move
    /// the reference.
    fn accept(&mut self, a: Vec<f64>, binding_planes: usize, was_best: bool) -> Flow {
        let (form, req) = (self.form, self.req);
        let Some(p) = make_plan(form, &a, req, self.bodies, self.it) else {
            return Flow::Answer(Box::new(PlanOutcome::SolverFailure {
                reason: "non-finite iterate".into(),
                best: self.best.take(),
            }));
        };
        let vs = plan_violations(form, &p, req);
        let step = a
            .iter()
            .zip(&self.reference)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0_f64, f64::max);
        let cost = p.report.cost;
        tracing::debug!(
            iteration = self.it,
            cost,
            certified = vs.is_empty(),
            step_m = step,
            "planner SCP iterate"
        );
        let scale = self.scale;
        if vs.is_empty() {
            let planes_free = binding_planes == 0 && self.heading_samples.is_empty();
            let best_cost = self.best.as_ref().map(|b| b.report.cost);
            let (new_best, stop) =
                self.rules
                    .certified(cost, step, scale, planes_free, best_cost, was_best);
            if new_best {
                self.best = Some(p.clone());
            }
            if let Some(why) = stop {
                tracing::debug!(iteration = self.it, pieces = self.pieces, rule = ?why, "planner SCP stationary");
                // Certified and stationary: subdivide to shrink the hull
                // conservatism while iterations remain.
                if !self.hull || self.pieces >= REFINE_PIECES {
                    return Flow::Done;
                }
                self.pieces *= 2;
                self.rules.refined();
                self.last_violations = vs;
                self.reference = a;
                return Flow::Next;
            }
        } else if step <= 1e-9 * scale && self.it > 2 {
            self.last_violations = vs;
            self.last = Some(p);
            return Flow::Stuck;
        }
        // Damp the linearisation point while violations remain (undamped
        // steps can cycle between separating planes).
        if self.rules.undamped(self.it, vs.is_empty(), cost) {
            self.reference = a;
        } else {
            for (r, x) in self.reference.iter_mut().zip(&a) {
                *r = 0.5 * (*r + x);
            }
        }
        self.last_violations = vs;
        self.last = Some(p);
        Flow::Next
    }

    /// The answer when the hull restriction is infeasible at the largest
    /// piece count: the infeasibility certificate's rows, named.
    fn infeasible_qp(self, mut tags: Vec<(RowTag, f64)>) -> PlanOutcome {
        let form = self.form;
        let mut vs: Vec<Violation> = Vec::new();
        let mut kinds: Vec<(ConstraintKind, f64, usize, Option<usize>, f64)> = Vec::new();
        tags.sort_by(|a, b| b.1.total_cmp(&a.1));
        for (t, w) in tags.iter().take(200) {
            if !kinds.iter().any(|k| k.0 == t.kind && k.3 == t.obstacle) {
                kinds.push((t.kind, t.time, t.segment, t.obstacle, *w));
            }
        }
        for k in &kinds {
            vs.push(Violation {
                kind: k.0,
                obstacle_index: k.3,
                time: k.1,
                segment: k.2,
                excess: 0.0,
            });
        }
        let names = kinds
            .iter()
            .map(|k| {
                format!(
                    "{} (binding around t = {:.4} s, segment {})",
                    k.0.name(),
                    k.1,
                    k.2
                )
            })
            .collect::<Vec<_>>()
            .join(", ");
        let reason = format!(
            "no trajectory of degree {} with these durations meets the {}; infeasibility certificate (convex-hull restriction with {} pieces per segment) involves: {}",
            form.n,
            if kinds.iter().any(|k| k.0 == ConstraintKind::Equality) {
                "equalities and limits"
            } else {
                "limits together with the boundary, waypoint and continuity equalities"
            },
            self.pieces,
            if names.is_empty() {
                "the equalities".to_string()
            } else {
                names
            }
        );
        PlanOutcome::Infeasible {
            reason,
            violations: vs,
            best: self.best.or(self.last),
        }
    }

    /// The answer after the loop: the best certified iterate, else a local
    /// answer (`stuck`) or not converged.
    fn finish(self, stuck: bool) -> PlanOutcome {
        let it = self.it;
        if let Some(mut b) = self.best {
            b.report.iterations = it;
            return PlanOutcome::Ok(b);
        }
        let last_violations = self.last_violations;
        let reason = describe(&last_violations, self.req);
        if stuck {
            let has = |k| last_violations.iter().any(|v| v.kind == k);
            let nonconvex = match (
                has(ConstraintKind::Obstacle),
                has(ConstraintKind::HeadingRate),
            ) {
                (true, true) => "obstacle avoidance and the heading-rate limit are non-convex",
                (true, false) => "obstacle avoidance is non-convex",
                (false, true) => "the heading-rate limit is non-convex",
                (false, false) => "the problem is non-convex",
            };
            PlanOutcome::Infeasible {
                reason: format!(
                    "the sequential convex method reached a stationary point that still violates: {reason} ({nonconvex}: this is a local answer; try more segments, a higher degree or longer durations)"
                ),
                violations: last_violations,
                best: self.last,
            }
        } else {
            PlanOutcome::NotConverged {
                reason: format!("after {it} iterations still violated: {reason}"),
                violations: last_violations,
                best: self.last,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A certified iterate of `cost` with a large step (no convergence by
    /// step size), planes binding; the rules' verdict and the new best.
    fn certify(r: &mut StopRules, best: &mut Option<f64>, cost: f64) -> Option<Stationary> {
        let was_best = r.take_was_best();
        let (new_best, stop) = r.certified(cost, 1.0, 1.0, false, *best, was_best);
        if new_best {
            *best = Some(cost);
        }
        if stop.is_none() {
            r.undamped(2, true, cost);
        }
        stop
    }

    #[test]
    fn a_rise_just_after_the_best_stops_the_loop() {
        let (mut r, mut best) = (StopRules::new(), None);
        assert_eq!(certify(&mut r, &mut best, 10.0), None);
        assert_eq!(certify(&mut r, &mut best, 9.0), None);
        assert_eq!(certify(&mut r, &mut best, 9.5), Some(Stationary::Rose));
        assert_eq!(best, Some(9.0));
    }

    #[test]
    fn three_certified_iterations_without_progress_stall() {
        let (mut r, mut best) = (StopRules::new(), None);
        assert_eq!(certify(&mut r, &mut best, 10.0), None);
        // below the best, but by less than STALL_TOL: no progress, and no
        // rise either
        let tiny = 10.0 * (1.0 - 0.5 * STALL_TOL);
        assert_eq!(certify(&mut r, &mut best, tiny), None);
        assert_eq!(
            certify(&mut r, &mut best, tiny * (1.0 - 0.1 * STALL_TOL)),
            None
        );
        let third = best.unwrap() * (1.0 - 0.1 * STALL_TOL);
        assert_eq!(certify(&mut r, &mut best, third), Some(Stationary::Stalled));
    }

    #[test]
    fn the_same_cost_with_a_small_step_has_converged() {
        let mut r = StopRules::new();
        r.undamped(1, true, 5.0);
        let (_, stop) = r.certified(5.0, 1e-4, 1.0, false, Some(5.0), false);
        assert_eq!(stop, Some(Stationary::Converged));
        // the same cost with a large step has not
        let (_, stop) = r.certified(5.0, 0.1, 1.0, false, Some(5.0), false);
        assert_eq!(stop, None);
        let (_, stop) = r.certified(5.0, 0.1, 1.0, true, Some(5.0), false);
        assert_eq!(stop, Some(Stationary::PlanesFree));
        // after a refinement the last cost is forgotten
        r.refined();
        let (_, stop) = r.certified(5.0, 1e-4, 1.0, false, Some(5.0), false);
        assert_eq!(stop, None);
    }

    #[test]
    fn steps_are_undamped_from_certified_iterates_up_to_the_limit() {
        let mut r = StopRules::new();
        assert!(
            r.undamped(1, false, 1.0),
            "the first iterate is always taken"
        );
        assert!(!r.undamped(2, false, 1.0), "an uncertified one is damped");
        for it in 0..FULL_STEPS {
            assert!(r.undamped(3 + it, true, 1.0));
        }
        assert!(!r.undamped(3 + FULL_STEPS, true, 1.0));
    }
}
