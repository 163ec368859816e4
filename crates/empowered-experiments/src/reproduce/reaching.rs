//! Section 5.1: the planar reaching task. Table 5.1 and Figures 5.1–5.3.
//!
//! ## Choice of β
//!
//! β is in reward units: the update trades one nat of outcome entropy against β units of
//! reward. Our reward is the thesis's own formula (−10⁵·d² − 0.7·Σuᵀu), so [`BETAS`] are
//! the thesis's own 100 / 1,000 / 10,000. (An earlier version ran one decade lower,
//! chosen by a sweep when the ν bound of the dual was 1000 and cut the dual off at small β;
//! see `EmpoweredConfig::nu_bound`.) A sweep with the final solver and floor (5 trials,
//! seed 2017, 75 iterations, κ = 1e-14, ν bound 1000) gave, for β = 30 / 100 / 300 /
//! 1000 / 3000 / 10000, outcome entropies −8.9 / −5.8 / −3.7 / −1.8 / −1.5 / 0.5 nats
//! (REPS −18.2) at rewards −3021 / −4364 / −3033 / −3135 / −3837 / −15853 (REPS −1108).
//!
//! ## The covariance floor
//!
//! The weighted fit is rank-deficient in most updates (10–25 effective samples for 30
//! parameters), so the floor of `empowered::CovarianceFloor` sets the variance of the
//! unseen directions. It is κ·Σ₀ in the metric of the initial covariance. Its sweep (5
//! trials, 75 iterations, seed 2017, β = 30 / 300 / 3000, the ν bound then 1000):
//!
//! | κ | REPS policy entropy | Empowered Skills − REPS (nats) |
//! |---|---|---|
//! | 1e-6 | −28.1 | +2.2 / +7.7 / +11.0 |
//! | 1e-8 | −93.6 | +5.6 / +10.9 / +15.1 |
//! | 1e-10 | −154.5 | +6.9 / +12.9 / +18.2 |
//! | 1e-12 | −213.6 | +11.2 / +16.7 / +21.9 |
//! | 1e-14 | −267.4 | +11.5 / +19.6 / +23.1 |
//! | 1e-16 | −316.3 | +11.2 / +20.7 / +147 (fits fell back to the old Σ) |
//!
//! Outcome entropies and rewards moved by less than their trial-to-trial spread. Every
//! row's absolute policy entropy follows κ (about (d/2)·ln 100 per factor 100, the
//! signature of a floor that binds), while the differences between settings change by
//! 0.3–4 nats per factor 100. No κ leaves the absolute entropy undecided, so κ = 1e-14 is
//! the smallest level at which every fit still factorised: the regulariser as weak as
//! the arithmetic allows. The thesis's policy entropies (REPS −311.5, its β +9 / +22 /
//! +47 above) come from its own, unstated, regularisation.
//!
//! ## Baselines
//!
//! MORE runs with the MORE paper's settings (ε = 0.05, γ = 0.99, h₀ = −75; the constants
//! of [`super::table_tennis`]), not the ε = 0.5 of REPS and Empowered Skills: with
//! 30 parameters and a KL of 0.05 per update it moves slowly, its entropy bound
//! (γ·(H − h₀) + h₀ from our initial policy's 167.8 nats) is not reached in 75
//! iterations, and it ends far wider than the thesis's MORE (−49.6 ± 0.00, which sat at
//! its bound, presumably from a narrower initial policy). CMA-ES starts from the initial
//! policy's mean with σ₀ = 0.3 in units of the initial standard deviations (better than
//! 0.1 or 1 in an earlier sweep) and population 50.

use empowered::metrics::convex_hull_area;
use empowered_plot::{
    arm_postures, learning_curves, palette, scatter_panels, ArmPanel, ArmPostures, CurvePanel,
    CurveSeries, LearningCurves, PointSet, ScatterPanel, ScatterPanels,
};
use empowered_tasks::{ReachingConfig, ReachingTask, ReachingTrace};

use super::table::{comparison_table, ThesisRow};
use super::table_tennis::{list_se, rises, with_se, yes, TREND_SIGNIFICANCE};
use super::{ReproduceOptions, ReproduceReport};
use crate::config::{AlgorithmKind, ExperimentConfig, SettingSpec, TaskSpec};
use crate::experiment::{run_experiment, ExperimentResults, RunOptions, SettingSummary, Stat};
use crate::ExperimentError;

/// The β values of our three Empowered Skills settings: the thesis's own, since our
/// reward is the thesis's formula (see the module docs).
pub const BETAS: [f64; 3] = [100.0, 1_000.0, 10_000.0];

/// The thesis's claim on the middle joint's spread: REPS covers less than this area (m²).
pub const REPS_HULL_LIMIT: f64 = 0.01e-6;

