//! Free joints (issue 15 item 2): with given durations, an interior joint
//! without a waypoint is a decision variable. Known answers: the one-piece
//! optimum (rest to rest, no waypoints) and a dense reference that
//! minimises the fixed-joint cost over the joint positions; an obstacle
//! that one segment cannot avoid; the RPC.

use crate::planner_check;
use crate::util;

use fwav::api::convert::planning::v3;
use fwav::api::pb;
use fwav::planner::{Obstacle, Plan, PlanOutcome, PlanRequest, Shape, Waypoint, plan};
use nalgebra::{DMatrix, DVector, Vector3};

type V3 = Vector3<f64>;

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

fn ok(req: &PlanRequest) -> Plan {
    match plan(req).unwrap() {
        PlanOutcome::Ok(p) => p,
        o => panic!("expected OK, got {o:?}"),
    }
}

/// Joint times of `durations` (0, T_0, T_0 + T_1, ...).
fn joint_times(durations: &[f64]) -> Vec<f64> {
    let mut t = vec![0.0];
    for d in durations {
        t.push(t.last().unwrap() + d);
    }
    t
}

/// Known answer A: rest to rest, degree 7, C3, no waypoints. Snap energy
/// over C3 functions (H^4 on each piece, C3 across) with the ends fixed is
/// minimised by one polynomial (its Euler-Lagrange equation p^(8) = 0 holds
/// across every joint), so K = 2..5 segments with free joints give the one
/// segment's optimum over the same total time.
#[test]
fn free_joints_reproduce_the_one_segment_optimum() {
    let (a, b) = (V3::new(0.0, 0.0, 0.0), V3::new(2.0, 1.0, 0.5));
    let total = 3.0;
    let mut one = PlanRequest::rest_to_rest(a, b);
    one.durations = vec![total];
    let p1 = ok(&one);
    let d = (b - a).norm();
    let want = 100800.0 * d * d / total.powi(7);
    assert!(rel(p1.report.snap_energy, want) < 1e-9);
    for k in 2..=5usize {
        // uneven durations 1, 2, ..., k scaled to the total
        let w: f64 = (1..=k).map(|i| i as f64).sum();
        let mut req = one.clone();
        req.durations = (1..=k).map(|i| total * i as f64 / w).collect();
        let p = ok(&req);
        planner_check::assert_certified(&p, &req);
        assert_eq!(p.trajectory.segments().len(), k);
        assert!(
            rel(p.report.cost, p1.report.cost) < 1e-8,
            "K = {k}: cost {} vs {}",
            p.report.cost,
            p1.report.cost
        );
        let mut worst = 0.0_f64;
        for i in 0..=60 {
            let t = total * i as f64 / 60.0;
            let e = (p.trajectory.position(t) - p1.trajectory.position(t)).norm();
            worst = worst.max(e / d);
        }
        eprintln!(
            "K = {k}: cost {:.3e} relative, positions {worst:.3e} relative",
            rel(p.report.cost, p1.report.cost)
        );
        // (measured: below 2e-12 relative for K = 2..5, cost below 3e-13;
        // without the dense KKT solve's iterative refinement for free
        // joints, 5e-7 at K = 5)
        assert!(worst < 1e-8, "K = {k}: positions {worst:e} relative");
    }
}

/// Free joints are solved by the dense KKT solve only: above its size
/// (240 coefficients per axis, 30 segments at degree 7) they are refused.
/// (Measured before the refusal: the sparse KKT solve missed the optimum by
/// a factor 10^3 at 40 segments with a fixed joint every 8th; the dense one
/// keeps 2e-6 m at 16 segments in a row joined by free joints, 2e-9 m at
/// 12, 1e-12 at 5.)
#[test]
fn free_joints_beyond_the_dense_solve_are_refused() {
    let mut req = PlanRequest::rest_to_rest(V3::zeros(), V3::new(3.0, -2.0, 1.0));
    req.durations = vec![0.1; 30];
    ok(&req);
    req.durations = vec![0.1; 31];
    let e = plan(&req).unwrap_err();
    assert_eq!(e.field, "segment_durations_s", "{e}");
    assert!(e.to_string().contains("free joints"), "{e}");
    // the same segments with every joint fixed are fine
    req.waypoints = (1..31)
        .map(|j| Waypoint {
            position: V3::new(0.1 * j as f64, 0.0, 0.0),
            time: None,
        })
        .collect();
    ok(&req);
}

