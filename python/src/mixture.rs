//! Mixture Empowered Skills: `MixtureEmpoweredSkills`, its search distribution
//! `GaussianMixture` and its `MixtureReport`.
//!
//! The Rust algorithm does not implement `SearchAlgorithm` (its distribution is a mixture,
//! its report a `MixtureReport`), so the class stands on its own rather than under the
//! `SearchAlgorithm` base; the Python layer (`empowered/_mixture.py`) puts it under the
//! Python `SearchAlgorithm`. Keywords are flat: `components`, `adaptation` and `bound_fit`
//! go to `MixtureConfig`, every other one to its Empowered Skills part.

use crate::algorithms::read_outcomes;
use crate::convert::{
    check_alloc, class_repr, config_from, from_state, read_array, read_box, read_failed, read_rows,
    read_vector, reduce, rows_to_array, runtime_error, size, to_python, to_state, value_error,
    vec_to_array, Reduced,
};
use crate::gaussian::Gaussian;
use crate::report::UpdateReport;
use empowered::mixture::{
    GaussianMixture as RsMixture, MixtureConfig, MixtureEmpoweredSkills as RsMixtureEs,
    MixtureReport as RsMixtureReport,
};
use empowered::{Batch, OutcomeSpace};
use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

/// The `MixtureConfig` fields outside its Empowered Skills part.
const MIXTURE_FIELDS: [&str; 3] = ["components", "adaptation", "bound_fit"];

/// A Gaussian mixture π(θ) = Σ_k w_k N(θ; m_k, Σ_k) with normalised weights.
#[pyclass(module = "empowered._core", name = "GaussianMixture", frozen)]
#[derive(Clone)]
pub struct GaussianMixture {
    inner: RsMixture,
}

#[pymethods]
impl GaussianMixture {
    /// From weights (> 0, summing to one within 1e-9) and a sequence of `Gaussian`s of one
    /// dimension.
    #[new]
    fn new(weights: &Bound<'_, PyAny>, components: &Bound<'_, PyAny>) -> PyResult<Self> {
        let mut comps = Vec::new();
        for item in components.try_iter()? {
            let item = item?;
            let g = item.cast::<Gaussian>().map_err(|_| {
                PyTypeError::new_err(format!(
                    "components must be Gaussians, got {}",
                    item.get_type()
                        .name()
                        .map_or_else(|_| "?".into(), |n| n.to_string())
                ))
            })?;
            comps.push(g.get().inner.clone());
        }
        let weights = read_vector("weights", weights, Some(comps.len()))?;
        let inner = RsMixture::new(weights, comps).map_err(value_error)?;
        Ok(GaussianMixture { inner })
    }

    #[getter]
    fn dim(&self) -> usize {
        self.inner.dim()
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    /// The weights w_k, (K,).
    #[getter]
    fn weights<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec_to_array(py, self.inner.weights())
    }

