//! A diagnostic β sweep of the contextual experiment on one task (not the reproduction's
//! settings): `cargo run --release -p empowered-experiments --example contextual_beta_sweep --
//! table_tennis TRIALS ITERATIONS BETA...`. Results go to
//! `results/contextual-beta-sweep/<task>` (replaced on every run); prints the rows.

use empowered_experiments::reproduce::contextual::{experiment_configs, settings};
use empowered_experiments::reproduce::driver::Experiment;
use empowered_experiments::reproduce::ReproduceOptions;
use empowered_experiments::{ContextualResults, RunOptions};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let which = args.get(1).map_or("table_tennis", String::as_str);
    let opts = ReproduceOptions {
        trials: Some(args.get(2).and_then(|s| s.parse().ok()).unwrap_or(2)),
        iterations: Some(args.get(3).and_then(|s| s.parse().ok()).unwrap_or(100)),
        ..ReproduceOptions::new("results/contextual-beta-sweep")
    };
    let betas: Vec<f64> = args.iter().skip(4).filter_map(|s| s.parse().ok()).collect();
    let [reaching, tt] = experiment_configs(&opts);
    let mut config = if which == "reaching" { reaching } else { tt };
    config.settings = settings(&betas);
    let run = RunOptions {
        force: true,
        ..RunOptions::default()
    };
    let results = ContextualResults::run(&config, &opts.out.join(&config.name), &run)?;
    for r in &results.summaries {
        println!(
            "{:<14} reward {:.3} ± {:.3}  entropy {:.2} ± {:.2}  returned {:.1} %  kept {:.1} %",
            r.label,
            r.mean_reward.mean,
            r.mean_reward.std,
            r.outcome_entropy.mean,
            r.outcome_entropy.std,
            100.0 * r.returned.mean,
            100.0 * r.kept_improvement
        );
    }
    Ok(())
}
