//! Feasibility of sampled flatness inputs against the actuator ranges.

use super::map::FlatnessSample;
use crate::vehicle::VehicleParams;

/// Which input or condition a feasibility interval concerns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FeasibilityKind {
    /// Flapping frequency below its minimum (excess in Hz).
    FlapFrequencyLow,
    /// Flapping frequency above its maximum (excess in Hz).
    FlapFrequencyHigh,
    /// |rudder| beyond its limit, or no roll authority (excess in rad;
    /// infinite where the authority is lost).
    Rudder,
    /// |elevator| beyond its limit, or no pitch authority (excess in rad).
    Elevator,
    /// Required vertical thrust <= 0 (excess = -thrust_z, N).
    NonPositiveThrust,
}

impl FeasibilityKind {
    /// All kinds, in reporting order.
    pub const ALL: [FeasibilityKind; 5] = [
        FeasibilityKind::FlapFrequencyLow,
        FeasibilityKind::FlapFrequencyHigh,
        FeasibilityKind::Rudder,
        FeasibilityKind::Elevator,
        FeasibilityKind::NonPositiveThrust,
    ];
}

/// A maximal run of consecutive offending samples of one kind.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FeasibilityInterval {
    /// What is out of range.
    pub kind: FeasibilityKind,
    /// Time of the first offending sample, s.
    pub start_s: f64,
    /// Time of the last offending sample, s.
    pub end_s: f64,
    /// Largest excess beyond the range, in the input's unit (Hz, rad, N).
    pub max_excess: f64,
    /// Time of the largest excess, s.
    pub max_excess_time_s: f64,
}

/// Feasibility summary of a sampled trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct Feasibility {
    /// True when no sample leaves any range.
    pub feasible: bool,
    /// Offending intervals, ordered by start time (ties in
    /// [`FeasibilityKind::ALL`] order).
    pub intervals: Vec<FeasibilityInterval>,
    /// Largest |heading rate|, rad/s.
    pub max_heading_rate_rad_per_s: f64,
    /// Smallest flapping frequency, Hz.
    pub min_flap_frequency_hz: f64,
    /// Largest flapping frequency, Hz.
    pub max_flap_frequency_hz: f64,
    /// Largest |rudder|, rad.
    pub max_abs_rudder_rad: f64,
    /// Largest |elevator|, rad.
    pub max_abs_elevator_rad: f64,
    /// Largest |yaw torque residual| (see `FlatnessSample`), N m.
    pub max_abs_yaw_torque_residual_nm: f64,
}

/// Excess of each kind at one sample (0 or negative = within range).
fn excesses(s: &FlatnessSample, p: &VehicleParams) -> [f64; 5] {
    let lost = if s.control_authority_lost {
        f64::INFINITY
    } else {
        f64::NEG_INFINITY
    };
    [
        p.flap_frequency_min_hz - s.flap_frequency_hz,
        s.flap_frequency_hz - p.flap_frequency_max_hz,
        (s.rudder_rad.abs() - p.rudder_max_rad).max(lost),
        (s.elevator_rad.abs() - p.elevator_max_rad).max(lost),
        if s.non_positive_thrust {
            -s.thrust_vertical_n
        } else {
            f64::NEG_INFINITY
        },
    ]
}

/// Streaming accumulator of a [`Feasibility`] summary: push samples in time
/// order, then [`FeasibilityTracker::finish`].
#[derive(Debug, Clone)]
pub struct FeasibilityTracker {
    open: [Option<FeasibilityInterval>; 5],
    done: Vec<FeasibilityInterval>,
    summary: Feasibility,
    count: usize,
}

impl Default for FeasibilityTracker {
    fn default() -> Self {
        Self::new()
    }
}

impl FeasibilityTracker {
    /// An empty tracker.
    pub fn new() -> Self {
        Self {
            open: [None; 5],
            done: Vec::new(),
            summary: Feasibility {
                feasible: true,
                intervals: Vec::new(),
                max_heading_rate_rad_per_s: 0.0,
                min_flap_frequency_hz: f64::INFINITY,
                max_flap_frequency_hz: f64::NEG_INFINITY,
                max_abs_rudder_rad: 0.0,
                max_abs_elevator_rad: 0.0,
                max_abs_yaw_torque_residual_nm: 0.0,
            },
            count: 0,
        }
    }

    /// Adds one sample (samples must come in increasing time).
    pub fn push(&mut self, s: &FlatnessSample, p: &VehicleParams) {
        self.count += 1;
        let t = s.flat.time;
        let sm = &mut self.summary;
        sm.max_heading_rate_rad_per_s = sm
            .max_heading_rate_rad_per_s
            .max(s.heading_rate_rad_per_s.abs());
        sm.min_flap_frequency_hz = sm.min_flap_frequency_hz.min(s.flap_frequency_hz);
        sm.max_flap_frequency_hz = sm.max_flap_frequency_hz.max(s.flap_frequency_hz);
        sm.max_abs_rudder_rad = sm.max_abs_rudder_rad.max(s.rudder_rad.abs());
        sm.max_abs_elevator_rad = sm.max_abs_elevator_rad.max(s.elevator_rad.abs());
        sm.max_abs_yaw_torque_residual_nm = sm
            .max_abs_yaw_torque_residual_nm
            .max(s.yaw_torque_residual_nm.abs());
        for (k, e) in excesses(s, p).into_iter().enumerate() {
            if e > 0.0 {
                match &mut self.open[k] {
                    Some(iv) => {
                        iv.end_s = t;
                        if e > iv.max_excess {
                            iv.max_excess = e;
                            iv.max_excess_time_s = t;
                        }
                    }
                    None => {
                        self.open[k] = Some(FeasibilityInterval {
                            kind: FeasibilityKind::ALL[k],
                            start_s: t,
                            end_s: t,
                            max_excess: e,
                            max_excess_time_s: t,
                        });
                    }
                }
            } else if let Some(iv) = self.open[k].take() {
                self.done.push(iv);
            }
        }
    }

    /// The summary. With no samples the flapping range is reported as 0..0.
    pub fn finish(mut self) -> Feasibility {
        for iv in self.open.iter_mut() {
            if let Some(iv) = iv.take() {
                self.done.push(iv);
            }
        }
        let order = |k: FeasibilityKind| FeasibilityKind::ALL.iter().position(|&x| x == k);
        self.done.sort_by(|a, b| {
            a.start_s
                .total_cmp(&b.start_s)
                .then(order(a.kind).cmp(&order(b.kind)))
        });
        let mut sm = self.summary;
        if self.count == 0 {
            sm.min_flap_frequency_hz = 0.0;
            sm.max_flap_frequency_hz = 0.0;
        }
        sm.feasible = self.done.is_empty();
        sm.intervals = self.done;
        sm
    }
}

/// The feasibility summary of `samples` (in time order).
pub fn feasibility(samples: &[FlatnessSample], params: &VehicleParams) -> Feasibility {
    let mut tr = FeasibilityTracker::new();
    for s in samples {
        tr.push(s, params);
    }
    tr.finish()
}
