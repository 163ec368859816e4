//! `UpdateReport`, what every `tell` returns, and the detached call that makes one.

use crate::convert::{to_python, value_error, vec_to_array, Reduced};
use empowered::UpdateReport as RsReport;
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyTuple;

/// What one `tell` did: multipliers, the achieved KL, the solver's status, entropies.
///
/// A subclass (`MixtureReport`) adds its own fields and inherits every getter.
#[pyclass(module = "empowered._core", name = "UpdateReport", frozen, subclass)]
pub struct UpdateReport {
    pub(crate) inner: RsReport,
}

/// Runs a Rust `tell` with the GIL released; its error is the caller's bad input.
pub(crate) fn tell_detached<F>(py: Python<'_>, tell: F) -> PyResult<UpdateReport>
where
    F: pyo3::marker::Ungil + FnOnce() -> Result<RsReport, empowered::Error>,
{
    let inner = py.detach(tell).map_err(value_error)?;
    Ok(UpdateReport { inner })
}

/// Getters of the report's plain (`Copy`) fields, each returning the field as is.
macro_rules! copied_getters {
    ($($(#[$doc:meta])* $field:ident: $ty:ty),+ $(,)?) => {
        #[pymethods]
        impl UpdateReport {
            $(
                $(#[$doc])*
                #[getter]
                fn $field(&self) -> $ty {
                    self.inner.$field
                }
            )+
        }
    };
}

copied_getters!(
    iteration: usize,
    /// The KL multiplier η (None for CMA-ES).
    eta: Option<f64>,
    /// MORE's entropy multiplier ω.
    omega: Option<f64>,
    /// The achieved KL, which the bound ε constrains.
    kl: f64,
    gaussian_kl: f64,
    epsilon: f64,
    feature_residual: Option<f64>,
    clamped_outcomes: usize,
    solver_iterations: usize,
    entropy_before: f64,
    entropy_after: f64,
    covariance_floor_applied: bool,
    /// How many eigen-directions of the fit the covariance floor raised.
    covariance_floor_directions: usize,
    /// Whether the dual was re-solved on a grid refined around the outcomes.
    quadrature_refined: bool,
    effective_sample_size: Option<f64>,
);

#[pymethods]
impl UpdateReport {
    #[getter]
    fn algorithm(&self) -> &str {
        &self.inner.algorithm
    }
    /// The feature multipliers μ (empty without outcomes).
    #[getter]
    fn mu<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec_to_array(py, &self.inner.mu)
    }
    #[getter]
    fn matching(&self) -> Option<&str> {
        self.inner.matching.as_deref()
    }
    /// The solver status: "converged", "max_iterations", "bound_hit", "fallback",
    /// "rejected" or "not_applicable".
    #[getter]
    fn status(&self) -> &'static str {
        self.inner.solver_status.as_str()
    }
    /// The same as `status`.
    #[getter]
    fn solver_status(&self) -> &'static str {
        self.inner.solver_status.as_str()
    }
    #[getter]
    fn weights<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec_to_array(py, &self.inner.weights)
    }
    #[getter]
    fn notes(&self) -> Vec<String> {
        self.inner.notes.clone()
    }
    /// Termination criteria that hold after this update (CMA-ES: "tolfun", "tolx",
    /// "conditioncov", "stagnation"); empty while the search should go on.
    #[getter]
    fn termination(&self) -> Vec<String> {
        self.inner.termination.clone()
    }
    /// Every field as a plain dict (lists for arrays), as the CLI writes it to JSON.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_python(py, &self.inner)
    }
    /// The report from its `to_dict()` (pickling goes through this, so NaN and infinite
    /// fields survive, which JSON would not carry).
    #[staticmethod]
    fn _from_dict(state: &Bound<'_, PyAny>) -> PyResult<Self> {
        let inner = pythonize::depythonize(state)
            .map_err(|e| value_error(format!("invalid pickled state: {e}")))?;
        Ok(UpdateReport { inner })
    }
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Reduced<'py>> {
        let py = slf.py();
        let ctor = slf.get_type().getattr("_from_dict")?;
        let args = PyTuple::new(py, [to_python(py, &slf.get().inner)?])?;
        Ok((ctor, args))
    }
    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<UpdateReport>()
            .is_ok_and(|o| o.get().inner == self.inner)
    }
    fn __repr__(&self) -> String {
        format!(
            "UpdateReport(algorithm={:?}, iteration={}, kl={:.6}, eta={}, status={:?})",
            self.inner.algorithm,
            self.inner.iteration,
            self.inner.kl,
            self.inner
                .eta
                .map_or_else(|| "None".to_string(), |e| e.to_string()),
            self.inner.solver_status.as_str()
        )
    }
}
