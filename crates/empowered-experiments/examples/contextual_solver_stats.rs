//! Solver statistics of contextual Empowered Skills on contextual reaching or table tennis:
//! `cargo run --release -p empowered-experiments --example contextual_solver_stats -- [reaching|table_tennis] [beta] [iterations]`.
//!
//! Prints per update: wall time, solver iterations, status, KL and feature residual.

use empowered::contextual::{
    ContextualBatch, ContextualEmpoweredConfig, ContextualEmpoweredSkills,
    ContextualSearchAlgorithm, LinearGaussianPolicy,
};
use empowered::{BoxRegion, Gaussian};
use empowered_experiments::contextual_runner::{draw_contexts, tags};
use empowered_experiments::reproduce::contextual::table_tennis_config;
use empowered_tasks::contextual::{
    ContextualReaching, ContextualReachingConfig, ContextualTableTennis, ContextualTask,
};

fn run<T: ContextualTask>(task: &T, beta: f64, iterations: usize) {
    let var: Vec<f64> = task.initial_std().iter().map(|s| s * s).collect();
    let g = Gaussian::diagonal(task.initial_mean(), var).unwrap();
    let policy = LinearGaussianPolicy::constant(g, task.context_region().lower.len()).unwrap();
    let r = task.outcome_region();
    let region = BoxRegion::new(r.lower, r.upper).unwrap();
    let cfg = ContextualEmpoweredConfig {
        beta,
        ..ContextualEmpoweredConfig::default()
    };
    let mut es = ContextualEmpoweredSkills::new(policy, region, cfg).unwrap();
    for t in 0..iterations {
        let contexts = draw_contexts(
            task.context_region(),
            50,
            1,
            &[tags::TRAIN_CONTEXTS, 0, t as u64],
        );
        let thetas = es.ask(&contexts).unwrap();
        let (mut rewards, mut outcomes) = (Vec::new(), Vec::new());
        for (i, (th, c)) in thetas.iter().zip(&contexts).enumerate() {
            let seed =
                empowered::rng::derive_seed(1, &[tags::TRAIN_ROLLOUTS, 0, t as u64, i as u64]);
            let ro = task.rollout(th, c, seed).unwrap();
            rewards.push(ro.reward);
            outcomes.push(ro.outcome);
        }
        let start = std::time::Instant::now();
        let rep = es
            .tell(&ContextualBatch::with_outcomes(
                &contexts, &thetas, &rewards, &outcomes,
            ))
            .unwrap();
        println!(
            "{t:3}: {:7.1} ms, {:3} iterations, {:?}, KL {:.4}, residual {:.1e}, mean reward {:.3}, ESS {:.1}, floored {}, notes {:?}",
            start.elapsed().as_secs_f64() * 1e3,
            rep.solver_iterations,
            rep.solver_status,
            rep.kl,
            rep.feature_residual.unwrap_or(0.0),
            rewards.iter().sum::<f64>() / 50.0,
            rep.effective_sample_size.unwrap_or(f64::NAN),
            rep.covariance_floor_directions,
            rep.notes
        );
        if let Some(f) = es.last_features() {
            // How strongly the joint features condition on the context: κ_l(c_j) over the
            // batch (1 everywhere would match only the marginal outcome density).
            let mut k: Vec<f64> = f.context_matrix(&contexts).iter().copied().collect();
            k.sort_by(f64::total_cmp);
            println!(
                "     context factors κ over the batch: 10 % {:.3}, median {:.3}, 90 % {:.3}; widths {:?}",
                k[k.len() / 10],
                k[k.len() / 2],
                k[9 * k.len() / 10],
                f.context_widths.iter().map(|w| (w * 100.0).round() / 100.0).collect::<Vec<_>>()
            );
        }
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let which = args.get(1).map(String::as_str).unwrap_or("reaching");
    let beta: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(300.0);
    let iterations: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(10);
    match which {
        "table_tennis" => run(
            &ContextualTableTennis::new(table_tennis_config()).unwrap(),
            beta,
            iterations,
        ),
        _ => run(
            &ContextualReaching::new(ContextualReachingConfig::default()).unwrap(),
            beta,
            iterations,
        ),
    }
}
