//! `empowered._core`: the pyo3 + numpy extension behind the `empowered` Python package.
//!
//! The bindings are thin: every class wraps one Rust type, keyword arguments are
//! deserialised into the Rust config structs with serde (so a new config field is settable
//! from Python without a change here), and pickling goes through the same serde
//! representation. Bad input becomes `ValueError` with the Rust error's message; anything
//! that can only be a bug of ours becomes `RuntimeError`.

use empowered::contextual::{
    ContextFeatures, ContextualBatch, ContextualEmpoweredConfig,
    ContextualEmpoweredSkills as RsContextualEmpowered, ContextualReps as RsContextualReps,
    ContextualRepsConfig, ContextualSearchAlgorithm, LinearGaussianPolicy,
};
use empowered::rng::{derive_seed, domain};
use empowered::{
    Batch, BoxRegion, CmaEs as RsCmaEs, CmaEsConfig, EmpoweredConfig,
    EmpoweredSkills as RsEmpowered, Gaussian as RsGaussian, GaussianRepr, More as RsMore,
    MoreConfig, OutcomeSpace, Reps as RsReps, RepsConfig, SearchAlgorithm,
    UpdateReport as RsReport,
};
use empowered_tasks::table_tennis::{TableTennisConfig, TableTennisTask};
use empowered_tasks::{ReachingConfig, ReachingTask, Rollout, Task, TaskError};
use numpy::ndarray::{Array1, Array2};
use numpy::{AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArrayLikeDyn};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyTuple};
use rayon::prelude::*;
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::sync::Arc;

/// The largest number of float entries one call may allocate on a caller's request
/// (`sample(n)`, a population): 2²⁸ doubles, 2 GiB.
const MAX_ENTRIES: usize = 1 << 28;

fn shape_str(shape: &[usize]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(|s| s.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

fn runtime_error(e: impl std::fmt::Display) -> PyErr {
    PyRuntimeError::new_err(e.to_string())
}

fn to_state<T: Serialize>(value: &T) -> PyResult<Vec<u8>> {
    serde_json::to_vec(value).map_err(|e| runtime_error(format!("cannot serialise the state: {e}")))
}

fn from_state<T: DeserializeOwned>(state: &[u8]) -> PyResult<T> {
    serde_json::from_slice(state).map_err(|e| value_error(format!("invalid pickled state: {e}")))
}

/// `(cls._from_state, (bytes,))`, the pickle protocol's `__reduce__` answer.
fn reduce<'py>(
    obj: &Bound<'py, PyAny>,
    state: Vec<u8>,
) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
    let py = obj.py();
    let ctor = obj.get_type().getattr("_from_state")?;
    let args = PyTuple::new(py, [PyBytes::new(py, &state)])?;
    Ok((ctor, args))
}

/// Deserialises keyword arguments into a serde config (unknown keys are refused by the
/// config's `deny_unknown_fields`).
fn config_from<T: DeserializeOwned>(
    py: Python<'_>,
    what: &str,
    kwargs: Option<&Bound<'_, PyDict>>,
) -> PyResult<T> {
    let dict = match kwargs {
        Some(d) => d.copy()?,
        None => PyDict::new(py),
    };
    pythonize::depythonize(dict.as_any())
        .map_err(|e| value_error(format!("invalid {what} argument: {e}")))
}

fn to_python<'py, T: Serialize>(py: Python<'py>, value: &T) -> PyResult<Bound<'py, PyAny>> {
    pythonize::pythonize(py, value).map_err(runtime_error)
}

/// Reads a float array of any memory order, with `ndim` dimensions.
fn read_array<'py>(
    name: &str,
    obj: &Bound<'py, PyAny>,
) -> PyResult<PyArrayLikeDyn<'py, f64, AllowTypeChange>> {
    obj.extract::<PyArrayLikeDyn<'py, f64, AllowTypeChange>>()
        .map_err(|e| value_error(format!("{name} must be a float array: {e}")))
}

/// An (N, cols) matrix as rows. `cols` is checked when given.
fn read_rows(name: &str, obj: &Bound<'_, PyAny>, cols: Option<usize>) -> PyResult<Vec<Vec<f64>>> {
    let a = read_array(name, obj)?;
    let v = a.as_array();
    let shape = v.shape().to_vec();
    let ok = shape.len() == 2 && cols.is_none_or(|c| shape[1] == c);
    if !ok {
        let want = match cols {
            Some(c) => format!("(N, {c})"),
            None => "(N, d)".to_string(),
        };
        return Err(value_error(format!(
            "{name} has shape {}, expected {want}",
            shape_str(&shape)
        )));
    }
    Ok(v.outer_iter()
        .map(|row| row.iter().copied().collect())
        .collect())
}

/// A vector of length `len` (when given).
fn read_vector(name: &str, obj: &Bound<'_, PyAny>, len: Option<usize>) -> PyResult<Vec<f64>> {
    let a = read_array(name, obj)?;
    let v = a.as_array();
    let shape = v.shape().to_vec();
    if shape.len() != 1 || len.is_some_and(|n| shape[0] != n) {
        let want = match len {
            Some(n) => format!("({n},)"),
            None => "(N,)".to_string(),
        };
        return Err(value_error(format!(
            "{name} has shape {}, expected {want}",
            shape_str(&shape)
        )));
    }
    Ok(v.iter().copied().collect())
}

