//! The contextual experiment's figures: outcomes for a few held-out contexts per
//! setting, and the training curves.

use std::path::{Path, PathBuf};

use empowered_plot::{
    learning_curves, scatter_panels, CurvePanel, CurveSeries, LearningCurves, Marker, PointSet,
    ScatterPanel, ScatterPanels, Shape,
};
use empowered_tasks::contextual::ContextualTableTennisConfig;

use crate::contextual_runner::{ContextualResults, Summary};
use crate::reproduce::figures::plot_error;
use crate::ExperimentError;

/// How many held-out contexts the outcome figures show.
const SHOWN_CONTEXTS: usize = 4;

/// The outcome figures of both tasks and the learning curves.
pub(super) fn figures(
    results: &[ContextualResults],
    out: &Path,
) -> Result<Vec<PathBuf>, ExperimentError> {
    let mut figures = Vec::new();
    let targets: Vec<[f64; 2]> = results[0]
        .test_contexts
        .iter()
        .map(|c| [c[0], c[1]])
        .collect();
    figures.push(outcome_figure(
        &results[0],
        "Contextual reaching: middle-joint positions of 20 samples for 4 held-out targets (squares: the tip's targets; trial 1)",
        Vec::new(),
        Some(targets),
        out.join("fig_contextual_reaching_outcomes"),
    )?);
    let tt: ContextualTableTennisConfig = results[1].config.task.options_as()?;
    let phys = &tt.table_tennis.physics;
    let (hx, hy) = (0.5 * phys.table_width, 0.5 * phys.table_length);
    let table_shapes = vec![
        Shape::Rect {
            min: [-hx, 0.0],
            max: [hx, hy],
            fill: Some(empowered_plot::Rgb(214, 228, 242)),
            stroke: Some(empowered_plot::Rgb(60, 70, 90)),
            width: 2,
        },
        Shape::Line {
            points: vec![
                [-hx - phys.net_overhang, 0.0],
                [hx + phys.net_overhang, 0.0],
            ],
            color: empowered_plot::Rgb(30, 30, 30),
            width: 3,
        },
    ];
    figures.push(outcome_figure(
        &results[1],
        "Contextual table tennis: landing points of the returned balls among 20 samples for 4 held-out incoming balls (trial 1)",
        table_shapes,
        None,
        out.join("fig_contextual_table_tennis_landings"),
    )?);
    figures.push(curves_figure(
        results,
        out.join("fig_contextual_learning_curves"),
    )?);
    if let Some(f) = super::targets::figure(results, &out.join("fig_contextual_targets"))? {
        figures.push(f);
    }
    Ok(figures)
}

fn outcome_figure(
    r: &ContextualResults,
    title: &str,
    shapes: Vec<Shape>,
    targets: Option<Vec<[f64; 2]>>,
    stem: PathBuf,
) -> Result<PathBuf, ExperimentError> {
    let panels = r
        .summaries
        .iter()
        .zip(&r.trials)
        .map(|(row, trials)| {
            let mut sets: Vec<PointSet> = trials[0]
                .evaluation
                .outcomes
                .iter()
                .take(SHOWN_CONTEXTS)
                .enumerate()
                .map(|(j, os)| {
                    PointSet::new(
                        format!("test context {}", j + 1),
                        os.iter().map(|o| [o[0], o[1]]).collect(),
                    )
                    .with_color(empowered_plot::palette(j))
                })
                .collect();
            if let Some(t) = &targets {
                for (j, p) in t.iter().take(SHOWN_CONTEXTS).enumerate() {
                    sets.push(
                        PointSet::new(String::new(), vec![*p])
                            .with_color(empowered_plot::palette(j))
                            .with_marker(Marker::Square),
                    );
                }
            }
            ScatterPanel {
                title: row.label.clone(),
                sets,
                target: None,
                shapes: shapes.clone(),
            }
        })
        .collect();
    let fig = ScatterPanels::new(panels).with_title(title);
    Ok(scatter_panels(&fig, stem).map_err(plot_error)?.png)
}

fn curves_figure(results: &[ContextualResults], stem: PathBuf) -> Result<PathBuf, ExperimentError> {
    let panels = results
        .iter()
        .map(|r| {
            let series = r
                .summaries
                .iter()
                .zip(&r.trials)
                .map(|(row, trials)| {
                    let n = trials[0].records.len();
                    let (mean, std): (Vec<f64>, Vec<f64>) = (0..n)
                        .map(|t| {
                            let rewards: Vec<f64> =
                                trials.iter().map(|o| o.records[t].mean_reward).collect();
                            let s = Summary::of(&rewards);
                            (s.mean, s.std)
                        })
                        .unzip();
                    CurveSeries::new(row.label.clone(), mean).with_std(std)
                })
                .collect();
            let panel = CurvePanel::new(
                format!("{}: training reward", r.task),
                "mean reward of the batch",
                series,
            );
            if r.task.contains("reaching") {
                panel.symlog(1e3)
            } else {
                panel
            }
        })
        .collect();
    let fig = LearningCurves::new(panels)
        .with_title("Contextual learning curves (mean ± std over trials)");
    Ok(learning_curves(&fig, stem).map_err(plot_error)?.png)
}
