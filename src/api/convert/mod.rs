//! Every conversion between the wire types ([`pb`]) and the core types:
//! this module holds the ones several services share (vectors,
//! quaternions, [`Trajectory`], [`VehicleParams`], controller [`Gains`],
//! the origin policy, the tracking report), and one submodule per service
//! holds that service's own messages ([`planning`], [`flatness`],
//! [`simulation`], [`control`], [`evaluation`], [`info`]). The service
//! files (`crate::api::planning`, ...) hold only the handlers.
//!
//! Conversions translate shapes: a missing required message or an unknown
//! enum number is refused here; value checks are the core's (its
//! validators already name the request's own field paths). Every
//! `*_from_pb` reports bad input as [`InvalidInput`] naming the field in
//! proto field names, relative to the message converted (callers prefix it
//! with [`InvalidInput::within`]).

pub mod control;
pub mod evaluation;
pub mod flatness;
pub mod fleet;
pub mod info;
pub mod planning;
pub mod simulation;

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use super::pb;
use crate::control::{GainPreset, Gains, GammaYLaw};
use crate::error::InvalidInput;
use crate::metrics::{ErrorStats, TrackingReport};
use crate::trajectory::{Segment, Trajectory};
use crate::vehicle::VehicleParams;

/// Overwrites `dst` with `src` when the optional wire field is present.
fn opt(dst: &mut f64, src: Option<f64>) {
    if let Some(v) = src {
        *dst = v;
    }
}

/// A required, finite 3-vector.
pub fn vec3_from_pb(field: &str, v: Option<&pb::Vector3>) -> Result<Vector3<f64>, InvalidInput> {
    match v {
        None => Err(InvalidInput::new(field, "is required")),
        Some(v) => finite_vec3(field, v),
    }
}

/// An optional 3-vector: `None` when absent, finite when present.
pub fn opt_vec3_from_pb(
    field: &str,
    v: Option<&pb::Vector3>,
) -> Result<Option<Vector3<f64>>, InvalidInput> {
    v.map(|v| finite_vec3(field, v)).transpose()
}

fn finite_vec3(field: &str, v: &pb::Vector3) -> Result<Vector3<f64>, InvalidInput> {
    for (name, c) in [("x", v.x), ("y", v.y), ("z", v.z)] {
        if !c.is_finite() {
            return Err(InvalidInput::new(
                format!("{field}.{name}"),
                format!("must be finite, got {c}"),
            ));
        }
    }
    Ok(Vector3::new(v.x, v.y, v.z))
}