fn rows_to_array<'py>(
    py: Python<'py>,
    rows: &[Vec<f64>],
    cols: usize,
) -> Bound<'py, PyArray2<f64>> {
    let flat: Vec<f64> = rows.iter().flat_map(|r| r.iter().copied()).collect();
    Array2::from_shape_vec((rows.len(), cols), flat)
        .expect("rows of equal length")
        .into_pyarray(py)
}

fn vec_to_array<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyArray1<f64>> {
    Array1::from_vec(v.to_vec()).into_pyarray(py)
}

fn check_alloc(n: usize, d: usize, what: &str) -> PyResult<()> {
    if n.checked_mul(d.max(1)).is_none_or(|e| e > MAX_ENTRIES) {
        return Err(value_error(format!(
            "{what}: {n} × {d} entries exceed the limit of {MAX_ENTRIES}"
        )));
    }
    Ok(())
}

// ------------------------------------------------------------------------------------
// Gaussian

/// A multivariate normal distribution N(mean, cov) with full covariance.
#[pyclass(module = "empowered._core", name = "Gaussian", frozen)]
#[derive(Clone)]
pub struct Gaussian {
    inner: RsGaussian,
}

#[pymethods]
impl Gaussian {
    #[new]
    fn new(mean: &Bound<'_, PyAny>, cov: &Bound<'_, PyAny>) -> PyResult<Self> {
        let mean = read_vector("mean", mean, None)?;
        let cov = read_rows("cov", cov, Some(mean.len()))?;
        let inner = RsGaussian::from_rows(mean, &cov).map_err(value_error)?;
        Ok(Gaussian { inner })
    }

    /// N(mean, variance·I).
    #[staticmethod]
    fn isotropic(mean: &Bound<'_, PyAny>, variance: f64) -> PyResult<Self> {
        let mean = read_vector("mean", mean, None)?;
        let inner = RsGaussian::isotropic(mean, variance).map_err(value_error)?;
        Ok(Gaussian { inner })
    }

    /// N(mean, diag(variances)).
    #[staticmethod]
    fn diagonal(mean: &Bound<'_, PyAny>, variances: &Bound<'_, PyAny>) -> PyResult<Self> {
        let mean = read_vector("mean", mean, None)?;
        let var = read_vector("variances", variances, Some(mean.len()))?;
        let inner = RsGaussian::diagonal(mean, var).map_err(value_error)?;
        Ok(Gaussian { inner })
    }

    #[getter]
    fn dim(&self) -> usize {
        self.inner.dim()
    }

    #[getter]
    fn mean<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec_to_array(py, self.inner.mean().as_slice())
    }

    #[getter]
    fn cov<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        rows_to_array(py, &self.inner.cov_rows(), self.inner.dim())
    }

    /// Differential entropy in nats.
    fn entropy(&self) -> f64 {
        self.inner.entropy()
    }

    /// KL(self ‖ other).
    fn kl(&self, other: &Gaussian) -> PyResult<f64> {
        if other.inner.dim() != self.inner.dim() {
            return Err(value_error(format!(
                "KL between Gaussians of dimension {} and {}",
                self.inner.dim(),
                other.inner.dim()
            )));
        }
        Ok(self.inner.kl(&other.inner))
    }

    /// ln N(x; mean, cov).
    fn log_density(&self, x: &Bound<'_, PyAny>) -> PyResult<f64> {
        let x = read_vector("x", x, Some(self.inner.dim()))?;
        self.inner.log_density(&x).map_err(value_error)
    }

    /// `n` samples as an (n, d) array; sample i comes from the stream (seed, i), as
    /// `ask` draws them at iteration 0.
    #[pyo3(signature = (n, seed=0))]
    fn sample<'py>(
        &self,
        py: Python<'py>,
        n: usize,
        seed: u64,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        check_alloc(n, self.inner.dim(), "sample")?;
        let rows = empowered::sample_population(&self.inner, n, seed, 0);
        Ok(rows_to_array(py, &rows, self.inner.dim()))
    }

    fn __repr__(&self) -> String {
        format!(
            "Gaussian(dim={}, entropy={:.6})",
            self.inner.dim(),
            self.inner.entropy()
        )
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<Gaussian>()
            .is_ok_and(|o| o.get().inner == self.inner)
    }

    #[staticmethod]
    fn _from_state(state: &[u8]) -> PyResult<Self> {
        let repr: GaussianRepr = from_state(state)?;
        let inner = RsGaussian::from_rows(repr.mean, &repr.cov).map_err(value_error)?;
        Ok(Gaussian { inner })
    }

    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let state = to_state(&GaussianRepr::from(slf.get().inner.clone()))?;
        reduce(slf.as_any(), state)
    }
}

// ------------------------------------------------------------------------------------
// UpdateReport

/// What one `tell` did: multipliers, the achieved KL, the solver's status, entropies.
#[pyclass(module = "empowered._core", name = "UpdateReport", frozen)]
pub struct UpdateReport {
    inner: RsReport,
}

fn status_name(r: &RsReport) -> String {
    serde_json::to_value(r.solver_status)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_else(|| format!("{:?}", r.solver_status))
}

