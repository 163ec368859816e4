//! The thesis's experiments, each a short description ([`driver::Reproduction`]): its
//! experiments (settings as data), its claims (functions of the results returning
//! [`claim::Claim`]), its tables and its figures. One driver ([`driver::run`]) runs any
//! of them through the experiment runner, with the store, `--resume`, `--force` and
//! progress. `docs/adding-an-experiment.md` shows how to add one.

pub mod all;
pub mod claim;
pub mod claims;
pub mod contextual;
pub mod driver;
pub mod figures;
pub mod mixture;
pub mod opponent;
pub mod reaching;
pub mod report;
pub mod table;
pub mod table_tennis;
pub mod targets;

use std::path::PathBuf;

pub use claim::Claim;

/// Options shared by the reproductions.
#[derive(Debug, Clone)]
pub struct ReproduceOptions {
    /// The results folder.
    pub out: PathBuf,
    /// Continue an interrupted run in `out`.
    pub resume: bool,
    /// Show progress bars.
    pub progress: bool,
    /// Replace the results of an earlier run in `out`.
    pub force: bool,
    /// Master seed.
    pub seed: u64,
    /// Override the number of trials (the thesis: 5).
    pub trials: Option<usize>,
    /// Override the number of iterations.
    pub iterations: Option<usize>,
    /// Leave out MORE and CMA-ES.
    pub skip_baselines: bool,
}

impl ReproduceOptions {
    /// Options for `out` with the thesis's trials and iterations, seed 2017, quiet.
    pub fn new(out: impl Into<PathBuf>) -> Self {
        ReproduceOptions {
            out: out.into(),
            resume: false,
            progress: false,
            force: false,
            seed: 2017,
            trials: None,
            iterations: None,
            skip_baselines: false,
        }
    }

    /// The options of one experiment's run.
    pub fn run_options(&self) -> crate::RunOptions {
        crate::RunOptions {
            resume: self.resume,
            progress: self.progress,
            force: self.force,
        }
    }
}

/// What a reproduction wrote.
#[derive(Debug, Clone)]
pub struct ReproduceReport {
    /// The results folder.
    pub out: PathBuf,
    /// The tables in Markdown (also written to the folder).
    pub table: String,
    /// Figures written (PNG paths; an SVG sits beside each).
    pub figures: Vec<PathBuf>,
    /// Trials loaded from an earlier run.
    pub resumed: usize,
    /// The thesis's claims checked on the run (also in `summary.json`).
    pub claims: Vec<Claim>,
}

/// The baselines' settings shared by the reproductions: MORE with the MORE paper's
/// settings, set explicitly because the experiment layer's default ε = 0.5 would apply
/// otherwise (`docs/reproductions/table-tennis.md` gives the grid runs behind them).
pub mod baselines {
    use crate::config::SettingSpec;
    use crate::spec::{AlgorithmSpec, CmaEsSpec, MoreSpec};

    /// MORE's KL bound (the MORE paper's 0.05).
    pub const MORE_EPSILON: f64 = 0.05;
    /// MORE's entropy rate γ (MORE's default, as in the public MORE code).
    pub const MORE_GAMMA: f64 = 0.99;
    /// MORE's entropy floor h₀ in nats (MORE's default).
    pub const MORE_H0: f64 = -75.0;

    /// MORE with [`MORE_EPSILON`], [`MORE_GAMMA`] and [`MORE_H0`].
    pub fn more() -> SettingSpec {
        SettingSpec::new(AlgorithmSpec::More(MoreSpec {
            epsilon: Some(MORE_EPSILON),
            gamma: Some(MORE_GAMMA),
            h0: Some(MORE_H0),
            pool_size: None,
        }))
    }

    /// CMA-ES with initial step `sigma0` in units of the task's initial standard
    /// deviations.
    pub fn cmaes(sigma0: f64) -> SettingSpec {
        SettingSpec::new(AlgorithmSpec::Cmaes(CmaEsSpec {
            sigma0: Some(sigma0),
        }))
    }
}
