//! `Skill` and `SkillLibrary`: the skill library of `empowered::skills` (`skills.json`),
//! read, sampled and written with the Rust code, so a file and its samples are the same
//! from Python and from Rust.

use std::path::PathBuf;

use crate::convert::{
    check_alloc, from_state, read_vector, reduce, rows_to_array, size, to_state, value_error,
    vec_to_array, Reduced,
};
use crate::gaussian::Gaussian;
use empowered::skills::{OutcomeSummary, Skill as RsSkill, SkillLibrary as RsSkillLibrary};
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;

/// One skill: a Gaussian over a task's parameters with its mean reward, the summary of
/// its outcomes and its provenance.
#[pyclass(module = "empowered._core", name = "Skill", frozen)]
#[derive(Clone)]
pub struct Skill {
    pub(crate) inner: RsSkill,
}

#[pymethods]
impl Skill {
    #[new]
    #[pyo3(signature = (name, distribution, mean_reward, outcome_mean, outcome_std, successes, provenance=None))]
    fn new(
        name: String,
        distribution: &Gaussian,
        mean_reward: f64,
        outcome_mean: &Bound<'_, PyAny>,
        outcome_std: &Bound<'_, PyAny>,
        successes: i64,
        provenance: Option<String>,
    ) -> PyResult<Self> {
        let mean = read_vector("outcome_mean", outcome_mean, None)?;
        let std = read_vector("outcome_std", outcome_std, Some(mean.len()))?;
        if !mean_reward.is_finite() {
            return Err(value_error(format!(
                "mean_reward must be finite, got {mean_reward}"
            )));
        }
        if mean.iter().chain(&std).any(|v| !v.is_finite()) {
            return Err(value_error("outcome_mean and outcome_std must be finite"));
        }
        if std.iter().any(|s| *s < 0.0) {
            return Err(value_error("outcome_std must be ≥ 0"));
        }
        Ok(Skill {
            inner: RsSkill {
                name,
                distribution: distribution.inner.clone(),
                mean_reward,
                outcome: OutcomeSummary {
                    mean,
                    std,
                    successes: size("successes", successes)?,
                },
                provenance: provenance.unwrap_or_default(),
            },
        })
    }

    /// A short name, e.g. the setting's label.
    #[getter]
    fn name(&self) -> &str {
        &self.inner.name
    }
    /// Where it came from: reproduction, setting, trial, seed.
    #[getter]
    fn provenance(&self) -> &str {
        &self.inner.provenance
    }
    /// The mean reward of its final samples.
    #[getter]
    fn mean_reward(&self) -> f64 {
        self.inner.mean_reward
    }
    /// The mean outcome of its successful rollouts.
    #[getter]
    fn outcome_mean<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec_to_array(py, &self.inner.outcome.mean)
    }
    /// The standard deviation of those outcomes, per coordinate.
    #[getter]
    fn outcome_std<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec_to_array(py, &self.inner.outcome.std)
    }
    /// How many successful rollouts the outcome summary is over.
    #[getter]
    fn successes(&self) -> usize {
        self.inner.outcome.successes
    }
    /// The search distribution over the task's parameters.
    #[getter]
    fn distribution(&self) -> Gaussian {
        Gaussian {
            inner: self.inner.distribution.clone(),
        }
    }
    /// The distribution's mean.
    #[getter]
    fn mean<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec_to_array(py, self.inner.distribution.mean().as_slice())
    }
    /// The distribution's covariance.
    #[getter]
    fn cov<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        crate::convert::matrix_to_array(py, self.inner.distribution.cov())
    }

    fn __repr__(&self) -> String {
        format!(
            "Skill(name={:?}, dim={}, mean_reward={})",
            self.inner.name,
            self.inner.distribution.dim(),
            self.inner.mean_reward
        )
    }
    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<Skill>()
            .is_ok_and(|o| o.get().inner == self.inner)
    }
    #[staticmethod]
    fn _from_state(state: &[u8]) -> PyResult<Self> {
        Ok(Skill {
            inner: from_state(state)?,
        })
    }
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Reduced<'py>> {
        reduce(slf.as_any(), to_state(&slf.get().inner)?)
    }
}

