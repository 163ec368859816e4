//! Mixture Empowered Skills on the four-goal arm (`docs/reproductions/mixture.md`):
//! REPS, Empowered Skills and mixture Empowered Skills (K₀ = 1 and 4, with adaptation),
//! goals covered, k-NN outcome entropy, mean reward, live components.
//!
//! The settings were fixed before the first run, by a stated rule: the thesis's ε = 0.5;
//! β = 1, one nat of outcome entropy worth the reward of one squared link length (the
//! reward's scale); 100 samples per iteration (twice the thesis's 50, since the
//! components share a batch); the mixture's add/delete rules at their defaults.
//!
//! One diversity-target row follows them (last, so that the other rows keep their
//! streams): mixture Empowered Skills from K₀ = 4 with `target_outcome_std` =
//! [`goal_spread`] of the task's goals, the spread of equal mass on every goal
//! ([`target_setting`]).

use empowered::mixture::Adaptation;

use crate::config::{ExperimentConfig, SettingSpec, TaskSpec};
use crate::reproduce::claim::{markdown_list, Claim};
use crate::reproduce::claims::{converged_claim_of, solver_notes};
use std::path::Path;

use empowered_tasks::table_tennis::TableTennisTrace;

use crate::experiment::{ExperimentResults, RunOptions};
use crate::reproduce::driver::{self, Experiment, Part, Reproduction};
use crate::reproduce::{ReproduceOptions, ReproduceReport};
use crate::spec::{AlgorithmSpec, EmpoweredSpec, MixtureSpec, RepsSpec};
use crate::ExperimentError;

mod figures;
pub mod inverse;
pub mod run;

pub use run::{run_arm_experiment, ArmResults, ArmTrial, MixtureTrace};

/// The outcome-entropy weight of every Empowered Skills setting.
pub const BETA: f64 = 1.0;
/// A goal counts as covered when at least this share of the final samples end near it.
pub const COVER_SHARE: f64 = 0.05;
/// ... within this distance of it (link lengths).
pub const COVER_RADIUS: f64 = 0.5;

fn mixture_setting(k0: usize) -> SettingSpec {
    SettingSpec::new(AlgorithmSpec::MixtureEmpowered(MixtureSpec {
        epsilon: None,
        beta: BETA,
        target_outcome_entropy: None,
        target_outcome_std: None,
        components: Some(k0),
        adaptation: Some(Adaptation::default()),
        quadrature: None,
        outcome_groups: None,
    }))
}

/// The per-coordinate standard deviation of equal mass on each of `goals`: the target
/// spread of the diversity-target row, stated by this rule before its first run (the
/// spread of outcomes that cover every goal, whatever the reward).
///
/// ```
/// use empowered_experiments::reproduce::mixture::goal_spread;
/// let s = goal_spread(&[[7.0, 0.0], [0.0, 7.0], [-7.0, 0.0], [0.0, -7.0]]);
/// assert!((s[0] - 24.5f64.sqrt()).abs() < 1e-12 && (s[1] - s[0]).abs() < 1e-12);
/// ```
pub fn goal_spread(goals: &[[f64; 2]]) -> Vec<f64> {
    let n = goals.len().max(1) as f64;
    (0..2)
        .map(|j| {
            let m = goals.iter().map(|g| g[j]).sum::<f64>() / n;
            (goals.iter().map(|g| (g[j] - m).powi(2)).sum::<f64>() / n).sqrt()
        })
        .collect()
}

/// Mixture Empowered Skills from K₀ = 4 with the diversity target `std` (one spread per
/// outcome coordinate); β starts at 0, so the first search starts at one reward
/// standard deviation, as in the other reproductions' target rows.
pub fn target_setting(std: Vec<f64>) -> SettingSpec {
    // The label rounds the spread (√24.5 for the default goals) to the table's digits.
    let label = match std.first() {
        Some(s0) if std.iter().all(|s| s == s0) => format!("mES K₀=4 σ*={s0:.2}"),
        _ => format!("mES K₀=4 σ*={std:.2?}"),
    };
    let mut setting = SettingSpec::new(AlgorithmSpec::MixtureEmpowered(MixtureSpec {
        epsilon: None,
        beta: 0.0,
        target_outcome_entropy: None,
        target_outcome_std: Some(std),
        components: Some(4),
        adaptation: Some(Adaptation::default()),
        quadrature: None,
        outcome_groups: None,
    }));
    setting.label = Some(label);
    setting
}

