//! The landing and speed statistics of the table-tennis reproduction's final policies,
//! and its Markdown tables.

use std::collections::BTreeSet;

use empowered::metrics::gaussian_fit_entropy;
use empowered_plot::TableGeometry;
use empowered_tasks::table_tennis::{RewardShape, TableTennisConfig, TableTennisTrace};

use super::{thesis_table, Experiment, GUN_VELOCITY_NOISE, SPEED_GRID_POINTS};
use crate::config::ExperimentConfig;
use crate::experiment::{ExperimentResults, SettingSummary, Stat};
use crate::reproduce::claim::{markdown_list, Claim};
use crate::reproduce::claims::solver_notes;
use crate::reproduce::table::{comparison_table, fmt};
use crate::spec::AlgorithmConfig;

/// The table as the figures draw it, from the task's physics.
pub(super) fn geometry(config: &TableTennisConfig) -> TableGeometry {
    let p = &config.physics;
    TableGeometry {
        length: p.table_length,
        width: p.table_width,
        centre: [0.0, 0.0, 0.0],
        net_height: p.net_height,
        net_overhang: p.net_overhang,
    }
}

/// The landing reward of an experiment's task as a formula in d, with its numbers.
pub(super) fn reward_formula(config: &ExperimentConfig) -> String {
    // The driver built the task from these options before the run, so they parse.
    let c: TableTennisConfig = config.task.options_as().unwrap_or_default();
    let max = c.max_reward;
    match c.reward_shape {
        // 20·0.05/(d + 0.05) is the specification's min(1/(d + 0.05), 20).
        RewardShape::Offset if max * c.reward_offset == 1.0 => {
            format!("min(1/(d + {}), {max})", c.reward_offset)
        }
        RewardShape::Offset => format!("{max}·{0}/(d + {0})", c.reward_offset),
        RewardShape::Capped => format!(
            "the capped reading {max}·min(1, {}/d) (flat within {} m of the target)",
            c.reward_cap_radius, c.reward_cap_radius
        ),
    }
}

/// Landing and speed statistics of one setting's final policies, each a [`Stat`] over
/// trials of a per-trial value computed from the final policy's samples.
#[derive(Debug, Clone)]
pub(super) struct SettingDetails {
    /// Mean landing point (x, y) of the samples that landed.
    pub(super) mean_x: Stat,
    pub(super) mean_y: Stat,
    /// Standard deviation of the landing points in x and y.
    pub(super) sd_x: Stat,
    pub(super) sd_y: Stat,
    /// Distance of the mean landing point from the nearest edge of the opponent's half
    /// (its side lines and end line).
    pub(super) edge_distance: Stat,
    /// Distance of the mean landing point from the target.
    pub(super) target_distance: Stat,
    /// Gaussian-fit entropy of the 2-D landing points (nats).
    pub(super) landing_entropy: Stat,
    /// Mean and standard deviation of the impact speed.
    pub(super) speed_mean: Stat,
    pub(super) speed_sd: Stat,
    /// Share of the final samples that landed on the opponent's half without failure.
    pub(super) good_share: Stat,
}

/// Per experiment: one [`SettingDetails`] per setting.
#[derive(Debug, Clone)]
pub(super) struct Details {
    pub(super) settings: Vec<SettingDetails>,
}

fn mean_sd(xs: &[f64]) -> (f64, f64) {
    if xs.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let n = xs.len() as f64;
    let m = xs.iter().sum::<f64>() / n;
    let v = xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n;
    (m, v.sqrt())
}

impl Details {
    /// The details of an experiment, on the table and target of its task.
    pub(super) fn of_results(results: &ExperimentResults<TableTennisTrace>) -> Details {
        // The driver built the task from these options before the run, so they parse.
        let config: TableTennisConfig = results.config.task.options_as().unwrap_or_default();
        Details::of(results, &geometry(&config), config.player.target)
    }

    fn of(
        results: &ExperimentResults<TableTennisTrace>,
        table: &TableGeometry,
        target: [f64; 2],
    ) -> Details {
        let (hx, hy) = (0.5 * table.width, 0.5 * table.length);
        let settings = results
            .trials
            .iter()
            .map(|trials| {
                let mut cols: [Vec<f64>; 10] = Default::default();
                for t in trials {
                    let points: Vec<[f64; 2]> = t
                        .final_samples
                        .iter()
                        .filter_map(|f| f.trace.landing_point)
                        .collect();
                    let speeds: Vec<f64> = t
                        .final_samples
                        .iter()
                        .filter_map(|f| f.trace.landing_speed)
                        .collect();
                    let xs: Vec<f64> = points.iter().map(|p| p[0]).collect();
                    let ys: Vec<f64> = points.iter().map(|p| p[1]).collect();
                    let (mx, sx) = mean_sd(&xs);
                    let (my, sy) = mean_sd(&ys);
                    let edge = (hx - mx.abs()).min(hy - my);
                    let to_target = (mx - target[0]).hypot(my - target[1]);
                    let entropy = if points.len() >= 3 {
                        gaussian_fit_entropy(&points.iter().map(|p| p.to_vec()).collect::<Vec<_>>())
                    } else {
                        f64::NAN
                    };
                    let (sm, ss) = mean_sd(&speeds);
                    let good = t
                        .final_samples
                        .iter()
                        .filter(|f| f.failure.is_none())
                        .count() as f64
                        / t.final_samples.len().max(1) as f64;
                    for (c, v) in cols
                        .iter_mut()
                        .zip([mx, my, sx, sy, edge, to_target, entropy, sm, ss, good])
                    {
                        c.push(v);
                    }
                }
                let s = |i: usize| Stat::of(&cols[i]);
                SettingDetails {
                    mean_x: s(0),
                    mean_y: s(1),
                    sd_x: s(2),
                    sd_y: s(3),
                    edge_distance: s(4),
                    target_distance: s(5),
                    landing_entropy: s(6),
                    speed_mean: s(7),
                    speed_sd: s(8),
                    good_share: s(9),
                }
            })
            .collect();
        Details { settings }
    }
}