#[pymethods]
impl UpdateReport {
    #[getter]
    fn algorithm(&self) -> &str {
        &self.inner.algorithm
    }
    #[getter]
    fn iteration(&self) -> usize {
        self.inner.iteration
    }
    #[getter]
    fn eta(&self) -> Option<f64> {
        self.inner.eta
    }
    #[getter]
    fn mu<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec_to_array(py, &self.inner.mu)
    }
    #[getter]
    fn omega(&self) -> Option<f64> {
        self.inner.omega
    }
    #[getter]
    fn kl(&self) -> f64 {
        self.inner.kl
    }
    #[getter]
    fn gaussian_kl(&self) -> f64 {
        self.inner.gaussian_kl
    }
    #[getter]
    fn epsilon(&self) -> f64 {
        self.inner.epsilon
    }
    #[getter]
    fn feature_residual(&self) -> Option<f64> {
        self.inner.feature_residual
    }
    #[getter]
    fn matching(&self) -> Option<&str> {
        self.inner.matching.as_deref()
    }
    #[getter]
    fn clamped_outcomes(&self) -> usize {
        self.inner.clamped_outcomes
    }
    #[getter]
    fn solver_iterations(&self) -> usize {
        self.inner.solver_iterations
    }
    /// The solver status: "converged", "max_iterations", "bound_hit", "fallback",
    /// "rejected" or "not_applicable".
    #[getter]
    fn status(&self) -> String {
        status_name(&self.inner)
    }
    #[getter]
    fn solver_status(&self) -> String {
        status_name(&self.inner)
    }
    #[getter]
    fn entropy_before(&self) -> f64 {
        self.inner.entropy_before
    }
    #[getter]
    fn entropy_after(&self) -> f64 {
        self.inner.entropy_after
    }
    #[getter]
    fn covariance_floor_applied(&self) -> bool {
        self.inner.covariance_floor_applied
    }
    #[getter]
    fn effective_sample_size(&self) -> Option<f64> {
        self.inner.effective_sample_size
    }
    #[getter]
    fn weights<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec_to_array(py, &self.inner.weights)
    }
    #[getter]
    fn notes(&self) -> Vec<String> {
        self.inner.notes.clone()
    }
    /// Every field as a plain dict (lists for arrays), as the CLI writes it to JSON.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_python(py, &self.inner)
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
            status_name(&self.inner)
        )
    }
}

// ------------------------------------------------------------------------------------
// Algorithms

fn ask_array<'py, A: SearchAlgorithm>(py: Python<'py>, alg: &mut A) -> Bound<'py, PyArray2<f64>> {
    let rows = alg.ask();
    rows_to_array(py, &rows, alg.dim())
}

fn tell_plain<A: SearchAlgorithm>(
    py: Python<'_>,
    alg: &mut A,
    thetas: &Bound<'_, PyAny>,
    rewards: &Bound<'_, PyAny>,
) -> PyResult<UpdateReport> {
    let thetas = read_rows("thetas", thetas, Some(alg.dim()))?;
    let rewards = read_vector("rewards", rewards, Some(thetas.len()))?;
    let inner = py
        .detach(|| alg.tell(&Batch::new(&thetas, &rewards)))
        .map_err(value_error)?;
    Ok(UpdateReport { inner })
}

/// Methods every algorithm class has; `$name` is the Python class name.
macro_rules! algorithm_common {
    ($ty:ident, $inner:ty) => {
        #[pymethods]
        impl $ty {
            /// The next population, an (N, d) float64 array.
            fn ask<'py>(&mut self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
                ask_array(py, &mut self.inner)
            }
            /// The current search distribution.
            #[getter]
            fn distribution(&self) -> Gaussian {
                Gaussian {
                    inner: self.inner.distribution().clone(),
                }
            }
            #[getter]
            fn dim(&self) -> usize {
                self.inner.dim()
            }
            #[getter]
            fn population_size(&self) -> usize {
                self.inner.population_size()
            }
            /// The number of completed updates.
            #[getter]
            fn iteration(&self) -> usize {
                self.inner.iteration()
            }
            #[getter]
            fn name(&self) -> &'static str {
                self.inner.name()
            }
            /// The resolved configuration, as a dict of keyword arguments.
            #[getter]
            fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
                to_python(py, self.inner.config())
            }
            /// An independent copy of the whole state (cheaper than a pickle round trip).
            fn copy(&self) -> Self {
                $ty {
                    inner: self.inner.clone(),
                }
            }
            fn __copy__(&self) -> Self {
                self.copy()
            }
            fn __deepcopy__(&self, _memo: &Bound<'_, PyAny>) -> Self {
                self.copy()
            }
            fn __repr__(&self) -> String {
                format!(
                    "{}(dim={}, population_size={}, iteration={})",
                    stringify!($ty),
                    self.inner.dim(),
                    self.inner.population_size(),
                    self.inner.iteration()
                )
            }
            #[staticmethod]
            fn _from_state(state: &[u8]) -> PyResult<Self> {
                let inner: $inner = from_state(state)?;
                Ok($ty { inner })
            }
            fn __reduce__<'py>(
                slf: &Bound<'py, Self>,
            ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
                let state = to_state(&slf.borrow().inner)?;
                reduce(slf.as_any(), state)
            }
        }
    };
}

/// Episodic REPS.
#[pyclass(module = "empowered._core", name = "Reps")]
pub struct Reps {
    inner: RsReps,
}

#[pymethods]
impl Reps {
    #[new]
    #[pyo3(signature = (distribution, **config))]
    fn new(
        py: Python<'_>,
        distribution: &Gaussian,
        config: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let config: RepsConfig = config_from(py, "Reps", config)?;
        let inner = RsReps::new(distribution.inner.clone(), config).map_err(value_error)?;
        Ok(Reps { inner })
    }