/// The thesis's claim on the middle joint's spread: its smallest β covers more than this
/// multiple of REPS's area.
pub const HULL_RATIO: f64 = 220.0;

/// How far (nats) above REPS every Empowered Skills setting's policy entropy may lie for
/// "only marginally increased": the thesis's largest β is 47 nats above its REPS.
pub const POLICY_ENTROPY_MARGIN: f64 = 50.0;

/// Table 5.1 of the thesis: (policy entropy, outcome entropy, average reward).
// The thesis's std 6.28 happens to look like τ; it is a measurement.
#[allow(clippy::approx_constant)]
pub fn thesis_table() -> Vec<(&'static str, [(f64, f64); 3])> {
    vec![
        (
            "β=100",
            [(-302.47, 6.28), (-10.980, 1.496), (-4032.0, 3329.0)],
        ),
        (
            "β=1000",
            [(-289.72, 10.04), (-8.675, 1.533), (-4316.0, 3363.0)],
        ),
        (
            "β=10000",
            [(-264.36, 10.87), (-5.677, 1.429), (-4406.0, 2480.0)],
        ),
        (
            "REPS",
            [(-311.48, 1.44), (-17.394, 0.989), (-3900.0, 3270.0)],
        ),
        (
            "MORE",
            [(-49.56, 0.00), (-14.291, 0.262), (-2144.0, 1946.0)],
        ),
    ]
}

/// The thesis's row for one of our settings (by position: ours β₁, β₂, β₃ ↔ 100, 1000, 10000).
fn thesis_row_for(setting: &SettingSpec) -> ThesisRow {
    let t = thesis_table();
    let key = match setting.algorithm {
        AlgorithmKind::Reps => "REPS".to_string(),
        AlgorithmKind::More => "MORE".to_string(),
        AlgorithmKind::Cmaes => return None,
        AlgorithmKind::Empowered => {
            let b = setting.beta.unwrap_or(0.0);
            match BETAS.iter().position(|x| *x == b) {
                Some(0) => "β=100".into(),
                Some(1) => "β=1000".into(),
                Some(2) => "β=10000".into(),
                _ => return None,
            }
        }
    };
    t.into_iter().find(|(l, _)| *l == key).map(|(_, r)| r)
}

/// The section 5.1 experiment with the thesis's settings: 5 trials of 75 iterations with
/// 50 samples; REPS, Empowered Skills at [`BETAS`], MORE and CMA-ES.
pub fn reaching_config(opts: &ReproduceOptions) -> ExperimentConfig {
    let mut settings = vec![SettingSpec::new(AlgorithmKind::Reps)];
    settings.extend(BETAS.iter().map(|b| SettingSpec::empowered(*b)));
    if !opts.skip_baselines {
        settings.push(SettingSpec {
            epsilon: Some(super::table_tennis::MORE_EPSILON),
            gamma: Some(super::table_tennis::MORE_GAMMA),
            h0: Some(super::table_tennis::MORE_H0),
            ..SettingSpec::new(AlgorithmKind::More)
        });
        settings.push(SettingSpec {
            sigma0: Some(0.3),
            ..SettingSpec::new(AlgorithmKind::Cmaes)
        });
    }
    ExperimentConfig {
        name: "reaching".into(),
        seed: opts.seed,
        trials: opts.trials.unwrap_or(5),
        iterations: opts.iterations.unwrap_or(75),
        samples: 50,
        epsilon: 0.5,
        task: TaskSpec {
            name: "reaching".into(),
            options: None,
        },
        settings,
        final_samples: 50,
        budget: empowered::Budget::default(),
    }
}