fn describe_settings(config: &ExperimentConfig) -> String {
    config
        .settings
        .iter()
        .map(|s| match s.algorithm.config(&config.defaults(), 0) {
            AlgorithmConfig::Reps(c) => format!("REPS ε = {}", c.epsilon),
            AlgorithmConfig::Empowered(c) => format!("{} ε = {}", s.label(), c.epsilon),
            AlgorithmConfig::More(c) => {
                format!("MORE ε = {}, γ = {}, h₀ = {}", c.epsilon, c.gamma, c.h0)
            }
            AlgorithmConfig::Cmaes(c) => format!(
                "CMA-ES σ₀ = {} (× initial std), population {}",
                c.sigma0, config.samples
            ),
            _ => s.label(),
        })
        .collect::<Vec<_>>()
        .join("; ")
}

/// The Markdown report: Table 5.2 beside ours, the speed experiment, landing details and
/// failure reasons of both, and the claim checks.
pub(super) fn tables(
    landing: &ExperimentResults<TableTennisTrace>,
    speed: &ExperimentResults<TableTennisTrace>,
    claims: &[Claim],
) -> String {
    let (exp1, exp2) = (Details::of_results(landing), Details::of_results(speed));
    let (exp1, exp2) = (&exp1, &exp2);
    let c1 = &landing.config;
    let betas: Vec<String> = c1
        .settings
        .iter()
        .filter(|s| !s.algorithm.has_target())
        .filter_map(|s| s.algorithm.beta())
        .map(|b| b.to_string())
        .collect();
    let mut notes = vec![
        format!(
            "β: ours {} stand in for the thesis's 10 / 100 / 1000, **matched by behaviour, not by value** (rows matched by position): under this reward the thesis's own β spread the landings over the whole half at a reward near 1.5 (docs/reproductions/table-tennis.md gives the sweep and the rule). The reward is {} for a return on the opponent's half at distance d from the target, the miss reward (≈ 0) for a ball lost off the table or in the net.",
            betas.join(" / "),
            reward_formula(&landing.config)
        ),
        format!(
            "The ball gun's launch velocity carries Gaussian noise of {GUN_VELOCITY_NOISE} m/s per component, drawn from each rollout's own stream; the level was chosen as the one of {{0.001, 0.003, 0.01, 0.03}} m/s whose REPS landing-point entropy lies closest to the thesis's −8.12 nats. Without noise REPS collapses to nanometre landings (−38 nats)."
        ),
        format!(
            "{} trials of {} iterations with {} samples per setting; settings: {}.",
            c1.trials,
            c1.iterations,
            c1.samples,
            describe_settings(c1)
        ),
        "Policy entropy is ½·ln det(2πe·Σ) of the final 18-D search distribution (9 DMP goals, 9 goal velocities; the thesis's absolute values depend on its parameter scales). Outcome entropy is the entropy of a Gaussian fitted to the final policy's 50 landing points; k-NN is the Kozachenko–Leonenko estimate (k = 3) of the same points. Rollouts without a landing count with their clamped exit point.".into(),
        format!(
            "The weighted fit of REPS and Empowered Skills floors Σ at κ = {:e} of the initial covariance in its metric (`empowered::CovarianceFloor`); its activity, and how the dual solves ended, per setting:",
            empowered::CovarianceFloor::default().relative_to_reference
        ),
    ];
    notes.extend(solver_notes(&landing.summaries));
    let mut out = comparison_table(
        &format!(
            "Table 5.2: robot table tennis, {}",
            Experiment::LandingPoint.title()
        ),
        &landing.summaries,
        &thesis_table().rows_for(&c1.settings),
        &notes,
        [3, 3, 3],
        "its Table 5.2",
    );
    out.push('\n');
    out.push_str(&details_table(
        "Landing points of the final policies (experiment 1)",
        &landing.summaries,
        exp1,
    ));
    out.push('\n');
    out.push_str(&failure_table(
        "Failure reasons of the final policies (experiment 1)",
        landing,
    ));
    out.push_str(&crate::reproduce::targets::target_table(
        landing,
        2,
        (100.0, "cm"),
    ));
    out.push_str(&format!(
        "\n# Robot table tennis, {} (no thesis numbers)\n\n",
        Experiment::ImpactSpeed.title()
    ));
    out.push_str(&format!("Final policy, mean ± std over trials, same settings as experiment 1 except that Empowered Skills integrates over the speed region [0, 12] m/s on {SPEED_GRID_POINTS} grid points. Outcome entropy is that of a Gaussian fitted to the 50 impact speeds; the k-NN estimate plunges for trials with several misses, which share one exit speed (docs/reproductions/table-tennis.md). The last two columns are the landing-point entropy of the same samples and of experiment 1. REPS, MORE and CMA-ES never see the outcome, so their runs repeat experiment 1's exactly.\n\n"));
    out.push_str("| setting | policy entropy | speed entropy, Gaussian fit | speed entropy, k-NN | average reward | impact speed [m/s] | speed std [m/s] | landing-point entropy (exp. 2) | landing-point entropy (exp. 1) |\n");
    out.push_str("|---|---|---|---|---|---|---|---|---|\n");
    for (i, s) in speed.summaries.iter().enumerate() {
        let d = &exp2.settings[i];
        let in_exp1 = landing
            .summaries
            .iter()
            .position(|l| l.label == s.label)
            .map(|j| fmt(&exp1.settings[j].landing_entropy, 3))
            .unwrap_or_else(|| "–".into());
        out.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            s.label,
            fmt(&s.policy_entropy, 2),
            fmt(&s.outcome_entropy, 3),
            fmt(&s.outcome_entropy_knn, 3),
            fmt(&s.mean_reward, 2),
            fmt(&d.speed_mean, 3),
            fmt(&d.speed_sd, 3),
            fmt(&d.landing_entropy, 3),
            in_exp1,
        ));
    }
    out.push_str("\nHow the dual solves ended, and the covariance floor's activity, per setting (experiment 2):\n\n");
    for line in solver_notes(&speed.summaries) {
        out.push_str(&format!("- {line}\n"));
    }
    out.push('\n');
    out.push_str(&details_table(
        "Landing points of the final policies (experiment 2)",
        &speed.summaries,
        exp2,
    ));
    out.push('\n');
    out.push_str(&failure_table(
        "Failure reasons of the final policies (experiment 2)",
        speed,
    ));
    out.push_str("\n# Claim checks\n\n");
    out.push_str(&markdown_list(claims));
    out
}