    /// Updates from an evaluated population: thetas (N, d), rewards (N,).
    fn tell(
        &mut self,
        py: Python<'_>,
        thetas: &Bound<'_, PyAny>,
        rewards: &Bound<'_, PyAny>,
    ) -> PyResult<UpdateReport> {
        tell_plain(py, &mut self.inner, thetas, rewards)
    }
}
algorithm_common!(Reps, RsReps);

/// MORE (model-based relative entropy stochastic search).
#[pyclass(module = "empowered._core", name = "More")]
pub struct More {
    inner: RsMore,
}

#[pymethods]
impl More {
    #[new]
    #[pyo3(signature = (distribution, **config))]
    fn new(
        py: Python<'_>,
        distribution: &Gaussian,
        config: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let config: MoreConfig = config_from(py, "More", config)?;
        let inner = RsMore::new(distribution.inner.clone(), config).map_err(value_error)?;
        Ok(More { inner })
    }

    /// Updates from an evaluated population: thetas (N, d), rewards (N,).
    fn tell(
        &mut self,
        py: Python<'_>,
        thetas: &Bound<'_, PyAny>,
        rewards: &Bound<'_, PyAny>,
    ) -> PyResult<UpdateReport> {
        tell_plain(py, &mut self.inner, thetas, rewards)
    }
}
algorithm_common!(More, RsMore);

/// CMA-ES (maximising), with the tutorial's defaults.
#[pyclass(module = "empowered._core", name = "CmaEs")]
pub struct CmaEs {
    inner: RsCmaEs,
}

#[pymethods]
impl CmaEs {
    #[new]
    #[pyo3(signature = (mean, sigma0, **config))]
    fn new(
        py: Python<'_>,
        mean: &Bound<'_, PyAny>,
        sigma0: f64,
        config: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let mean = read_vector("mean", mean, None)?;
        let dict = match config {
            Some(d) => d.copy()?,
            None => PyDict::new(py),
        };
        dict.set_item("sigma0", sigma0)?;
        let config: CmaEsConfig = config_from(py, "CmaEs", Some(&dict))?;
        let inner = RsCmaEs::new(mean, config).map_err(value_error)?;
        Ok(CmaEs { inner })
    }

    /// Updates from an evaluated population (rewards are maximised).
    fn tell(
        &mut self,
        py: Python<'_>,
        thetas: &Bound<'_, PyAny>,
        rewards: &Bound<'_, PyAny>,
    ) -> PyResult<UpdateReport> {
        tell_plain(py, &mut self.inner, thetas, rewards)
    }

    /// The step size σ.
    #[getter]
    fn sigma(&self) -> f64 {
        self.inner.sigma()
    }

    /// The covariance matrix C (the distribution's covariance is σ²C).
    #[getter]
    fn covariance<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let c = self.inner.covariance();
        let rows: Vec<Vec<f64>> = (0..c.nrows())
            .map(|i| c.row(i).iter().copied().collect())
            .collect();
        rows_to_array(py, &rows, c.ncols())
    }
}
algorithm_common!(CmaEs, RsCmaEs);

/// Empowered Skills: REPS plus β times the entropy of the outcomes.
#[pyclass(module = "empowered._core", name = "EmpoweredSkills")]
pub struct EmpoweredSkills {
    inner: RsEmpowered,
}

#[pymethods]
impl EmpoweredSkills {
    #[new]
    #[pyo3(signature = (distribution, lower=None, upper=None, *, categories=None, **config))]
    fn new(
        py: Python<'_>,
        distribution: &Gaussian,
        lower: Option<&Bound<'_, PyAny>>,
        upper: Option<&Bound<'_, PyAny>>,
        categories: Option<usize>,
        config: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let space = match (lower, upper, categories) {
            (Some(l), Some(u), None) => {
                let l = read_vector("lower", l, None)?;
                let u = read_vector("upper", u, Some(l.len()))?;
                OutcomeSpace::Continuous(BoxRegion::new(l, u).map_err(value_error)?)
            }
            (None, None, Some(k)) => OutcomeSpace::Finite { categories: k },
            _ => {
                return Err(value_error(
                    "give either the outcome region (lower, upper) or categories=K, not both",
                ))
            }
        };
        let config: EmpoweredConfig = config_from(py, "EmpoweredSkills", config)?;
        let inner =
            RsEmpowered::new(distribution.inner.clone(), space, config).map_err(value_error)?;
        Ok(EmpoweredSkills { inner })
    }

