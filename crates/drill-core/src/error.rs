//! the engine's error type, mapped one-to-one onto the Python exception hierarchy.

use thiserror::Error;

/// every failure the engine can report.
#[derive(Debug, Clone, Error, PartialEq)]
pub enum DrillError {
    /// a parameter is outside its allowed range; `field` is its dotted name (`section.key`).
    #[error("{field}: {message}")]
    InvalidParameter { field: String, message: String },
    /// the Newton iteration on the two bit velocities did not converge.
    #[error("Newton iteration on the bit velocities did not converge at step {step} (t = {time:.6} s): {message}")]
    NonConvergence {
        step: usize,
        time: f64,
        message: String,
    },
    /// the state became NaN or infinite (divergence).
    #[error("the response is not finite at step {step} (t = {time:.6} s): {what}")]
    NonFinite {
        step: usize,
        time: f64,
        what: String,
    },
    /// a factorisation or an eigen decomposition failed.
    #[error("numerical failure: {0}")]
    Numerical(String),
    /// the run was cancelled by the caller (Ctrl-C).
    #[error("cancelled")]
    Cancelled,
}

impl DrillError {
    /// an [`DrillError::InvalidParameter`] of `field`.
    pub(crate) fn invalid(field: &str, message: impl Into<String>) -> Self {
        DrillError::InvalidParameter {
            field: field.to_string(),
            message: message.into(),
        }
    }
}

pub type Result<T> = std::result::Result<T, DrillError>;