fn details_table(title: &str, summaries: &[SettingSummary], d: &Details) -> String {
    let mut out = format!("## {title}\n\nPer trial from the final policy's landed samples, then mean ± std over trials; distances in metres. \"Edge\" is the distance of the mean landing point from the nearest side or end line of the opponent's half; the target sits 0.22 m from the end line.\n\n");
    out.push_str("| setting | mean x | mean y | sd x | sd y | mean to edge | mean to target | landing-point entropy | clean returns |\n");
    out.push_str("|---|---|---|---|---|---|---|---|---|\n");
    for (s, d) in summaries.iter().zip(&d.settings) {
        out.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            s.label,
            fmt(&d.mean_x, 3),
            fmt(&d.mean_y, 3),
            fmt(&d.sd_x, 4),
            fmt(&d.sd_y, 4),
            fmt(&d.edge_distance, 3),
            fmt(&d.target_distance, 3),
            fmt(&d.landing_entropy, 3),
            if d.good_share.mean.is_finite() {
                format!("{:.0} %", 100.0 * d.good_share.mean)
            } else {
                "–".into()
            },
        ));
    }
    out
}

fn failure_table(title: &str, results: &ExperimentResults<TableTennisTrace>) -> String {
    let reasons: BTreeSet<&String> = results
        .summaries
        .iter()
        .flat_map(|s| s.final_failures.keys())
        .collect();
    let rollouts = results.config.trials * results.config.final_samples.max(2);
    let mut out = format!(
        "## {title}\n\nFailed rollouts among the {rollouts} samples of the final policies ({} trials × {}), by reason (see `empowered_tasks::table_tennis::task`). A ball lost off the table or in the net earns the miss reward (≈ 0); a `net` ball that still lands on the opponent's half earns its landing reward.\n\n",
        results.config.trials,
        results.config.final_samples.max(2)
    );
    if reasons.is_empty() {
        out.push_str("No rollout of any final policy failed.\n");
        return out;
    }
    out.push_str("| setting |");
    for r in &reasons {
        out.push_str(&format!(" {r} |"));
    }
    out.push_str(" total |\n|---|");
    for _ in &reasons {
        out.push_str("---|");
    }
    out.push_str("---|\n");
    for s in &results.summaries {
        out.push_str(&format!("| {} |", s.label));
        for r in &reasons {
            out.push_str(&format!(
                " {} |",
                s.final_failures.get(*r).copied().unwrap_or(0)
            ));
        }
        out.push_str(&format!(
            " {} |\n",
            s.final_failures.values().sum::<usize>()
        ));
    }
    out
}