/// One mixed case for known answer B: the request with its free joints,
/// and which interior joints are free.
struct Mixed {
    name: &'static str,
    req: PlanRequest,
    free: Vec<usize>,
}

fn mixed_cases() -> Vec<Mixed> {
    let mut out = Vec::new();
    // degree 7, C3, rest to rest: an untimed waypoint takes joint 1,
    // joints 2 and 3 are free.
    let mut r = PlanRequest::rest_to_rest(V3::zeros(), V3::new(3.0, -1.0, 0.5));
    r.durations = vec![1.0, 1.5, 0.8, 1.2];
    r.waypoints = vec![Waypoint {
        position: V3::new(1.0, 0.5, 0.2),
        time: None,
    }];
    out.push(Mixed {
        name: "deg7-untimed-then-free",
        req: r,
        free: vec![2, 3],
    });
    // degree 9, C4, free boundary derivatives (start acceleration and jerk,
    // goal acceleration and jerk): a waypoint timed at joint 2 leaves
    // joint 1 free.
    let mut r = PlanRequest::rest_to_rest(V3::new(0.0, 0.0, 1.0), V3::new(2.0, 2.0, 1.0));
    r.options.degree = 9;
    r.options.continuity = 4;
    r.start.velocity = Some(V3::new(0.5, 0.0, 0.0));
    r.start.acceleration = None;
    r.start.jerk = None;
    r.goal.acceleration = None;
    r.goal.jerk = None;
    r.durations = vec![1.0, 1.2, 0.9];
    r.waypoints = vec![Waypoint {
        position: V3::new(1.5, 0.5, 1.3),
        time: Some(2.2),
    }];
    out.push(Mixed {
        name: "deg9-free-ends-timed-joint",
        req: r,
        free: vec![1],
    });
    // degree 7, C3, a velocity weight: a waypoint timed inside segment 1
    // leaves joints 1 and 2 free.
    let mut r = PlanRequest::rest_to_rest(V3::zeros(), V3::new(2.0, 0.0, 0.0));
    r.options.velocity_weight = 0.3;
    r.durations = vec![1.0, 1.0, 1.0];
    r.waypoints = vec![Waypoint {
        position: V3::new(1.0, 1.0, 0.0),
        time: Some(1.5),
    }];
    out.push(Mixed {
        name: "deg7-timed-interior",
        req: r,
        free: vec![1, 2],
    });
    // degree 9, C3: a waypoint timed inside segment 2 leaves joints 1 and 2
    // free before it and joint 3 after it.
    let mut r = PlanRequest::rest_to_rest(V3::zeros(), V3::new(1.0, 2.0, -0.5));
    r.options.degree = 9;
    r.durations = vec![0.7, 1.1, 1.3, 0.9];
    r.waypoints = vec![Waypoint {
        position: V3::new(0.2, 1.5, 0.0),
        time: Some(0.7 + 1.1 + 0.6),
    }];
    out.push(Mixed {
        name: "deg9-free-interior-free",
        req: r,
        free: vec![1, 2, 3],
    });
    out
}

/// The request of `m` with its free joints fixed at `q` (3 coordinates per
/// free joint): every waypoint is timed (an untimed one at its joint's
/// time), the free joints added as waypoints timed at their joints.
fn fixed_at(m: &Mixed, q: &DVector<f64>) -> PlanRequest {
    let times = joint_times(&m.req.durations);
    let mut next = 1;
    let mut wps: Vec<Waypoint> = Vec::new();
    for w in &m.req.waypoints {
        let t = match w.time {
            Some(t) => t,
            None => {
                while m.free.contains(&next) {
                    next += 1;
                }
                times[next]
            }
        };
        if let Some(j) = (1..times.len()).find(|&j| (times[j] - t).abs() < 1e-12) {
            next = j + 1;
        }
        wps.push(Waypoint {
            position: w.position,
            time: Some(t),
        });
    }
    for (f, &j) in m.free.iter().enumerate() {
        wps.push(Waypoint {
            position: V3::new(q[3 * f], q[3 * f + 1], q[3 * f + 2]),
            time: Some(times[j]),
        });
    }
    wps.sort_by(|a, b| a.time.partial_cmp(&b.time).unwrap());
    let mut r = m.req.clone();
    r.waypoints = wps;
    r
}