    /// The component means, (K, d).
    #[getter]
    fn means<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let c = self.inner.components();
        Array2::from_shape_fn((c.len(), self.inner.dim()), |(k, i)| c[k].mean()[i]).into_pyarray(py)
    }

    /// The component covariances, (K, d, d).
    #[getter]
    fn covs<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray3<f64>> {
        let c = self.inner.components();
        let d = self.inner.dim();
        Array3::from_shape_fn((c.len(), d, d), |(k, i, j)| c[k].cov()[(i, j)]).into_pyarray(py)
    }

    /// The components as `Gaussian`s.
    #[getter]
    fn components(&self) -> Vec<Gaussian> {
        self.inner
            .components()
            .iter()
            .map(|g| Gaussian { inner: g.clone() })
            .collect()
    }

    /// ln π(x): a float for one point (d,), an (n,) array for points (n, d).
    fn log_pdf<'py>(&self, py: Python<'py>, x: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let d = self.inner.dim();
        if read_array("x", x)?.as_array().ndim() == 1 {
            let x = read_vector("x", x, Some(d))?;
            let v = self.inner.log_pdf(&x).map_err(value_error)?;
            return Ok(v.into_pyobject(py)?.into_any());
        }
        let rows = read_rows("x", x, Some(d))?;
        let v = rows
            .iter()
            .map(|r| self.inner.log_pdf(r))
            .collect::<Result<Vec<_>, _>>()
            .map_err(value_error)?;
        Ok(vec_to_array(py, &v).into_any())
    }

    /// The responsibilities p(k | x) of one point (d,), (K,).
    fn responsibilities<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let x = read_vector("x", x, Some(self.inner.dim()))?;
        let r = self.inner.responsibilities(&x).map_err(value_error)?;
        Ok(vec_to_array(py, &r))
    }

    /// `n` samples, (n, d), stratified over the components as `ask` draws them at
    /// iteration 0: component k draws its largest-remainder share of n·w_k, in component
    /// order, and sample i comes from the stream (seed, i).
    #[pyo3(signature = (n, seed=0))]
    fn sample<'py>(
        &self,
        py: Python<'py>,
        n: i64,
        seed: u64,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let n = size("n", n)?;
        check_alloc(n, self.inner.dim(), "sample")?;
        let (rows, _) = self.inner.sample_stratified(n, seed, 0);
        Ok(rows_to_array(py, &rows, self.inner.dim()))
    }

    /// The component of every sample `sample(n, seed)` draws, (n,) (the same for every
    /// seed: the allocation depends on the weights only).
    fn sample_labels(&self, n: i64) -> PyResult<Vec<usize>> {
        let n = size("n", n)?;
        check_alloc(n, 1, "sample_labels")?;
        let counts = self.inner.allocation(n);
        Ok(counts
            .iter()
            .enumerate()
            .flat_map(|(k, &c)| std::iter::repeat_n(k, c))
            .collect())
    }

    /// The mixture's mean and covariance as a `Gaussian` (its moment-matched Gaussian).
    fn moment_matched(&self) -> PyResult<Gaussian> {
        let inner = self.inner.moment_matched().map_err(value_error)?;
        Ok(Gaussian { inner })
    }

    /// H(w) + Σ_k w_k H(N_k) in nats: the entropy of the joint over (component, θ), an
    /// upper bound on the mixture's entropy.
    fn joint_entropy(&self) -> f64 {
        self.inner.joint_entropy()
    }

    fn __repr__(&self) -> String {
        format!(
            "GaussianMixture(components={}, dim={})",
            self.inner.len(),
            self.inner.dim()
        )
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<GaussianMixture>()
            .is_ok_and(|o| o.get().inner == self.inner)
    }

    #[staticmethod]
    fn _from_state(state: &[u8]) -> PyResult<Self> {
        Ok(GaussianMixture {
            inner: from_state(state)?,
        })
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Reduced<'py>> {
        reduce(slf.as_any(), to_state(&slf.get().inner)?)
    }
}

/// The `MixtureReport` fields beside `update`, which `to_dict` puts beside the update's
/// own (no name is shared).
const REPORT_FIELDS: [&str; 13] = [
    "sample_weight_kl",
    "sample_component_kl",
    "component_samples",
    "weight_kl",
    "component_kl",
    "joint_kl",
    "fit_step",
    "ml_joint_kl",
    "deleted",
    "added",
    "components_before",
    "components_after",
    "weights_after",
];

/// The report as one flat dict: the update's fields, then the mixture's.
fn flat_dict<'py>(py: Python<'py>, report: &RsMixtureReport) -> PyResult<Bound<'py, PyAny>> {
    let nested = to_python(py, report)?.cast_into::<PyDict>()?;
    let flat = nested
        .get_item("update")?
        .ok_or_else(|| runtime_error("the report has no update"))?
        .cast_into::<PyDict>()?;
    for key in REPORT_FIELDS {
        let v = nested
            .get_item(key)?
            .ok_or_else(|| runtime_error(format!("the report has no {key}")))?;
        if flat.contains(key)? {
            return Err(runtime_error(format!(
                "the report's {key} is in its update too"
            )));
        }
        flat.set_item(key, v)?;
    }
    if nested.len() != REPORT_FIELDS.len() + 1 {
        return Err(runtime_error(
            "the mixture report has fields REPORT_FIELDS does not list",
        ));
    }
    Ok(flat.into_any())
}

/// What one mixture `tell` did: every `UpdateReport` field of the dual over the joint
/// samples (inherited), and the KL split, the fit and the components that came and went.
#[pyclass(module = "empowered._core", name = "MixtureReport", extends = UpdateReport, frozen)]
pub struct MixtureReport {
    inner: RsMixtureReport,
}

impl MixtureReport {
    fn create(py: Python<'_>, inner: RsMixtureReport) -> PyResult<Py<Self>> {
        let base = UpdateReport {
            inner: inner.update.clone(),
        };
        Py::new(
            py,
            PyClassInitializer::from(base).add_subclass(MixtureReport { inner }),
        )
    }
}

