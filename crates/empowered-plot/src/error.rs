//! The error type of the crate.

use std::path::PathBuf;

/// Why a figure could not be written.
///
/// Every public figure function validates its input before it draws anything, so a
/// returned error means that no file, or (for [`PlotError::Io`]) not every file, was
/// written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PlotError {
    /// A file could not be written.
    #[error("cannot write `{}`: {source}; check that the folder exists and is writable", path.display())]
    Io {
        /// The file that failed.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// There is nothing to draw.
    #[error("nothing to plot: {what}; give at least one finite value")]
    EmptyData {
        /// What was empty, e.g. `learning_curves: panels`.
        what: String,
    },
    /// Two sequences that must have the same length do not.
    #[error("{what}: expected {expected} values, found {found}; give one value per point")]
    LengthMismatch {
        /// Which sequence has the wrong length.
        what: String,
        /// The length it must have.
        expected: usize,
        /// The length it has.
        found: usize,
    },
    /// A configured value (target, axis range, table size, disc, threshold) is NaN or
    /// infinite. Data values are never rejected for this: they are skipped.
    #[error("{what} must be finite, got {value}")]
    NonFinite {
        /// Which value.
        what: String,
        /// The offending value.
        value: f64,
    },
    /// An option is out of its valid range.
    #[error("invalid {what}: {reason}")]
    InvalidOption {
        /// Which option.
        what: String,
        /// What is wrong and what to change.
        reason: String,
    },
    /// The drawing backend failed (should not happen for valid input).
    #[error("rendering failed: {0}")]
    Render(String),
    /// The embedded font could not be registered.
    #[error("the embedded DejaVu Sans font could not be loaded")]
    Font,
}

impl PlotError {
    pub(crate) fn empty(what: impl Into<String>) -> Self {
        PlotError::EmptyData { what: what.into() }
    }

    pub(crate) fn invalid(what: impl Into<String>, reason: impl Into<String>) -> Self {
        PlotError::InvalidOption {
            what: what.into(),
            reason: reason.into(),
        }
    }
}

/// Rejects a non-finite configured value.
pub(crate) fn check_finite(what: &str, values: &[f64]) -> Result<(), PlotError> {
    match values.iter().find(|v| !v.is_finite()) {
        Some(&value) => Err(PlotError::NonFinite {
            what: what.to_string(),
            value,
        }),
        None => Ok(()),
    }
}

/// Rejects an axis range that is not finite or not increasing.
pub(crate) fn check_range(what: &str, range: Option<[f64; 2]>) -> Result<(), PlotError> {
    if let Some(r) = range {
        check_finite(what, &r)?;
        if r[0] >= r[1] {
            return Err(PlotError::invalid(
                what,
                format!("the range [{}, {}] must have min < max", r[0], r[1]),
            ));
        }
    }
    Ok(())
}

/// Rejects a panel size that is too small to hold axes or too large to allocate.
pub(crate) fn check_panel_size(what: &str, size: [u32; 2]) -> Result<(), PlotError> {
    if size[0] < 150 || size[1] < 120 || size[0] > 4000 || size[1] > 4000 {
        return Err(PlotError::invalid(
            what,
            format!(
                "{}x{} px; use a width in 150..=4000 and a height in 120..=4000",
                size[0], size[1]
            ),
        ));
    }
    Ok(())
}

/// Rejects an opacity outside (0, 1].
pub(crate) fn check_opacity(what: &str, opacity: f64) -> Result<(), PlotError> {
    if !(opacity > 0.0 && opacity <= 1.0) {
        return Err(PlotError::invalid(
            what,
            format!("{opacity}; use a value in (0, 1]"),
        ));
    }
    Ok(())
}