/// Known answer B: the cost with the free joints fixed at `q` is an exact
/// quadratic `J(q) = c + g.q + q^T H q / 2`. The test recovers `g` and `H`
/// from the planner's fixed-joint answers (central differences, exact for a
/// quadratic up to rounding), minimises it densely (`H q = -g`), and
/// compares the free-joint plan with that minimiser: cost to 1e-8
/// relative, joint positions to 1e-6 m.
#[test]
fn free_joints_match_the_dense_reference() {
    for m in mixed_cases() {
        let free = ok(&m.req);
        planner_check::assert_certified(&free, &m.req);
        let nq = 3 * m.free.len();
        let cost = |q: &DVector<f64>| ok(&fixed_at(&m, q)).report.cost;
        // a base point: the straight line's joints would do; zeros are fine
        let q0 = DVector::<f64>::zeros(nq);
        let h = 1.0;
        let e = |i: usize| {
            let mut v = DVector::<f64>::zeros(nq);
            v[i] = h;
            v
        };
        let j0 = cost(&q0);
        let jp: Vec<f64> = (0..nq).map(|i| cost(&(&q0 + e(i)))).collect();
        let jm: Vec<f64> = (0..nq).map(|i| cost(&(&q0 - e(i)))).collect();
        let mut hess = DMatrix::<f64>::zeros(nq, nq);
        let mut grad = DVector::<f64>::zeros(nq);
        for i in 0..nq {
            grad[i] = (jp[i] - jm[i]) / (2.0 * h);
            hess[(i, i)] = (jp[i] + jm[i] - 2.0 * j0) / (h * h);
            for j in 0..i {
                let jij = cost(&(&q0 + e(i) + e(j)));
                let v = (jij - jp[i] - jp[j] + j0) / (h * h);
                hess[(i, j)] = v;
                hess[(j, i)] = v;
            }
        }
        let qstar = hess
            .clone()
            .cholesky()
            .unwrap_or_else(|| panic!("{}: Hessian not positive definite", m.name))
            .solve(&(-&grad));
        let reference = ok(&fixed_at(&m, &qstar));
        assert!(
            rel(free.report.cost, reference.report.cost) < 1e-8,
            "{}: free {} vs reference {}",
            m.name,
            free.report.cost,
            reference.report.cost
        );
        // the dense minimum is the least cost over the joints: never above
        // the base point's
        assert!(reference.report.cost <= j0 * (1.0 + 1e-12), "{}", m.name);
        let times = joint_times(&m.req.durations);
        let mut worst = 0.0_f64;
        for (f, &j) in m.free.iter().enumerate() {
            let want = V3::new(qstar[3 * f], qstar[3 * f + 1], qstar[3 * f + 2]);
            let got = free.trajectory.position(times[j]);
            // the segment ends meet there (position continuity)
            let end = free.trajectory.segments()[j - 1].eval_local(m.req.durations[j - 1])[0];
            let start = free.trajectory.segments()[j].eval_local(0.0)[0];
            assert!((end - start).norm() < 1e-9, "{}: joint {j} torn", m.name);
            assert!(
                (got - want).norm() < 1e-6,
                "{}: joint {j} at {got:?}, reference {want:?}",
                m.name
            );
            worst = worst.max((got - want).norm());
        }
        eprintln!(
            "{}: cost {:.3e} relative, joints within {worst:.3e} m",
            m.name,
            rel(free.report.cost, reference.report.cost)
        );
    }
}

fn ball_request(durations: Vec<f64>) -> PlanRequest {
    let mut r = PlanRequest::rest_to_rest(V3::zeros(), V3::new(4.0, 0.0, 0.0));
    r.durations = durations;
    r.obstacles = vec![Obstacle {
        shape: Shape::Sphere {
            center: V3::new(2.0, 0.05, 0.0),
            radius: 0.5,
        },
        name: "ball".into(),
    }];
    r
}

/// A ball on the straight line: one degree-7 rest-to-rest segment has no
/// freedom (INFEASIBLE); three segments with two free joints go around it,
/// certified.
#[test]
fn free_joints_give_the_freedom_to_avoid_an_obstacle() {
    match plan(&ball_request(vec![6.0])).unwrap() {
        PlanOutcome::Infeasible { reason, .. } => {
            assert!(reason.contains("no freedom"), "{reason}")
        }
        o => panic!("expected INFEASIBLE, got {o:?}"),
    }
    let req = ball_request(vec![2.0, 2.0, 2.0]);
    let p = ok(&req);
    planner_check::assert_certified(&p, &req);
    assert_eq!(p.trajectory.segments().len(), 3);
    eprintln!(
        "ball: cost {:.6}, {} iterations, clearance {:?}",
        p.report.cost, p.report.iterations, p.report.certificate.clearances
    );
}

