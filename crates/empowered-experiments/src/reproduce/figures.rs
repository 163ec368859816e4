//! Figure functions shared by the reproductions: which trial a figure shows, learning
//! curves from the setting summaries, and the plot crate's errors.

use std::path::PathBuf;

use empowered_plot::{learning_curves, CurvePanel, CurveSeries, LearningCurves};

use crate::experiment::SettingSummary;
use crate::runner::TrialResult;
use crate::ExperimentError;

/// The plot crate's error as the experiment layer's.
pub fn plot_error(e: empowered_plot::PlotError) -> ExperimentError {
    ExperimentError::Io(format!("figure: {e}"))
}

/// The index of the trial whose final outcome entropy is closest to the median over the
/// setting's trials (the lower median for an even count), so that a figure of one trial
/// shows a typical run rather than the first. `None` for no trials.
pub fn median_trial<Tr>(trials: &[TrialResult<Tr>]) -> Option<usize> {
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

/// [`median_trial`], or the first trial.
pub fn shown_trial<Tr>(trials: &[TrialResult<Tr>]) -> usize {
    median_trial(trials).unwrap_or(0)
}

/// Which curve of [`SettingSummary::curves`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Curve {
    /// Policy entropy.
    PolicyEntropy = 0,
    /// Outcome entropy (Gaussian fit).
    OutcomeEntropy = 1,
    /// Average reward.
    Reward = 2,
}

/// One series (mean ± std over trials) per setting.
pub fn series(summaries: &[SettingSummary], curve: Curve) -> Vec<CurveSeries> {
    let k = curve as usize;
    summaries
        .iter()
        .map(|s| {
            let mean = s.curves.iter().map(|c| c[k].mean).collect();
            let std = s.curves.iter().map(|c| c[k].std).collect();
            CurveSeries::new(s.label.clone(), mean).with_std(std)
        })
        .collect()
}

/// The three learning-curve panels of the thesis's figures (outcome entropy, policy
/// entropy, reward); `reward` may rescale the reward panel (e.g. a symmetric log).
pub fn learning_curve_figure(
    summaries: &[SettingSummary],
    title: &str,
    outcome_label: &str,
    reward: impl FnOnce(CurvePanel) -> CurvePanel,
    stem: PathBuf,
) -> Result<PathBuf, ExperimentError> {
    let fig = LearningCurves::new(vec![
        CurvePanel::new(
            outcome_label,
            "entropy [nats]",
            series(summaries, Curve::OutcomeEntropy),
        ),
        CurvePanel::new(
            "Policy entropy",
            "entropy [nats]",
            series(summaries, Curve::PolicyEntropy),
        ),
        reward(CurvePanel::new(
            "Average reward",
            "reward",
            series(summaries, Curve::Reward),
        )),
    ])
    .with_title(title);
    Ok(learning_curves(&fig, stem).map_err(plot_error)?.png)
}
