//! Benchmark support (`python/benchmarks/bench_ask_tell.py`): ask/tell timed in Rust.

use crate::algorithms::{Algorithm, PySearchAlgorithm};
use crate::convert::{check_alloc, read_vector, value_error};
use empowered::Batch;
use pyo3::prelude::*;

/// Nanoseconds of `repeats` runs of clone + ask + tell from `alg`'s state.
fn time_clone_ask_tell(
    alg: &dyn Algorithm,
    rewards: &[f64],
    outcomes: Option<&[Vec<f64>]>,
    repeats: usize,
) -> Result<Vec<u64>, empowered::Error> {
    let mut times = Vec::with_capacity(repeats);
    for _ in 0..repeats {
        let start = std::time::Instant::now();
        let mut a = alg.boxed_clone();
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
pub(crate) fn _time_ask_tell(
    py: Python<'_>,
    algorithm: PyRef<'_, PySearchAlgorithm>,
    rewards: &Bound<'_, PyAny>,
    outcomes: Option<&Bound<'_, PyAny>>,
    repeats: usize,
) -> PyResult<Vec<u64>> {
    check_alloc(repeats, 1, "repeats")?;
    let rewards = read_vector(
        "rewards",
        rewards,
        Some(algorithm.algorithm().population_size()),
    )?;
    let outcomes = outcomes
        .map(|o| algorithm.read_outcomes(o, rewards.len()))
        .transpose()?;
    let alg = algorithm.algorithm().boxed_clone();
    drop(algorithm);
    py.detach(|| time_clone_ask_tell(&*alg, &rewards, outcomes.as_deref(), repeats))
        .map_err(value_error)
}
