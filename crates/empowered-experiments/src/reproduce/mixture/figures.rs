//! The mixture reproduction's figures: end effectors over the goals, postures coloured
//! by component, and the number of components over the iterations.

use std::path::{Path, PathBuf};

use empowered_plot::{
    learning_curves, palette, scatter_panels, CurvePanel, CurveSeries, LearningCurves, PointSet,
    Rgb, ScatterPanel, ScatterPanels, Shape,
};

use super::{goals_covered, goals_of, ArmTrial, COVER_RADIUS};
use crate::reproduce::figures::plot_error;
use crate::ExperimentError;

/// The trial shown per setting: the one with the most goals covered, the first of ties
/// (the table lists every trial).
fn shown(trials: &[ArmTrial], goals: &[[f64; 2]]) -> usize {
    let mut best = 0;
    for (i, t) in trials.iter().enumerate() {
        if goals_covered(t, goals) > goals_covered(&trials[best], goals) {
            best = i;
        }
    }
    best
}

fn goal_shapes(goals: &[[f64; 2]]) -> Vec<Shape> {
    goals
        .iter()
        .map(|g| Shape::Line {
            points: (0..=48)
                .map(|i| {
                    let a = i as f64 / 48.0 * std::f64::consts::TAU;
                    [g[0] + COVER_RADIUS * a.cos(), g[1] + COVER_RADIUS * a.sin()]
                })
                .collect(),
            color: Rgb::BLACK,
            width: 2,
        })
        .collect()
}

pub(super) fn figures(
    all: &[super::MixtureResults],
    out: &Path,
) -> Result<Vec<PathBuf>, ExperimentError> {
    let Some(r) = super::arm(all) else {
        return Ok(Vec::new());
    };
    let goals = goals_of(r)?;
    let n_trials = r.config.trials;
    let shown: Vec<usize> = r.trials.iter().map(|t| shown(t, &goals)).collect();
    let mut written = Vec::new();
    // End effectors of the final samples over the goals.
    let panels: Vec<ScatterPanel> = r
        .summaries
        .iter()
        .enumerate()
        .map(|(s, sum)| {
            let t = &r.trials[s][shown[s]];
            ScatterPanel {
                title: format!(
                    "{} (trial {} of {n_trials}): {} goals covered",
                    sum.label,
                    shown[s] + 1,
                    goals_covered(t, &goals)
                ),
                sets: vec![PointSet::new(
                    "end effector",
                    t.trial
                        .final_samples
                        .iter()
                        .map(|f| [f.outcome[0], f.outcome[1]])
                        .collect(),
                )
                .with_color(palette(s))],
                target: None,
                shapes: goal_shapes(&goals),
            }
        })
        .collect();
    let mut fig = ScatterPanels::new(panels).with_title(
        "End effectors of 200 samples of the final policy; circles: the goals' 0.5 coverage radius (per setting the trial covering most goals)",
    );
    fig.equal_aspect = true;
    fig.shared_axes = true;
    fig.columns = 4;
    fig.x_label = "x [link lengths]".into();
    fig.y_label = "y [link lengths]".into();
    written.push(
        scatter_panels(&fig, out.join("fig_mixture_end_effectors"))
            .map_err(plot_error)?
            .png,
    );
    // Postures coloured by the component that drew them (mixture settings), or in one
    // colour (a single Gaussian); 60 of the 200 samples, evenly spaced.
    let panels: Vec<ScatterPanel> = r
        .summaries
        .iter()
        .enumerate()
        .map(|(s, sum)| {
            let t = &r.trials[s][shown[s]];
            let labels = t.mixture.as_ref().map(|m| m.final_labels.clone());
            let n = t.trial.final_samples.len();
            let step = (n / 60).max(1);
            let shapes = goal_shapes(&goals)
                .into_iter()
                .chain((0..n).step_by(step).map(|i| Shape::Line {
                    points: t.trial.final_samples[i].trace.joint_positions.clone(),
                    color: palette(labels.as_ref().map_or(0, |l| l[i])),
                    width: 1,
                }))
                .collect();
            ScatterPanel {
                title: format!(
                    "{} (trial {}): {} component(s)",
                    sum.label,
                    shown[s] + 1,
                    super::live_components(t)
                ),
                sets: vec![PointSet::new("goal", goals.to_vec()).with_color(Rgb::BLACK)],
                target: None,
                shapes,
            }
        })
        .collect();
    let mut fig = ScatterPanels::new(panels)
        .with_title("Final postures coloured by the component that drew them (60 of 200 samples)");
    fig.equal_aspect = true;
    fig.shared_axes = true;
    fig.columns = 4;
    fig.x_label = "x [link lengths]".into();
    fig.y_label = "y [link lengths]".into();
    written.push(
        scatter_panels(&fig, out.join("fig_mixture_postures"))
            .map_err(plot_error)?
            .png,
    );
    // Components over the iterations, mean ± std over trials.
    let series: Vec<CurveSeries> = r
        .trials
        .iter()
        .enumerate()
        .filter_map(|(s, ts)| {
            let per_trial: Vec<Vec<f64>> = ts
                .iter()
                .filter_map(|t| t.mixture.as_ref())
                .map(|m| {
                    m.updates
                        .iter()
                        .map(|u| u.components_after as f64)
                        .collect()
                })
                .collect();
            let len = per_trial.iter().map(Vec::len).min()?;
            let stat = |i: usize| {
                crate::experiment::Stat::of(&per_trial.iter().map(|v| v[i]).collect::<Vec<_>>())
            };
            let stats: Vec<_> = (0..len).map(stat).collect();
            Some(
                CurveSeries::new(
                    r.summaries[s].label.clone(),
                    stats.iter().map(|x| x.mean).collect(),
                )
                .with_std(stats.iter().map(|x| x.std).collect())
                .with_color(palette(s)),
            )
        })
        .collect();
    if !series.is_empty() {
        let fig = LearningCurves::new(vec![CurvePanel::new(
            "Live components after each update",
            "components",
            series,
        )])
        .with_title(
            "Mixture Empowered Skills: components over the iterations, mean ± std over trials",
        );
        written.push(
            learning_curves(&fig, out.join("fig_mixture_components"))
                .map_err(plot_error)?
                .png,
        );
    }
    written.extend(crate::reproduce::targets::target_figure(
        &r.plain(),
        "Diversity target on the four-goal arm: β and the outcome entropy over the iterations",
        &out.join("fig_mixture_target"),
    )?);
    Ok(written)
}
