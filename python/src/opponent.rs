//! Skills against an opponent: `TableTennisMatch` (the table-tennis task with an opponent
//! who learns where the returns land), the higher-level policy `Exp3S` and
//! `solve_zero_sum`. The rally step is the task crate's `Opponent::rally`, the one
//! `empowered reproduce opponent` plays.

use crate::convert::{
    config_from, from_state, read_rows, reduce, rows_to_array, runtime_error, size, to_python,
    to_state, value_error, vec_to_array, Reduced,
};
use crate::tasks::rollout_seed;
use empowered::selector::{solve_zero_sum as rs_solve, Exp3S as RsExp3S, Exp3SConfig};
use empowered_tasks::table_tennis::opponent::{Opponent, OpponentConfig, OpponentKind, Point};
use empowered_tasks::table_tennis::{TableTennisConfig, TableTennisTask};
use empowered_tasks::{Rollout, Task, TaskError};
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The largest number of rounds `solve_zero_sum` runs.
const MAX_ROUNDS: usize = 10_000_000;

/// What a pickled match holds: the opponent's memory is replayed on load, which puts it
/// where it stood (its position is a function of the remembered landings).
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct MatchState {
    task: TableTennisConfig,
    opponent: OpponentConfig,
    seed: u64,
    rallies: u64,
    history: Vec<[f64; 2]>,
}

fn kind_name(kind: OpponentKind) -> &'static str {
    match kind {
        OpponentKind::Naive => "naive",
        OpponentKind::BestResponse => "best_response",
    }
}

/// Robot table tennis against an opponent who learns where the returns land.
#[pyclass(module = "empowered._core", name = "TableTennisMatch")]
pub struct TableTennisMatch {
    task: TableTennisTask,
    opponent: Opponent,
    seed: u64,
    rallies: u64,
}

impl TableTennisMatch {
    fn build(py: Python<'_>, state: MatchState) -> PyResult<Self> {
        let MatchState {
            task,
            opponent,
            seed,
            rallies,
            history,
        } = state;
        let task = py
            .detach(|| TableTennisTask::new(task))
            .map_err(value_error)?;
        let mut opponent = Opponent::for_task(opponent, &task).map_err(value_error)?;
        for p in history {
            opponent.observe(Some(p));
        }
        Ok(Self {
            task,
            opponent,
            seed,
            rallies,
        })
    }
}

#[pymethods]
impl TableTennisMatch {
    #[new]
    #[pyo3(signature = (opponent="best_response", reach=0.3, memory=20, seed=0, **config))]
    fn new(
        py: Python<'_>,
        opponent: &str,
        reach: f64,
        memory: i64,
        seed: u64,
        config: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let kind = match opponent {
            "naive" => OpponentKind::Naive,
            "best_response" => OpponentKind::BestResponse,
            other => {
                return Err(value_error(format!(
                    "opponent must be \"naive\" or \"best_response\", got {other:?}"
                )))
            }
        };
        let opponent = OpponentConfig {
            kind,
            reach,
            memory: size("memory", memory)?,
        };
        let task = config_from(py, "TableTennisMatch", config)?;
        Self::build(
            py,
            MatchState {
                task,
                opponent,
                seed,
                rallies: 0,
                history: Vec::new(),
            },
        )
    }

