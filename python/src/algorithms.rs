//! The episodic algorithms. `SearchAlgorithm` is a real base class: it holds any of the
//! Rust algorithms behind [`Algorithm`] and carries every method they share (ask, the
//! validated tell, pickling, copy, the distribution, the config). Its subclasses `Reps`,
//! `More`, `CmaEs` and `EmpoweredSkills` add only their constructor, the Python signature
//! of their `tell`, and their own accessors.

use crate::convert::{
    class_repr, config_from, from_state, matrix_to_array, read_array, read_box, read_failed,
    read_rows, read_vector, reduce, rows_to_array, runtime_error, shape_str, subclass, tell_method,
    to_python, to_state, value_error, vec_to_array, Reduced,
};
use crate::gaussian::Gaussian;
use crate::report::{tell_detached, UpdateReport};
use empowered::{
    Batch, BoxRegion, CmaEs as RsCmaEs, CmaEsConfig, EmpoweredConfig,
    EmpoweredSkills as RsEmpowered, More as RsMore, MoreConfig, OutcomeSpace, Reps as RsReps,
    RepsConfig, SearchAlgorithm as RsSearchAlgorithm,
};
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use pyo3::PyClassInitializer;
use std::any::Any;

/// What the base class needs of the Rust algorithm it holds beyond the Rust trait: the
/// inherent `config()`, the serde state, a clone, and the Python subclass that wraps it.
pub(crate) trait Algorithm: RsSearchAlgorithm + Sync + Any {
    fn config_py<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>>;
    fn state(&self) -> PyResult<Vec<u8>>;
    fn boxed_clone(&self) -> Box<dyn Algorithm>;
    /// `self` in a new object of its Python subclass.
    fn into_object(self: Box<Self>, py: Python<'_>) -> PyResult<Py<PyAny>>;
    fn as_any(&self) -> &dyn Any;
    /// The outcome space, for the algorithms whose `tell` takes outcomes.
    fn outcome_space(&self) -> Option<&OutcomeSpace> {
        None
    }
}

/// The base class of the episodic algorithms (not constructible itself): ask/tell over a
/// Gaussian search distribution.
#[pyclass(module = "empowered._core", name = "SearchAlgorithm", subclass)]
pub struct PySearchAlgorithm {
    inner: Box<dyn Algorithm>,
}

impl PySearchAlgorithm {
    /// Checks an evaluated batch against the algorithm (shapes, outcome space) and tells
    /// it with the GIL released. A refused batch leaves the algorithm as it was.
    fn tell(
        &mut self,
        py: Python<'_>,
        thetas: &Bound<'_, PyAny>,
        rewards: &Bound<'_, PyAny>,
        outcomes: Option<&Bound<'_, PyAny>>,
        failed: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<UpdateReport> {
        let thetas = read_rows("thetas", thetas, Some(self.inner.dim()))?;
        let rewards = read_vector("rewards", rewards, Some(thetas.len()))?;
        let outcomes = outcomes
            .map(|o| self.read_outcomes(o, thetas.len()))
            .transpose()?;
        let failed = read_failed(failed, thetas.len())?;
        let batch = match &outcomes {
            Some(o) => Batch::with_outcomes(&thetas, &rewards, o).with_failures(&failed),
            None => Batch::new(&thetas, &rewards),
        };
        let alg = &mut self.inner;
        tell_detached(py, || alg.tell(&batch))
    }

    /// `n` outcomes of this algorithm's outcome space ([`read_outcomes`]).
    pub(crate) fn read_outcomes(
        &self,
        outcomes: &Bound<'_, PyAny>,
        n: usize,
    ) -> PyResult<Vec<Vec<f64>>> {
        read_outcomes(self.inner.outcome_space(), self.inner.name(), outcomes, n)
    }

    pub(crate) fn algorithm(&self) -> &dyn Algorithm {
        &*self.inner
    }

    /// The Rust algorithm as its own type, for a subclass's own accessors.
    fn get<T: 'static>(&self) -> PyResult<&T> {
        self.inner
            .as_any()
            .downcast_ref::<T>()
            .ok_or_else(|| runtime_error("the algorithm is not of its class's type"))
    }
}

/// `n` outcomes of `space`: (n, m) points of the outcome region, or (n,) category indices
/// (an (n, 1) column too) for finite outcomes; `algorithm` names the caller of an
/// algorithm without outcomes (`space` None).
pub(crate) fn read_outcomes(
    space: Option<&OutcomeSpace>,
    algorithm: &str,
    outcomes: &Bound<'_, PyAny>,
    n: usize,
) -> PyResult<Vec<Vec<f64>>> {
    match space {
        Some(OutcomeSpace::Continuous(region)) => {
            let o = read_rows("outcomes", outcomes, Some(region.dim()))?;
            if o.len() != n {
                return Err(value_error(format!(
                    "outcomes has {} rows, thetas {n}",
                    o.len()
                )));
            }
            Ok(o)
        }
        Some(OutcomeSpace::Finite { .. }) => {
            let a = read_array("outcomes", outcomes)?;
            let v = a.as_array();
            let shape = v.shape();
            let ok = (shape.len() == 1 && shape[0] == n)
                || (shape.len() == 2 && shape[0] == n && shape[1] == 1);
            if !ok {
                return Err(value_error(format!(
                    "outcomes has shape {}, expected ({n},) category indices",
                    shape_str(shape)
                )));
            }
            Ok(v.iter().map(|&c| vec![c]).collect())
        }
        None => Err(value_error(format!("{algorithm} takes no outcomes"))),
    }
}

#[pymethods]
impl PySearchAlgorithm {
    /// The next population, an (N, d) float64 array.
    fn ask<'py>(&mut self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let rows = self.inner.ask();
        rows_to_array(py, &rows, self.inner.dim())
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
    fn __repr__(slf: &Bound<'_, Self>) -> PyResult<String> {
        let alg = &slf.borrow().inner;
        let fields = [
            ("dim", alg.dim()),
            ("population_size", alg.population_size()),
            ("iteration", alg.iteration()),
        ];
        class_repr(slf.as_any(), &fields)
    }
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Reduced<'py>> {
        let state = slf.borrow().inner.state()?;
        reduce(slf.as_any(), state)
    }
}