#[pymethods]
impl MixtureReport {
    /// The dual's report alone, as an `UpdateReport`.
    #[getter]
    fn update(&self) -> UpdateReport {
        UpdateReport {
            inner: self.inner.update.clone(),
        }
    }
    /// The fitted joint KL KL(w' ‖ w) + Σ_k w'_k KL(N'_k ‖ N_k), an upper bound on the
    /// mixture's KL (before any add or delete).
    #[getter]
    fn joint_kl(&self) -> f64 {
        self.inner.joint_kl
    }
    /// KL(w' ‖ w) of the fitted weights.
    #[getter]
    fn weight_kl(&self) -> f64 {
        self.inner.weight_kl
    }
    /// KL(N'_k ‖ N_k) of every fitted component, (K,).
    #[getter]
    fn component_kl<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec_to_array(py, &self.inner.component_kl)
    }
    /// The part of the sample KL that moves the weights.
    #[getter]
    fn sample_weight_kl(&self) -> f64 {
        self.inner.sample_weight_kl
    }
    /// Per component, the KL of its reweighted samples from uniform, (K,).
    #[getter]
    fn sample_component_kl<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec_to_array(py, &self.inner.sample_component_kl)
    }
    /// The samples each component drew.
    #[getter]
    fn component_samples(&self) -> Vec<usize> {
        self.inner.component_samples.clone()
    }
    /// The step t ∈ [0, 1] of the bounded fit (1: the ML fit itself).
    #[getter]
    fn fit_step(&self) -> f64 {
        self.inner.fit_step
    }
    /// The ML fit's joint KL before the bound moved it back.
    #[getter]
    fn ml_joint_kl(&self) -> f64 {
        self.inner.ml_joint_kl
    }
    /// The deleted components, as dicts (component, weight, kl_bound).
    #[getter]
    fn deleted<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_python(py, &self.inner.deleted)
    }
    /// The added component as a dict (sample, score, parent, weight, kl_bound), or None.
    #[getter]
    fn added<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_python(py, &self.inner.added)
    }
    #[getter]
    fn components_before(&self) -> usize {
        self.inner.components_before
    }
    #[getter]
    fn components_after(&self) -> usize {
        self.inner.components_after
    }
    /// The weights after the update, (K,).
    #[getter]
    fn weights_after<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec_to_array(py, &self.inner.weights_after)
    }
    /// Every field as one flat plain dict: the `UpdateReport` fields of the dual, then the
    /// mixture's own.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        flat_dict(py, &self.inner)
    }
    /// The report from its `to_dict()`.
    #[staticmethod]
    fn _from_dict(py: Python<'_>, state: &Bound<'_, PyAny>) -> PyResult<Py<Self>> {
        let flat = state
            .cast::<PyDict>()
            .map_err(|_| value_error("invalid pickled state: not a dict"))?
            .copy()?;
        let nested = PyDict::new(py);
        for key in REPORT_FIELDS {
            if let Some(v) = flat.get_item(key)? {
                nested.set_item(key, v)?;
                flat.del_item(key)?;
            }
        }
        nested.set_item("update", flat)?;
        let inner = pythonize::depythonize(nested.as_any())
            .map_err(|e| value_error(format!("invalid pickled state: {e}")))?;
        Self::create(py, inner)
    }
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Reduced<'py>> {
        let py = slf.py();
        let ctor = slf.get_type().getattr("_from_dict")?;
        let args = PyTuple::new(py, [flat_dict(py, &slf.get().inner)?])?;
        Ok((ctor, args))
    }
    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<MixtureReport>()
            .is_ok_and(|o| o.get().inner == self.inner)
    }
    fn __repr__(&self) -> String {
        format!(
            "MixtureReport(iteration={}, kl={:.6}, joint_kl={:.6}, components={} -> {})",
            self.inner.update.iteration,
            self.inner.update.kl,
            self.inner.joint_kl,
            self.inner.components_before,
            self.inner.components_after
        )
    }
}

/// Mixture Empowered Skills over the outcome box [lower, upper].
#[pyclass(module = "empowered._core", name = "MixtureEmpoweredSkills")]
pub struct MixtureEmpoweredSkills {
    inner: RsMixtureEs,
}

/// The flat keywords as a `MixtureConfig`.
fn mixture_config(py: Python<'_>, kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<MixtureConfig> {
    let empowered = match kwargs {
        Some(d) => d.copy()?,
        None => PyDict::new(py),
    };
    let top = PyDict::new(py);
    for key in MIXTURE_FIELDS {
        if let Some(v) = empowered.get_item(key)? {
            top.set_item(key, v)?;
            empowered.del_item(key)?;
        }
    }
    top.set_item("empowered", empowered)?;
    config_from(py, "MixtureEmpoweredSkills", Some(&top))
}

#[pymethods]
impl MixtureEmpoweredSkills {
    #[new]
    #[pyo3(signature = (distribution, lower, upper, **config))]
    fn new(
        py: Python<'_>,
        distribution: &Gaussian,
        lower: &Bound<'_, PyAny>,
        upper: &Bound<'_, PyAny>,
        config: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let space = OutcomeSpace::Continuous(read_box(lower, upper)?);
        let config = mixture_config(py, config)?;
        let inner =
            RsMixtureEs::new(distribution.inner.clone(), space, config).map_err(value_error)?;
        Ok(MixtureEmpoweredSkills { inner })
    }

