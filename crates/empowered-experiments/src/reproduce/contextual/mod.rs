//! Contextual REPS against contextual Empowered Skills (`docs/contextual.md`) on the two
//! contextual tasks: reaching with a target drawn from a box, and table tennis against
//! incoming balls drawn from a ball-gun range.
//!
//! **Protocol.** Per task, 5 trials of contextual REPS, of contextual Empowered Skills
//! at three β and at a diversity target ([`targets`]), each iteration with 50 training
//! contexts; after training each policy is
//! evaluated on held-out test contexts ([`crate::contextual_runner`] gives the streams
//! and the evaluation). The claim (issue 12): at its middle β, contextual Empowered
//! Skills has a per-context outcome entropy above contextual REPS's by more than
//! [`SIGNIFICANCE`] standard errors of the difference of the means over trials, and
//! keeps at least [`KEPT_IMPROVEMENT`] of REPS's reward improvement.
//!
//! **Settings.** ε = 0.5, the contextual algorithms' defaults otherwise; β: the values of
//! the non-contextual reproductions, [`super::reaching::BETAS`] and
//! [`super::table_tennis::BETAS`], not tuned here; table tennis with the gun noise and
//! the reward of `reproduce table-tennis` ([`table_tennis_config`]). Iterations: 75
//! (reaching) and 100 (table tennis). Each task is an experiment of its own folder
//! (`<out>/reaching`, `<out>/table-tennis`), with the store and `--resume` of every
//! experiment. Results, timings and the analysis of the table-tennis result are in
//! `docs/reproductions/contextual.md`.

mod figures;
pub mod targets;

use empowered_tasks::contextual::ContextualTableTennisConfig;
use empowered_tasks::table_tennis::LostReturn;

use super::claim::Claim;
use super::driver::{self, Part, Reproduction};
use super::{ReproduceOptions, ReproduceReport};
use crate::config::{ExperimentConfig, SettingSpec, TaskSpec};
use crate::contextual_runner::{
    ContextualResults, ContextualSummary, SAMPLES_PER_TEST_CONTEXT, TEST_CONTEXTS,
};
use crate::spec::{AlgorithmSpec, ContextualEmpoweredSpec, ContextualRepsSpec};
use crate::ExperimentError;

/// Training samples (contexts) per iteration.
pub const SAMPLES: usize = 50;
/// The KL bound of every setting.
pub const EPSILON: f64 = 0.5;
/// The entropy margin of the claim, in standard errors of the difference.
pub const SIGNIFICANCE: f64 = 2.0;
/// The share of REPS's reward improvement the middle β must keep.
pub const KEPT_IMPROVEMENT: f64 = 0.9;

/// The contextual table-tennis task of the experiment: the ball gun's velocity noise and
/// the reward of `reproduce table-tennis` ([`super::table_tennis::GUN_VELOCITY_NOISE`]
/// on top of each context's launch, reward `min(1/(d + 0.05), 20)`, a ball lost off the
/// table earns the miss reward), the default ball-gun range.
pub fn table_tennis_config() -> ContextualTableTennisConfig {
    let mut c = ContextualTableTennisConfig::default();
    c.table_tennis.ball_gun.velocity_noise = super::table_tennis::GUN_VELOCITY_NOISE;
    c.table_tennis.reward_offset = super::table_tennis::REWARD_OFFSET;
    c.table_tennis.lost_return = LostReturn::Miss;
    c
}

/// The β settings of one task: contextual REPS and contextual Empowered Skills at `betas`
/// (the reproduction adds a target row, [`targets::target_setting`]).
pub fn settings(betas: &[f64]) -> Vec<SettingSpec> {
    std::iter::once(SettingSpec::new(AlgorithmSpec::ContextualReps(
        ContextualRepsSpec::default(),
    )))
    .chain(betas.iter().map(|&beta| {
        SettingSpec::new(AlgorithmSpec::ContextualEmpowered(
            ContextualEmpoweredSpec {
                epsilon: None,
                beta,
                target_outcome_entropy: None,
                target_outcome_std: None,
                quadrature: None,
                nu_bound: None,
                features: None,
                rollouts_per_context: None,
            },
        ))
    }))
    .collect()
}

