//! The contextual algorithms. `ContextualSearchAlgorithm` is a real base class holding
//! either Rust algorithm behind [`Contextual`], with every method they share (ask per
//! context, the policy's accessors, the validated tell); its subclasses `ContextualReps`
//! and `ContextualEmpoweredSkills` add their constructor and their `tell`'s signature.

use crate::convert::{
    check_alloc, class_repr, config_from, from_state, matrix_to_array, read_box, read_failed,
    read_rows, read_vector, reduce, rows_to_array, subclass, tell_method, to_python, to_state,
    value_error, vec_to_array, Reduced,
};
use crate::gaussian::Gaussian;
use crate::report::{tell_detached, UpdateReport};
use empowered::contextual::{
    ContextFeatures, ContextualBatch, ContextualEmpoweredConfig,
    ContextualEmpoweredSkills as RsContextualEmpowered, ContextualReps as RsContextualReps,
    ContextualRepsConfig, ContextualSearchAlgorithm as RsContextualSearchAlgorithm,
    LinearGaussianPolicy,
};
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use pyo3::PyClassInitializer;
use std::sync::Arc;

/// What the base class needs of the Rust algorithm beyond the Rust trait: its inherent
/// `config()`, the serde state, a clone, and the Python subclass that wraps it.
pub(crate) trait Contextual: RsContextualSearchAlgorithm + Sync {
    fn config_py<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>>;
    fn state(&self) -> PyResult<Vec<u8>>;
    fn boxed_clone(&self) -> Box<dyn Contextual>;
    /// `self` in a new object of its Python subclass.
    fn into_object(self: Box<Self>, py: Python<'_>) -> PyResult<Py<PyAny>>;
}

/// The base class of the contextual algorithms (not constructible itself): a
/// linear-Gaussian policy π(θ | c) = N(a + A·φ(c), Σ) behind ask(contexts)/tell.
#[pyclass(
    module = "empowered._core",
    name = "ContextualSearchAlgorithm",
    subclass
)]
pub struct PyContextualSearchAlgorithm {
    inner: Box<dyn Contextual>,
}

impl PyContextualSearchAlgorithm {
    /// Checks an evaluated batch against the policy's dimensions and tells it with the
    /// GIL released.
    fn tell(
        &mut self,
        py: Python<'_>,
        thetas: &Bound<'_, PyAny>,
        contexts: &Bound<'_, PyAny>,
        rewards: &Bound<'_, PyAny>,
        outcomes: Option<&Bound<'_, PyAny>>,
        failed: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<UpdateReport> {
        let policy = self.inner.policy();
        let thetas = read_rows("thetas", thetas, Some(policy.dim()))?;
        let contexts = read_rows("contexts", contexts, Some(policy.context_dim()))?;
        let rewards = read_vector("rewards", rewards, Some(thetas.len()))?;
        let outcomes = outcomes
            .map(|o| read_rows("outcomes", o, None))
            .transpose()?;
        let failed = read_failed(failed, thetas.len())?;
        let batch = match &outcomes {
            Some(o) => ContextualBatch::with_outcomes(&contexts, &thetas, &rewards, o)
                .with_failures(&failed),
            None => ContextualBatch::new(&contexts, &thetas, &rewards),
        };
        let alg = &mut self.inner;
        tell_detached(py, || alg.tell(&batch))
    }

    fn read_context(&self, context: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
        read_vector("context", context, Some(self.inner.policy().context_dim()))
    }
}

#[pymethods]
impl PyContextualSearchAlgorithm {
    /// One θ per context: contexts (N, c) in, an (N, d) float64 array out.
    fn ask<'py>(
        &mut self,
        py: Python<'py>,
        contexts: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let (dim, context_dim) = (self.inner.policy().dim(), self.inner.policy().context_dim());
        let contexts = read_rows("contexts", contexts, Some(context_dim))?;
        check_alloc(contexts.len(), dim, "ask(contexts)")?;
        let rows = self.inner.ask(&contexts).map_err(value_error)?;
        Ok(rows_to_array(py, &rows, dim))
    }
    /// The mean a + A·φ(c) of π(θ | c), a (d,) array.
    fn mean<'py>(
        &self,
        py: Python<'py>,
        context: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let c = self.read_context(context)?;
        let m = self.inner.policy().mean(&c).map_err(value_error)?;
        Ok(vec_to_array(py, &m))
    }
    /// π(· | c) as a Gaussian.
    fn conditional(&self, context: &Bound<'_, PyAny>) -> PyResult<Gaussian> {
        let c = self.read_context(context)?;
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
        matrix_to_array(py, self.inner.policy().gain())
    }
    /// The covariance Σ, (d, d).
    #[getter]
    fn cov<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        matrix_to_array(py, self.inner.policy().cov())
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
        self.inner.config_py(py)
    }
    /// An independent copy of the whole state (cheaper than a pickle round trip).
    fn copy(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        self.inner.boxed_clone().into_object(py)
    }
    fn __copy__(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        self.copy(py)
    }
    fn __deepcopy__(&self, py: Python<'_>, _memo: &Bound<'_, PyAny>) -> PyResult<Py<PyAny>> {
        self.copy(py)
    }
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Reduced<'py>> {
        let state = slf.borrow().inner.state()?;
        reduce(slf.as_any(), state)
    }
    fn __repr__(slf: &Bound<'_, Self>) -> PyResult<String> {
        let alg = &slf.borrow().inner;
        let fields = [
            ("dim", alg.policy().dim()),
            ("context_dim", alg.policy().context_dim()),
            ("iteration", alg.iteration()),
        ];
        class_repr(slf.as_any(), &fields)
    }
}

