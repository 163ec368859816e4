//! Figures 5.4–5.9 of the table-tennis reproduction.

use std::path::{Path, PathBuf};

use empowered_plot::{
    ball_trajectories, palette, robot_rendering, scatter_panels, strip_or_histogram,
    table_top_view, BallTrajectories, Disc, Distributions, LandingPanel, PointSet, Projection, Rgb,
    RobotFrame, RobotScene, ScatterPanel, ScatterPanels, Shape, TableGeometry, TableTopView,
    TrajectoryPanel, ValueGroup,
};
use empowered_tasks::table_tennis::{TableTennisConfig, TableTennisTask, TableTennisTrace};
use empowered_tasks::Task;

use super::details::geometry;
use super::{empowered_indices, reps_index};
use crate::experiment::ExperimentResults;
use crate::reproduce::figures::{learning_curve_figure, plot_error, shown_trial};
use crate::spec::AlgorithmSpec;
use crate::ExperimentError;

/// Figure 5.4: the stroke of the learned policy's mean (the middle β, its median trial) at a few
/// instants before, at and after the hit, with the racket disc, the ball and its path:
/// once in the whole scene with the table, once close up around the robot.
pub(super) fn robot_figure(
    results: &ExperimentResults<TableTennisTrace>,
    task: &TableTennisTask,
    out: &Path,
) -> Result<Vec<PathBuf>, ExperimentError> {
    let es = empowered_indices(&results.config);
    let s = es
        .get(es.len() / 2)
        .copied()
        .or_else(|| reps_index(&results.config))
        .unwrap_or(0);
    let shown = shown_trial(&results.trials[s]);
    let trial = &results.trials[s][shown];
    let theta: Vec<f64> = trial.final_distribution.mean().iter().copied().collect();
    let (_, trace) = task.rollout_with_trace(&theta, 0)?;
    let trajectory = task.joint_trajectory(&theta)?;
    let dt = trajectory.dt;
    let hit_step = trace
        .hit_time
        .map(|t| (t / dt).round() as usize)
        .unwrap_or(task.plan().hit_step);
    let every = task.config().trace_every.max(1);
    let robot = task.robot();
    let radius = task.config().physics.racket_radius;
    let follow = (0.1 / dt).round() as usize;
    let steps = [
        0,
        hit_step * 7 / 10,
        hit_step * 9 / 10,
        hit_step,
        hit_step + follow,
    ];
    let frames: Vec<RobotFrame> = steps
        .iter()
        .map(|&k| {
            let k = k.min(trajectory.q.len().saturating_sub(1));
            let (q, _) = trajectory.at(k);
            let pose = robot.racket_pose(&q);
            let label = if k == hit_step {
                format!("t = {:.2} s (hit)", k as f64 * dt)
            } else {
                format!("t = {:.2} s", k as f64 * dt)
            };
            RobotFrame {
                label,
                joints: robot.link_positions(&q),
                racket: Some(Disc {
                    centre: [pose.centre.x, pose.centre.y, pose.centre.z],
                    normal: [pose.normal.x, pose.normal.y, pose.normal.z],
                    radius,
                }),
                ball: trace.ball_path.get(k / every).copied(),
                color: None,
            }
        })
        .collect();
    let label = &results.summaries[s].label;
    let mut scene = RobotScene::new(frames.clone(), trace.ball_path.clone()).with_title(format!(
        "Figure 5.4: a stroke of the learned policy's mean ({label}, trial {})",
        shown + 1
    ));
    scene.table = Some(geometry(task.config()));
    scene.projections = vec![
        Projection::Side,
        Projection::Oblique {
            azimuth_deg: -60.0,
            elevation_deg: 25.0,
        },
    ];
    scene.panel_size = [560, 420];
    let mut written = vec![
        robot_rendering(&scene, out.join("fig5_4_robot"))
            .map_err(plot_error)?
            .png,
    ];
    // Close up: the robot and the ball near it, without the table.
    let base_y = robot.config().base_position[1];
    let near: Vec<[f64; 3]> = trace
        .ball_path
        .iter()
        .copied()
        .filter(|p| p[1] < base_y + 1.0)
        .collect();
    let frames: Vec<RobotFrame> = frames
        .into_iter()
        .map(|f| RobotFrame {
            ball: f.ball.filter(|b| b[1] < base_y + 1.0),
            ..f
        })
        .collect();
    let mut close = RobotScene::new(frames, near).with_title(format!(
        "Figure 5.4 (close up): the stroke of {label}, trial {}, around the robot",
        shown + 1
    ));
    close.table = None;
    close.projections = vec![
        Projection::Side,
        Projection::Front,
        Projection::Oblique {
            azimuth_deg: -60.0,
            elevation_deg: 25.0,
        },
    ];
    written.push(
        robot_rendering(&close, out.join("fig5_4_robot_closeup"))
            .map_err(plot_error)?
            .png,
    );
    Ok(written)
}