    /// Updates from an evaluated population: thetas (N, d), rewards (N,) and outcomes
    /// (N, m) in the outcome region, or (N,) integer categories in 0..K.
    fn tell(
        &mut self,
        py: Python<'_>,
        thetas: &Bound<'_, PyAny>,
        rewards: &Bound<'_, PyAny>,
        outcomes: &Bound<'_, PyAny>,
    ) -> PyResult<UpdateReport> {
        let alg = &mut self.inner;
        let thetas = read_rows("thetas", thetas, Some(alg.dim()))?;
        let n = thetas.len();
        let rewards = read_vector("rewards", rewards, Some(n))?;
        let outcomes = match alg.outcome_space() {
            OutcomeSpace::Continuous(region) => {
                let o = read_rows("outcomes", outcomes, Some(region.dim()))?;
                if o.len() != n {
                    return Err(value_error(format!(
                        "outcomes has {} rows, thetas {n}",
                        o.len()
                    )));
                }
                o
            }
            OutcomeSpace::Finite { .. } => {
                let a = read_array("outcomes", outcomes)?;
                let v = a.as_array();
                let shape = v.shape().to_vec();
                let ok = (shape.len() == 1 && shape[0] == n)
                    || (shape.len() == 2 && shape[0] == n && shape[1] == 1);
                if !ok {
                    return Err(value_error(format!(
                        "outcomes has shape {}, expected ({n},) category indices",
                        shape_str(&shape)
                    )));
                }
                v.iter().map(|&c| vec![c]).collect()
            }
        };
        let inner = py
            .detach(|| alg.tell(&Batch::with_outcomes(&thetas, &rewards, &outcomes)))
            .map_err(value_error)?;
        Ok(UpdateReport { inner })
    }

    /// The outcome region's lower corner (None for finite outcomes).
    #[getter]
    fn outcome_lower<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        match self.inner.outcome_space() {
            OutcomeSpace::Continuous(r) => Some(vec_to_array(py, r.lower())),
            OutcomeSpace::Finite { .. } => None,
        }
    }

    /// The outcome region's upper corner (None for finite outcomes).
    #[getter]
    fn outcome_upper<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        match self.inner.outcome_space() {
            OutcomeSpace::Continuous(r) => Some(vec_to_array(py, r.upper())),
            OutcomeSpace::Finite { .. } => None,
        }
    }

    /// K for finite outcomes, None for continuous ones.
    #[getter]
    fn categories(&self) -> Option<usize> {
        match self.inner.outcome_space() {
            OutcomeSpace::Finite { categories } => Some(*categories),
            OutcomeSpace::Continuous(_) => None,
        }
    }
}
algorithm_common!(EmpoweredSkills, RsEmpowered);

// ------------------------------------------------------------------------------------
// Contextual algorithms

/// The policy features by name: "linear" (the context) or "quadratic" (and its products).
fn context_features(name: &str) -> PyResult<ContextFeatures> {
    match name {
        "linear" => Ok(ContextFeatures::Linear),
        "quadratic" => Ok(ContextFeatures::Quadratic),
        other => Err(value_error(format!(
            "features must be \"linear\" or \"quadratic\", got {other:?}"
        ))),
    }
}

fn contextual_policy(
    distribution: &Gaussian,
    context_dim: usize,
    features: &str,
) -> PyResult<LinearGaussianPolicy> {
    LinearGaussianPolicy::with_features(
        distribution.inner.clone(),
        context_dim,
        Arc::new(context_features(features)?),
    )
    .map_err(value_error)
}

fn contextual_ask<'py, A: ContextualSearchAlgorithm>(
    py: Python<'py>,
    alg: &mut A,
    contexts: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let contexts = read_rows("contexts", contexts, Some(alg.policy().context_dim()))?;
    check_alloc(contexts.len(), alg.policy().dim(), "ask(contexts)")?;
    let rows = alg.ask(&contexts).map_err(value_error)?;
    Ok(rows_to_array(py, &rows, alg.policy().dim()))
}

/// Methods both contextual classes have.
macro_rules! contextual_common {
    ($ty:ident) => {
        #[pymethods]
        impl $ty {
            /// One θ per context: contexts (N, c) in, an (N, d) float64 array out.
            fn ask<'py>(
                &mut self,
                py: Python<'py>,
                contexts: &Bound<'py, PyAny>,
            ) -> PyResult<Bound<'py, PyArray2<f64>>> {
                contextual_ask(py, &mut self.inner, contexts)
            }
            /// The mean a + A·φ(c) of π(θ | c), a (d,) array.
            fn mean<'py>(
                &self,
                py: Python<'py>,
                context: &Bound<'py, PyAny>,
            ) -> PyResult<Bound<'py, PyArray1<f64>>> {
                let c = read_vector("context", context, Some(self.inner.policy().context_dim()))?;
                let m = self.inner.policy().mean(&c).map_err(value_error)?;
                Ok(vec_to_array(py, &m))
            }
            /// π(· | c) as a Gaussian.
            fn conditional(&self, context: &Bound<'_, PyAny>) -> PyResult<Gaussian> {
                let c = read_vector("context", context, Some(self.inner.policy().context_dim()))?;
                let inner = self.inner.policy().conditional(&c).map_err(value_error)?;
                Ok(Gaussian { inner })
            }
            /// The offset a, (d,).
            #[getter]
            fn offset<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
                vec_to_array(py, self.inner.policy().offset().as_slice())
            }
            /// The gain A, (d, features).
            #[getter]
            fn gain<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
                let g = self.inner.policy().gain();
                let rows: Vec<Vec<f64>> = (0..g.nrows())
                    .map(|r| g.row(r).iter().copied().collect())
                    .collect();
                rows_to_array(py, &rows, g.ncols())
            }
            /// The covariance Σ, (d, d).
            #[getter]
            fn cov<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
                let c = self.inner.policy().cov();
                let rows: Vec<Vec<f64>> = (0..c.nrows())
                    .map(|r| c.row(r).iter().copied().collect())
                    .collect();
                rows_to_array(py, &rows, c.ncols())
            }
            /// Entropy of π(· | c) in nats (the same for every c).
            #[getter]
            fn entropy(&self) -> f64 {
                self.inner.policy().entropy()
            }
            #[getter]
            fn dim(&self) -> usize {
                self.inner.policy().dim()
            }
            #[getter]
            fn context_dim(&self) -> usize {
                self.inner.policy().context_dim()
            }
            /// The number of completed updates.
            #[getter]
            fn iteration(&self) -> usize {
                self.inner.iteration()
            }
            #[getter]
            fn name(&self) -> &'static str {
                self.inner.name()
            }
            /// The resolved configuration, as a dict of keyword arguments.
            #[getter]
            fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
                to_python(py, self.inner.config())
            }
            fn __repr__(&self) -> String {
                format!(
                    "{}(dim={}, context_dim={}, iteration={})",
                    stringify!($ty),
                    self.inner.policy().dim(),
                    self.inner.policy().context_dim(),
                    self.inner.iteration()
                )
            }
        }
    };
}

