//! The inverse diversity term on table tennis: the outcome (x, y, |v|) in two groups,
//! the landing point spread at β and the impact speed concentrated at −β, against plain
//! Empowered Skills at the same β on the landing point alone (`docs/mixture.md`, "The
//! inverse term").
//!
//! Settings fixed before the first run, by rule: the task as the table-tennis
//! reproduction configures it (gun noise, reward offset, lost returns); β = 2.5, the
//! table-tennis reproduction's middle β (the largest of its grid with no spread trial);
//! the concentrating group's β = −2.5, the same magnitude.

use empowered::outcome::OutcomeGroups;
use empowered_tasks::table_tennis::TableTennisTrace;

use crate::config::{ExperimentConfig, SettingSpec, TaskSpec};
use crate::experiment::{ExperimentResults, Stat};
use crate::reproduce::claim::Claim;
use crate::reproduce::table_tennis::{GUN_VELOCITY_NOISE, REWARD_OFFSET};
use crate::reproduce::ReproduceOptions;
use crate::spec::{AlgorithmSpec, EmpoweredSpec};

/// β of the landing group (and of plain Empowered Skills).
pub const LANDING_BETA: f64 = 2.5;
/// β of the impact-speed group.
pub const SPEED_BETA: f64 = -2.5;

fn grouped(betas: Vec<f64>, groups: Vec<Vec<usize>>) -> SettingSpec {
    SettingSpec::new(AlgorithmSpec::Empowered(EmpoweredSpec {
        outcome_groups: Some(OutcomeGroups { groups, betas }),
        ..EmpoweredSpec::new(0.0)
    }))
}

/// The experiment: plain Empowered Skills on the landing point (one group, β), and the
/// signed groups (landing β, speed −β); the thesis's 5 trials of 100 iterations of 50
/// samples.
pub fn config(opts: &ReproduceOptions) -> ExperimentConfig {
    let mut options = toml::Table::new();
    options.insert(
        "outcome".into(),
        toml::Value::String("landing_and_speed".into()),
    );
    options.insert("reward_offset".into(), toml::Value::Float(REWARD_OFFSET));
    options.insert("lost_return".into(), toml::Value::String("miss".into()));
    let mut gun = toml::Table::new();
    gun.insert(
        "velocity_noise".into(),
        toml::Value::Float(GUN_VELOCITY_NOISE),
    );
    options.insert("ball_gun".into(), toml::Value::Table(gun));
    ExperimentConfig {
        name: "table-tennis-inverse".into(),
        seed: opts.seed,
        trials: opts.trials.unwrap_or(5),
        iterations: opts.iterations.unwrap_or(100),
        samples: 50,
        epsilon: 0.5,
        task: TaskSpec {
            name: "table-tennis".into(),
            options: Some(options),
        },
        settings: vec![
            grouped(vec![LANDING_BETA], vec![vec![0, 1]]),
            grouped(vec![LANDING_BETA, SPEED_BETA], vec![vec![0, 1], vec![2]]),
        ],
        final_samples: 50,
        budget: empowered::Budget::default(),
    }
}