/// The experiment's configuration.
pub fn config(opts: &ReproduceOptions) -> ExperimentConfig {
    ExperimentConfig {
        name: "mixture".into(),
        seed: opts.seed,
        trials: opts.trials.unwrap_or(5),
        iterations: opts.iterations.unwrap_or(100),
        samples: 100,
        epsilon: 0.5,
        task: TaskSpec::named("four-goal-arm"),
        settings: vec![
            SettingSpec::new(AlgorithmSpec::Reps(RepsSpec::default())),
            SettingSpec::new(AlgorithmSpec::Empowered(EmpoweredSpec::new(BETA))),
            mixture_setting(1),
            mixture_setting(4),
            target_setting(goal_spread(
                &empowered_tasks::FourGoalArmConfig::default().goals,
            )),
        ],
        final_samples: 200,
        budget: Default::default(),
    }
}

/// The goals a trial's final samples cover ([`COVER_SHARE`] within [`COVER_RADIUS`]).
pub fn goals_covered(trial: &ArmTrial, goals: &[[f64; 2]]) -> usize {
    goals_within(trial, goals, COVER_RADIUS)
}

/// The goals with at least [`COVER_SHARE`] of the final samples within `radius`.
pub fn goals_within(trial: &ArmTrial, goals: &[[f64; 2]], radius: f64) -> usize {
    let n = trial.trial.final_samples.len().max(1) as f64;
    goals
        .iter()
        .filter(|g| {
            let near = trial
                .trial
                .final_samples
                .iter()
                .filter(|f| (f.outcome[0] - g[0]).hypot(f.outcome[1] - g[1]) <= radius)
                .count();
            near as f64 >= COVER_SHARE * n
        })
        .count()
}

/// Live components at the end of a trial (1 for a single Gaussian).
pub fn live_components(trial: &ArmTrial) -> usize {
    trial.mixture.as_ref().map_or(1, |m| m.final_mixture.len())
}

fn goals_of(r: &ArmResults) -> Result<Vec<[f64; 2]>, ExperimentError> {
    let c: empowered_tasks::FourGoalArmConfig = r.config.task.options_as()?;
    Ok(c.goals)
}

/// Per setting, the goals covered in every trial.
fn coverage(r: &ArmResults) -> Vec<Vec<usize>> {
    let goals = goals_of(r).unwrap_or_default();
    r.trials
        .iter()
        .map(|ts| ts.iter().map(|t| goals_covered(t, &goals)).collect())
        .collect()
}