/// Runs section 5.1 and writes `table_5_1.md` and Figures 5.1–5.3 (PNG and SVG).
pub fn reproduce(opts: &ReproduceOptions) -> Result<ReproduceReport, ExperimentError> {
    let config = reaching_config(opts);
    config.validate()?;
    let task_config = ReachingConfig::default();
    let task = ReachingTask::new(task_config.clone())?;
    let results = run_experiment(
        &config,
        &task,
        &opts.out,
        &RunOptions {
            resume: opts.resume,
            progress: opts.progress,
            force: opts.force,
        },
    )?;
    let hulls = hull_areas(&results);
    let checks = check_claims(&results.summaries, &config, &hulls);
    let thesis: Vec<(String, ThesisRow)> = config
        .settings
        .iter()
        .map(|s| (s.label(), thesis_row_for(s)))
        .collect();
    let mut notes = vec![
        format!(
            "β: the thesis's own {:?}: our reward is the thesis's formula (−10⁵·d² − 0.7·Σuᵀu), so its β are in the same units; the module docs of `reproduce::reaching` give a sweep.",
            BETAS
        ),
        "Policy entropy is ½·ln det(2πe·Σ) of the final 30-D search distribution; outcome entropy is the entropy of a Gaussian fitted to the 50 middle-joint positions; k-NN is the Kozachenko–Leonenko estimate (k = 3) of the same points.".into(),
        format!(
            "The weighted fit of REPS and Empowered Skills floors Σ at κ = {:e} of the initial covariance, in its metric (affine-invariant; see `empowered::CovarianceFloor`). With 50 samples for 30 parameters the fit is rank-deficient in most updates, so the floor sets the unseen directions' variance and with it the *absolute* policy entropy of every row alike (each factor 100 in κ moves every row by 50–60 nats); the differences between rows are the algorithm's. Its activity per setting is listed below.",
            empowered::CovarianceFloor::default().relative_to_reference
        ),
        format!(
            "ε = {} for REPS and Empowered Skills; MORE runs with the MORE paper's ε = {}, γ = {}, h₀ = {} (with a KL of 0.05 per update MORE does not reach its entropy bound γ·(H − h₀) + h₀ in 75 iterations, unlike the thesis's MORE, whose ± 0.00 says it ended at its bound); CMA-ES uses population {} and σ₀ = 0.3 in units of the initial standard deviations.",
            config.epsilon,
            super::table_tennis::MORE_EPSILON,
            super::table_tennis::MORE_GAMMA,
            super::table_tennis::MORE_H0,
            config.samples
        ),
    ];
    notes.extend(super::solver_notes(&results.summaries));
    notes.extend(checks.iter().cloned());
    let mut table = comparison_table(
        "Table 5.1: planar reaching",
        &results.summaries,
        &thesis,
        &notes,
    );
    table.push_str(&hull_table(&results.summaries, &hulls));
    let store = crate::store::Store::open(&opts.out, &config, true)?;
    store.write("table_5_1.md", table.as_bytes())?;
    let figures = figures(&results, &task_config, &opts.out)?;
    Ok(ReproduceReport {
        out: opts.out.clone(),
        table,
        figures,
        resumed: results.resumed,
        checks,
    })
}

/// Per setting: the convex-hull area (m²) of the final policy's middle-joint positions,
/// as a [`Stat`] over trials.
fn hull_areas(results: &ExperimentResults<ReachingTrace>) -> Vec<Stat> {
    results
        .trials
        .iter()
        .map(|trials| {
            let a: Vec<f64> = trials
                .iter()
                .map(|t| {
                    let pts: Vec<[f64; 2]> = t
                        .final_samples
                        .iter()
                        .map(|f| f.trace.middle_joint)
                        .collect();
                    convex_hull_area(&pts)
                })
                .collect();
            Stat::of(&a)
        })
        .collect()
}

fn hull_table(summaries: &[SettingSummary], hulls: &[Stat]) -> String {
    let mut out = String::from(
        "\n## Area covered by the middle joint\n\nConvex hull of the final policy's 50 middle-joint positions, mean ± std over trials (the thesis: REPS below 0.01 mm², its β = 100 more than 220 times larger).\n\n| setting | hull area [mm²] |\n|---|---|\n",
    );
    for (s, h) in summaries.iter().zip(hulls) {
        let mm2 = Stat {
            mean: h.mean * 1e6,
            std: h.std * 1e6,
        };
        out.push_str(&format!("| {} | {} |\n", s.label, fmt_sig(&mm2)));
    }
    out
}

/// `mean ± std` with three significant digits of the mean, for values spanning decades.
fn fmt_sig(s: &Stat) -> String {
    if !s.mean.is_finite() {
        return "–".into();
    }
    format!("{:.3e} ± {:.1e}", s.mean, s.std)
}