    /// Plays one rally per row of `thetas` (N, 18), in order, the opponent adapting after
    /// each: `(won (N,), landed (N,), outcomes (N, m))`, with `failures` a list of the
    /// rollouts' failure strings (None for a clean return) appended when asked for.
    /// `landed`: the return landed cleanly on the opponent's half (won or reached).
    /// Rally k of the match (counted from construction or `reset`) draws its noise as
    /// `TableTennis.rollouts(thetas, seed=seed, start=k)` does.
    #[pyo3(signature = (thetas, failures=false))]
    fn play<'py>(
        &mut self,
        py: Python<'py>,
        thetas: &Bound<'py, PyAny>,
        failures: bool,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let thetas = read_rows("thetas", thetas, Some(self.task.parameter_dim()))?;
        let (task, seed, start) = (&self.task, self.seed, self.rallies);
        // The rollouts do not depend on the opponent, so they run in parallel; only the
        // rallies are sequential. A refused θ leaves the match as it was.
        let rollouts: Vec<Rollout> = py
            .detach(|| {
                thetas
                    .par_iter()
                    .enumerate()
                    .map(|(i, t)| task.rollout(t, rollout_seed(seed, 0, start + i as u64)))
                    .collect::<Result<_, TaskError>>()
            })
            .map_err(value_error)?;
        let mut won = Vec::with_capacity(rollouts.len());
        let mut landed = Vec::with_capacity(rollouts.len());
        for r in &rollouts {
            let rally = self.opponent.rally(r).map_err(runtime_error)?;
            won.push(rally.point == Point::Won);
            landed.push(rally.point != Point::Lost);
        }
        self.rallies += rollouts.len() as u64;
        let outcomes: Vec<Vec<f64>> = rollouts.iter().map(|r| r.outcome.clone()).collect();
        let mut items: Vec<Bound<'py, PyAny>> = vec![
            PyArray1::from_vec(py, won).into_any(),
            PyArray1::from_vec(py, landed).into_any(),
            rows_to_array(py, &outcomes, self.task.outcome_dim()).into_any(),
        ];
        if failures {
            let f: Vec<Option<String>> = rollouts.into_iter().map(|r| r.failure).collect();
            items.push(f.into_pyobject(py)?.into_any());
        }
        PyTuple::new(py, items)
    }

    /// Forgets the opponent's memory (it goes back to the centre of the half) and restarts
    /// the rally count, so the next `play` draws the noise of rally 0 again.
    fn reset(&mut self) {
        self.opponent.reset();
        self.rallies = 0;
    }

    /// Where the opponent stands for the next return, (x, y) in metres.
    #[getter]
    fn opponent_position<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec_to_array(py, &self.opponent.position())
    }
    /// The landings the opponent remembers, oldest first, as an (n, 2) array.
    #[getter]
    fn history<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let rows: Vec<Vec<f64>> = self.opponent.history().map(|p| p.to_vec()).collect();
        rows_to_array(py, &rows, 2)
    }
    /// `"naive"` or `"best_response"`.
    #[getter]
    fn opponent(&self) -> &'static str {
        kind_name(self.opponent.config().kind)
    }
    /// The opponent's reach in metres.
    #[getter]
    fn reach(&self) -> f64 {
        self.opponent.config().reach
    }
    /// How many landings the opponent remembers.
    #[getter]
    fn memory(&self) -> usize {
        self.opponent.config().memory
    }
    #[getter]
    fn seed(&self) -> u64 {
        self.seed
    }
    /// Rallies played since construction or `reset`.
    #[getter]
    fn rallies(&self) -> u64 {
        self.rallies
    }
    /// Length of θ.
    #[getter]
    fn dim(&self) -> usize {
        self.task.parameter_dim()
    }
    /// Length of the outcome vector.
    #[getter]
    fn outcome_dim(&self) -> usize {
        self.task.outcome_dim()
    }
    /// The task's resolved configuration, as a dict of keyword arguments.
    #[getter]
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_python(py, self.task.config())
    }
    fn __repr__(&self) -> String {
        format!(
            "TableTennisMatch(opponent={:?}, reach={}, memory={}, rallies={})",
            self.opponent(),
            self.reach(),
            self.memory(),
            self.rallies
        )
    }
    #[staticmethod]
    fn _from_state(py: Python<'_>, state: &[u8]) -> PyResult<Self> {
        Self::build(py, from_state(state)?)
    }
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Reduced<'py>> {
        let m = slf.borrow();
        let state = to_state(&MatchState {
            task: m.task.config().clone(),
            opponent: *m.opponent.config(),
            seed: m.seed,
            rallies: m.rallies,
            history: m.opponent.history().copied().collect(),
        })?;
        reduce(slf.as_any(), state)
    }
}

/// EXP3.S (Auer et al. 2002): a higher-level policy over `k` skills that learns from a
/// reward in [0, 1] per episode against an adversary that adapts.
#[pyclass(module = "empowered._core", name = "Exp3S")]
pub struct Exp3S {
    inner: RsExp3S,
}