fn claims(results: &[MixtureResults]) -> Vec<Claim> {
    let Some(r) = arm(results) else {
        return Vec::new();
    };
    let cov = coverage(r);
    let goals = goals_of(r).map_or(4, |g| g.len());
    let mut out = Vec::new();
    for (s, setting) in r.config.settings.iter().enumerate() {
        let full = cov[s].iter().filter(|&&c| c == goals).count();
        let list = cov[s]
            .iter()
            .map(|c| c.to_string())
            .collect::<Vec<_>>()
            .join(", ");
        let mut c = match setting.algorithm {
            AlgorithmSpec::MixtureEmpowered(_) => Claim::new(
                format!("mixture.covers-all-goals.{}", setting.slug()),
                format!(
                    "{} covers all {goals} goals in at least 4 of {} trials",
                    setting.label(),
                    cov[s].len()
                ),
            )
            .holds(full >= 4),
            _ => Claim::new(
                format!("mixture.coverage.{}", setting.slug()),
                format!("goals a single Gaussian covers: {}", setting.label()),
            ),
        };
        c = c
            .ours(format!(
                "goals covered per trial: {list}; all {goals} in {full}"
            ))
            .number("trials_all_goals", full as f64);
        out.push(c);
    }
    let es = r
        .config
        .settings
        .iter()
        .position(|s| matches!(s.algorithm, AlgorithmSpec::Empowered(_)));
    let mix = r
        .config
        .settings
        .iter()
        .position(|s| matches!(s.algorithm, AlgorithmSpec::MixtureEmpowered(_)));
    if let (Some(e), Some(m)) = (es, mix) {
        let (he, hm) = (
            r.summaries[e].outcome_entropy_knn,
            r.summaries[m].outcome_entropy_knn,
        );
        out.push(
            Claim::new(
                "mixture.knn-entropy-above-empowered",
                format!(
                    "{}'s k-NN outcome entropy above single-Gaussian Empowered Skills'",
                    r.summaries[m].label
                ),
            )
            .ours(format!(
                "{:.2} ± {:.2} vs {:.2} ± {:.2} nats",
                hm.mean, hm.std, he.mean, he.std
            ))
            .number("mixture", hm.mean)
            .number("empowered", he.mean)
            .holds(hm.mean > he.mean),
        );
    }
    let eps = r.config.epsilon;
    let worst = r
        .trials
        .iter()
        .flatten()
        .flat_map(|t| t.trial.records.iter().filter_map(|x| x.kl))
        .fold(0.0, f64::max);
    out.push(
        Claim::new(
            "mixture.kl-bound",
            "every update's sample KL (the joint KL over component and θ that the dual bounds) ≤ ε",
        )
        .ours(format!("largest {worst:.6} (ε = {eps})"))
        .number("largest", worst)
        .holds(worst <= eps * (1.0 + 1e-9)),
    );
    let worst_joint = r
        .trials
        .iter()
        .flatten()
        .filter_map(|t| t.mixture.as_ref())
        .flat_map(|m| m.updates.iter().map(|u| u.joint_kl))
        .fold(0.0, f64::max);
    out.push(
        Claim::new(
            "mixture.joint-kl-bound",
            "every mixture update's fitted joint KL KL(w'‖w) + Σ w'_k KL(N'_k‖N_k), an upper bound on the mixture's KL, ≤ ε",
        )
        .ours(format!("largest {worst_joint:.6} (ε = {eps})"))
        .number("largest", worst_joint)
        .holds(worst_joint <= eps * (1.0 + 1e-9)),
    );
    out.extend(crate::reproduce::targets::target_claims(
        &r.plain(),
        "mixture",
    ));
    out.push(converged_claim_of("mixture.dual-converged", &r.summaries));
    if let Some(inv) = inverse_part(results) {
        out.extend(inverse::claims(inv));
        out.push(converged_claim_of(
            "mixture.inverse.dual-converged",
            &inv.summaries,
        ));
    }
    out
}

fn tables(results: &[MixtureResults], claims: &[Claim]) -> String {
    let Some(r) = arm(results) else {
        return String::new();
    };
    let cov = coverage(r);
    let mut t = String::from(
        "# Mixture Empowered Skills on the four-goal arm\n\n\
         Final policy, mean ± std over trials. Goals covered: a goal counts when at least \
         5 % of the 200 final samples end within 0.5 of it (the claim's criterion); \
         “within 1.0” counts the goals with 5 % within 1.0, a diagnostic only. The outcome entropy is the \
         Kozachenko–Leonenko k-NN estimate (k = 3): a Gaussian fit is meaningless for a \
         multi-modal outcome set. Policy entropy of a mixture: H(w) + Σ w_k H_k, an upper \
         bound on its entropy.\n\n\
         | setting | goals covered (per trial) | all 4 | within 1.0 (diagnostic) | k-NN outcome entropy [nats] | mean reward | live components | policy entropy [nats] |\n\
         |---|---|---|---|---|---|---|---|\n",
    );
    for (s, sum) in r.summaries.iter().enumerate() {
        let live: Vec<String> = r.trials[s]
            .iter()
            .map(|t| live_components(t).to_string())
            .collect();
        t.push_str(&format!(
            "| {} | {} | {} / {} | {} | {:.2} ± {:.2} | {:.3} ± {:.3} | {} | {:.1} ± {:.1} |\n",
            sum.label,
            cov[s]
                .iter()
                .map(|c| c.to_string())
                .collect::<Vec<_>>()
                .join(", "),
            cov[s].iter().filter(|&&c| c == 4).count(),
            cov[s].len(),
            r.trials[s]
                .iter()
                .map(|t| goals_within(t, &goals_of(r).unwrap_or_default(), 1.0).to_string())
                .collect::<Vec<_>>()
                .join(", "),
            sum.outcome_entropy_knn.mean,
            sum.outcome_entropy_knn.std,
            sum.mean_reward.mean,
            sum.mean_reward.std,
            live.join(", "),
            sum.policy_entropy.mean,
            sum.policy_entropy.std,
        ));
    }
    t.push_str("\nNotes:\n\n");
    for n in solver_notes(&r.summaries) {
        t.push_str(&format!("- {n}\n"));
    }
    for (s, setting) in r.config.settings.iter().enumerate() {
        if !matches!(setting.algorithm, AlgorithmSpec::MixtureEmpowered(_)) {
            continue;
        }
        let ups: Vec<_> = r.trials[s]
            .iter()
            .filter_map(|t| t.mixture.as_ref())
            .flat_map(|m| m.updates.iter())
            .collect();
        let n = ups.len().max(1) as f64;
        let adds = ups.iter().filter(|u| u.added).count();
        let dels: usize = ups.iter().map(|u| u.deleted).sum();
        let max_joint = ups.iter().map(|u| u.joint_kl).fold(0.0, f64::max);
        let mean_joint = ups.iter().map(|u| u.joint_kl).sum::<f64>() / n;
        let max_comp = ups
            .iter()
            .flat_map(|u| u.component_kl.iter().cloned())
            .fold(0.0, f64::max);
        t.push_str(&format!(
            "- {}: {adds} components added, {dels} deleted over {} updates; fitted joint KL KL(w'‖w) + Σ w'_k KL_k mean {mean_joint:.3}, largest {max_joint:.3}; largest single component KL {max_comp:.3} (a component is not bounded alone; the joint KL is held ≤ ε)\n",
            setting.label(),
            ups.len()
        ));
    }
    t.push_str(&crate::reproduce::targets::target_table(
        &r.plain(),
        2,
        (1.0, "link lengths"),
    ));
    if let Some(inv) = inverse_part(results) {
        t.push_str(&inverse::table(inv));
        t.push_str("\nNotes:\n\n");
        for n in solver_notes(&inv.summaries) {
            t.push_str(&format!("- {n}\n"));
        }
    }
    t.push_str("\n## Claims\n\n");
    t.push_str(&markdown_list(claims));
    t
}