/// Per setting and trial: the k-NN (k = 3) entropy of the final landings and the std of
/// the final impact speeds.
pub fn measures(r: &ExperimentResults<TableTennisTrace>) -> Vec<Vec<(f64, f64)>> {
    r.trials
        .iter()
        .map(|ts| {
            ts.iter()
                .map(|t| {
                    let landing: Vec<Vec<f64>> = t
                        .final_samples
                        .iter()
                        .map(|f| f.outcome[..2].to_vec())
                        .collect();
                    let speeds: Vec<f64> = t.final_samples.iter().map(|f| f.outcome[2]).collect();
                    let n = speeds.len().max(2) as f64;
                    let m = speeds.iter().sum::<f64>() / n;
                    let sd =
                        (speeds.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
                    (empowered::metrics::knn_entropy(&landing, 3), sd)
                })
                .collect()
        })
        .collect()
}

fn stat(xs: impl Iterator<Item = f64>) -> Stat {
    Stat::of(&xs.collect::<Vec<_>>())
}

/// The two claims: the speed spread shrinks, the landing entropy is kept (the signed
/// setting's mean at least plain's mean minus plain's std over trials, a margin fixed
/// before the run).
pub fn claims(r: &ExperimentResults<TableTennisTrace>) -> Vec<Claim> {
    let m = measures(r);
    if m.len() < 2 {
        return Vec::new();
    }
    let (hp, hs) = (
        stat(m[0].iter().map(|x| x.0)),
        stat(m[1].iter().map(|x| x.0)),
    );
    let (sp, ss) = (
        stat(m[0].iter().map(|x| x.1)),
        stat(m[1].iter().map(|x| x.1)),
    );
    vec![
        Claim::new(
            "mixture.inverse.speed-spread-shrinks",
            "table tennis: β < 0 on the impact speed shrinks its spread against plain Empowered Skills at the same landing β",
        )
        .ours(format!(
            "speed std {:.4} ± {:.4} m/s vs {:.4} ± {:.4} m/s",
            ss.mean, ss.std, sp.mean, sp.std
        ))
        .number("signed", ss.mean)
        .number("plain", sp.mean)
        .holds(ss.mean < sp.mean),
        Claim::new(
            "mixture.inverse.landing-entropy-kept",
            "table tennis: the signed groups keep the landing entropy (mean ≥ plain's mean − plain's std over trials)",
        )
        .ours(format!(
            "landing k-NN entropy {:.2} ± {:.2} vs {:.2} ± {:.2} nats",
            hs.mean, hs.std, hp.mean, hp.std
        ))
        .number("signed", hs.mean)
        .number("plain", hp.mean)
        .holds(hs.mean >= hp.mean - hp.std),
    ]
}

/// The table rows of the inverse experiment.
pub fn table(r: &ExperimentResults<TableTennisTrace>) -> String {
    let m = measures(r);
    let mut t = format!(
        "\n## The inverse term on table tennis\n\n\
         Outcome (x, y, |v|): landing point and impact speed; {} trials of {} iterations of \
         {} samples, {} final samples. Landing entropy: k-NN (k = 3) of the final landings.\n\n\
         The speed std is over all final samples (a lost return's speed is taken at its \
         exit); the last column gives it per trial over the returns that landed only.\n\n\
         | setting | landing k-NN entropy [nats] | impact-speed std [m/s] | mean reward | speed std per trial | landed only, per trial |\n\
         |---|---|---|---|---|---|\n",
        r.config.trials, r.config.iterations, r.config.samples, r.config.final_samples
    );
    for (s, sum) in r.summaries.iter().enumerate() {
        let (h, sd) = (
            stat(m[s].iter().map(|x| x.0)),
            stat(m[s].iter().map(|x| x.1)),
        );
        let per_trial = m[s]
            .iter()
            .map(|x| format!("{:.4}", x.1))
            .collect::<Vec<_>>()
            .join(", ");
        let landed = r.trials[s]
            .iter()
            .map(|t| {
                let v: Vec<f64> = t
                    .final_samples
                    .iter()
                    .filter(|f| f.failure.is_none())
                    .map(|f| f.outcome[2])
                    .collect();
                if v.len() < 2 {
                    return "–".to_string();
                }
                let mean = v.iter().sum::<f64>() / v.len() as f64;
                let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (v.len() - 1) as f64;
                format!("{:.4}", var.sqrt())
            })
            .collect::<Vec<_>>()
            .join(", ");
        t.push_str(&format!(
            "| {} | {:.2} ± {:.2} | {:.4} ± {:.4} | {:.2} ± {:.2} | {per_trial} | {landed} |\n",
            sum.label, h.mean, h.std, sd.mean, sd.std, sum.mean_reward.mean, sum.mean_reward.std
        ));
    }
    t
}