/// Landing points close to the target (±[`ZOOM`] m), where the final policies' spreads
/// of millimetres to centimetres are visible; points beyond lie outside the panel.
fn zoom_view(
    results: &ExperimentResults<TableTennisTrace>,
    table: &TableGeometry,
    target: [f64; 2],
    title: &str,
    stem: PathBuf,
) -> Result<PathBuf, ExperimentError> {
    let (hx, hy) = (0.5 * table.width, 0.5 * table.length);
    let panels = results
        .summaries
        .iter()
        .zip(&results.trials)
        .enumerate()
        .map(|(i, (s, trials))| ScatterPanel {
            title: format!("{} (trial {})", s.label, shown_trial(trials) + 1),
            sets: vec![PointSet::new(
                "landing points (colour per setting)",
                trials[shown_trial(trials)]
                    .final_samples
                    .iter()
                    .filter_map(|f| f.trace.landing_point)
                    .collect(),
            )
            .with_color(palette(i))],
            target: Some(target),
            shapes: vec![Shape::Rect {
                min: [-hx, 0.0],
                max: [hx, hy],
                fill: Some(Rgb(214, 228, 242)),
                stroke: Some(Rgb(60, 70, 90)),
                width: 2,
            }],
        })
        .collect();
    let mut fig = ScatterPanels::new(panels).with_title(title);
    fig.x_label = "x (across) [m]".into();
    fig.y_label = "y (along) [m]".into();
    fig.x_range = Some([target[0] - ZOOM, target[0] + ZOOM]);
    fig.y_range = Some([target[1] - ZOOM, target[1] + ZOOM]);
    fig.columns = 3;
    fig.panel_size = [380, 380];
    fig.marker_size = 3;
    Ok(scatter_panels(&fig, stem).map_err(plot_error)?.png)
}

/// Half the side of the zoomed landing views, in metres.
const ZOOM: f64 = 0.33;

fn curves(
    results: &ExperimentResults<TableTennisTrace>,
    title: &str,
    outcome_label: &str,
    stem: PathBuf,
) -> Result<PathBuf, ExperimentError> {
    learning_curve_figure(&results.summaries, title, outcome_label, |p| p, stem)
}