/// The initial policy: `distribution` at every context, over the features named
/// `features`: "linear" (the context) or "quadratic" (and its products).
fn initial_policy(
    distribution: &Gaussian,
    context_dim: usize,
    features: &str,
) -> PyResult<LinearGaussianPolicy> {
    let features = match features {
        "linear" => ContextFeatures::Linear,
        "quadratic" => ContextFeatures::Quadratic,
        other => {
            return Err(value_error(format!(
                "features must be \"linear\" or \"quadratic\", got {other:?}"
            )))
        }
    };
    LinearGaussianPolicy::with_features(distribution.inner.clone(), context_dim, Arc::new(features))
        .map_err(value_error)
}

/// The subclass `$py` of `ContextualSearchAlgorithm` over the Rust algorithm `$rs`.
macro_rules! contextual_class {
    ($(#[$doc:meta])* $py:ident($rs:ty)) => {
        subclass!($(#[$doc])* $py($rs) extends PyContextualSearchAlgorithm);

        impl Contextual for $rs {
            fn config_py<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
                to_python(py, self.config())
            }
            fn state(&self) -> PyResult<Vec<u8>> {
                to_state(self)
            }
            fn boxed_clone(&self) -> Box<dyn Contextual> {
                Box::new(self.clone())
            }
            fn into_object(self: Box<Self>, py: Python<'_>) -> PyResult<Py<PyAny>> {
                Ok(Py::new(py, $py::init(*self))?.into_any())
            }
        }

        #[pymethods]
        impl $py {
            #[staticmethod]
            fn _from_state(py: Python<'_>, state: &[u8]) -> PyResult<Py<Self>> {
                Py::new(py, Self::init(from_state::<$rs>(state)?))
            }
        }
    };
}

contextual_class!(
    /// Contextual REPS: a linear-Gaussian policy π(θ | c) = N(a + A·φ(c), Σ).
    ContextualReps(RsContextualReps)
);

tell_method!(
    /// Updates from thetas (N, d), their contexts (N, c) and rewards (N,).
    ContextualReps(thetas, contexts, rewards)
);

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
    ) -> PyResult<PyClassInitializer<Self>> {
        let policy = initial_policy(distribution, context_dim, features)?;
        let config: ContextualRepsConfig = config_from(py, "ContextualReps", config)?;
        let inner = RsContextualReps::new(policy, config).map_err(value_error)?;
        Ok(Self::init(inner))
    }
}

contextual_class!(
    /// Contextual Empowered Skills over the outcome box [lower, upper].
    ///
    /// `target_outcome_std=[σ₁, …]` (the spread within one context, outcome units) or
    /// `target_outcome_entropy=h` (nats) replaces β by a target on E_c[H(O | c)], with β
    /// found per update as its multiplier.
    ContextualEmpoweredSkills(RsContextualEmpowered)
);

tell_method!(
    /// Updates from thetas (N, d), their contexts (N, c), rewards (N,) and outcomes
    /// (N, m) in the outcome region. `failed` (N,) booleans mark the rollouts that failed,
    /// whose outcomes a diversity target leaves out; where the others leave fewer than m
    /// residual degrees of freedom around their per-context means (their count less the
    /// number of distinct contexts among them, when contexts repeat), no spread can be
    /// measured, and the update takes the β = 0 step (`to_dict()["target"]["measured"]`
    /// is False).
    ContextualEmpoweredSkills(thetas, contexts, rewards; outcomes)
);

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
    ) -> PyResult<PyClassInitializer<Self>> {
        let policy = initial_policy(distribution, context_dim, features)?;
        let region = read_box(lower, upper)?;
        let config: ContextualEmpoweredConfig =
            config_from(py, "ContextualEmpoweredSkills", config)?;
        let inner = RsContextualEmpowered::new(policy, region, config).map_err(value_error)?;
        Ok(Self::init(inner))
    }
}

/// Adds the base class and its subclasses to the module.
pub(crate) fn add_classes(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyContextualSearchAlgorithm>()?;
    m.add_class::<ContextualReps>()?;
    m.add_class::<ContextualEmpoweredSkills>()?;
    Ok(())
}
