//! Independent dense verification of planned trajectories, written apart
//! from the planner's certificate code: >= 10,000 samples per segment of
//! speeds, acceleration, heading rate and clearances, plus the equalities.

use fwav::planner::{Plan, PlanRequest, Shape};
use fwav::trajectory::Trajectory;
use nalgebra::Vector3;

pub const SAMPLES: usize = 10_000;

/// Worst values found by dense sampling.
#[derive(Debug, Default, Clone)]
pub struct Dense {
    pub max_vh: f64,
    pub max_vv: f64,
    pub max_acc: f64,
    pub max_psi_dot: f64,
    pub min_clearance: Vec<f64>,
}

/// Signed distance, implemented independently of `fwav::planner::geometry`
/// (for polyhedra: `max_j n_j.p - o_j`, exact in sign, a lower bound of the
/// distance outside).
pub fn sd(shape: &Shape, p: &Vector3<f64>) -> f64 {
    match shape {
        Shape::Sphere { center, radius } => (p - center).norm() - radius,
        Shape::Cylinder {
            point,
            axis,
            radius,
            length,
        } => {
            let d = p - point;
            let a = d.dot(axis);
            let r = (d - axis * a).norm() - radius;
            match length {
                None => r,
                Some(l) => {
                    let h = a.abs() - l / 2.0;
                    if r <= 0.0 && h <= 0.0 {
                        r.max(h)
                    } else {
                        (r.max(0.0).powi(2) + h.max(0.0).powi(2)).sqrt()
                    }
                }
            }
        }
        Shape::Box { min, max } => {
            let mut out = 0.0_f64;
            let mut inside = f64::NEG_INFINITY;
            for k in 0..3 {
                let q = (min[k] - p[k]).max(p[k] - max[k]);
                out += q.max(0.0).powi(2);
                inside = inside.max(q);
            }
            if inside > 0.0 { out.sqrt() } else { inside }
        }
        Shape::Polyhedron { normals, offsets } => normals
            .iter()
            .zip(offsets)
            .map(|(n, o)| n.dot(p) - o)
            .fold(f64::NEG_INFINITY, f64::max),
    }
}

/// Position, velocity and acceleration of one axis at local time `t`, by
/// a Horner loop over the ascending-power coefficients (no allocation,
/// independent of `fwav::trajectory::poly`).
#[inline]
fn pva(c: &[f64], t: f64) -> (f64, f64, f64) {
    let (mut p, mut v, mut a) = (0.0, 0.0, 0.0);
    for &cj in c.iter().rev() {
        a = a * t + 2.0 * v;
        v = v * t + p;
        p = p * t + cj;
    }
    (p, v, a)
}

/// Dense sampling of the segments `segs` (>= `SAMPLES` + 1 points each;
/// the heading rate also 2,001 points around its largest sample).
fn dense_range(segs: &[fwav::trajectory::Segment], req: &PlanRequest) -> Dense {
    let thr = req.limits.heading_rate_min_speed;
    let mut d = Dense {
        min_clearance: vec![f64::INFINITY; req.obstacles.len()],
        ..Default::default()
    };
    let psi_at = |seg: &fwav::trajectory::Segment, t: f64| {
        let [cx, cy, _] = &seg.coeffs;
        let (_, vx, ax) = pva(cx, t);
        let (_, vy, ay) = pva(cy, t);
        let vh = (vx * vx + vy * vy).sqrt();
        (vh > thr).then(|| ((vx * ay - vy * ax) / (vh * vh)).abs())
    };
    for seg in segs {
        let [cx, cy, cz] = &seg.coeffs;
        // this segment's largest heading-rate sample and its index
        let mut psi_best = (f64::NEG_INFINITY, 0usize);
        for i in 0..=SAMPLES {
            let t = seg.duration * i as f64 / SAMPLES as f64;
            let (px, vx, ax) = pva(cx, t);
            let (py, vy, ay) = pva(cy, t);
            let (pz, vz, az) = pva(cz, t);
            let vh = (vx * vx + vy * vy).sqrt();
            d.max_vh = d.max_vh.max(vh);
            d.max_vv = d.max_vv.max(vz.abs());
            d.max_acc = d.max_acc.max((ax * ax + ay * ay + az * az).sqrt());
            if vh > thr {
                let psi = ((vx * ay - vy * ax) / (vh * vh)).abs();
                d.max_psi_dot = d.max_psi_dot.max(psi);
                if psi > psi_best.0 {
                    psi_best = (psi, i);
                }
            }
            if !req.obstacles.is_empty() {
                let p = Vector3::new(px, py, pz);
                for (k, o) in req.obstacles.iter().enumerate() {
                    d.min_clearance[k] = d.min_clearance[k].min(sd(&o.shape, &p));
                }
            }
        }
        // The heading rate can peak sharply (speed just above the
        // threshold): 2,000 more samples between the neighbours of this
        // segment's largest sample, when it is within 1% of the maximum.
        if psi_best.0 >= 0.99 * d.max_psi_dot {
            let step = seg.duration / SAMPLES as f64;
            let t0 = step * psi_best.1.saturating_sub(1) as f64;
            for j in 0..=2000 {
                let t = (t0 + 2.0 * step * j as f64 / 2000.0).min(seg.duration);
                if let Some(psi) = psi_at(seg, t) {
                    d.max_psi_dot = d.max_psi_dot.max(psi);
                }
            }
        }
    }
    d
}