/// Contextual REPS: a linear-Gaussian policy π(θ | c) = N(a + A·φ(c), Σ).
#[pyclass(module = "empowered._core", name = "ContextualReps")]
pub struct ContextualReps {
    inner: RsContextualReps,
}

#[pymethods]
impl ContextualReps {
    #[new]
    #[pyo3(signature = (distribution, context_dim, *, features="linear", **config))]
    fn new(
        py: Python<'_>,
        distribution: &Gaussian,
        context_dim: usize,
        features: &str,
        config: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let policy = contextual_policy(distribution, context_dim, features)?;
        let config: ContextualRepsConfig = config_from(py, "ContextualReps", config)?;
        let inner = RsContextualReps::new(policy, config).map_err(value_error)?;
        Ok(ContextualReps { inner })
    }

    /// Updates from thetas (N, d), their contexts (N, c) and rewards (N,).
    fn tell(
        &mut self,
        py: Python<'_>,
        thetas: &Bound<'_, PyAny>,
        contexts: &Bound<'_, PyAny>,
        rewards: &Bound<'_, PyAny>,
    ) -> PyResult<UpdateReport> {
        let alg = &mut self.inner;
        let thetas = read_rows("thetas", thetas, Some(alg.policy().dim()))?;
        let contexts = read_rows("contexts", contexts, Some(alg.policy().context_dim()))?;
        let rewards = read_vector("rewards", rewards, Some(thetas.len()))?;
        let inner = py
            .detach(|| alg.tell(&ContextualBatch::new(&contexts, &thetas, &rewards)))
            .map_err(value_error)?;
        Ok(UpdateReport { inner })
    }
}
contextual_common!(ContextualReps);

/// Contextual Empowered Skills over the outcome box [lower, upper].
#[pyclass(module = "empowered._core", name = "ContextualEmpoweredSkills")]
pub struct ContextualEmpoweredSkills {
    inner: RsContextualEmpowered,
}

#[pymethods]
impl ContextualEmpoweredSkills {
    #[new]
    #[pyo3(signature = (distribution, context_dim, lower, upper, *, features="linear", **config))]
    fn new(
        py: Python<'_>,
        distribution: &Gaussian,
        context_dim: usize,
        lower: &Bound<'_, PyAny>,
        upper: &Bound<'_, PyAny>,
        features: &str,
        config: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let policy = contextual_policy(distribution, context_dim, features)?;
        let l = read_vector("lower", lower, None)?;
        let u = read_vector("upper", upper, Some(l.len()))?;
        let region = BoxRegion::new(l, u).map_err(value_error)?;
        let config: ContextualEmpoweredConfig =
            config_from(py, "ContextualEmpoweredSkills", config)?;
        let inner = RsContextualEmpowered::new(policy, region, config).map_err(value_error)?;
        Ok(ContextualEmpoweredSkills { inner })
    }

    /// Updates from thetas (N, d), their contexts (N, c), rewards (N,) and outcomes
    /// (N, m) in the outcome region.
    fn tell(
        &mut self,
        py: Python<'_>,
        thetas: &Bound<'_, PyAny>,
        contexts: &Bound<'_, PyAny>,
        rewards: &Bound<'_, PyAny>,
        outcomes: &Bound<'_, PyAny>,
    ) -> PyResult<UpdateReport> {
        let alg = &mut self.inner;
        let thetas = read_rows("thetas", thetas, Some(alg.policy().dim()))?;
        let n = thetas.len();
        let contexts = read_rows("contexts", contexts, Some(alg.policy().context_dim()))?;
        let rewards = read_vector("rewards", rewards, Some(n))?;
        let outcomes = read_rows("outcomes", outcomes, None)?;
        let inner = py
            .detach(|| {
                alg.tell(&ContextualBatch::with_outcomes(
                    &contexts, &thetas, &rewards, &outcomes,
                ))
            })
            .map_err(value_error)?;
        Ok(UpdateReport { inner })
    }
}
contextual_common!(ContextualEmpoweredSkills);

// ------------------------------------------------------------------------------------
// Tasks

/// The rollout seed of sample `index` of iteration `iteration`, as the experiment runner
/// derives it: the task's randomness depends on (seed, iteration, index), not on the worker.
fn rollout_seed(seed: u64, iteration: u64, index: u64) -> u64 {
    derive_seed(seed, &[domain::ROLLOUT, iteration, index])
}