/// The subclass `$py` of `SearchAlgorithm` over the Rust algorithm `$rs`: the struct, the
/// [`Algorithm`] impl (with `$extra` items), and the unpickling constructor.
macro_rules! algorithm_class {
    ($(#[$doc:meta])* $py:ident($rs:ty) $({ $($extra:item)* })?) => {
        subclass!($(#[$doc])* $py($rs) extends PySearchAlgorithm);

        impl Algorithm for $rs {
            fn config_py<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
                to_python(py, self.config())
            }
            fn state(&self) -> PyResult<Vec<u8>> {
                to_state(self)
            }
            fn boxed_clone(&self) -> Box<dyn Algorithm> {
                Box::new(self.clone())
            }
            fn into_object(self: Box<Self>, py: Python<'_>) -> PyResult<Py<PyAny>> {
                Ok(Py::new(py, $py::init(*self))?.into_any())
            }
            fn as_any(&self) -> &dyn Any {
                self
            }
            $($($extra)*)?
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

/// `__init__(distribution, **config)`, for the algorithms built from a Gaussian and their
/// config's fields as keywords.
macro_rules! distribution_new {
    ($py:ident($rs:ty, $config:ty)) => {
        #[pymethods]
        impl $py {
            #[new]
            #[pyo3(signature = (distribution, **config))]
            fn new(
                py: Python<'_>,
                distribution: &Gaussian,
                config: Option<&Bound<'_, PyDict>>,
            ) -> PyResult<PyClassInitializer<Self>> {
                let config: $config = config_from(py, stringify!($py), config)?;
                let inner = <$rs>::new(distribution.inner.clone(), config).map_err(value_error)?;
                Ok(Self::init(inner))
            }
        }
    };
}

algorithm_class!(
    /// Episodic REPS.
    Reps(RsReps)
);
distribution_new!(Reps(RsReps, RepsConfig));
tell_method!(
    /// Updates from an evaluated population: thetas (N, d), rewards (N,), which are
    /// maximised.
    Reps(thetas, rewards)
);

algorithm_class!(
    /// MORE (model-based relative entropy stochastic search).
    More(RsMore)
);
distribution_new!(More(RsMore, MoreConfig));
tell_method!(
    /// Updates from an evaluated population: thetas (N, d), rewards (N,), which are
    /// maximised.
    More(thetas, rewards)
);

algorithm_class!(
    /// CMA-ES (maximising), with the tutorial's defaults.
    CmaEs(RsCmaEs)
);
tell_method!(
    /// Updates from an evaluated population: thetas (N, d), rewards (N,), which are
    /// maximised.
    CmaEs(thetas, rewards)
);

#[pymethods]
impl CmaEs {
    #[new]
    #[pyo3(signature = (mean, sigma0, **config))]
    fn new(
        py: Python<'_>,
        mean: &Bound<'_, PyAny>,
        sigma0: f64,
        config: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<PyClassInitializer<Self>> {
        let mean = read_vector("mean", mean, None)?;
        let dict = match config {
            Some(d) => d.copy()?,
            None => PyDict::new(py),
        };
        dict.set_item("sigma0", sigma0)?;
        let config: CmaEsConfig = config_from(py, "CmaEs", Some(&dict))?;
        let inner = RsCmaEs::new(mean, config).map_err(value_error)?;
        Ok(Self::init(inner))
    }

    /// The step size σ.
    #[getter]
    fn sigma(slf: PyRef<'_, Self>) -> PyResult<f64> {
        Ok(slf.as_super().get::<RsCmaEs>()?.sigma())
    }

    /// The covariance matrix C (the distribution's covariance is σ²C).
    #[getter]
    fn covariance<'py>(
        slf: PyRef<'py, Self>,
        py: Python<'py>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        Ok(matrix_to_array(
            py,
            slf.as_super().get::<RsCmaEs>()?.covariance(),
        ))
    }
}

algorithm_class!(
    /// Empowered Skills: REPS plus β times the entropy of the outcomes.
    ///
    /// Say how diverse, not which β: `target_outcome_std=[σ₁, …]` (one spread per outcome
    /// dimension, in outcome units) or `target_outcome_entropy=h` (nats) makes every update
    /// maximise the reward subject to the reweighted outcomes' entropy ≥ the target (the
    /// entropy of a Gaussian fitted robustly to them, so that a few failed rollouts far
    /// from the rest do not count as spread), with β found per update as the constraint's
    /// multiplier (each report's `to_dict()["target"]`
    /// holds the β used and the entropy aimed at). β is in reward units and does not
    /// transfer between tasks; a spread does. Give β when you know its scale for the task.
    EmpoweredSkills(RsEmpowered) {
        fn outcome_space(&self) -> Option<&OutcomeSpace> {
            Some(RsEmpowered::outcome_space(self))
        }
    }
);

tell_method!(
    /// Updates from an evaluated population: thetas (N, d), rewards (N,) and outcomes
    /// (N, m) in the outcome region, or (N,) integer categories in 0..K. `failed` (N,)
    /// booleans mark the rollouts that failed, whose outcomes a diversity target leaves
    /// out; with fewer than m + 1 rollouts left (one, for categories) no spread can be
    /// measured, and the update takes the β = 0 step (`to_dict()["target"]["measured"]`
    /// is False).
    EmpoweredSkills(thetas, rewards; outcomes)
);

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
    ) -> PyResult<PyClassInitializer<Self>> {
        let space = match (lower, upper, categories) {
            (Some(l), Some(u), None) => OutcomeSpace::Continuous(read_box(l, u)?),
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
        Ok(Self::init(inner))
    }

    /// The outcome region's lower corner (None for finite outcomes).
    #[getter]
    fn outcome_lower<'py>(
        slf: PyRef<'py, Self>,
        py: Python<'py>,
    ) -> Option<Bound<'py, PyArray1<f64>>> {
        region(&slf).map(|r| vec_to_array(py, r.lower()))
    }

    /// The outcome region's upper corner (None for finite outcomes).
    #[getter]
    fn outcome_upper<'py>(
        slf: PyRef<'py, Self>,
        py: Python<'py>,
    ) -> Option<Bound<'py, PyArray1<f64>>> {
        region(&slf).map(|r| vec_to_array(py, r.upper()))
    }

    /// K for finite outcomes, None for continuous ones.
    #[getter]
    fn categories(slf: PyRef<'_, Self>) -> Option<usize> {
        match slf.as_super().inner.outcome_space() {
            Some(OutcomeSpace::Finite { categories }) => Some(*categories),
            _ => None,
        }
    }
}

/// The outcome region of continuous outcomes.
fn region<'a>(es: &'a PyRef<'_, EmpoweredSkills>) -> Option<&'a BoxRegion> {
    match es.as_super().inner.outcome_space() {
        Some(OutcomeSpace::Continuous(r)) => Some(r),
        _ => None,
    }
}

/// Adds the base class and its subclasses to the module.
pub(crate) fn add_classes(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PySearchAlgorithm>()?;
    m.add_class::<Reps>()?;
    m.add_class::<More>()?;
    m.add_class::<CmaEs>()?;
    m.add_class::<EmpoweredSkills>()?;
    Ok(())
}