/// The two experiments' configurations: contextual reaching (75 iterations) and
/// contextual table tennis (100 iterations), 5 trials each unless `opts` says otherwise.
pub fn experiment_configs(opts: &ReproduceOptions) -> [ExperimentConfig; 2] {
    let config = |task: &str,
                  options: Option<toml::Table>,
                  (betas, target): (&[f64], f64),
                  iterations: usize| {
        ExperimentConfig {
            name: task.into(),
            seed: opts.seed,
            trials: opts.trials.unwrap_or(5),
            iterations: opts.iterations.unwrap_or(iterations),
            samples: SAMPLES,
            epsilon: EPSILON,
            task: TaskSpec {
                name: task.into(),
                options,
            },
            // The β rows, then the diversity target on the task's 2-D outcome.
            settings: settings(betas)
                .into_iter()
                .chain(std::iter::once(targets::target_setting(target, 2)))
                .collect(),
            final_samples: 50,
            budget: empowered::Budget::default(),
        }
    };
    // Only what differs from the defaults, so that `config.toml` stays readable.
    let tt: toml::Table = toml::from_str(&format!(
        "[table_tennis]\nreward_offset = {:?}\nlost_return = \"miss\"\n[table_tennis.ball_gun]\nvelocity_noise = {:?}\n",
        super::table_tennis::REWARD_OFFSET,
        super::table_tennis::GUN_VELOCITY_NOISE
    ))
    .expect("a valid TOML table");
    [
        config(
            "contextual-reaching",
            None,
            (&super::reaching::BETAS, targets::REACHING_TARGET_STD),
            75,
        ),
        config(
            "contextual-table-tennis",
            Some(tt),
            (
                &super::table_tennis::BETAS,
                targets::TABLE_TENNIS_TARGET_STD,
            ),
            100,
        ),
    ]
}

/// The contextual experiment as data, for the given configurations.
pub fn reproduction(configs: [ExperimentConfig; 2]) -> Reproduction<ContextualResults> {
    let [reaching, tt] = configs;
    Reproduction {
        name: "contextual",
        table_file: "table_contextual.md",
        experiments: vec![
            Part {
                folder: "reaching".into(),
                config: reaching,
            },
            Part {
                folder: "table-tennis".into(),
                config: tt,
            },
        ],
        claims: |r| r.iter().flat_map(claims).collect(),
        tables: markdown,
        figures: figures::figures,
    }
}

/// Runs both tasks and writes `table_contextual.md`, `summary.json` and the figures into
/// `opts.out` (each task's trials in its folder, resumable).
pub fn reproduce(opts: &ReproduceOptions) -> Result<ReproduceReport, ExperimentError> {
    driver::run(&reproduction(experiment_configs(opts)), opts)
}

fn reps_and_middle(r: &ContextualResults) -> Option<(&ContextualSummary, &ContextualSummary)> {
    let reps = r.summaries.iter().find(|s| s.beta.is_none())?;
    // The fixed-β settings; a target setting's β is found per update.
    let es: Vec<&ContextualSummary> = r
        .summaries
        .iter()
        .zip(&r.config.settings)
        .filter(|(s, spec)| s.beta.is_some() && !spec.algorithm.has_target())
        .map(|(s, _)| s)
        .collect();
    Some((reps, es.get(es.len() / 2).copied()?))
}

/// The claims of issue 12 on one task: the middle β's per-context outcome entropy above
/// contextual REPS's, at most a small cost in reward, and the dual's convergence; then the
/// diversity target's (issue 19).
pub fn claims(r: &ContextualResults) -> Vec<Claim> {
    let id = |s: &str| format!("contextual.{}.{s}", r.config.task.name);
    let statuses: Vec<(String, f64, usize)> = r
        .summaries
        .iter()
        .map(|s| {
            let n = s.statuses.values().sum();
            (s.label.clone(), s.converged_fraction(), n)
        })
        .collect();
    let mut converged = super::claims::converged_claim(&id("converged"), &statuses);
    converged.statement = format!("{}: {}", r.task, converged.statement);
    let mut out = vec![converged];
    let Some((reps, mid)) = reps_and_middle(r) else {
        out.push(Claim::unchecked(
            id("comparisons"),
            format!(
                "{}: the claims compare cREPS with contextual Empowered Skills",
                r.task
            ),
            "the run lacks one of them",
        ));
        return out;
    };
    let diff = mid.outcome_entropy.mean - reps.outcome_entropy.mean;
    let se = mid.outcome_entropy.se.hypot(reps.outcome_entropy.se);
    let entropy = Claim::new(
        id("entropy-above-reps"),
        format!(
            "{}: {} vs cREPS: per-context outcome entropy more than {SIGNIFICANCE} standard errors above",
            r.task, mid.label
        ),
    )
    .number("difference", diff)
    .number("se", se);
    out.push(if r.config.trials < 2 {
        entropy.ours(format!(
            "not checked: one trial has no standard error (difference {diff:+.2} nats)"
        ))
    } else {
        entropy
            .ours(format!("{diff:+.2} nats, {:.1} standard errors", diff / se))
            .holds(diff > SIGNIFICANCE * se)
    });
    out.push(
        Claim::new(
            id("reward-kept"),
            format!(
                "{}: {} keeps ≥ {:.0} % of cREPS's reward improvement",
                r.task,
                mid.label,
                100.0 * KEPT_IMPROVEMENT
            ),
        )
        .ours(format!("{:.1} %", 100.0 * mid.kept_improvement))
        .number("kept", mid.kept_improvement)
        .holds(mid.kept_improvement >= KEPT_IMPROVEMENT),
    );
    out.extend(targets::claims(r));
    out
}

