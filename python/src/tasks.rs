//! The tasks. `Task` is a real base class holding either Rust task behind [`TaskState`],
//! with every method (rollouts in parallel, the initial distribution, pickling through
//! the config); its subclasses `Reaching` and `TableTennis` add only their constructor.

use crate::convert::{
    class_repr, config_from, from_state, read_rows, read_vector, reduce, rows_to_array, subclass,
    to_python, to_state, value_error, vec_to_array, Reduced,
};
use crate::gaussian::Gaussian;
use empowered::rng::{derive_seed, domain};
use empowered::Gaussian as RsGaussian;
use empowered_tasks::table_tennis::{TableTennisConfig, TableTennisTask};
use empowered_tasks::{OutcomeRegion, ReachingConfig, ReachingTask, Rollout, Task, TaskError};
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use pyo3::PyClassInitializer;
use rayon::prelude::*;
use serde::de::DeserializeOwned;
use serde::Serialize;

/// A task built from, and pickled as, its serde configuration.
pub(crate) trait Configured: Task + Sized {
    type Config: Serialize + DeserializeOwned + Send;
    fn build(config: Self::Config) -> Result<Self, TaskError>;
    fn config(&self) -> &Self::Config;
}

/// The object-safe part of [`Task`] the base class calls, with the config as Python.
pub(crate) trait TaskState: Send + Sync {
    fn name(&self) -> &str;
    fn parameter_dim(&self) -> usize;
    fn outcome_dim(&self) -> usize;
    fn outcome_region(&self) -> OutcomeRegion;
    fn initial_mean(&self) -> Vec<f64>;
    fn initial_std(&self) -> Vec<f64>;
    fn rollout(&self, theta: &[f64], seed: u64) -> Result<Rollout, TaskError>;
    fn config_py<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>>;
    fn state(&self) -> PyResult<Vec<u8>>;
}

impl<T: Configured> TaskState for T {
    fn name(&self) -> &str {
        Task::name(self)
    }
    fn parameter_dim(&self) -> usize {
        Task::parameter_dim(self)
    }
    fn outcome_dim(&self) -> usize {
        Task::outcome_dim(self)
    }
    fn outcome_region(&self) -> OutcomeRegion {
        Task::outcome_region(self)
    }
    fn initial_mean(&self) -> Vec<f64> {
        Task::initial_mean(self)
    }
    fn initial_std(&self) -> Vec<f64> {
        Task::initial_std(self)
    }
    fn rollout(&self, theta: &[f64], seed: u64) -> Result<Rollout, TaskError> {
        Task::rollout(self, theta, seed)
    }
    fn config_py<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_python(py, Configured::config(self))
    }
    fn state(&self) -> PyResult<Vec<u8>> {
        to_state(Configured::config(self))
    }
}

/// Builds a task with the GIL released (the table-tennis task learns its imitation
/// primitives when built: tens of milliseconds).
fn build<T: Configured + 'static>(py: Python<'_>, config: T::Config) -> PyResult<T> {
    py.detach(|| T::build(config)).map_err(value_error)
}

/// The rollout seed of sample `index` of iteration `iteration`, as the experiment runner
/// derives it: the task's randomness depends on (seed, iteration, index), not on the worker.
pub(crate) fn rollout_seed(seed: u64, iteration: u64, index: u64) -> u64 {
    derive_seed(seed, &[domain::ROLLOUT, iteration, index])
}

/// The base class of the tasks (not constructible itself): a black-box function from θ
/// to a reward and an outcome vector.
#[pyclass(module = "empowered._core", name = "Task", subclass, frozen)]
pub struct PyTask {
    inner: Box<dyn TaskState>,
}

#[pymethods]
impl PyTask {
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
        let inner = RsGaussian::diagonal(self.inner.initial_mean(), var).map_err(value_error)?;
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
        self.inner.config_py(py)
    }
    /// One rollout: `(reward, outcome)`. Its noise comes from (seed, iteration, index), as
    /// sample `index` of `rollouts`.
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
    /// `(rewards (N,), outcomes (N, m))`, with `failures` a list of the rollouts' failure
    /// strings (None for a rollout without failure) appended when asked for. Row i is
    /// sample `start + i`.
    #[pyo3(signature = (thetas, seed=0, iteration=0, start=0, failures=false))]
    fn rollouts<'py>(
        &self,
        py: Python<'py>,
        thetas: &Bound<'py, PyAny>,
        seed: u64,
        iteration: u64,
        start: u64,
        failures: bool,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let task = &*self.inner;
        let thetas = read_rows("thetas", thetas, Some(task.parameter_dim()))?;
        let results: Result<Vec<Rollout>, TaskError> = py.detach(|| {
            thetas
                .par_iter()
                .enumerate()
                .map(|(i, t)| task.rollout(t, rollout_seed(seed, iteration, start + i as u64)))
                .collect()
        });
        let results = results.map_err(value_error)?;
        let rewards: Vec<f64> = results.iter().map(|r| r.reward).collect();
        let outcomes: Vec<Vec<f64>> = results.iter().map(|r| r.outcome.clone()).collect();
        let mut items: Vec<Bound<'py, PyAny>> = vec![
            vec_to_array(py, &rewards).into_any(),
            rows_to_array(py, &outcomes, task.outcome_dim()).into_any(),
        ];
        if failures {
            let f: Vec<Option<String>> = results.into_iter().map(|r| r.failure).collect();
            items.push(f.into_pyobject(py)?.into_any());
        }
        PyTuple::new(py, items)
    }
    fn __repr__(slf: &Bound<'_, Self>) -> PyResult<String> {
        let task = &slf.get().inner;
        let fields = [
            ("dim", task.parameter_dim()),
            ("outcome_dim", task.outcome_dim()),
        ];
        class_repr(slf.as_any(), &fields)
    }
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Reduced<'py>> {
        let state = slf.get().inner.state()?;
        reduce(slf.as_any(), state)
    }
}

/// The subclass `$py` of `Task` over the Rust task `$rs`, built from `**config`.
macro_rules! task_class {
    ($(#[$doc:meta])* $py:ident($rs:ty, $config:ty)) => {
        subclass!($(#[$doc])* $py($rs) extends PyTask, frozen);

        impl Configured for $rs {
            type Config = $config;
            fn build(config: $config) -> Result<Self, TaskError> {
                <$rs>::new(config)
            }
            fn config(&self) -> &$config {
                <$rs>::config(self)
            }
        }

        #[pymethods]
        impl $py {
            #[new]
            #[pyo3(signature = (**config))]
            fn new(
                py: Python<'_>,
                config: Option<&Bound<'_, PyDict>>,
            ) -> PyResult<PyClassInitializer<Self>> {
                Ok(Self::init(build(py, config_from(py, stringify!($py), config)?)?))
            }
            #[staticmethod]
            fn _from_state(py: Python<'_>, state: &[u8]) -> PyResult<Py<Self>> {
                Py::new(py, Self::init(build(py, from_state(state)?)?))
            }
        }
    };
}

task_class!(
    /// The 5-link planar reaching arm of the thesis's section 5.1.
    Reaching(ReachingTask, ReachingConfig)
);

task_class!(
    /// Robot table tennis of the thesis's section 5.2.
    TableTennis(TableTennisTask, TableTennisConfig)
);

/// Adds the base class and its subclasses to the module.
pub(crate) fn add_classes(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyTask>()?;
    m.add_class::<Reaching>()?;
    m.add_class::<TableTennis>()?;
    Ok(())
}
