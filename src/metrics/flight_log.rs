//! Loader for the motion-capture flight logs of `shared/data/flights/`.
//!
//! Principal types: [`FlightRecord`] (one CSV row, every column) and
//! [`FlightLogError`]. Columns are matched by header name, so their order does
//! not matter; extra columns are ignored; every value must be finite.
//! Rows are kept as recorded (including the logs' repeated time stamps).
//!
//! ```no_run
//! let rows = fwav::metrics::flight_log::load_csv("flight.csv").unwrap();
//! let samples = fwav::metrics::flight_log::position_samples(&rows);
//! assert_eq!(samples.len(), rows.len());
//! ```

use std::path::{Path, PathBuf};

use nalgebra::{Quaternion, Vector3};
use serde::Deserialize;
use thiserror::Error;

use super::RecordedSample;

/// One row of a flight log (see `shared/data/README.md` for the columns).
/// Units SI; positions and velocities inertial (z up).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
pub struct FlightRecord {
    /// Seconds since control start.
    pub t_s: f64,
    /// Position x, m.
    pub x_m: f64,
    /// Position y, m.
    pub y_m: f64,
    /// Position z, m.
    pub z_m: f64,
    /// Velocity x (finite differences, ~0.1 s lag), m/s.
    pub vx_mps: f64,
    /// Velocity y, m/s.
    pub vy_mps: f64,
    /// Velocity z, m/s.
    pub vz_mps: f64,
    /// Attitude quaternion scalar part (body to inertial).
    pub qw: f64,
    /// Attitude quaternion x.
    pub qx: f64,
    /// Attitude quaternion y.
    pub qy: f64,
    /// Attitude quaternion z.
    pub qz: f64,
    /// Angular rate x, rad/s (inertial frame in these logs).
    pub wx_radps: f64,
    /// Angular rate y, rad/s (inertial frame).
    pub wy_radps: f64,
    /// Angular rate z, rad/s (inertial frame).
    pub wz_radps: f64,
    /// Desired position x (hover set-point, then origin + trajectory), m.
    pub xd_m: f64,
    /// Desired position y, m.
    pub yd_m: f64,
    /// Desired position z, m.
    pub zd_m: f64,
}

impl FlightRecord {
    /// Position, m.
    pub fn position(&self) -> Vector3<f64> {
        Vector3::new(self.x_m, self.y_m, self.z_m)
    }
    /// Velocity, m/s.
    pub fn velocity(&self) -> Vector3<f64> {
        Vector3::new(self.vx_mps, self.vy_mps, self.vz_mps)
    }
    /// Attitude quaternion as logged (not normalised).
    pub fn attitude(&self) -> Quaternion<f64> {
        Quaternion::new(self.qw, self.qx, self.qy, self.qz)
    }
    /// Angular rate as logged (inertial frame), rad/s.
    pub fn angular_rate_inertial(&self) -> Vector3<f64> {
        Vector3::new(self.wx_radps, self.wy_radps, self.wz_radps)
    }
    /// Logged desired position, m.
    pub fn desired_position(&self) -> Vector3<f64> {
        Vector3::new(self.xd_m, self.yd_m, self.zd_m)
    }
    fn all_finite(&self) -> bool {
        [
            self.t_s,
            self.x_m,
            self.y_m,
            self.z_m,
            self.vx_mps,
            self.vy_mps,
            self.vz_mps,
            self.qw,
            self.qx,
            self.qy,
            self.qz,
            self.wx_radps,
            self.wy_radps,
            self.wz_radps,
            self.xd_m,
            self.yd_m,
            self.zd_m,
        ]
        .iter()
        .all(|v| v.is_finite())
    }
}

/// Why a flight log could not be loaded.
#[derive(Debug, Error)]
pub enum FlightLogError {
    /// The file could not be opened or read.
    #[error("cannot read flight log {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A row could not be parsed (missing column, non-number, ...).
    #[error("flight log {path}: {source}")]
    Csv {
        /// The file.
        path: PathBuf,
        /// The cause (names the line).
        source: csv::Error,
    },
    /// A value is not finite.
    #[error("flight log {path}: non-finite value on data row {row}")]
    NonFinite {
        /// The file.
        path: PathBuf,
        /// Data row (1-based, header not counted).
        row: usize,
    },
    /// The file has no data rows.
    #[error("flight log {path}: no data rows")]
    Empty {
        /// The file.
        path: PathBuf,
    },
}

