//! The paper's Table, "Lines" row, reproduced from the real flight logs in
//! `../shared/data/` (see its README): the three line flights pooled over the
//! window (first sample with t > 3 s) ..= (first sample with t > 7 s),
//! duplicates kept, origin at the first window sample.

use crate::util;

use fwav::metrics::{
    EvaluationOptions, Origin, TrackingAccumulator, TrackingReport, accumulate_recorded, flight_log,
};
use fwav::trajectory::{Segment, Trajectory};

const LINE_FLIGHTS: [&str; 3] = [
    "line-2023-10-01-goodline.csv",
    "line-2023-10-01-videoline.csv",
    "line-2023-10-02-0659.csv",
];

fn pooled(reference: &Trajectory, opts: &EvaluationOptions) -> TrackingReport {
    let mut pool = TrackingAccumulator::new();
    for f in LINE_FLIGHTS {
        let rows = flight_log::load_csv(util::shared_data(&format!("flights/{f}"))).unwrap();
        let samples = flight_log::position_samples(&rows);
        let acc = accumulate_recorded(reference, &samples, opts).unwrap();
        pool.merge(&acc);
    }
    pool.report()
}

fn line(speed: f64) -> Trajectory {
    Trajectory::new(vec![Segment::new(
        10.0,
        [vec![0.0, speed], vec![0.0], vec![0.0]],
    )])
    .unwrap()
}

fn paper_window() -> EvaluationOptions {
    EvaluationOptions {
        start_s: Some(3.0),
        end_s: Some(7.0),
        origin: Origin::FirstSample,
        ..Default::default()
    }
}

fn close(got: f64, want: f64, what: &str) {
    // The paper prints three decimals.
    assert!(
        (got - want).abs() <= 5e-4,
        "{what}: got {got:.5}, paper {want}"
    );
}

#[test]
fn lines_row_against_half_metre_per_second() {
    let r = pooled(&line(0.5), &paper_window());
    close(r.along_track.max, 0.307, "along MAX");
    close(r.along_track.rms, 0.113, "along RMS");
    close(r.cross_track.max, 0.282, "cross MAX");
    close(r.cross_track.rms, 0.096, "cross RMS");
    close(r.altitude.max, 0.114, "altitude MAX");
    close(r.altitude.rms, 0.052, "altitude RMS");
    assert_eq!(r.sample_count, 1110);
}

#[test]
fn lines_row_against_the_reference_that_flew() {
    let path = util::shared_data("trajectories/line-0p4mps.json");
    let text = std::fs::read_to_string(&path).unwrap();
    let pb: fwav::api::pb::Trajectory = serde_json::from_str(&text).unwrap();
    let segs = pb
        .segments
        .iter()
        .map(|s| Segment::new(s.duration_s, [s.x.clone(), s.y.clone(), s.z.clone()]))
        .collect();
    let flown = Trajectory::new(segs).unwrap();
    let r = pooled(&flown, &paper_window());
    close(r.along_track.max, 0.659, "along MAX");
    close(r.along_track.rms, 0.308, "along RMS");
    // Cross and altitude do not depend on the speed of a line along x.
    close(r.cross_track.rms, 0.096, "cross RMS");
    close(r.altitude.rms, 0.052, "altitude RMS");
    // The 3-D norm bounds every component.
    assert!(r.position.max >= r.along_track.max && r.position.rms >= r.along_track.rms);
}

#[test]
fn time_zero_at_first_sample_does_not_reproduce_the_table() {
    // Cross-check that the time-zero choice matters: measuring reference time
    // from the first window sample instead of from 3 s shifts the along-track
    // figures off the paper's by more than its rounding.
    let opts = EvaluationOptions {
        time_zero: fwav::metrics::TimeZero::FirstSample,
        ..paper_window()
    };
    let r = pooled(&line(0.5), &opts);
    assert!((r.along_track.max - 0.307).abs() > 2e-3, "{r:?}");
    close(r.cross_track.rms, 0.096, "cross RMS");
}

#[test]
fn logged_desired_position_matches_our_origin_rule() {
    // The logs carry the flight code's desired position (origin + trajectory)
    // while tracking; our first-sample origin must agree with it to within the
    // motion the vehicle makes between t = 3 s and the first sample after.
    let rows =
        flight_log::load_csv(util::shared_data(&format!("flights/{}", LINE_FLIGHTS[0]))).unwrap();
    let first = rows.iter().position(|r| r.t_s > 3.0).unwrap();
    let d = rows[first].desired_position() - rows[first].position();
    assert!(
        d.x.abs() < 0.05 && d.y.abs() < 0.05 && d.z.abs() < 0.05,
        "{d:?}"
    );
}
