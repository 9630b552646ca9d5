//! EvaluateFlatness's and StreamFlatness's messages: the request's
//! sampling and heading options ([`sampling_from_pb`], [`options_from_pb`]),
//! and a [`FlatnessEvaluation`] on the wire: samples ([`sample_to_pb`]),
//! the [`Feasibility`] summary ([`feasibility_to_pb`], [`status_to_pb`]),
//! the unary answer ([`response_to_pb`]) and the stream's last message
//! ([`summary_to_pb`]).

use crate::api::pb;
use crate::error::InvalidInput;
use crate::flatness::{
    self, Feasibility, FeasibilityKind, FlatnessEvaluation, FlatnessOptions, FlatnessSample,
    Sampling,
};

/// The required `sampling` of an EvaluateFlatnessRequest (values are
/// checked by [`Sampling::resolve`]).
pub fn sampling_from_pb(s: Option<&pb::Sampling>) -> Result<Sampling, InvalidInput> {
    let s = s.ok_or_else(|| InvalidInput::new("sampling", "is required (with rate_hz > 0)"))?;
    Ok(Sampling {
        rate_hz: s.rate_hz,
        start_s: s.start_s,
        end_s: s.end_s,
    })
}

/// The heading options of an EvaluateFlatnessRequest, defaults for absent
/// fields (values are checked by [`FlatnessOptions::validate`]).
pub fn options_from_pb(req: &pb::EvaluateFlatnessRequest) -> FlatnessOptions {
    FlatnessOptions {
        initial_heading_rad: req.initial_heading_rad.unwrap_or(0.0),
        heading_hold_speed_m_per_s: req
            .heading_hold_speed_m_per_s
            .unwrap_or(flatness::DEFAULT_HEADING_HOLD_SPEED_MPS),
    }
}

/// One core sample on the wire.
pub fn sample_to_pb(s: &FlatnessSample) -> pb::FlatnessSample {
    let v = super::vec3_to_pb;
    pb::FlatnessSample {
        time_s: s.flat.time,
        position_m: Some(v(&s.flat.position)),
        velocity_m_per_s: Some(v(&s.flat.velocity)),
        acceleration_m_per_s2: Some(v(&s.flat.acceleration)),
        jerk_m_per_s3: Some(v(&s.flat.jerk)),
        snap_m_per_s4: Some(v(&s.flat.snap)),
        vertical_velocity_m_per_s: Some(v(&s.vertical_velocity)),
        vertical_acceleration_m_per_s2: Some(v(&s.vertical_acceleration)),
        heading_rad: s.heading_rad,
        heading_rate_rad_per_s: s.heading_rate_rad_per_s,
        heading_acceleration_rad_per_s2: s.heading_acceleration_rad_per_s2,
        heading_held: s.heading_held,
        reduced_attitude: Some(v(&s.reduced_attitude)),
        attitude: Some(super::quat_to_pb(&s.attitude)),
        angular_velocity_rad_per_s: Some(v(&s.angular_velocity)),
        angular_acceleration_rad_per_s2: Some(v(&s.angular_acceleration)),
        thrust_n: s.thrust_n,
        flap_frequency_hz: s.flap_frequency_hz,
        rudder_rad: s.rudder_rad,
        elevator_rad: s.elevator_rad,
    }
}

/// The wire enum of a feasibility kind.
pub fn kind_to_pb(k: FeasibilityKind) -> pb::FeasibilityKind {
    match k {
        FeasibilityKind::FlapFrequencyLow => pb::FeasibilityKind::FlapFrequencyLow,
        FeasibilityKind::FlapFrequencyHigh => pb::FeasibilityKind::FlapFrequencyHigh,
        FeasibilityKind::Rudder => pb::FeasibilityKind::Rudder,
        FeasibilityKind::Elevator => pb::FeasibilityKind::Elevator,
        FeasibilityKind::NonPositiveThrust => pb::FeasibilityKind::NonPositiveThrust,
    }
}

/// A feasibility summary on the wire.
pub fn feasibility_to_pb(f: &Feasibility) -> pb::FeasibilitySummary {
    use pb::feasibility_interval::MaxExcessAmount as E;
    pb::FeasibilitySummary {
        intervals: f
            .intervals
            .iter()
            .map(|i| pb::FeasibilityInterval {
                kind: kind_to_pb(i.kind) as i32,
                start_s: i.start_s,
                end_s: i.end_s,
                // infinite in the core where a surface has no authority
                max_excess_amount: Some(if !i.max_excess.is_finite() {
                    E::NoTorqueAuthority(true)
                } else {
                    match i.kind {
                        FeasibilityKind::FlapFrequencyLow | FeasibilityKind::FlapFrequencyHigh => {
                            E::MaxExcessHz(i.max_excess)
                        }
                        FeasibilityKind::Rudder | FeasibilityKind::Elevator => {
                            E::MaxExcessRad(i.max_excess)
                        }
                        FeasibilityKind::NonPositiveThrust => E::MaxExcessN(i.max_excess),
                    }
                }),
                max_excess_time_s: i.max_excess_time_s,
            })
            .collect(),
        max_heading_rate_rad_per_s: f.max_heading_rate_rad_per_s,
        min_flap_frequency_hz: f.min_flap_frequency_hz,
        max_flap_frequency_hz: f.max_flap_frequency_hz,
        max_abs_rudder_rad: f.max_abs_rudder_rad,
        max_abs_elevator_rad: f.max_abs_elevator_rad,
    }
}

/// The outcome of a feasibility summary on the wire: status and reason
/// (the first interval, in words).
pub fn status_to_pb(f: &Feasibility) -> (pb::FlatnessStatus, String) {
    if f.feasible {
        return (pb::FlatnessStatus::Feasible, String::new());
    }
    let reason = match f.intervals.first() {
        Some(i) => format!(
            "{} from {:.3} s to {:.3} s (and {} more interval(s))",
            kind_to_pb(i.kind).as_str_name(),
            i.start_s,
            i.end_s,
            f.intervals.len() - 1
        ),
        None => "an input leaves its range".to_owned(),
    };
    (pb::FlatnessStatus::Infeasible, reason)
}

/// The summary of an evaluation on the wire (StreamFlatness's last
/// message; also `fwav flatness --format summary`).
pub fn summary_to_pb(e: &FlatnessEvaluation) -> pb::FlatnessSummary {
    let (status, reason) = status_to_pb(&e.feasibility);
    pb::FlatnessSummary {
        status: status as i32,
        reason,
        feasibility: Some(feasibility_to_pb(&e.feasibility)),
        sample_count: e.samples.len() as u64,
    }
}

/// A whole evaluation on the wire.
pub fn response_to_pb(e: &FlatnessEvaluation) -> pb::EvaluateFlatnessResponse {
    let (status, reason) = status_to_pb(&e.feasibility);
    pb::EvaluateFlatnessResponse {
        samples: e.samples.iter().map(sample_to_pb).collect(),
        feasibility: Some(feasibility_to_pb(&e.feasibility)),
        status: status as i32,
        reason,
    }
}
