//! A diagnostic β sweep of the contextual experiment on one task (not the reproduction's
//! settings): `cargo run --release -p empowered-experiments --example contextual_beta_sweep --
//! table_tennis TRIALS ITERATIONS BETA...`. Prints the table rows.

use empowered_experiments::reproduce::contextual::{run_task, table_tennis_config, Setting};
use empowered_tasks::contextual::{
    ContextualReaching, ContextualReachingConfig, ContextualTableTennis,
};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let which = args
        .get(1)
        .cloned()
        .unwrap_or_else(|| "table_tennis".into());
    let trials: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(2);
    let iterations: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(100);
    let settings: Vec<Setting> = std::iter::once(Setting::Reps)
        .chain(
            args.iter()
                .skip(4)
                .filter_map(|s| s.parse().ok())
                .map(|beta| Setting::Empowered { beta }),
        )
        .collect();
    let results = if which == "reaching" {
        let task = ContextualReaching::new(ContextualReachingConfig::default()).unwrap();
        run_task(&task, &settings, trials, iterations, 2017).unwrap()
    } else {
        let task = ContextualTableTennis::new(table_tennis_config()).unwrap();
        run_task(&task, &settings, trials, iterations, 2017).unwrap()
    };
    for r in &results.rows {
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
}
