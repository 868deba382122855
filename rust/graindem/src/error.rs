//! Errors of the engine. The core never panics on user input: every constructor validates and
//! returns [`Error::InvalidInput`] naming the field, and a run that blows up returns
//! [`Error::Unstable`] with the step, the particles involved and a suggested time step.

use std::fmt;

/// Everything that can go wrong in the engine.
#[derive(Debug, Clone, PartialEq)]
pub enum Error {
    /// An input value is out of its valid range; `field` names it (with an index where it has one).
    InvalidInput { field: String, reason: String },
    /// A step produced a non-finite value or an absurd overlap.
    Unstable {
        step: u64,
        reason: String,
        particles: Vec<usize>,
        suggested_dt: Option<f64>,
    },
}

/// Result type of the engine.
pub type Result<T> = std::result::Result<T, Error>;

/// Shorthand for [`Error::InvalidInput`].
pub fn invalid(field: impl Into<String>, reason: impl Into<String>) -> Error {
    Error::InvalidInput {
        field: field.into(),
        reason: reason.into(),
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::InvalidInput { field, reason } => write!(f, "{field}: {reason}"),
            Error::Unstable {
                step,
                reason,
                particles,
                suggested_dt,
            } => {
                write!(f, "unstable at step {step}: {reason}")?;
                if !particles.is_empty() {
                    let shown: Vec<String> =
                        particles.iter().take(8).map(|p| p.to_string()).collect();
                    write!(f, "; particles {}", shown.join(", "))?;
                }
                if let Some(dt) = suggested_dt {
                    write!(f, "; suggested dt <= {dt:.4e}")?;
                }
                Ok(())
            }
        }
    }
}

impl std::error::Error for Error {}

/// The name of a checked field: a string, or a closure that formats one (`|| format!("x[{i}]")`),
/// called only when the check fails, so that checking every element of a large array formats
/// nothing.
pub trait FieldName {
    fn name(self) -> String;
}

impl FieldName for &str {
    fn name(self) -> String {
        self.to_string()
    }
}

impl<F: FnOnce() -> String> FieldName for F {
    fn name(self) -> String {
        self()
    }
}

/// Checks that a scalar is finite and strictly positive.
pub fn positive(field: impl FieldName, value: f64) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(invalid(
            field.name(),
            format!("= {value} must be finite and > 0"),
        ))
    }
}

/// Checks that a scalar is finite and not negative.
pub fn non_negative(field: impl FieldName, value: f64) -> Result<()> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(invalid(
            field.name(),
            format!("= {value} must be finite and >= 0"),
        ))
    }
}

/// Checks that a scalar is finite.
pub fn finite(field: impl FieldName, value: f64) -> Result<()> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(invalid(field.name(), format!("= {value} must be finite")))
    }
}