/// Worst values over `SAMPLES` + 1 samples of every segment, on two
/// threads (each takes half of the segments).
pub fn dense(tr: &Trajectory, req: &PlanRequest) -> Dense {
    let segs = tr.segments();
    if segs.len() < 8 {
        return dense_range(segs, req);
    }
    let (a, b) = segs.split_at(segs.len() / 2);
    let (da, db) = std::thread::scope(|s| {
        let h = s.spawn(|| dense_range(b, req));
        let da = dense_range(a, req);
        (da, h.join().expect("dense check thread"))
    });
    Dense {
        max_vh: da.max_vh.max(db.max_vh),
        max_vv: da.max_vv.max(db.max_vv),
        max_acc: da.max_acc.max(db.max_acc),
        max_psi_dot: da.max_psi_dot.max(db.max_psi_dot),
        min_clearance: da
            .min_clearance
            .iter()
            .zip(&db.min_clearance)
            .map(|(x, y)| x.min(*y))
            .collect(),
    }
}

/// Asserts that the trajectory keeps every limit and clearance of `req`
/// at the dense samples and meets the boundary conditions.
pub fn assert_keeps_everything(tr: &Trajectory, req: &PlanRequest) -> Dense {
    let d = dense(tr, req);
    let l = &req.limits;
    let ok = |v: f64, lim: Option<f64>| lim.is_none_or(|lim| v <= lim * (1.0 + 1e-9));
    assert!(
        ok(d.max_vh, l.max_horizontal_speed),
        "horizontal speed {} > {:?}",
        d.max_vh,
        l.max_horizontal_speed
    );
    assert!(
        ok(d.max_vv, l.max_vertical_speed),
        "vertical speed {} > {:?}",
        d.max_vv,
        l.max_vertical_speed
    );
    assert!(
        ok(d.max_acc, l.max_acceleration),
        "acceleration {} > {:?}",
        d.max_acc,
        l.max_acceleration
    );
    assert!(
        ok(d.max_psi_dot, l.max_heading_rate),
        "heading rate {} > {:?}",
        d.max_psi_dot,
        l.max_heading_rate
    );
    for (k, c) in d.min_clearance.iter().enumerate() {
        assert!(
            *c >= req.options.safety_margin - 1e-9,
            "obstacle {k}: clearance {c} < margin {}",
            req.options.safety_margin
        );
    }
    let s0 = tr.eval(0.0);
    let s1 = tr.eval(tr.duration());
    assert!(
        (s0.position - req.start.position).norm() < 1e-7,
        "start {:?}",
        s0.position
    );
    assert!(
        (s1.position - req.goal.position).norm() < 1e-7,
        "goal {:?}",
        s1.position
    );
    for (b, s) in [(&req.start, &s0), (&req.goal, &s1)] {
        for (want, got) in b
            .derivatives()
            .iter()
            .zip([s.velocity, s.acceleration, s.jerk])
        {
            if let Some(w) = want {
                assert!(
                    (w - got).norm() < 1e-6 * (1.0 + w.norm()),
                    "boundary derivative {w:?} vs {got:?}"
                );
            }
        }
    }
    for k in 0..=req.options.continuity {
        let jump = tr.max_joint_discontinuity(k);
        assert!(jump < 1e-6, "derivative {k} jumps by {jump} at a joint");
    }
    for w in &req.waypoints {
        if let Some(t) = w.time {
            assert!(
                (tr.position(t) - w.position).norm() < 1e-7,
                "timed waypoint {w:?}"
            );
        } else {
            let best = (0..=tr.segments().len())
                .map(|i| {
                    let t = if i < tr.segments().len() {
                        tr.segment_starts()[i]
                    } else {
                        tr.duration()
                    };
                    (tr.position(t) - w.position).norm()
                })
                .fold(f64::INFINITY, f64::min);
            assert!(best < 1e-7, "joint waypoint {w:?} missed by {best}");
        }
    }
    d
}

