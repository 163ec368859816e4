//! The error type of the algorithm crate.

/// Everything that can go wrong in an update or in building an algorithm.
///
/// Messages say what to change. A numerical failure inside an update is never a panic:
/// it is either one of these errors or a documented fallback recorded in the
/// [`UpdateReport`](crate::UpdateReport).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// Two inputs that must have the same length do not.
    #[error("length mismatch: {what} has length {got}, expected {expected}")]
    LengthMismatch {
        /// Which input.
        what: String,
        /// Expected length.
        expected: usize,
        /// Actual length.
        got: usize,
    },
    /// A value is NaN or infinite.
    #[error("{what} must be finite, but entry {index} is {value}")]
    NonFinite {
        /// Which input.
        what: String,
        /// Index of the first offending entry.
        index: usize,
        /// Its value.
        value: f64,
    },
    /// Too few samples for an update.
    #[error("an update needs at least {needed} samples, got {got}")]
    TooFewSamples {
        /// Minimum.
        needed: usize,
        /// Given.
        got: usize,
    },
    /// A covariance matrix is not symmetric positive definite.
    #[error("the covariance matrix is not symmetric positive definite ({0}); pass a symmetric matrix with positive eigenvalues")]
    NotPositiveDefinite(String),
    /// A hyper-parameter is out of its range.
    #[error("invalid parameter `{name}` = {value}: {reason}")]
    InvalidParameter {
        /// Parameter name.
        name: String,
        /// Given value.
        value: f64,
        /// The admissible range.
        reason: String,
    },
    /// The outcome region is empty or inverted.
    #[error("invalid outcome region: {0}")]
    InvalidRegion(String),
    /// Something else about the input is wrong.
    #[error("invalid input: {0}")]
    InvalidInput(String),
}

impl Error {
    pub(crate) fn param(name: &str, value: f64, reason: &str) -> Self {
        Error::InvalidParameter {
            name: name.to_string(),
            value,
            reason: reason.to_string(),
        }
    }
}

/// Checks that every entry of `xs` is finite.
pub(crate) fn check_finite(what: &str, xs: &[f64]) -> Result<(), Error> {
    match xs.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(Error::NonFinite {
            what: what.to_string(),
            index,
            value: xs[index],
        }),
        None => Ok(()),
    }
}

/// Checks a length.
pub(crate) fn check_len(what: &str, expected: usize, got: usize) -> Result<(), Error> {
    if expected != got {
        return Err(Error::LengthMismatch {
            what: what.to_string(),
            expected,
            got,
        });
    }
    Ok(())
}