fn run_rollouts<T: Task>(
    py: Python<'_>,
    task: &T,
    thetas: &Bound<'_, PyAny>,
    seed: u64,
    iteration: u64,
    start: u64,
) -> PyResult<(Vec<f64>, Vec<Vec<f64>>)> {
    let thetas = read_rows("thetas", thetas, Some(task.parameter_dim()))?;
    let results: Result<Vec<Rollout>, TaskError> = py.detach(|| {
        thetas
            .par_iter()
            .enumerate()
            .map(|(i, t)| task.rollout(t, rollout_seed(seed, iteration, start + i as u64)))
            .collect()
    });
    let results = results.map_err(value_error)?;
    Ok(results.into_iter().map(|r| (r.reward, r.outcome)).unzip())
}

macro_rules! task_common {
    ($ty:ident, $inner:ty, $config:ty) => {
        #[pymethods]
        impl $ty {
            /// Length of θ.
            #[getter]
            fn dim(&self) -> usize {
                self.inner.parameter_dim()
            }
            /// Length of the outcome vector.
            #[getter]
            fn outcome_dim(&self) -> usize {
                self.inner.outcome_dim()
            }
            #[getter]
            fn initial_mean<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
                vec_to_array(py, &self.inner.initial_mean())
            }
            #[getter]
            fn initial_std<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
                vec_to_array(py, &self.inner.initial_std())
            }
            /// The initial search distribution N(initial_mean, diag(initial_std²)).
            fn initial_distribution(&self) -> PyResult<Gaussian> {
                let var = self.inner.initial_std().iter().map(|s| s * s).collect();
                let inner =
                    RsGaussian::diagonal(self.inner.initial_mean(), var).map_err(value_error)?;
                Ok(Gaussian { inner })
            }
            #[getter]
            fn outcome_lower<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
                vec_to_array(py, &self.inner.outcome_region().lower)
            }
            #[getter]
            fn outcome_upper<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
                vec_to_array(py, &self.inner.outcome_region().upper)
            }
            #[getter]
            fn name(&self) -> String {
                self.inner.name().to_string()
            }
            /// The resolved configuration, as a dict of keyword arguments.
            #[getter]
            fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
                to_python(py, self.inner.config())
            }
            /// One rollout: `(reward, outcome)`. Its noise comes from
            /// (seed, iteration, index), as sample `index` of `rollouts`.
            #[pyo3(signature = (theta, seed=0, iteration=0, index=0))]
            fn rollout<'py>(
                &self,
                py: Python<'py>,
                theta: &Bound<'py, PyAny>,
                seed: u64,
                iteration: u64,
                index: u64,
            ) -> PyResult<(f64, Bound<'py, PyArray1<f64>>)> {
                let theta = read_vector("theta", theta, Some(self.inner.parameter_dim()))?;
                let r = self
                    .inner
                    .rollout(&theta, rollout_seed(seed, iteration, index))
                    .map_err(value_error)?;
                Ok((r.reward, vec_to_array(py, &r.outcome)))
            }
            /// Rollouts of every row of `thetas`, in parallel with the GIL released:
            /// `(rewards (N,), outcomes (N, m))`. Row i is sample `start + i`.
            #[pyo3(signature = (thetas, seed=0, iteration=0, start=0))]
            fn rollouts<'py>(
                &self,
                py: Python<'py>,
                thetas: &Bound<'py, PyAny>,
                seed: u64,
                iteration: u64,
                start: u64,
            ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray2<f64>>)> {
                let (r, o) = run_rollouts(py, &self.inner, thetas, seed, iteration, start)?;
                Ok((
                    vec_to_array(py, &r),
                    rows_to_array(py, &o, self.inner.outcome_dim()),
                ))
            }
            fn __repr__(&self) -> String {
                format!(
                    "{}(dim={}, outcome_dim={})",
                    stringify!($ty),
                    self.inner.parameter_dim(),
                    self.inner.outcome_dim()
                )
            }
            #[staticmethod]
            fn _from_state(state: &[u8]) -> PyResult<Self> {
                let config: $config = from_state(state)?;
                let inner = <$inner>::new(config).map_err(value_error)?;
                Ok($ty { inner })
            }
            fn __reduce__<'py>(
                slf: &Bound<'py, Self>,
            ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
                let state = to_state(slf.get().inner.config())?;
                reduce(slf.as_any(), state)
            }
        }
    };
}

/// The 5-link planar reaching arm of the thesis's section 5.1.
#[pyclass(module = "empowered._core", name = "Reaching", frozen)]
pub struct Reaching {
    inner: ReachingTask,
}

#[pymethods]
impl Reaching {
    #[new]
    #[pyo3(signature = (**config))]
    fn new(py: Python<'_>, config: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let config: ReachingConfig = config_from(py, "Reaching", config)?;
        let inner = ReachingTask::new(config).map_err(value_error)?;
        Ok(Reaching { inner })
    }
}
task_common!(Reaching, ReachingTask, ReachingConfig);

/// Robot table tennis of the thesis's section 5.2.
#[pyclass(module = "empowered._core", name = "TableTennis", frozen)]
pub struct TableTennis {
    inner: TableTennisTask,
}

#[pymethods]
impl TableTennis {
    #[new]
    #[pyo3(signature = (**config))]
    fn new(py: Python<'_>, config: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let config: TableTennisConfig = config_from(py, "TableTennis", config)?;
        let inner = py
            .detach(|| TableTennisTask::new(config))
            .map_err(value_error)?;
        Ok(TableTennis { inner })
    }
}
task_common!(TableTennis, TableTennisTask, TableTennisConfig);