    /// The next population, (N, d): every component its share of it.
    fn ask<'py>(&mut self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let rows = self.inner.ask();
        rows_to_array(py, &rows, self.inner.dim())
    }

    /// Updates from thetas (N, d), rewards (N,) and outcomes (N, m) in the outcome region.
    /// θ that `ask` did not propose are labelled by their most responsible component. A
    /// refused batch leaves the algorithm as it was. `failed` (N,) booleans mark the
    /// rollouts that failed, whose outcomes a diversity target leaves out.
    #[pyo3(signature = (thetas, rewards, outcomes, failed=None))]
    fn tell(
        &mut self,
        py: Python<'_>,
        thetas: &Bound<'_, PyAny>,
        rewards: &Bound<'_, PyAny>,
        outcomes: &Bound<'_, PyAny>,
        failed: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Py<MixtureReport>> {
        let thetas = read_rows("thetas", thetas, Some(self.inner.dim()))?;
        let rewards = read_vector("rewards", rewards, Some(thetas.len()))?;
        let outcomes = read_outcomes(
            Some(self.inner.outcome_space()),
            "MixtureEmpoweredSkills",
            outcomes,
            thetas.len(),
        )?;
        let failed = read_failed(failed, thetas.len())?;
        let batch = Batch::with_outcomes(&thetas, &rewards, &outcomes).with_failures(&failed);
        let alg = &mut self.inner;
        let report = py.detach(|| alg.tell(&batch)).map_err(value_error)?;
        MixtureReport::create(py, report)
    }

    /// The current search distribution.
    #[getter]
    fn distribution(&self) -> GaussianMixture {
        GaussianMixture {
            inner: self.inner.distribution().clone(),
        }
    }

    /// The components that drew the last `ask`'s samples, in its order (None before the
    /// first `ask` and after a `tell`).
    #[getter]
    fn last_labels(&self) -> Option<Vec<usize>> {
        self.inner.last_labels().map(<[usize]>::to_vec)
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
        "mixture-empowered"
    }
    /// The resolved configuration as flat keyword arguments: the Empowered Skills fields,
    /// then components, adaptation and bound_fit.
    #[getter]
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let c = self.inner.config();
        let dict = to_python(py, &c.empowered)?.cast_into::<PyDict>()?;
        dict.set_item("components", c.components)?;
        dict.set_item("adaptation", to_python(py, &c.adaptation)?)?;
        dict.set_item("bound_fit", c.bound_fit)?;
        Ok(dict.into_any())
    }
    /// The outcome region's lower corner.
    #[getter]
    fn outcome_lower<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        match self.inner.outcome_space() {
            OutcomeSpace::Continuous(r) => Some(vec_to_array(py, r.lower())),
            OutcomeSpace::Finite { .. } => None,
        }
    }
    /// The outcome region's upper corner.
    #[getter]
    fn outcome_upper<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        match self.inner.outcome_space() {
            OutcomeSpace::Continuous(r) => Some(vec_to_array(py, r.upper())),
            OutcomeSpace::Finite { .. } => None,
        }
    }
    /// An independent copy of the whole state.
    fn copy(&self) -> Self {
        MixtureEmpoweredSkills {
            inner: self.inner.clone(),
        }
    }
    fn __copy__(&self) -> Self {
        self.copy()
    }
    fn __deepcopy__(&self, _memo: &Bound<'_, PyAny>) -> Self {
        self.copy()
    }
    fn __repr__(slf: &Bound<'_, Self>) -> PyResult<String> {
        let alg = &slf.borrow().inner;
        let fields = [
            ("dim", alg.dim()),
            ("population_size", alg.population_size()),
            ("iteration", alg.iteration()),
        ];
        class_repr(slf.as_any(), &fields)
    }
    #[staticmethod]
    fn _from_state(state: &[u8]) -> PyResult<Self> {
        let inner: RsMixtureEs = from_state(state)?;
        inner.config().validate().map_err(value_error)?;
        Ok(MixtureEmpoweredSkills { inner })
    }
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Reduced<'py>> {
        let state = to_state(&slf.borrow().inner)?;
        reduce(slf.as_any(), state)
    }
}

/// Adds the mixture classes to the module.
pub(crate) fn add_classes(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<GaussianMixture>()?;
    m.add_class::<MixtureReport>()?;
    m.add_class::<MixtureEmpoweredSkills>()?;
    Ok(())
}