/// Snap energy (sum over axes of int snap^2), by exact polynomial integration.
pub fn snap_energy(tr: &Trajectory) -> f64 {
    energy(tr, 4)
}

/// Sum over axes of int (d^r/dt^r)^2 dt, exact.
pub fn energy(tr: &Trajectory, r: usize) -> f64 {
    let mut e = 0.0;
    for seg in tr.segments() {
        for c in &seg.coeffs {
            let mut d = c.clone();
            for _ in 0..r {
                d = d
                    .iter()
                    .enumerate()
                    .skip(1)
                    .map(|(k, v)| v * k as f64)
                    .collect();
            }
            for (i, a) in d.iter().enumerate() {
                for (j, b) in d.iter().enumerate() {
                    e += a * b * seg.duration.powi((i + j + 1) as i32) / (i + j + 1) as f64;
                }
            }
        }
    }
    e
}

/// What a plan claims about itself, from the core [`Plan`] or from the
/// wire report, so the same soundness check covers both.
#[derive(Debug, Clone)]
pub struct Claimed {
    pub max_vh: f64,
    pub max_vv: f64,
    pub max_acc: f64,
    pub max_psi_dot: f64,
    /// Where each maximum is attained, (segment index, global time in s),
    /// in the order horizontal speed, vertical speed, acceleration,
    /// heading rate; known for core plans, not on the wire.
    pub at: Option<[(usize, f64); 4]>,
    /// Per obstacle, in request order: (reported minimum, rigorous lower
    /// bound, time of the minimum in s).
    pub clearances: Vec<(f64, f64, f64)>,
}

impl Claimed {
    pub fn of(plan: &Plan) -> Claimed {
        let c = &plan.report.certificate;
        Claimed {
            max_vh: c.max_horizontal_speed.value,
            max_vv: c.max_vertical_speed.value,
            max_acc: c.max_acceleration.value,
            max_psi_dot: c.max_heading_rate.value,
            at: Some(
                [
                    c.max_horizontal_speed,
                    c.max_vertical_speed,
                    c.max_acceleration,
                    c.max_heading_rate,
                ]
                .map(|e| (e.segment, e.time)),
            ),
            clearances: c
                .clearances
                .iter()
                .map(|c| (c.min_clearance, c.lower_bound, c.time))
                .collect(),
        }
    }

    pub fn of_pb(r: &fwav::api::pb::PlanReport) -> Claimed {
        Claimed {
            max_vh: r.max_horizontal_speed_m_per_s,
            max_vv: r.max_vertical_speed_m_per_s,
            max_acc: r.max_acceleration_m_per_s2,
            max_psi_dot: r.max_heading_rate_rad_per_s,
            at: None,
            clearances: r
                .clearances
                .iter()
                .map(|c| (c.min_clearance_m, c.lower_bound_m, c.time_s))
                .collect(),
        }
    }
}

/// Horizontal speed, vertical speed, acceleration norm and heading rate
/// (0 at or below `thr` m/s of horizontal speed) of segment `seg` at
/// global time `t`, in the units of the certificate.
fn quantities_at(tr: &Trajectory, seg: usize, t: f64, thr: f64) -> [f64; 4] {
    let segs = tr.segments();
    let start = tr.segment_starts()[seg];
    let s = &segs[seg];
    let u = (t - start).clamp(0.0, s.duration);
    let [cx, cy, cz] = &s.coeffs;
    let (_, vx, ax) = pva(cx, u);
    let (_, vy, ay) = pva(cy, u);
    let (_, vz, az) = pva(cz, u);
    let vh = (vx * vx + vy * vy).sqrt();
    let psi_dot = if vh > thr {
        ((vx * ay - vy * ax) / (vh * vh)).abs()
    } else {
        0.0
    };
    [vh, vz.abs(), (ax * ax + ay * ay + az * az).sqrt(), psi_dot]
}

