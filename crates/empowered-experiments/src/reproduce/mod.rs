//! One command per thesis experiment: the configuration with the thesis's settings, the
//! run, the table with the thesis's numbers beside ours, and the figures.

pub mod all;
pub mod contextual;
pub mod reaching;
pub mod report;
pub mod table;
pub mod table_tennis;

use std::path::PathBuf;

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

/// What a reproduction wrote.
#[derive(Debug, Clone)]
pub struct ReproduceReport {
    /// The results folder.
    pub out: PathBuf,
    /// The comparison table in Markdown (also written to the folder).
    pub table: String,
    /// Figures written (PNG paths; an SVG sits beside each).
    pub figures: Vec<PathBuf>,
    /// Trials loaded from an earlier run.
    pub resumed: usize,
    /// Findings checked against the thesis's claims, one line each.
    pub checks: Vec<String>,
}

/// The index of the trial whose final outcome entropy is closest to the median over the
/// setting's trials (the lower median for an even count), so that a figure of one trial
/// shows a typical run rather than the first. `None` for no trials.
pub fn median_trial<Tr>(trials: &[crate::runner::TrialResult<Tr>]) -> Option<usize> {
    let h: Vec<(usize, f64)> = trials
        .iter()
        .enumerate()
        .filter_map(|(i, t)| t.records.last().map(|r| (i, r.outcome_entropy)))
        .collect();
    if h.is_empty() {
        return None;
    }
    let mut sorted: Vec<f64> = h.iter().map(|x| x.1).collect();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[(sorted.len() - 1) / 2];
    h.iter()
        .min_by(|a, b| {
            (a.1 - median)
                .abs()
                .total_cmp(&(b.1 - median).abs())
                .then(a.0.cmp(&b.0))
        })
        .map(|x| x.0)
}

/// The share of converged dual solves that the fidelity claim asks of every setting.
pub const CONVERGED_SHARE: f64 = 0.9;

/// The claim that the dual solves of every setting with a dual (REPS, Empowered Skills,
/// MORE) ended converged in at least [`CONVERGED_SHARE`] of the updates, with the lowest.
pub fn converged_claim(summaries: &[crate::experiment::SettingSummary]) -> String {
    let with_dual: Vec<_> = summaries
        .iter()
        .filter(|s| {
            s.solver_statuses.keys().any(|k| k != "NotApplicable")
                && s.solver_statuses.values().sum::<usize>() > 0
        })
        .collect();
    let Some(lowest) = with_dual
        .iter()
        .min_by(|a, b| a.converged_fraction().total_cmp(&b.converged_fraction()))
    else {
        return "the dual converged in ≥ 90 % of every setting's updates: no setting has a dual; not checked".into();
    };
    let holds = with_dual
        .iter()
        .all(|s| s.converged_fraction() >= CONVERGED_SHARE);
    format!(
        "the dual converged (not at a bound, not repaired, not at the iteration limit) in ≥ {:.0} % of every setting's updates: {} (lowest: {} {:.1} %)",
        100.0 * CONVERGED_SHARE,
        table_tennis::yes(holds),
        lowest.label,
        100.0 * lowest.converged_fraction()
    )
}

/// One line per setting: how its updates' dual solves ended, and how often the
/// covariance floor acted, for the tables' notes.
pub fn solver_notes(summaries: &[crate::experiment::SettingSummary]) -> Vec<String> {
    summaries
        .iter()
        .filter(|s| !s.solver_statuses.is_empty())
        .map(|s| {
            format!(
                "{}: solver {}; covariance floor acted in {:.0} % of updates ({:.1} eigen-directions raised on average)",
                s.label,
                s.solver_status_line(),
                100.0 * s.floor_fraction,
                s.floor_directions
            )
        })
        .collect()
}
