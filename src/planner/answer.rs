//! A plan from coefficients ([`make_plan`]: trajectory, cost and the exact
//! certificate) and its violations, named for a reason text
//! ([`plan_violations`], [`describe`]). Shared by the orchestration
//! (`solve.rs`) and the sequential convex loop (`scp`).

use super::certify::{certify, violations};
use super::geometry::Body;
use super::problem::Form;
use super::types::{ConstraintKind, Plan, PlanReport, PlanRequest, SolverWork, Violation};

/// The plan of normalised coefficients `a` of `form` after `iterations`
/// sequential convex iterations, certified against `req`'s limits and
/// `bodies`; `None` when a coefficient is not finite.
pub(super) fn make_plan(
    form: &Form,
    a: &[f64],
    req: &PlanRequest,
    bodies: &[(Body, String)],
    iterations: usize,
) -> Option<Plan> {
    let trajectory = form.trajectory(a)?;
    let (cost, snap_energy) = form.cost(a);
    let certificate = certify(form, a, &req.limits, bodies, req.options.safety_margin);
    Some(Plan {
        report: PlanReport {
            cost,
            snap_energy,
            solve_time_s: 0.0,
            iterations,
            certificate,
            durations: form.durations.clone(),
            total_duration: trajectory.duration(),
            work: SolverWork::default(),
        },
        trajectory,
    })
}

fn segment_at(form: &Form, time: f64) -> usize {
    let starts = form.starts();
    starts.partition_point(|&s| s <= time).saturating_sub(1)
}

/// The certificate's violations of `req`'s limits and margin, obstacle
/// violations with their segment.
pub(super) fn plan_violations(form: &Form, p: &Plan, req: &PlanRequest) -> Vec<Violation> {
    let mut v = violations(
        &p.report.certificate,
        &req.limits,
        req.options.safety_margin,
    );
    for x in &mut v {
        if x.kind == ConstraintKind::Obstacle {
            x.segment = segment_at(form, x.time);
        }
    }
    v
}

/// The violations as one reason text (what, by how much, when, where).
pub(super) fn describe(v: &[Violation], req: &PlanRequest) -> String {
    v.iter()
        .map(|x| {
            let what = match x.obstacle_index {
                Some(i) => format!("obstacle {i} ('{}')", req.obstacles[i].name),
                None => x.kind.name().to_string(),
            };
            format!(
                "{what} exceeded by {:.6} at t = {:.4} s (segment {})",
                x.excess, x.time, x.segment
            )
        })
        .collect::<Vec<_>>()
        .join("; ")
}
