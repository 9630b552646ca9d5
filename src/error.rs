//! Errors shared by the numerical core.
//!
//! The core reports bad input as [`InvalidInput`]: the path of the offending
//! field (in the request's own field names, e.g. `segments[2].duration_s`)
//! and what is wrong with it. Outcomes that are *answers* (an infeasible plan,
//! an out-of-range actuator) are never errors: they are enums in the module
//! that produces them. The API layer maps `InvalidInput` to gRPC
//! `INVALID_ARGUMENT` with a `BadRequest` field violation, in one place
//! (`api::status`).

use thiserror::Error;

use crate::budget::Interrupted;

/// Why a budgeted computation (planning, flatness sampling, simulation,
/// tracking evaluation) gave no answer: bad input, or its
/// [`crate::budget::Budget`] ran out or was cancelled. An interruption is an
/// error, never an outcome.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum WorkError {
    /// A request field fails validation.
    #[error(transparent)]
    Invalid(#[from] InvalidInput),
    /// The deadline passed or the work was cancelled before it finished.
    #[error("interrupted: {0}")]
    Interrupted(#[from] Interrupted),
}

/// A request field that fails validation.
///
/// ```
/// use fwav::error::InvalidInput;
/// let e = InvalidInput::new("duration_s", "must be finite and > 0, got NaN").within("segments[2]");
/// assert_eq!(e.field, "segments[2].duration_s");
/// ```
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("{field}: {message}")]
pub struct InvalidInput {
    /// Dotted path of the field, with `[i]` for repeated elements.
    pub field: String,
    /// What is wrong, with the offending value where it helps.
    pub message: String,
}

impl InvalidInput {
    /// An error about `field`.
    pub fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            message: message.into(),
        }
    }

    /// The same error with `prefix.` put in front of the field path (so a
    /// nested validator can report paths relative to its own input).
    #[must_use]
    pub fn within(mut self, prefix: &str) -> Self {
        if prefix.is_empty() {
            return self;
        }
        self.field = if self.field.is_empty() {
            prefix.to_owned()
        } else if self.field.starts_with('[') {
            format!("{prefix}{}", self.field)
        } else {
            format!("{prefix}.{}", self.field)
        };
        self
    }
}

/// A number for messages, printed compactly: plain decimal (shortest
/// round-trip form) for magnitudes in `[1e-4, 1e16)` and zero, scientific
/// otherwise (`{}` of `1e-300` would print 300 zeros). The one formatter of
/// numbers in error messages.
///
/// ```
/// use fwav::error::Compact;
/// assert_eq!(Compact(1e-300).to_string(), "1e-300");
/// assert_eq!(Compact(1e300).to_string(), "1e300");
/// assert_eq!(Compact(0.25).to_string(), "0.25");
/// assert_eq!(Compact(-3.0).to_string(), "-3");
/// assert_eq!(Compact(f64::NAN).to_string(), "NaN");
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Compact(pub f64);

impl std::fmt::Display for Compact {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let a = self.0.abs();
        if !self.0.is_finite() || a == 0.0 || (1e-4..1e16).contains(&a) {
            write!(f, "{}", self.0)
        } else {
            write!(f, "{:e}", self.0)
        }
    }
}

/// Checks that `value` is finite, naming `field` otherwise.
pub fn require_finite(field: &str, value: f64) -> Result<f64, InvalidInput> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(InvalidInput::new(
            field,
            format!("must be finite, got {}", Compact(value)),
        ))
    }
}

/// Checks that `value` is finite and strictly positive, naming `field` otherwise.
pub fn require_positive(field: &str, value: f64) -> Result<f64, InvalidInput> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(InvalidInput::new(
            field,
            format!("must be finite and > 0, got {}", Compact(value)),
        ))
    }
}

/// Checks that `value` is finite and non-negative, naming `field` otherwise.
pub fn require_non_negative(field: &str, value: f64) -> Result<f64, InvalidInput> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(InvalidInput::new(
            field,
            format!("must be finite and >= 0, got {}", Compact(value)),
        ))
    }
}