/// A core vector on the wire.
pub fn vec3_to_pb(v: &Vector3<f64>) -> pb::Vector3 {
    pb::Vector3 {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

/// A required attitude quaternion, normalised. Refused when absent,
/// non-finite, or when its norm is further than `tolerance` from 1.
pub fn quat_from_pb(
    field: &str,
    q: Option<&pb::Quaternion>,
    tolerance: f64,
) -> Result<UnitQuaternion<f64>, InvalidInput> {
    let q = q.ok_or_else(|| InvalidInput::new(field, "is required"))?;
    for (name, c) in [("w", q.w), ("x", q.x), ("y", q.y), ("z", q.z)] {
        if !c.is_finite() {
            return Err(InvalidInput::new(
                format!("{field}.{name}"),
                format!("must be finite, got {c}"),
            ));
        }
    }
    let raw = Quaternion::new(q.w, q.x, q.y, q.z);
    let norm = raw.norm();
    if (norm - 1.0).abs() > tolerance {
        return Err(InvalidInput::new(
            field,
            format!("must be a unit quaternion (norm within {tolerance} of 1), got norm {norm}"),
        ));
    }
    Ok(UnitQuaternion::from_quaternion(raw))
}

/// A core attitude on the wire (scalar first).
pub fn quat_to_pb(q: &UnitQuaternion<f64>) -> pb::Quaternion {
    pb::Quaternion {
        w: q.w,
        x: q.i,
        y: q.j,
        z: q.k,
    }
}

/// A trajectory from the wire, validated (field paths like
/// `segments[2].duration_s`; prefix with `trajectory` at the call site).
/// An axis with no coefficients is the zero polynomial.
pub fn trajectory_from_pb(t: &pb::Trajectory) -> Result<Trajectory, InvalidInput> {
    Trajectory::new(
        t.segments
            .iter()
            .map(|s| Segment::new(s.duration_s, [s.x.clone(), s.y.clone(), s.z.clone()]))
            .collect(),
    )
}

/// A required trajectory field from the wire (`field` names it in errors).
pub fn required_trajectory(
    field: &str,
    t: Option<&pb::Trajectory>,
) -> Result<Trajectory, InvalidInput> {
    let t = t.ok_or_else(|| InvalidInput::new(field, "is required"))?;
    trajectory_from_pb(t).map_err(|e| e.within(field))
}

/// A core trajectory on the wire. Negative zeros (from sign flips of zero
/// coefficients in the solvers) go out as `0.0`, so JSON shows `0.0`, not
/// `-0.0`; every other value is passed bit for bit.
pub fn trajectory_to_pb(t: &Trajectory) -> pb::Trajectory {
    // x + 0.0 is x for every x except -0.0, which becomes +0.0 (IEEE 754).
    let wire = |c: &[f64]| c.iter().map(|v| v + 0.0).collect();
    pb::Trajectory {
        segments: t
            .segments()
            .iter()
            .map(|s| pb::PolynomialSegment {
                duration_s: s.duration,
                x: wire(&s.coeffs[0]),
                y: wire(&s.coeffs[1]),
                z: wire(&s.coeffs[2]),
            })
            .collect(),
    }
}

/// Vehicle parameters: the fields present in `v` override `base`; the result
/// is validated as a whole. Field paths are the proto names (prefix with
/// `vehicle` at the call site).
pub fn vehicle_from_pb(
    v: Option<&pb::VehicleParameters>,
    base: &VehicleParams,
) -> Result<VehicleParams, InvalidInput> {
    let mut p = base.clone();
    let Some(v) = v else { return Ok(p) };
    let scalar = |dst: &mut f64, src: Option<f64>| {
        if let Some(x) = src {
            *dst = x;
        }
    };
    let vector =
        |field: &str, dst: &mut [f64; 3], src: Option<&pb::Vector3>| -> Result<(), InvalidInput> {
            if let Some(x) = opt_vec3_from_pb(field, src)? {
                *dst = [x.x, x.y, x.z];
            }
            Ok(())
        };
    scalar(&mut p.mass_kg, v.mass_kg);
    scalar(&mut p.gravity_m_per_s2, v.gravity_m_per_s2);
    vector(
        "inertia_kg_m2",
        &mut p.inertia_kg_m2,
        v.inertia_kg_m2.as_ref(),
    )?;
    scalar(
        &mut p.thrust_coefficient_n_per_hz2,
        v.thrust_coefficient_n_per_hz2,
    );
    vector(
        "body_drag_n_s2_per_m2",
        &mut p.body_drag_n_s2_per_m2,
        v.body_drag_n_s2_per_m2.as_ref(),
    )?;
    vector(
        "vertical_drag_n_s2_per_m2",
        &mut p.vertical_drag_n_s2_per_m2,
        v.vertical_drag_n_s2_per_m2.as_ref(),
    )?;
    vector(
        "tail_velocity_torque_n_m_s2_per_m2_rad",
        &mut p.tail_velocity_torque_n_m_s2_per_m2_rad,
        v.tail_velocity_torque_n_m_s2_per_m2_rad.as_ref(),
    )?;
    vector(
        "tail_flap_torque_n_m_per_hz2_rad",
        &mut p.tail_flap_torque_n_m_per_hz2_rad,
        v.tail_flap_torque_n_m_per_hz2_rad.as_ref(),
    )?;
    scalar(
        &mut p.wind_vane_n_m_s2_per_m2_rad,
        v.wind_vane_n_m_s2_per_m2_rad,
    );
    vector(
        "rate_damping_n_m_s_per_rad",
        &mut p.rate_damping_n_m_s_per_rad,
        v.rate_damping_n_m_s_per_rad.as_ref(),
    )?;
    scalar(&mut p.flap_time_constant_s, v.flap_time_constant_s);
    scalar(&mut p.rudder_time_constant_s, v.rudder_time_constant_s);
    scalar(&mut p.elevator_time_constant_s, v.elevator_time_constant_s);
    scalar(&mut p.flap_frequency_min_hz, v.flap_frequency_min_hz);
    scalar(&mut p.flap_frequency_max_hz, v.flap_frequency_max_hz);
    scalar(&mut p.rudder_max_rad, v.rudder_max_rad);
    scalar(&mut p.elevator_max_rad, v.elevator_max_rad);
    p.validate_fields()?;
    Ok(p)
}

/// Vehicle parameters on the wire, every field set.
pub fn vehicle_to_pb(p: &VehicleParams) -> pb::VehicleParameters {
    let v = |a: &[f64; 3]| {
        Some(pb::Vector3 {
            x: a[0],
            y: a[1],
            z: a[2],
        })
    };
    pb::VehicleParameters {
        mass_kg: Some(p.mass_kg),
        gravity_m_per_s2: Some(p.gravity_m_per_s2),
        inertia_kg_m2: v(&p.inertia_kg_m2),
        thrust_coefficient_n_per_hz2: Some(p.thrust_coefficient_n_per_hz2),
        body_drag_n_s2_per_m2: v(&p.body_drag_n_s2_per_m2),
        vertical_drag_n_s2_per_m2: v(&p.vertical_drag_n_s2_per_m2),
        tail_velocity_torque_n_m_s2_per_m2_rad: v(&p.tail_velocity_torque_n_m_s2_per_m2_rad),
        tail_flap_torque_n_m_per_hz2_rad: v(&p.tail_flap_torque_n_m_per_hz2_rad),
        wind_vane_n_m_s2_per_m2_rad: Some(p.wind_vane_n_m_s2_per_m2_rad),
        rate_damping_n_m_s_per_rad: v(&p.rate_damping_n_m_s_per_rad),
        flap_time_constant_s: Some(p.flap_time_constant_s),
        rudder_time_constant_s: Some(p.rudder_time_constant_s),
        elevator_time_constant_s: Some(p.elevator_time_constant_s),
        flap_frequency_min_hz: Some(p.flap_frequency_min_hz),
        flap_frequency_max_hz: Some(p.flap_frequency_max_hz),
        rudder_max_rad: Some(p.rudder_max_rad),
        elevator_max_rad: Some(p.elevator_max_rad),
    }
}

/// The origin policy from the wire (unspecified: the current position, as
/// the paper flew); shared by TrackControl and SimulateFlight. The error
/// names `origin_policy` (callers prefix their own path).
pub fn origin_policy_from_pb(v: i32) -> Result<crate::control::OriginPolicy, InvalidInput> {
    use crate::control::OriginPolicy;
    match pb::OriginPolicy::try_from(v) {
        Ok(pb::OriginPolicy::Unspecified | pb::OriginPolicy::CurrentPosition) => {
            Ok(OriginPolicy::CurrentPosition)
        }
        Ok(pb::OriginPolicy::Absolute) => Ok(OriginPolicy::Absolute),
        Ok(pb::OriginPolicy::Fixed) => Err(InvalidInput::new(
            "origin_policy",
            "ORIGIN_POLICY_FIXED applies to EvaluateTracking only",
        )),
        Err(_) => Err(InvalidInput::new(
            "origin_policy",
            format!("unknown OriginPolicy {v}"),
        )),
    }
}

/// Controller gains from the wire: the preset's values overridden by the
/// fields present; validated (field paths relative to `ControllerGains`).
pub fn gains_from_pb(g: Option<&pb::ControllerGains>) -> Result<Gains, InvalidInput> {
    let Some(g) = g else {
        return Ok(Gains::preset(GainPreset::Paper));
    };
    let preset = match pb::GainPreset::try_from(g.preset) {
        Ok(pb::GainPreset::Unspecified | pb::GainPreset::Paper) => GainPreset::Paper,
        Ok(pb::GainPreset::Flown) => GainPreset::Flown,
        Err(_) => {
            return Err(InvalidInput::new(
                "preset",
                format!("unknown GainPreset {}", g.preset),
            ));
        }
    };
    let mut out = Gains::preset(preset);
    if let Some(v) = opt_vec3_from_pb("position_gain_per_s", g.position_gain_per_s.as_ref())? {
        out.position_gain = v;
    }
    if let Some(v) = opt_vec3_from_pb("velocity_gain_per_s", g.velocity_gain_per_s.as_ref())? {
        out.velocity_gain = v;
    }
    opt(
        &mut out.velocity_tanh_scale_per_m,
        g.velocity_tanh_scale_per_m,
    );
    opt(
        &mut out.acceleration_tanh_scale_per_m,
        g.acceleration_tanh_scale_per_m,
    );
    opt(&mut out.hysteresis_delta, g.hysteresis_delta);
    opt(&mut out.heading_gain, g.heading_gain_rad_per_s);
    opt(&mut out.heading_rate_gain, g.heading_rate_gain_per_s);
    opt(&mut out.gamma_bound_min, g.gamma_bound_min);
    opt(&mut out.gamma_bound_max, g.gamma_bound_max);
    match pb::GammaYLaw::try_from(g.gamma_y_law) {
        Ok(pb::GammaYLaw::Unspecified) => {}
        Ok(pb::GammaYLaw::Robust) => out.gamma_y_law = GammaYLaw::Robust,
        Ok(pb::GammaYLaw::HeadingError) => out.gamma_y_law = GammaYLaw::HeadingError,
        Err(_) => {
            return Err(InvalidInput::new(
                "gamma_y_law",
                format!("unknown GammaYLaw {}", g.gamma_y_law),
            ));
        }
    }
    opt(&mut out.gamma_y_max, g.gamma_y_max);
    opt(&mut out.gamma_x_min, g.gamma_x_min);
    opt(&mut out.gamma_x_max, g.gamma_x_max);
    opt(&mut out.rudder_gain, g.rudder_gain_rad);
    opt(&mut out.elevator_gain, g.elevator_gain_rad);
    opt(&mut out.rudder_rate_damping, g.rudder_rate_damping_s);
    opt(&mut out.elevator_rate_damping, g.elevator_rate_damping_s);
    opt(
        &mut out.filter_natural_frequency_rad_per_s,
        g.filter_natural_frequency_rad_per_s,
    );
    opt(&mut out.filter_damping, g.filter_damping_ratio);
    opt(
        &mut out.disturbance_observer_bandwidth_rad_per_s,
        g.disturbance_observer_bandwidth_rad_per_s,
    );
    opt(
        &mut out.disturbance_observer_limit_m_per_s2,
        g.disturbance_observer_limit_m_per_s2,
    );
    opt(&mut out.hover_velocity_gain, g.hover_velocity_gain_per_s);
    out.validate()?;
    Ok(out)
}

/// Controller gains on the wire, every wire field set (as `preset`; the
/// non-wire tuning fields of [`Gains`] are not part of the message).
pub fn gains_to_pb(g: &Gains, preset: GainPreset) -> pb::ControllerGains {
    pb::ControllerGains {
        preset: match preset {
            GainPreset::Paper => pb::GainPreset::Paper,
            GainPreset::Flown => pb::GainPreset::Flown,
        } as i32,
        position_gain_per_s: Some(vec3_to_pb(&g.position_gain)),
        velocity_gain_per_s: Some(vec3_to_pb(&g.velocity_gain)),
        velocity_tanh_scale_per_m: Some(g.velocity_tanh_scale_per_m),
        acceleration_tanh_scale_per_m: Some(g.acceleration_tanh_scale_per_m),
        hysteresis_delta: Some(g.hysteresis_delta),
        heading_gain_rad_per_s: Some(g.heading_gain),
        heading_rate_gain_per_s: Some(g.heading_rate_gain),
        gamma_bound_min: Some(g.gamma_bound_min),
        gamma_bound_max: Some(g.gamma_bound_max),
        gamma_y_law: match g.gamma_y_law {
            GammaYLaw::Robust => pb::GammaYLaw::Robust,
            GammaYLaw::HeadingError => pb::GammaYLaw::HeadingError,
        } as i32,
        gamma_y_max: Some(g.gamma_y_max),
        gamma_x_min: Some(g.gamma_x_min),
        gamma_x_max: Some(g.gamma_x_max),
        rudder_gain_rad: Some(g.rudder_gain),
        elevator_gain_rad: Some(g.elevator_gain),
        rudder_rate_damping_s: Some(g.rudder_rate_damping),
        elevator_rate_damping_s: Some(g.elevator_rate_damping),
        filter_natural_frequency_rad_per_s: Some(g.filter_natural_frequency_rad_per_s),
        filter_damping_ratio: Some(g.filter_damping),
        disturbance_observer_bandwidth_rad_per_s: Some(g.disturbance_observer_bandwidth_rad_per_s),
        disturbance_observer_limit_m_per_s2: Some(g.disturbance_observer_limit_m_per_s2),
        hover_velocity_gain_per_s: Some(g.hover_velocity_gain),
    }
}

/// One component's statistics on the wire.
pub fn error_stats_to_pb(s: &ErrorStats) -> pb::ErrorStats {
    pb::ErrorStats {
        max_m: s.max,
        rms_m: s.rms,
    }
}

/// A tracking report on the wire (`sample_count` saturates at `u32::MAX`).
pub fn tracking_report_to_pb(r: &TrackingReport) -> pb::TrackingReport {
    pb::TrackingReport {
        along_track: Some(error_stats_to_pb(&r.along_track)),
        cross_track: Some(error_stats_to_pb(&r.cross_track)),
        altitude: Some(error_stats_to_pb(&r.altitude)),
        position: Some(error_stats_to_pb(&r.position)),
        sample_count: u32::try_from(r.sample_count).unwrap_or(u32::MAX),
        duration_s: r.duration_s,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trajectory_round_trip_and_field_paths() {
        let pb_t = pb::Trajectory {
            segments: vec![pb::PolynomialSegment {
                duration_s: 2.0,
                x: vec![1.0, 2.0],
                y: vec![],
                z: vec![3.0],
            }],
        };
        let t = trajectory_from_pb(&pb_t).unwrap();
        assert_eq!(trajectory_to_pb(&t), pb_t);
        // negative zero goes out as +0.0; other values bit for bit
        let neg = pb::Trajectory {
            segments: vec![pb::PolynomialSegment {
                duration_s: 1.0,
                x: vec![-0.0, -1e-300, 0.1],
                y: vec![0.0],
                z: vec![-0.0],
            }],
        };
        let out = trajectory_to_pb(&trajectory_from_pb(&neg).unwrap());
        let seg = &out.segments[0];
        assert_eq!(seg.x[0].to_bits(), 0.0_f64.to_bits());
        assert_eq!(seg.x[1].to_bits(), (-1e-300_f64).to_bits());
        assert_eq!(seg.x[2].to_bits(), 0.1_f64.to_bits());
        assert_eq!(seg.z[0].to_bits(), 0.0_f64.to_bits());
        assert!(!serde_json::to_string(&out).unwrap().contains("-0.0"));
        let bad = pb::Trajectory {
            segments: vec![pb::PolynomialSegment {
                duration_s: -1.0,
                ..Default::default()
            }],
        };
        let e = required_trajectory("trajectory", Some(&bad)).unwrap_err();
        assert_eq!(e.field, "trajectory.segments[0].duration_s");
        assert_eq!(
            required_trajectory("trajectory", None).unwrap_err().field,
            "trajectory"
        );
    }

    #[test]
    fn vectors_and_quaternions_are_checked() {
        let e = vec3_from_pb(
            "p",
            Some(&pb::Vector3 {
                x: 0.0,
                y: f64::INFINITY,
                z: 0.0,
            }),
        )
        .unwrap_err();
        assert_eq!(e.field, "p.y");
        assert!(opt_vec3_from_pb("p", None).unwrap().is_none());
        let q = quat_from_pb(
            "q",
            Some(&pb::Quaternion {
                w: 1.001,
                x: 0.0,
                y: 0.0,
                z: 0.0,
            }),
            0.01,
        )
        .unwrap();
        assert!((q.w - 1.0).abs() < 1e-12);
        assert!(
            quat_from_pb(
                "q",
                Some(&pb::Quaternion {
                    w: 2.0,
                    ..Default::default()
                }),
                0.01
            )
            .is_err()
        );
    }

    #[test]
    fn vehicle_overrides_and_round_trip() {
        let base = VehicleParams::default();
        assert_eq!(
            vehicle_from_pb(Some(&vehicle_to_pb(&base)), &base).unwrap(),
            base
        );
        let over = pb::VehicleParameters {
            mass_kg: Some(0.05),
            ..Default::default()
        };
        assert_eq!(vehicle_from_pb(Some(&over), &base).unwrap().mass_kg, 0.05);
        let bad = pb::VehicleParameters {
            mass_kg: Some(-1.0),
            ..Default::default()
        };
        assert!(
            vehicle_from_pb(Some(&bad), &base)
                .unwrap_err()
                .field
                .contains("mass_kg")
        );
    }

    #[test]
    fn gains_take_the_preset_then_the_fields_present() {
        assert_eq!(
            gains_from_pb(None).unwrap(),
            Gains::preset(GainPreset::Paper)
        );
        let g = gains_from_pb(Some(&pb::ControllerGains {
            preset: pb::GainPreset::Flown as i32,
            heading_gain_rad_per_s: Some(2.5),
            position_gain_per_s: Some(pb::Vector3 {
                x: 0.5,
                y: 0.6,
                z: 0.7,
            }),
            ..Default::default()
        }))
        .unwrap();
        let flown = Gains::preset(GainPreset::Flown);
        assert_eq!(g.heading_gain, 2.5);
        assert_eq!(g.position_gain, Vector3::new(0.5, 0.6, 0.7));
        assert_eq!(g.velocity_gain, flown.velocity_gain);
        assert_eq!(g.gamma_y_law, flown.gamma_y_law);
        let law = gains_from_pb(Some(&pb::ControllerGains {
            gamma_y_law: pb::GammaYLaw::Robust as i32,
            preset: pb::GainPreset::Flown as i32,
            ..Default::default()
        }))
        .unwrap();
        assert_eq!(law.gamma_y_law, GammaYLaw::Robust);
        let e = gains_from_pb(Some(&pb::ControllerGains {
            preset: 7,
            ..Default::default()
        }))
        .unwrap_err();
        assert_eq!(e.field, "preset");
        // the disturbance observer and hover damping can be switched off
        let paper_law = gains_from_pb(Some(&pb::ControllerGains {
            disturbance_observer_bandwidth_rad_per_s: Some(0.0),
            hover_velocity_gain_per_s: Some(0.0),
            ..Default::default()
        }))
        .unwrap();
        assert_eq!(paper_law.disturbance_observer_bandwidth_rad_per_s, 0.0);
        assert_eq!(paper_law.hover_velocity_gain, 0.0);
        for (g, field) in [
            (
                pb::ControllerGains {
                    disturbance_observer_bandwidth_rad_per_s: Some(-1.0),
                    ..Default::default()
                },
                "disturbance_observer_bandwidth_rad_per_s",
            ),
            (
                pb::ControllerGains {
                    disturbance_observer_limit_m_per_s2: Some(f64::NAN),
                    ..Default::default()
                },
                "disturbance_observer_limit_m_per_s2",
            ),
            (
                pb::ControllerGains {
                    hover_velocity_gain_per_s: Some(f64::INFINITY),
                    ..Default::default()
                },
                "hover_velocity_gain_per_s",
            ),
        ] {
            assert_eq!(gains_from_pb(Some(&g)).unwrap_err().field, field);
        }
    }

    #[test]
    fn gains_round_trip_through_the_wire() {
        for preset in [GainPreset::Paper, GainPreset::Flown] {
            let g = Gains::preset(preset);
            let back = gains_from_pb(Some(&gains_to_pb(&g, preset))).unwrap();
            assert_eq!(back, g, "{preset:?}");
        }
    }
}