/// Limits on free-joint plans: horizontal and vertical speed,
/// acceleration and heading rate, through the constrained loop, certified.
#[test]
fn free_joints_under_limits() {
    let mut req = PlanRequest::rest_to_rest(V3::zeros(), V3::new(4.0, 0.0, 0.0));
    req.options.degree = 9;
    req.durations = vec![2.0, 2.0, 2.0, 2.0];
    req.waypoints = vec![Waypoint {
        position: V3::new(2.0, 2.0, 0.5),
        time: Some(3.0),
    }];
    let free = ok(&req);
    let c = &free.report.certificate;
    let (vh, psi) = (
        0.9 * c.max_horizontal_speed.value,
        0.8 * c.max_heading_rate.value,
    );
    req.limits.max_horizontal_speed = Some(vh);
    req.limits.max_heading_rate = Some(psi);
    req.limits.max_vertical_speed = Some(0.9 * c.max_vertical_speed.value);
    req.limits.max_acceleration = Some(c.max_acceleration.value);
    let p = ok(&req);
    planner_check::assert_certified(&p, &req);
    let c = &p.report.certificate;
    assert!(c.max_horizontal_speed.value <= vh && c.max_heading_rate.value <= psi);
    assert!(p.report.cost >= free.report.cost);
    eprintln!(
        "limits: cost {:.6} (free {:.6}), {} iterations",
        p.report.cost, free.report.cost, p.report.iterations
    );
}

/// Durations without waypoints are free joints: still refused when
/// untimed waypoints outnumber the interior joints, and when a timed
/// waypoint falls on a joint that already has a position.
#[test]
fn the_layout_errors_that_remain() {
    let mut r = PlanRequest::rest_to_rest(V3::zeros(), V3::new(1.0, 0.0, 0.0));
    r.durations = vec![1.0, 1.0];
    let w = |t: Option<f64>| Waypoint {
        position: V3::new(0.5, 0.2, 0.0),
        time: t,
    };
    r.waypoints = vec![w(None), w(None)];
    let e = plan(&r).unwrap_err();
    assert_eq!(e.field, "segment_durations_s", "{e}");
    r.waypoints = vec![w(None), w(Some(1.0))];
    let e = plan(&r).unwrap_err();
    assert_eq!(e.field, "waypoints[1].time_s", "{e}");
    assert!(e.to_string().contains("already has a position"), "{e}");
    // a timed waypoint past a free joint is fine now
    r.waypoints = vec![w(Some(1.5))];
    ok(&r);
}

/// Over the RPC: three durations and no waypoints are OK (two free joints),
/// formerly INVALID_ARGUMENT.
#[tokio::test]
async fn durations_without_waypoints_over_grpc() {
    let t = util::spawn_server().await;
    let mut c = t.planning().await;
    let req = pb::PlanTrajectoryRequest {
        start: Some(pb::BoundaryState {
            position_m: Some(v3(0.0, 0.0, 0.0)),
            ..Default::default()
        }),
        goal: Some(pb::BoundaryState {
            position_m: Some(v3(3.0, 1.0, 0.0)),
            ..Default::default()
        }),
        segment_durations_s: vec![1.0, 2.0, 1.5],
        ..Default::default()
    };
    let resp = c.plan_trajectory(req.clone()).await.unwrap().into_inner();
    assert_eq!(resp.status, pb::PlanStatus::Ok as i32, "{}", resp.reason);
    let tr = fwav::api::convert::trajectory_from_pb(resp.trajectory.as_ref().unwrap()).unwrap();
    assert_eq!(tr.segments().len(), 3);
    let core = fwav::api::convert::planning::request_from_pb(&req).unwrap();
    let d = planner_check::assert_keeps_everything(&tr, &core);
    let claimed = planner_check::Claimed::of_pb(resp.report.as_ref().unwrap());
    planner_check::assert_sound(&claimed, &d, &tr, &core);
    t.server.shutdown().await.unwrap();
}
