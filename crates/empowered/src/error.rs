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
    #[error("{what} must be finite, but entry {index} is {}", short(*.value))]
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
    #[error("the covariance matrix is not symmetric positive definite ({0})")]
    NotPositiveDefinite(String),
    /// A hyper-parameter is out of its range.
    #[error("invalid parameter `{name}` = {}: {reason}", short(*.value))]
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
    /// The estimated memory or work of a computation exceeds its [`Budget`](crate::Budget).
    #[error("{what} would need about {estimate}; reduce it, or raise the budget ({hint})")]
    OverBudget {
        /// The parameter or computation that is too large, with its value.
        what: String,
        /// The estimate and the limit, formatted.
        estimate: String,
        /// How to raise the budget.
        hint: &'static str,
    },
    /// A computation failed numerically although its inputs were valid.
    #[error("numerical failure: {0}")]
    Numerical(String),
    /// Reading or writing a file failed (only [`SkillLibrary`](crate::skills::SkillLibrary)
    /// touches files); the message names the file.
    #[error("{0}")]
    Io(String),
}

/// Formats a number short: plain when moderate, `{:e}` when very large or very small,
/// so that messages never print 309 digits.
///
/// ```
/// use empowered::error::short;
/// assert_eq!(short(0.5), "0.5");
/// assert_eq!(short(2f64.powi(63)), "9.223372036854776e18");
/// assert_eq!(short(1e-300), "1e-300");
/// ```
pub fn short(x: f64) -> String {
    let a = x.abs();
    if x.is_finite() && a != 0.0 && !(1e-4..1e6).contains(&a) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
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