fn check_claims(
    summaries: &[SettingSummary],
    config: &ExperimentConfig,
    hulls: &[Stat],
) -> Vec<String> {
    let find = |pred: &dyn Fn(&SettingSpec) -> bool| config.settings.iter().position(pred);
    let mut out = vec![super::converged_claim(summaries)];
    let n = config.trials;
    let reps = find(&|s| s.algorithm == AlgorithmKind::Reps);
    let more = find(&|s| s.algorithm == AlgorithmKind::More);
    let es: Vec<usize> = BETAS
        .iter()
        .filter_map(|b| find(&|s| s.algorithm == AlgorithmKind::Empowered && s.beta == Some(*b)))
        .collect();
    let (Some(reps), true) = (reps, es.len() == 3) else {
        out.push(
            "the claims compare REPS with three Empowered Skills settings; not checked".into(),
        );
        return out;
    };
    let h: Vec<(f64, f64)> = es
        .iter()
        .map(|&i| with_se(summaries[i].outcome_entropy, n))
        .collect();
    let baselines: Vec<(String, f64)> = std::iter::once(reps)
        .chain(more)
        .map(|i| {
            (
                summaries[i].label.clone(),
                summaries[i].outcome_entropy.mean,
            )
        })
        .collect();
    let above = h.iter().all(|x| baselines.iter().all(|b| x.0 > b.1));
    out.push(format!(
        "outcome entropy rises with β (judged against {TREND_SIGNIFICANCE} standard errors over trials): {} ({}); every β above {}: {}",
        yes(rises(&h)),
        list_se(&h, 2),
        baselines
            .iter()
            .map(|(l, v)| format!("{l} ({v:.2})"))
            .collect::<Vec<_>>()
            .join(" and "),
        yes(above)
    ));
    // The margin: the middle setting keeps at least 99% of the reward improvement
    // REPS makes over the initial policy (rewards start near −3e6 and end near −1e3).
    let start = summaries[reps]
        .curves
        .first()
        .map(|c| c[2].mean)
        .unwrap_or(f64::NAN);
    let kept =
        (summaries[es[1]].mean_reward.mean - start) / (summaries[reps].mean_reward.mean - start);
    out.push(format!(
        "middle β keeps ≥ 99% of REPS's reward improvement over the initial policy (mean reward {:.0} → REPS {:.0}, middle β {:.0}): {} ({:.2}%)",
        start,
        summaries[reps].mean_reward.mean,
        summaries[es[1]].mean_reward.mean,
        yes(kept >= 0.99),
        100.0 * kept
    ));
    let p_reps = summaries[reps].policy_entropy.mean;
    let dp: Vec<f64> = es
        .iter()
        .map(|&i| summaries[i].policy_entropy.mean - p_reps)
        .collect();
    let marginal = dp.iter().all(|d| d.abs() <= POLICY_ENTROPY_MARGIN);
    let below_more = more.map(|m| {
        es.iter()
            .all(|&i| summaries[i].policy_entropy.mean < summaries[m].policy_entropy.mean)
    });
    out.push(format!(
        "policy entropy only marginally above REPS's (within {POLICY_ENTROPY_MARGIN} nats; the thesis: +9, +22, +47): {} ({}){}",
        yes(marginal),
        dp.iter()
            .map(|d| format!("{d:+.1}"))
            .collect::<Vec<_>>()
            .join(", "),
        match below_more {
            Some(b) => format!("; every β below MORE's: {}", yes(b)),
            None => String::new(),
        }
    ));
    let (a_reps, a_first) = (hulls[reps].mean, hulls[es[0]].mean);
    out.push(format!(
        "middle-joint area: REPS below 0.01 mm²: {} ({:.3e} mm²); the smallest β more than {HULL_RATIO}× REPS's: {} ({:.3e} mm², {:.3e}×)",
        yes(a_reps < REPS_HULL_LIMIT),
        a_reps * 1e6,
        yes(a_first > HULL_RATIO * a_reps),
        a_first * 1e6,
        a_first / a_reps
    ));
    out
}

fn figures(
    results: &ExperimentResults<ReachingTrace>,
    task: &ReachingConfig,
    out: &std::path::Path,
) -> Result<Vec<std::path::PathBuf>, ExperimentError> {
    let plot = |e: empowered_plot::PlotError| ExperimentError::Io(format!("figure: {e}"));
    let mut written = Vec::new();
    let series = |k: usize| -> Vec<CurveSeries> {
        results
            .summaries
            .iter()
            .map(|s| {
                let mean = s.curves.iter().map(|c| c[k].mean).collect();
                let std = s.curves.iter().map(|c| c[k].std).collect();
                CurveSeries::new(s.label.clone(), mean).with_std(std)
            })
            .collect()
    };
    let curves = LearningCurves::new(vec![
        CurvePanel::new("Outcome entropy", "entropy [nats]", series(1)),
        CurvePanel::new("Policy entropy", "entropy [nats]", series(0)),
        CurvePanel::new("Average reward", "reward (symmetric log)", series(2))
            .symlog(100.0)
            .with_y_range(-1e7, -10.0),
    ])
    .with_title("Figure 5.1: reaching, mean ± std over trials");
    written.push(
        learning_curves(&curves, out.join("fig5_1_learning_curves"))
            .map_err(plot)?
            .png,
    );
    // Figures 5.2 and 5.3 show, per setting, the trial whose final outcome entropy is
    // the median of the setting's trials.
    let n_trials = results.config.trials;
    let shown: Vec<usize> = results
        .trials
        .iter()
        .map(|t| super::median_trial(t).unwrap_or(0))
        .collect();
    let title_of = |s: usize| {
        format!(
            "{} (trial {} of {n_trials})",
            results.summaries[s].label,
            shown[s] + 1
        )
    };
    let trial = |s: usize| &results.trials[s][shown[s]];
    // The thesis's layout: the plain RL algorithms on top, Empowered Skills below.
    let (rl, es): (Vec<usize>, Vec<usize>) = (0..results.summaries.len())
        .partition(|&s| results.config.settings[s].algorithm != AlgorithmKind::Empowered);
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
