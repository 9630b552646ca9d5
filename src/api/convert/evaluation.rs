//! EvaluateTracking's messages: recorded samples ([`samples_from_pb`]) and
//! the evaluation options ([`options_from_pb`]); the answer's
//! [`crate::metrics::TrackingReport`] is shared
//! ([`super::tracking_report_to_pb`]).

use crate::api::pb;
use crate::error::InvalidInput;
use crate::metrics::{EvaluationOptions, Origin, RecordedSample};

/// Recorded samples from the wire (positions required; field paths
/// `samples[i].position_m`).
pub fn samples_from_pb(s: &[pb::RecordedSample]) -> Result<Vec<RecordedSample>, InvalidInput> {
    s.iter()
        .enumerate()
        .map(|(i, r)| {
            Ok(RecordedSample {
                time_s: r.time_s,
                position: super::vec3_from_pb("position_m", r.position_m.as_ref())
                    .map_err(|e| e.within(&format!("samples[{i}]")))?,
            })
        })
        .collect()
}

/// The evaluation options of a request.
pub fn options_from_pb(
    req: &pb::EvaluateTrackingRequest,
) -> Result<EvaluationOptions, InvalidInput> {
    let origin = match pb::OriginPolicy::try_from(req.origin_policy) {
        Err(_) => {
            return Err(InvalidInput::new(
                "origin_policy",
                format!("unknown OriginPolicy value {}", req.origin_policy),
            ));
        }
        Ok(pb::OriginPolicy::Unspecified | pb::OriginPolicy::CurrentPosition) => {
            Origin::FirstSample
        }
        Ok(pb::OriginPolicy::Absolute) => Origin::Absolute,
        Ok(pb::OriginPolicy::Fixed) => {
            Origin::Fixed(super::vec3_from_pb("origin_m", req.origin_m.as_ref())?)
        }
    };
    Ok(EvaluationOptions {
        start_s: req.start_s,
        end_s: req.end_s,
        origin,
        drop_duplicate_times: req.drop_duplicate_times,
        ..Default::default()
    })
}
