//! How the initial (context-independent) policy fares over the context boxes of the two
//! contextual tasks: `cargo run --release -p empowered-tasks --example contextual_spread`.
//!
//! Prints, per task, the share of rollouts without failure and the mean reward over a grid
//! of contexts, for the initial mean θ₀ alone.

use empowered_tasks::contextual::{
    ContextualReaching, ContextualReachingConfig, ContextualTableTennis,
    ContextualTableTennisConfig, ContextualTask,
};

fn probe<T: ContextualTask>(task: &T, n: usize) {
    let d = task.context_region().lower.len();
    let theta = task.initial_mean();
    let (mut ok, mut total, mut count) = (0, 0.0, 0);
    for i in 0..n {
        // A low-discrepancy walk through the box (golden-ratio offsets per coordinate).
        let u: Vec<f64> = (0..d)
            .map(|j| ((i as f64 + 0.5) * (0.618_033_988_7 + 0.1 * j as f64)).fract())
            .collect();
        let c = task.context_region().at(&u);
        let r = task.rollout(&theta, &c, 0).expect("valid input");
        if r.failure.is_none() {
            ok += 1;
        }
        total += r.reward;
        count += 1;
    }
    println!(
        "{}: {ok}/{count} without failure, mean reward {:.3}",
        task.name(),
        total / count as f64
    );
}

fn main() {
    let reaching = ContextualReaching::new(ContextualReachingConfig::default()).unwrap();
    probe(&reaching, 200);
    let tt = ContextualTableTennis::new(ContextualTableTennisConfig::default()).unwrap();
    probe(&tt, 200);
}