/// Asserts that a certificate is sound and tight against the dense samples
/// `d` of `tr`:
/// - each certified maximum (horizontal and vertical speed, acceleration,
///   heading rate) is at least the sampled maximum (to 1e-9 relative);
/// - it is attained: where the claim says where (core plans), the value
///   there, evaluated here, equals it to 1e-9 relative; on the wire (no
///   times) it is at most 1e-4 relative above the sampled maximum (10,000
///   samples per segment miss a sharp heading-rate peak at low speed by
///   about 2e-6 relative, seen on the examples);
/// - per obstacle: the rigorous lower bound is at most the reported
///   minimum; the reported minimum is the distance at its reported time;
///   for spheres, cylinders and boxes (whose distance [`sd`] computes
///   exactly) the lower bound is at most the sampled minimum and the
///   reported minimum at most the sampled one (to 1e-9): it is a true
///   minimum, not only a bound. For polyhedra [`sd`] is itself only a lower
///   bound outside, so only the first two are checked.
pub fn assert_sound(claimed: &Claimed, d: &Dense, tr: &Trajectory, req: &PlanRequest) {
    let thr = req.limits.heading_rate_min_speed;
    for (q, (name, sampled, certified)) in [
        ("horizontal speed", d.max_vh, claimed.max_vh),
        ("vertical speed", d.max_vv, claimed.max_vv),
        ("acceleration", d.max_acc, claimed.max_acc),
        ("heading rate", d.max_psi_dot, claimed.max_psi_dot),
    ]
    .into_iter()
    .enumerate()
    {
        assert!(
            sampled <= certified * (1.0 + 1e-9) + 1e-12,
            "certificate unsound: sampled {name} {sampled} > certified {certified}"
        );
        match claimed.at {
            Some(at) => {
                let (seg, t) = at[q];
                let there = quantities_at(tr, seg, t, thr)[q];
                assert!(
                    (there - certified).abs() <= 1e-9 * certified.abs() + 1e-12,
                    "certificate not attained: certified {name} {certified}, {there} at t = {t} (segment {seg})"
                );
            }
            None => assert!(
                certified <= sampled * (1.0 + 1e-4) + 1e-9,
                "certificate not tight: certified {name} {certified} > sampled {sampled}"
            ),
        }
    }
    assert_eq!(
        claimed.clearances.len(),
        req.obstacles.len(),
        "one clearance per obstacle"
    );
    for (k, ((min, lower, time), o)) in claimed.clearances.iter().zip(&req.obstacles).enumerate() {
        assert!(
            lower <= min,
            "obstacle {k}: lower bound {lower} > reported minimum {min}"
        );
        let at = sd(&o.shape, &tr.position(*time));
        let exact = !matches!(o.shape, Shape::Polyhedron { .. });
        if exact {
            assert!(
                (at - min).abs() <= 1e-9 * (1.0 + min.abs()),
                "obstacle {k}: reported minimum {min} but the distance at t = {time} is {at}"
            );
            let sampled = d.min_clearance[k];
            assert!(
                *lower <= sampled + 1e-9,
                "obstacle {k}: lower bound {lower} > sampled minimum {sampled}"
            );
            assert!(
                *min <= sampled + 1e-9,
                "obstacle {k}: reported minimum {min} > sampled minimum {sampled}"
            );
        } else {
            assert!(
                at <= min + 1e-9 * (1.0 + min.abs()),
                "obstacle {k}: reported minimum {min} below the sampled bound {at} at t = {time}"
            );
        }
    }
}

/// [`assert_keeps_everything`], and that the plan's certificate is sound
/// ([`assert_sound`]).
pub fn assert_certified(plan: &Plan, req: &PlanRequest) -> Dense {
    let d = assert_keeps_everything(&plan.trajectory, req);
    assert_sound(&Claimed::of(plan), &d, &plan.trajectory, req);
    d
}

/// Harness, not referee (the one function here that calls the planner):
/// plans `req` and returns its OK plan after [`assert_certified`]; panics
/// naming `name` on any other outcome.
pub fn certified_plan(name: &str, req: &PlanRequest) -> Plan {
    match fwav::planner::plan(req).unwrap() {
        fwav::planner::PlanOutcome::Ok(p) => {
            assert_certified(&p, req);
            p
        }
        o => panic!("{name}: expected OK, got {o:#?}"),
    }
}