#[pymethods]
impl Exp3S {
    #[new]
    #[pyo3(signature = (k, horizon, switches=1, seed=0, gamma=None, alpha=None))]
    fn new(
        k: i64,
        horizon: i64,
        switches: i64,
        seed: u64,
        gamma: Option<f64>,
        alpha: Option<f64>,
    ) -> PyResult<Self> {
        let (k, horizon, switches) = (
            size("k", k)?,
            size("horizon", horizon)?,
            size("switches", switches)?,
        );
        if horizon == 0 {
            return Err(value_error("horizon must be ≥ 1 episode"));
        }
        let tuned = Exp3SConfig::tuned(k, horizon, switches);
        let config = Exp3SConfig {
            gamma: gamma.unwrap_or(tuned.gamma),
            alpha: alpha.unwrap_or(tuned.alpha),
        };
        Ok(Self {
            inner: RsExp3S::new(k, config, seed).map_err(value_error)?,
        })
    }

    /// The skill of the next episode (asking twice before a `tell` gives the same one).
    fn ask(&self) -> usize {
        self.inner.ask()
    }
    /// The reward ∈ [0, 1] of `skill` in the episode just played (a won point 1).
    fn tell(&mut self, skill: i64, reward: f64) -> PyResult<()> {
        self.inner
            .tell(size("skill", skill)?, reward)
            .map_err(value_error)
    }
    /// The probabilities with which the next skill is drawn, shape (k,).
    #[getter]
    fn probabilities<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec_to_array(py, &self.inner.probabilities())
    }
    /// The uniform exploration γ.
    #[getter]
    fn gamma(&self) -> f64 {
        self.inner.config().gamma
    }
    /// The share α of the weight returned to every skill per update.
    #[getter]
    fn alpha(&self) -> f64 {
        self.inner.config().alpha
    }
    /// Episodes told so far.
    #[getter]
    fn episodes(&self) -> u64 {
        self.inner.episodes()
    }
    fn __len__(&self) -> usize {
        self.inner.len()
    }
    fn __repr__(&self) -> String {
        format!(
            "Exp3S(k={}, gamma={}, alpha={}, episodes={})",
            self.inner.len(),
            self.gamma(),
            self.alpha(),
            self.inner.episodes()
        )
    }
    #[staticmethod]
    fn _from_state(state: &[u8]) -> PyResult<Self> {
        Ok(Self {
            inner: from_state(state)?,
        })
    }
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Reduced<'py>> {
        let state = to_state(&slf.borrow().inner)?;
        reduce(slf.as_any(), state)
    }
}

/// The row player's minimax mixed strategy of the zero-sum game `payoff` (an (n, m)
/// array in [0, 1], the row player maximises), by `iterations` rounds of multiplicative
/// weights: `(strategy (n,), value, gap)`, where `value` is the payoff the strategy
/// guarantees against every column and `gap` the certified distance to the game's value.
#[pyfunction]
#[pyo3(signature = (payoff, iterations=20_000))]
pub(crate) fn solve_zero_sum<'py>(
    py: Python<'py>,
    payoff: &Bound<'py, PyAny>,
    iterations: i64,
) -> PyResult<(Bound<'py, PyArray1<f64>>, f64, f64)> {
    let iterations = size("iterations", iterations)?;
    if iterations > MAX_ROUNDS {
        return Err(value_error(format!(
            "iterations must be at most {MAX_ROUNDS}, got {iterations}"
        )));
    }
    let payoff = read_rows("payoff", payoff, None)?;
    let s = py
        .detach(|| rs_solve(&payoff, iterations))
        .map_err(value_error)?;
    Ok((vec_to_array(py, &s.rows), s.lower, s.upper - s.lower))
}

/// Adds the classes and the function to the module.
pub(crate) fn add(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<TableTennisMatch>()?;
    m.add_class::<Exp3S>()?;
    m.add_function(wrap_pyfunction!(solve_zero_sum, m)?)?;
    Ok(())
}
