//! A whole reproduction in one file (`docs/adding-an-experiment.md` walks through it):
//! REPS against Empowered Skills on the reaching task, one claim, one table, one figure.
//!
//! `cargo run --release -p empowered-experiments --example tiny_reproduction -- OUT`
//! (add `--resume` to continue an interrupted run).

use empowered_experiments::reproduce::claim::{markdown_list, Claim};
use empowered_experiments::reproduce::claims::{list_se, with_se};
use empowered_experiments::reproduce::driver::{self, Part, Reproduction};
use empowered_experiments::reproduce::figures::learning_curve_figure;
use empowered_experiments::reproduce::table::comparison_table;
use empowered_experiments::reproduce::ReproduceOptions;
use empowered_experiments::spec::{AlgorithmSpec, RepsSpec};
use empowered_experiments::{ExperimentConfig, ExperimentResults, SettingSpec, TaskSpec};
use empowered_tasks::ReachingTrace;

/// The results this reproduction's claims, tables and figures read.
type Results = ExperimentResults<ReachingTrace>;

/// The experiment: its settings are data.
fn config(opts: &ReproduceOptions) -> ExperimentConfig {
    ExperimentConfig {
        name: "tiny".into(),
        seed: opts.seed,
        trials: opts.trials.unwrap_or(2),
        iterations: opts.iterations.unwrap_or(5),
        samples: 20,
        epsilon: 0.5,
        task: TaskSpec::named("reaching"),
        settings: vec![
            SettingSpec::new(AlgorithmSpec::Reps(RepsSpec::default())),
            SettingSpec::empowered(1e4),
        ],
        final_samples: 20,
        budget: Default::default(),
    }
}

/// The claim: Empowered Skills ends with a wider outcome distribution than REPS.
fn claims(results: &[Results]) -> Vec<Claim> {
    let r = &results[0];
    let h: Vec<(f64, f64)> = r
        .summaries
        .iter()
        .map(|s| with_se(s.outcome_entropy, r.config.trials))
        .collect();
    vec![Claim::new(
        "tiny.entropy-above-reps",
        "Empowered Skills' outcome entropy above REPS's",
    )
    .ours(list_se(&h, 2))
    .number("reps", h[0].0)
    .number("empowered", h[1].0)
    .holds(h[1].0 > h[0].0)]
}

/// The table: ours (no thesis numbers), then the claims.
fn tables(results: &[Results], claims: &[Claim]) -> String {
    let r = &results[0];
    let mut t = comparison_table(
        "A tiny reproduction",
        &r.summaries,
        &[],
        &[],
        [2, 3, 1],
        "nowhere",
    );
    t.push_str("\n## Claims\n\n");
    t.push_str(&markdown_list(claims));
    t
}

/// The reproduction as data: one experiment in the results folder itself.
pub fn reproduction(opts: &ReproduceOptions) -> Reproduction<Results> {
    Reproduction {
        name: "tiny",
        table_file: "table_tiny.md",
        experiments: vec![Part {
            folder: String::new(),
            config: config(opts),
        }],
        claims,
        tables,
        figures: |results, out| {
            let png = learning_curve_figure(
                &results[0].summaries,
                "A tiny reproduction",
                "Outcome entropy",
                |panel| panel.symlog(100.0),
                out.join("fig_tiny_learning_curves"),
            )?;
            Ok(vec![png])
        },
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let out = args.next().unwrap_or_else(|| "results/tiny".into());
    let opts = ReproduceOptions {
        resume: args.any(|a| a == "--resume"),
        ..ReproduceOptions::new(out)
    };
    let report = driver::run(&reproduction(&opts), &opts)?;
    println!("{}", report.table);
    println!("results in {}", report.out.display());
    Ok(())
}