/// A set of skills for one task, as `empowered reproduce opponent` writes it
/// (`skills.json`).
#[pyclass(module = "empowered._core", name = "SkillLibrary", frozen)]
pub struct SkillLibrary {
    inner: RsSkillLibrary,
}

#[pymethods]
impl SkillLibrary {
    /// A library of `skills` (a sequence of `Skill`, all of one dimension) for `task`.
    #[new]
    fn new(task: String, skills: Vec<PyRef<'_, Skill>>) -> PyResult<Self> {
        let skills = skills.iter().map(|s| s.inner.clone()).collect();
        let inner = RsSkillLibrary::new(task, skills).map_err(value_error)?;
        Ok(SkillLibrary { inner })
    }

    /// Reads a `skills.json`; `ValueError` on bad JSON or skills of different
    /// dimensions, `OSError` when the file cannot be read.
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let text = std::fs::read_to_string(&path).map_err(|e| {
            pyo3::exceptions::PyOSError::new_err(format!("{}: {e}", path.display()))
        })?;
        let inner = py
            .detach(|| RsSkillLibrary::from_json(&text))
            .map_err(|e| value_error(format!("{}: {e}", path.display())))?;
        Ok(SkillLibrary { inner })
    }

    /// Writes the library as `skills.json` does, atomically.
    fn save(&self, path: PathBuf) -> PyResult<()> {
        self.inner
            .save(&path)
            .map_err(|e| pyo3::exceptions::PyOSError::new_err(e.to_string()))
    }

    /// The task's name.
    #[getter]
    fn task(&self) -> &str {
        &self.inner.task
    }
    /// The skills, in order (copies).
    #[getter]
    fn skills(&self) -> Vec<Skill> {
        self.inner
            .skills
            .iter()
            .map(|s| Skill { inner: s.clone() })
            .collect()
    }
    /// Length of θ (0 for an empty library).
    #[getter]
    fn dim(&self) -> usize {
        self.inner
            .skills
            .first()
            .map_or(0, |s| s.distribution.dim())
    }

    /// `n` parameter vectors of skill `i` as an (n, d) array: sample k from the stream
    /// (seed, i, k), the numbers Rust's `SkillLibrary::sample` draws.
    #[pyo3(signature = (i, n, seed=0))]
    fn sample<'py>(
        &self,
        py: Python<'py>,
        i: i64,
        n: i64,
        seed: u64,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let (i, n) = (size("i", i)?, size("n", n)?);
        let d = self.dim();
        check_alloc(n, d, "sample")?;
        let rows = py
            .detach(|| self.inner.sample(i, n, seed))
            .map_err(value_error)?;
        Ok(rows_to_array(py, &rows, d))
    }

    /// The JSON text of `skills.json`.
    fn to_json(&self) -> PyResult<String> {
        self.inner.to_json().map_err(value_error)
    }

    fn __len__(&self) -> usize {
        self.inner.skills.len()
    }
    fn __repr__(&self) -> String {
        format!(
            "SkillLibrary(task={:?}, skills={}, dim={})",
            self.inner.task,
            self.inner.skills.len(),
            self.dim()
        )
    }
    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<SkillLibrary>()
            .is_ok_and(|o| o.get().inner == self.inner)
    }
    #[staticmethod]
    fn _from_state(state: &[u8]) -> PyResult<Self> {
        let invalid =
            |e: &dyn std::fmt::Display| value_error(format!("invalid pickled state: {e}"));
        let text = std::str::from_utf8(state).map_err(|e| invalid(&e))?;
        let inner = RsSkillLibrary::from_json(text).map_err(|e| invalid(&e))?;
        Ok(SkillLibrary { inner })
    }
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Reduced<'py>> {
        reduce(slf.as_any(), to_state(&slf.get().inner)?)
    }
}

/// Adds `Skill` and `SkillLibrary` to the module.
pub(crate) fn add_classes(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Skill>()?;
    m.add_class::<SkillLibrary>()?;
    Ok(())
}
