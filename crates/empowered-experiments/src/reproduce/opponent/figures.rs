//! The opponent experiment's figures: win rate over the rallies per row, and landings
//! with the opponent's positions.

use std::path::{Path, PathBuf};

use empowered_plot::{
    learning_curves, palette, scatter_panels, CurvePanel, CurveSeries, LearningCurves, Marker,
    PointSet, Rgb, ScatterPanel, ScatterPanels, Shape,
};
use empowered_tasks::table_tennis::opponent::OpponentKind;
use empowered_tasks::table_tennis::TableTennisConfig;

use super::OpponentResults;
use crate::reproduce::figures::plot_error;
use crate::reproduce::table_tennis as tt;
use crate::ExperimentError;

/// The moving window of the win-rate curves, in rallies.
const WINDOW: usize = 100;

pub(super) fn figures(r: &OpponentResults, out: &Path) -> Result<Vec<PathBuf>, ExperimentError> {
    Ok(vec![
        win_rate_figure(r, out.join("fig_opponent_win_rate"))?,
        landing_figure(r, out.join("fig_opponent_landings"))?,
    ])
}

fn win_rate_figure(r: &OpponentResults, stem: PathBuf) -> Result<PathBuf, ExperimentError> {
    let panels = [OpponentKind::Naive, OpponentKind::BestResponse]
        .into_iter()
        .map(|kind| {
            let series = r
                .rows
                .iter()
                .map(|label| {
                    let ms = r.of(label, kind);
                    let n = ms[0].won.len();
                    let (x, (mean, std)): (Vec<f64>, (Vec<f64>, Vec<f64>)) = (WINDOW..=n)
                        .step_by(10)
                        .map(|end| {
                            let rates: Vec<f64> = ms
                                .iter()
                                .map(|m| {
                                    m.won[end - WINDOW..end]
                                        .iter()
                                        .map(|&w| w as f64)
                                        .sum::<f64>()
                                        / WINDOW as f64
                                })
                                .collect();
                            let k = rates.len() as f64;
                            let mu = rates.iter().sum::<f64>() / k;
                            let sd =
                                (rates.iter().map(|v| (v - mu).powi(2)).sum::<f64>() / k).sqrt();
                            (end as f64, (mu, sd))
                        })
                        .unzip();
                    let mut s = CurveSeries::new(label.clone(), mean).with_std(std);
                    s.x = x;
                    // The palette has nine colours; the tenth row would repeat the first.
                    if label == "library, minimax" {
                        s.color = Some(Rgb(20, 20, 20));
                    }
                    s
                })
                .collect();
            let mut p = CurvePanel::new(
                if kind == OpponentKind::Naive {
                    "against the naive opponent"
                } else {
                    "against the best-responding opponent"
                },
                "win rate (last 100 rallies)",
                series,
            );
            p.x_label = "rally".into();
            p.y_range = Some([0.0, 1.0]);
            p
        })
        .collect();
    let fig = LearningCurves::new(panels)
        .with_title("Points won over the rallies (mean ± std over trials)");
    Ok(learning_curves(&fig, stem).map_err(plot_error)?.png)
}

fn landing_figure(r: &OpponentResults, stem: PathBuf) -> Result<PathBuf, ExperimentError> {
    let config: TableTennisConfig = r.training.config.task.options_as()?;
    let phys = &config.physics;
    let (hx, hy) = (0.5 * phys.table_width, 0.5 * phys.table_length);
    let shapes = vec![
        Shape::Rect {
            min: [-hx, 0.0],
            max: [hx, hy],
            fill: Some(Rgb(214, 228, 242)),
            stroke: Some(Rgb(60, 70, 90)),
            width: 2,
        },
        Shape::Line {
            points: vec![
                [-hx - phys.net_overhang, 0.0],
                [hx + phys.net_overhang, 0.0],
            ],
            color: Rgb(30, 30, 30),
            width: 3,
        },
    ];
    let es = tt::empowered_indices(&r.training.config);
    let reps = tt::reps_index(&r.training.config).unwrap_or(0);
    let shown = [
        r.rows[reps].clone(),
        r.rows[es.get(es.len() / 2).copied().unwrap_or(0)].clone(),
        "library, EXP3.S".to_string(),
    ];
    let panels = shown
        .iter()
        .map(|label| {
            let m = r.of(label, OpponentKind::BestResponse)[0];
            ScatterPanel {
                title: format!("{label}: {:.0} % won", 100.0 * m.win_rate()),
                sets: vec![
                    PointSet::new("landings (first 200 clean)", m.landings.clone())
                        .with_color(palette(0)),
                    PointSet::new("opponent stood", m.positions.clone())
                        .with_color(Rgb(20, 20, 20))
                        .with_marker(Marker::Square),
                ],
                target: Some(config.player.target),
                shapes: shapes.clone(),
            }
        })
        .collect();
    let mut fig = ScatterPanels::new(panels)
        .with_title("Landings and the best-responding opponent's positions (trial 1)");
    fig.x_label = "x [m]".into();
    fig.y_label = "y [m]".into();
    fig.equal_aspect = true;
    fig.shared_axes = true;
    Ok(scatter_panels(&fig, stem).map_err(plot_error)?.png)
}