fn markdown(results: &[ContextualResults], claims: &[Claim]) -> String {
    let mut s = String::from("# Contextual REPS vs contextual Empowered Skills\n\n");
    for r in results {
        s += &format!(
            "## {}\n\n{} trials × {} iterations × {} contexts; evaluated on {TEST_CONTEXTS} held-out contexts × {SAMPLES_PER_TEST_CONTEXT} samples. Reward, returned and policy entropy: mean ± sample std over trials; outcome entropy: mean ± standard error over trials. Initial policy: reward {:.3}, per-context outcome entropy {:.2}, returned {:.1} %.\n\n",
            r.task,
            r.config.trials,
            r.config.iterations,
            r.config.samples,
            r.initial.mean_reward,
            r.initial.outcome_entropy,
            100.0 * r.initial.returned
        );
        s += "| setting | mean reward | per-context outcome entropy ± se (contexts) | returned | policy entropy | share of cREPS's reward gain | max KL | floor active |\n|---|---|---|---|---|---|---|---|\n";
        for row in &r.summaries {
            s += &format!(
                "| {} | {} ± {} | {:.2} ± {:.2} ({:.1}) | {:.1} ± {:.1} % | {:.1} ± {:.1} | {:.1} % | {:.4} | {:.0} % |\n",
                row.label,
                sig(row.mean_reward.mean),
                sig(row.mean_reward.std),
                row.outcome_entropy.mean,
                row.outcome_entropy.se,
                row.entropy_contexts,
                100.0 * row.returned.mean,
                100.0 * row.returned.std,
                row.policy_entropy.mean,
                row.policy_entropy.std,
                100.0 * row.kept_improvement,
                row.max_kl,
                100.0 * row.floor_share
            );
        }
        s += "\n";
        s += &targets::table(r, 2, (100.0, "cm"));
        s += &targets::overshoot_table(r);
        let prefix = format!("contextual.{}.", r.config.task.name);
        s += "Claims:\n\n";
        for c in claims.iter().filter(|c| c.id.starts_with(&prefix)) {
            s += &format!("- {}\n", c.line());
        }
        s += "\nPer setting, over all updates of all trials:\n\n";
        for row in &r.summaries {
            let total: usize = row.statuses.values().sum();
            // Alphabetical, as the statuses have always been listed here.
            let mut named: Vec<(&str, usize)> =
                row.statuses.iter().map(|(k, n)| (k.as_str(), *n)).collect();
            named.sort();
            let statuses: Vec<String> = named
                .iter()
                .map(|(k, n)| format!("{k} {:.0} %", 100.0 * *n as f64 / total.max(1) as f64))
                .collect();
            s += &format!(
                "- {}: outcomes of different test contexts {:.3} ± {:.3} apart (RMS from their grand mean), within a context {:.4} ± {:.4} (RMS over successful rollouts, outcome units); dual {}; covariance floor acted in {:.0} % of updates ({:.2} eigen-directions raised on average); effective sample size {:.1}; largest E_c KL of a fitted policy {:.3}\n",
                row.label,
                row.between_context_spread.mean,
                row.between_context_spread.std,
                row.within_context_spread.mean,
                row.within_context_spread.std,
                statuses.join(", "),
                100.0 * row.floor_share,
                row.floor_directions,
                row.mean_ess,
                row.max_policy_kl
            );
        }
        s += &format!(
            "\nWall time of the task's runs: {:.1} s ({} trials resumed).\n\n",
            r.seconds, r.resumed
        );
    }
    s
}

/// Four significant digits for rewards of any scale.
fn sig(v: f64) -> String {
    if v.abs() >= 1000.0 {
        format!("{v:.0}")
    } else {
        format!("{v:.3}")
    }
}