/// Reads every row of a flight log CSV.
pub fn load_csv(path: impl AsRef<Path>) -> Result<Vec<FlightRecord>, FlightLogError> {
    let path = path.as_ref();
    let file = std::fs::File::open(path).map_err(|source| FlightLogError::Io {
        path: path.to_owned(),
        source,
    })?;
    read_csv(file, path)
}

/// Reads every row of a flight log CSV from `reader` (`path` only labels errors).
pub fn read_csv(
    reader: impl std::io::Read,
    path: &Path,
) -> Result<Vec<FlightRecord>, FlightLogError> {
    let mut rdr = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(reader);
    let mut out = Vec::new();
    for (i, row) in rdr.deserialize::<FlightRecord>().enumerate() {
        let rec = row.map_err(|source| FlightLogError::Csv {
            path: path.to_owned(),
            source,
        })?;
        if !rec.all_finite() {
            return Err(FlightLogError::NonFinite {
                path: path.to_owned(),
                row: i + 1,
            });
        }
        out.push(rec);
    }
    if out.is_empty() {
        return Err(FlightLogError::Empty {
            path: path.to_owned(),
        });
    }
    Ok(out)
}

/// The (time, position) samples of a log, for [`super::evaluate_recorded`].
pub fn position_samples(rows: &[FlightRecord]) -> Vec<RecordedSample> {
    rows.iter()
        .map(|r| RecordedSample {
            time_s: r.t_s,
            position: r.position(),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEADER: &str = "t_s,x_m,y_m,z_m,vx_mps,vy_mps,vz_mps,qw,qx,qy,qz,wx_radps,wy_radps,wz_radps,gamma_x,gamma_y,gamma_z,gamma_cmd_x,gamma_cmd_y,gamma_cmd_z,psi_rad,xd_m,yd_m,zd_m,cmd_throttle,cmd_roll,cmd_pitch,cmd_yaw";

    #[test]
    fn parses_rows_and_reports_errors() {
        let text = format!(
            "{HEADER}\n0.5,1,2,3,0.1,0.2,0.3,1,0,0,0,0,0,0,0,0,1,0,0,1,0,0,0,1.5,0,0,0,0\n"
        );
        let rows = read_csv(text.as_bytes(), Path::new("mem")).unwrap();
        assert_eq!(rows.len(), 1);
        assert_eq!(rows[0].position(), Vector3::new(1.0, 2.0, 3.0));
        assert_eq!(rows[0].zd_m, 1.5);
        let s = position_samples(&rows);
        assert_eq!(s[0].time_s, 0.5);

        let bad =
            format!("{HEADER}\n0.5,1,2,x,0,0,0,1,0,0,0,0,0,0,0,0,1,0,0,1,0,0,0,1.5,0,0,0,0\n");
        assert!(matches!(
            read_csv(bad.as_bytes(), Path::new("mem")),
            Err(FlightLogError::Csv { .. })
        ));
        let nan =
            format!("{HEADER}\nNaN,1,2,3,0,0,0,1,0,0,0,0,0,0,0,0,1,0,0,1,0,0,0,1.5,0,0,0,0\n");
        assert!(matches!(
            read_csv(nan.as_bytes(), Path::new("mem")),
            Err(FlightLogError::NonFinite { row: 1, .. })
        ));
        assert!(matches!(
            read_csv(format!("{HEADER}\n").as_bytes(), Path::new("mem")),
            Err(FlightLogError::Empty { .. })
        ));
        let missing = "t_s,x_m\n0,1\n";
        assert!(matches!(
            read_csv(missing.as_bytes(), Path::new("mem")),
            Err(FlightLogError::Csv { .. })
        ));
        let e = load_csv("/nonexistent/flight.csv").unwrap_err();
        assert!(e.to_string().contains("/nonexistent/flight.csv"));
    }
}
