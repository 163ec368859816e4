//! Figures 5.1–5.3 of the reaching reproduction.

use std::path::{Path, PathBuf};

use empowered_plot::{
    arm_postures, palette, scatter_panels, ArmPanel, ArmPostures, PointSet, ScatterPanel,
    ScatterPanels,
};
use empowered_tasks::{ReachingConfig, ReachingTrace};

use crate::experiment::ExperimentResults;
use crate::reproduce::figures::{learning_curve_figure, plot_error, shown_trial};
use crate::spec::AlgorithmSpec;
use crate::ExperimentError;

/// Figure 5.1 (learning curves), 5.2 (arm postures) and 5.3 (middle joint and end
/// effector), each setting shown by its median trial.
pub(super) fn figures(
    all: &[ExperimentResults<ReachingTrace>],
    out: &Path,
) -> Result<Vec<PathBuf>, ExperimentError> {
    let results = &all[0];
    let task: ReachingConfig = results.config.task.options_as()?;
    let plot = plot_error;
    let mut written = vec![learning_curve_figure(
        &results.summaries,
        "Figure 5.1: reaching, mean ± std over trials",
        "Outcome entropy",
        |mut p| {
            p.y_label = "reward (symmetric log)".into();
            p.symlog(100.0).with_y_range(-1e7, -10.0)
        },
        out.join("fig5_1_learning_curves"),
    )?];
    written.extend(crate::reproduce::targets::target_figure(
        results,
        "Diversity targets on reaching: β and the middle-joint entropy over the iterations",
        &out.join("fig_targets"),
    )?);
    // Figures 5.2 and 5.3 show, per setting, the trial whose final outcome entropy is
    // the median of the setting's trials.
    let n_trials = results.config.trials;
    let shown: Vec<usize> = results.trials.iter().map(|t| shown_trial(t)).collect();
    let title_of = |s: usize| {
        format!(
            "{} (trial {} of {n_trials})",
            results.summaries[s].label,
            shown[s] + 1
        )
    };
    let trial = |s: usize| &results.trials[s][shown[s]];
    // The thesis's layout: the plain RL algorithms on top, Empowered Skills below.
    let (rl, es): (Vec<usize>, Vec<usize>) = (0..results.summaries.len()).partition(|&s| {
        !matches!(
            results.config.settings[s].algorithm,
            AlgorithmSpec::Empowered(_)
        )
    });
    let columns = rl.len().max(es.len()).max(1);
    let arm_panel = |s: usize| ArmPanel {
        title: title_of(s),
        arms: trial(s)
            .final_samples
            .iter()
            .map(|f| f.trace.joint_positions.clone())
            .collect(),
        target: Some(task.target),
        color: Some(palette(s)),
    };
    let mut panels = Vec::new();
    for row in [&rl, &es] {
        if row.is_empty() {
            continue;
        }
        panels.extend(row.iter().map(|&s| arm_panel(s)));
        panels.extend((row.len()..columns).map(|_| ArmPanel::blank()));
    }
    let mut arms = ArmPostures::new(panels).with_title(
        "Figure 5.2: final postures of 50 samples of the final policy (top: REPS and the baselines; bottom: Empowered Skills; per setting its median trial by outcome entropy)",
    );
    arms.columns = columns;
    written.push(
        arm_postures(&arms, out.join("fig5_2_arm_postures"))
            .map_err(plot)?
            .png,
    );
    // Figure 5.3, zoomed: per setting, the middle joint (outcome) and the end effector
    // (reward) relative to their mean, in millimetres, each panel on its own scale.
    let rel_mm = |pts: Vec<[f64; 2]>| -> ([f64; 2], Vec<[f64; 2]>) {
        let n = pts.len().max(1) as f64;
        let m = [
            pts.iter().map(|p| p[0]).sum::<f64>() / n,
            pts.iter().map(|p| p[1]).sum::<f64>() / n,
        ];
        let rel = pts
            .iter()
            .map(|p| [1e3 * (p[0] - m[0]), 1e3 * (p[1] - m[1])])
            .collect();
        (m, rel)
    };
    let mut panels = Vec::new();
    for s in rl.iter().chain(&es) {
        let s = *s;
        let t = trial(s);
        let (m_mid, mid) = rel_mm(
            t.final_samples
                .iter()
                .map(|f| f.trace.middle_joint)
                .collect(),
        );
        let (m_end, end) = rel_mm(
            t.final_samples
                .iter()
                .map(|f| f.trace.end_effector)
                .collect(),
        );
        panels.push(ScatterPanel {
            title: format!(
                "{}, trial {}: middle joint ({:.3}, {:.3}) m",
                results.summaries[s].label,
                shown[s] + 1,
                m_mid[0],
                m_mid[1]
            ),
            sets: vec![PointSet::new("middle joint (outcome)", mid).with_color(palette(0))],
            target: None,
            shapes: Vec::new(),
        });
        panels.push(ScatterPanel {
            title: format!(
                "{}: end effector ({:.3}, {:.3}) m",
                results.summaries[s].label, m_end[0], m_end[1]
            ),
            sets: vec![PointSet::new("end effector (reward)", end).with_color(palette(1))],
            target: None,
            shapes: Vec::new(),
        });
    }
    let mut scatter = ScatterPanels::new(panels).with_title(
        "Figure 5.3: middle joint (outcome) and end effector (reward) of 50 samples of the final policy, relative to their mean (median trial per setting; each panel on its own scale)",
    );
    scatter.equal_aspect = true;
    scatter.shared_axes = false;
    scatter.columns = 4;
    scatter.x_label = "Δx [mm]".into();
    scatter.y_label = "Δy [mm]".into();
    written.push(
        scatter_panels(&scatter, out.join("fig5_3_joint_scatter"))
            .map_err(plot)?
            .png,
    );
    Ok(written)
}
