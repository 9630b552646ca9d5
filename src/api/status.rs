//! The one place where core errors become gRPC statuses.
//!
//! | core | gRPC code |
//! |---|---|
//! | [`InvalidInput`] | `INVALID_ARGUMENT`, with a `google.rpc.BadRequest` field violation |
//! | request over a published limit ([`over_limit`]) | `INVALID_ARGUMENT`, field violation |
//! | too many concurrent sessions, or work slots and queue full ([`exhausted`]) | `RESOURCE_EXHAUSTED` |
//! | [`Interrupted::DeadlineExceeded`] (the call's deadline passed) | `DEADLINE_EXCEEDED` |
//! | [`Interrupted::Cancelled`] (client gone, or shutdown grace over) | `CANCELLED` |
//! | [`WorkError`] | as its `Invalid` or `Interrupted` |
//! | RPC not in this build ([`unimplemented()`](fn@unimplemented)) | `UNIMPLEMENTED`, naming what is missing |
//! | a bug caught at the edge ([`internal`]) | `INTERNAL` |
//! | no valid bearer token ([`unauthenticated`]) | `UNAUTHENTICATED`, no detail |
//! | token without the RPC's scope ([`permission_denied`]) | `PERMISSION_DENIED`, naming the RPC only |
//!
//! Outcomes (an infeasible plan, an out-of-range input) are *answers* and
//! never reach this module.

use tonic::{Code, Status};
use tonic_types::{ErrorDetails, StatusExt};

use crate::budget::Interrupted;
use crate::error::{InvalidInput, WorkError};

impl From<InvalidInput> for Status {
    fn from(e: InvalidInput) -> Self {
        invalid(&e.field, &e.message)
    }
}

impl From<Interrupted> for Status {
    fn from(i: Interrupted) -> Self {
        match i {
            Interrupted::DeadlineExceeded => {
                Status::deadline_exceeded("the call's deadline passed before the work finished")
            }
            Interrupted::Cancelled => Status::cancelled(
                "the work was cancelled (the client went away, or the server is stopping)",
            ),
        }
    }
}

impl From<WorkError> for Status {
    fn from(e: WorkError) -> Self {
        match e {
            WorkError::Invalid(e) => e.into(),
            WorkError::Interrupted(i) => i.into(),
        }
    }
}

/// `INVALID_ARGUMENT` naming `field`, with a BadRequest detail.
pub fn invalid(field: &str, message: &str) -> Status {
    Status::with_error_details(
        Code::InvalidArgument,
        format!("{field}: {message}"),
        ErrorDetails::with_bad_request_violation(field, message),
    )
}

/// `INVALID_ARGUMENT` for a request over a published server limit.
pub fn over_limit(field: &str, count: usize, limit: usize) -> Status {
    invalid(
        field,
        &format!(
            "has {count} entries; this server accepts at most {limit} (see GetServerInfo.limits)"
        ),
    )
}

/// `RESOURCE_EXHAUSTED` with a reason.
pub fn exhausted(message: &str) -> Status {
    Status::resource_exhausted(message)
}

/// `UNIMPLEMENTED` naming the missing capability.
pub fn unimplemented(rpc: &str, missing: &str) -> Status {
    Status::unimplemented(format!("{rpc} is not implemented in this build: {missing}"))
}

/// `INTERNAL` for invariant breaks caught at the edge (never for bad input).
pub fn internal(message: &str) -> Status {
    Status::internal(message)
}

/// The only message of `UNAUTHENTICATED` answers.
pub const UNAUTHENTICATED_MESSAGE: &str = "missing or invalid credentials";

/// `UNAUTHENTICATED` for a missing, malformed or unknown bearer token,
/// with no detail (the auth layer, `crate::server::auth`).
pub fn unauthenticated() -> Status {
    Status::unauthenticated(UNAUTHENTICATED_MESSAGE)
}

/// `PERMISSION_DENIED` for a valid token without the scope `rpc` needs,
/// naming only the RPC.
pub fn permission_denied(rpc: &str) -> Status {
    Status::permission_denied(format!("this token may not call {rpc}"))
}

/// The field violations of a status, as `(field, description)` pairs
/// (for clients and tests).
pub fn field_violations(status: &Status) -> Vec<(String, String)> {
    status
        .get_error_details()
        .bad_request()
        .map(|b| {
            b.field_violations
                .iter()
                .map(|v| (v.field.clone(), v.description.clone()))
                .collect()
        })
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interruptions_map_to_deadline_exceeded_and_cancelled() {
        let d: Status = WorkError::Interrupted(Interrupted::DeadlineExceeded).into();
        assert_eq!(d.code(), Code::DeadlineExceeded);
        let c: Status = Interrupted::Cancelled.into();
        assert_eq!(c.code(), Code::Cancelled);
        let i: Status = WorkError::Invalid(InvalidInput::new("x", "bad")).into();
        assert_eq!(i.code(), Code::InvalidArgument);
    }

    #[test]
    fn invalid_input_maps_to_invalid_argument_with_field() {
        let s: Status =
            InvalidInput::new("trajectory.segments[0].duration_s", "must be > 0").into();
        assert_eq!(s.code(), Code::InvalidArgument);
        assert_eq!(
            field_violations(&s),
            vec![(
                "trajectory.segments[0].duration_s".to_owned(),
                "must be > 0".to_owned()
            )]
        );
    }
}
