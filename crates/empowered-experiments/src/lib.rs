//! The experiment layer of `empowered`: composes the algorithm crate (`empowered`) with
//! the task crate (`empowered-tasks`), runs trials in parallel with deterministic seeds,
//! logs per-iteration metrics, stores results atomically (with `--resume`), and
//! reproduces the thesis's chapter 5 ([`reproduce`]).

pub mod config;
pub mod contextual_runner;
pub mod experiment;
mod nan_as_null;
pub mod offline;
pub mod offline_contextual;
pub mod runner;
pub mod spec;
pub mod store;

pub use config::{ExperimentConfig, SettingSpec, TaskSpec};
pub use contextual_runner::{run_contextual_experiment, ContextualResults, ContextualTrial};
pub use experiment::{run_experiment, ExperimentResults, RunOptions, SettingSummary, Stat};
pub use runner::{
    build_algorithm, run_trial, FinalSample, IterationRecord, Observer, Silent, TrialResult,
};
pub use spec::AlgorithmSpec;

/// Errors of the experiment layer.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ExperimentError {
    /// The experiment description is invalid.
    #[error("invalid experiment configuration: {0}")]
    Config(String),
    /// An algorithm could not be built.
    #[error(transparent)]
    Algorithm(#[from] empowered::Error),
    /// A task could not be built or a rollout was refused.
    #[error(transparent)]
    Task(#[from] empowered_tasks::TaskError),
    /// An update failed.
    #[error("update {iteration} of {setting} trial {trial} failed: {cause}")]
    Update {
        /// Setting label.
        setting: String,
        /// Trial.
        trial: usize,
        /// Iteration.
        iteration: usize,
        /// The algorithm's error.
        cause: empowered::Error,
    },
    /// The input of `empowered update` is invalid.
    #[error("invalid update input: {0}")]
    UpdateInput(String),
    /// Reading or writing results failed.
    #[error("{0}")]
    Io(String),
}

pub mod reproduce;