// ------------------------------------------------------------------------------------
// Metrics

fn read_points(points: &Bound<'_, PyAny>) -> PyResult<Vec<Vec<f64>>> {
    let p = read_rows("points", points, None)?;
    if p.first().is_some_and(|r| r.is_empty()) {
        return Err(value_error(
            "points has shape (N, 0); give at least one column",
        ));
    }
    if let Some((i, j)) = p
        .iter()
        .enumerate()
        .find_map(|(i, r)| r.iter().position(|v| !v.is_finite()).map(|j| (i, j)))
    {
        return Err(value_error(format!("points[{i}, {j}] is not finite")));
    }
    Ok(p)
}

/// Entropy (nats) of the Gaussian fitted to the points, an (N, d) array with N ≥ 2.
#[pyfunction]
fn gaussian_entropy(py: Python<'_>, points: &Bound<'_, PyAny>) -> PyResult<f64> {
    let p = read_points(points)?;
    if p.len() < 2 {
        return Err(value_error("gaussian_entropy needs at least 2 points"));
    }
    Ok(py.detach(|| empowered::metrics::gaussian_fit_entropy(&p)))
}

/// Kozachenko–Leonenko k-nearest-neighbour entropy estimate (nats); needs N > k ≥ 1.
#[pyfunction]
#[pyo3(signature = (points, k=3))]
fn knn_entropy(py: Python<'_>, points: &Bound<'_, PyAny>, k: usize) -> PyResult<f64> {
    let p = read_points(points)?;
    if k == 0 || p.len() <= k {
        return Err(value_error(format!(
            "knn_entropy needs 1 ≤ k < N, got k = {k} and N = {}",
            p.len()
        )));
    }
    Ok(py.detach(|| empowered::metrics::knn_entropy(&p, k)))
}

// ------------------------------------------------------------------------------------
// Benchmark support

fn time_clone_ask_tell<A: SearchAlgorithm + Clone>(
    alg: &A,
    rewards: &[f64],
    outcomes: Option<&[Vec<f64>]>,
    repeats: usize,
) -> Result<Vec<u64>, empowered::Error> {
    let mut times = Vec::with_capacity(repeats);
    for _ in 0..repeats {
        let start = std::time::Instant::now();
        let mut a = alg.clone();
        let t = a.ask();
        let batch = match outcomes {
            Some(o) => Batch::with_outcomes(&t, rewards, o),
            None => Batch::new(&t, rewards),
        };
        std::hint::black_box(a.tell(&batch)?);
        times.push(start.elapsed().as_nanos() as u64);
    }
    Ok(times)
}

/// Benchmark support (`python/benchmarks/bench_ask_tell.py`): the nanoseconds of
/// `repeats` clone + ask + tell runs of `algorithm`'s current state, timed in Rust, so the
/// benchmark can interleave them with the same work called from Python.
#[pyfunction]
#[pyo3(signature = (algorithm, rewards, outcomes=None, repeats=100))]
fn _time_ask_tell(
    py: Python<'_>,
    algorithm: &Bound<'_, PyAny>,
    rewards: &Bound<'_, PyAny>,
    outcomes: Option<&Bound<'_, PyAny>>,
    repeats: usize,
) -> PyResult<Vec<u64>> {
    check_alloc(repeats, 1, "repeats")?;
    let rewards = read_vector("rewards", rewards, None)?;
    let outcomes = outcomes
        .map(|o| read_rows("outcomes", o, None))
        .transpose()?;
    let o = outcomes.as_deref();
    let result = if let Ok(a) = algorithm.cast::<EmpoweredSkills>() {
        let inner = a.borrow().inner.clone();
        py.detach(|| time_clone_ask_tell(&inner, &rewards, o, repeats))
    } else if let Ok(a) = algorithm.cast::<Reps>() {
        let inner = a.borrow().inner.clone();
        py.detach(|| time_clone_ask_tell(&inner, &rewards, None, repeats))
    } else if let Ok(a) = algorithm.cast::<CmaEs>() {
        let inner = a.borrow().inner.clone();
        py.detach(|| time_clone_ask_tell(&inner, &rewards, None, repeats))
    } else if let Ok(a) = algorithm.cast::<More>() {
        let inner = a.borrow().inner.clone();
        py.detach(|| time_clone_ask_tell(&inner, &rewards, None, repeats))
    } else {
        return Err(value_error(
            "algorithm must be Reps, More, CmaEs or EmpoweredSkills",
        ));
    };
    result.map_err(value_error)
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Gaussian>()?;
    m.add_class::<UpdateReport>()?;
    m.add_class::<Reps>()?;
    m.add_class::<More>()?;
    m.add_class::<CmaEs>()?;
    m.add_class::<EmpoweredSkills>()?;
    m.add_class::<ContextualReps>()?;
    m.add_class::<ContextualEmpoweredSkills>()?;
    m.add_class::<Reaching>()?;
    m.add_class::<TableTennis>()?;
    m.add_function(wrap_pyfunction!(gaussian_entropy, m)?)?;
    m.add_function(wrap_pyfunction!(knn_entropy, m)?)?;
    m.add_function(wrap_pyfunction!(_time_ask_tell, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