/// The two experiments' results: the four-goal arm, and table tennis with the inverse
/// term.
#[derive(Debug, Clone)]
pub enum MixtureResults {
    /// The four-goal arm.
    Arm(ArmResults),
    /// Table tennis with signed outcome groups.
    Inverse(ExperimentResults<TableTennisTrace>),
}

fn arm(results: &[MixtureResults]) -> Option<&ArmResults> {
    results.iter().find_map(|r| match r {
        MixtureResults::Arm(a) => Some(a),
        MixtureResults::Inverse(_) => None,
    })
}

fn inverse_part(results: &[MixtureResults]) -> Option<&ExperimentResults<TableTennisTrace>> {
    results.iter().find_map(|r| match r {
        MixtureResults::Inverse(a) => Some(a),
        MixtureResults::Arm(_) => None,
    })
}

impl Experiment for MixtureResults {
    fn check(config: &ExperimentConfig) -> Result<(), ExperimentError> {
        if config.task.name == "table-tennis" {
            ExperimentResults::<TableTennisTrace>::check(config)
        } else {
            ArmResults::check(config)
        }
    }
    fn run(c: &ExperimentConfig, out: &Path, o: &RunOptions) -> Result<Self, ExperimentError> {
        Ok(if c.task.name == "table-tennis" {
            MixtureResults::Inverse(ExperimentResults::<TableTennisTrace>::run(c, out, o)?)
        } else {
            MixtureResults::Arm(ArmResults::run(c, out, o)?)
        })
    }
    fn resumed(&self) -> usize {
        match self {
            MixtureResults::Arm(a) => a.resumed(),
            MixtureResults::Inverse(a) => a.resumed(),
        }
    }
    fn summary(&self) -> Result<serde_json::Value, ExperimentError> {
        match self {
            MixtureResults::Arm(a) => a.summary(),
            MixtureResults::Inverse(a) => a.summary(),
        }
    }
}

/// The reproduction as data: the four-goal arm in `<out>/four-goal-arm`, table tennis
/// with the inverse term in `<out>/table-tennis-inverse`.
pub fn reproduction(opts: &ReproduceOptions) -> Reproduction<MixtureResults> {
    Reproduction {
        name: "mixture",
        table_file: "table_mixture.md",
        experiments: vec![
            Part {
                folder: "four-goal-arm".into(),
                config: config(opts),
            },
            Part {
                folder: "table-tennis-inverse".into(),
                config: inverse::config(opts),
            },
        ],
        claims,
        tables,
        figures: figures::figures,
    }
}

/// Runs the reproduction into `opts.out`.
pub fn reproduce(opts: &ReproduceOptions) -> Result<ReproduceReport, ExperimentError> {
    driver::run(&reproduction(opts), opts)
}