/// Figures 5.5–5.7 of experiment 1 (the median trial of every setting for 5.6 and 5.7).
pub(super) fn landing_figures(
    results: &ExperimentResults<TableTennisTrace>,
    task: &TableTennisConfig,
    out: &Path,
) -> Result<Vec<PathBuf>, ExperimentError> {
    let (table, target) = (&geometry(task), task.player.target);
    let trace_step = task.physics.dt * task.trace_every as f64;
    let mut written = vec![curves(
        results,
        "Figure 5.5: table tennis, outcome = landing point, mean ± std over trials",
        "Outcome entropy (landing point)",
        out.join("fig5_5_learning_curves"),
    )?];
    written.push(top_view(
        results,
        table,
        target,
        "Figure 5.6: landing points of 50 samples of the final policy (exp. 1, median trial by outcome entropy)",
        out.join("fig5_6_landing_points"),
    )?);
    written.push(zoom_view(
        results,
        table,
        target,
        "Figure 5.6 (zoom): landing points within 33 cm of the target, with the table's corner (exp. 1, median trial by outcome entropy)",
        out.join("fig5_6b_landing_points_zoom"),
    )?);
    // As in the thesis, REPS and Empowered Skills only: the paths of six settings side
    // by side would be too narrow to read.
    let panels = results
        .summaries
        .iter()
        .zip(&results.trials)
        .zip(&results.config.settings)
        .filter(|(_, spec)| {
            matches!(
                spec.algorithm,
                AlgorithmSpec::Reps(_) | AlgorithmSpec::Empowered(_)
            )
        })
        .map(|((s, trials), _)| {
            let t = &trials[shown_trial(trials)];
            let (mut incoming, mut returned) = (Vec::new(), Vec::new());
            for f in &t.final_samples {
                let p = &f.trace.ball_path;
                // The path is recorded every `trace_every` physics steps from the launch.
                match f.trace.hit_time {
                    Some(h) => {
                        let k = ((h / trace_step).ceil() as usize).min(p.len());
                        incoming.push(p[..k].to_vec());
                        returned.push(p[k.saturating_sub(1)..].to_vec());
                    }
                    None => incoming.push(p.clone()),
                }
            }
            TrajectoryPanel {
                title: format!("{} (trial {})", s.label, shown_trial(trials) + 1),
                paths: returned,
                incoming,
                target: Some(target),
                color: None,
            }
        })
        .collect();
    let mut fig = BallTrajectories::new(panels)
        .with_title("Figure 5.7: ball paths of 50 samples of the final policy, REPS and Empowered Skills (exp. 1, median trial by outcome entropy; incoming balls grey)");
    fig.table = *table;
    written.push(
        ball_trajectories(&fig, out.join("fig5_7_ball_trajectories"))
            .map_err(plot_error)?
            .png,
    );
    Ok(written)
}

fn top_view(
    results: &ExperimentResults<TableTennisTrace>,
    table: &TableGeometry,
    target: [f64; 2],
    title: &str,
    stem: PathBuf,
) -> Result<PathBuf, ExperimentError> {
    let panels = results
        .summaries
        .iter()
        .zip(&results.trials)
        .map(|(s, trials)| LandingPanel {
            title: format!("{} (trial {})", s.label, shown_trial(trials) + 1),
            points: trials[shown_trial(trials)]
                .final_samples
                .iter()
                .filter_map(|f| f.trace.landing_point)
                .collect(),
            target: Some(target),
            color: None,
        })
        .collect();
    let mut fig = TableTopView::new(panels).with_title(title);
    fig.table = *table;
    Ok(table_top_view(&fig, stem).map_err(plot_error)?.png)
}

/// Figures 5.8 and 5.9 of experiment 2, plus its learning curves.
pub(super) fn speed_figures(
    results: &ExperimentResults<TableTennisTrace>,
    task: &TableTennisConfig,
    out: &Path,
) -> Result<Vec<PathBuf>, ExperimentError> {
    let (table, target) = (&geometry(task), task.player.target);
    let groups = results
        .summaries
        .iter()
        .zip(&results.trials)
        .map(|(s, trials)| ValueGroup {
            label: format!("{} (trial {})", s.label, shown_trial(trials) + 1),
            values: trials[shown_trial(trials)]
                .final_samples
                .iter()
                .filter_map(|f| f.trace.landing_speed)
                .collect(),
            color: None,
        })
        .collect();
    let fig = Distributions::strip(groups, "impact speed [m/s]").with_title(
        "Figure 5.8: impact speeds of 50 samples of the final policy (exp. 2, median trial by outcome entropy)",
    );
    let mut written = vec![
        strip_or_histogram(&fig, out.join("fig5_8_impact_speeds"))
            .map_err(plot_error)?
            .png,
    ];
    written.push(top_view(
        results,
        table,
        target,
        "Figure 5.9: landing points in the speed experiment (exp. 2, median trial by outcome entropy)",
        out.join("fig5_9_speed_landing_points"),
    )?);
    written.push(zoom_view(
        results,
        table,
        target,
        "Figure 5.9 (zoom): landing points within 33 cm of the target, with the table's corner (exp. 2, median trial by outcome entropy)",
        out.join("fig5_9b_speed_landing_points_zoom"),
    )?);
    written.push(curves(
        results,
        "Table tennis, outcome = impact speed, mean ± std over trials",
        "Outcome entropy (impact speed)",
        out.join("fig5_8b_speed_learning_curves"),
    )?);
    Ok(written)
}
