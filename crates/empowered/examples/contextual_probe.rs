//! Solver statistics of one contextual Empowered Skills update on the benchmark's batch:
//! `cargo run --release -p empowered --example contextual_probe -- [context_dim]`.

use empowered::contextual::{
    contextual_empowered_update, ContextualBatch, ContextualEmpoweredConfig, LinearGaussianPolicy,
};
use empowered::outcome::BoxRegion;
use empowered::rng::stream;
use empowered::Gaussian;
use rand::RngExt;

fn main() {
    let dc: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(2);
    let region = BoxRegion::new(vec![-1.0; 2], vec![1.0; 2]).unwrap();
    let q = LinearGaussianPolicy::constant(Gaussian::isotropic(vec![0.0; 30], 1.0).unwrap(), dc)
        .unwrap();
    let mut rng = stream(5, &[dc as u64]);
    let contexts: Vec<Vec<f64>> = (0..50)
        .map(|_| (0..dc).map(|_| rng.random::<f64>()).collect())
        .collect();
    let thetas = q.sample_batch(&contexts, 3, 0).unwrap();
    let rewards: Vec<f64> = thetas
        .iter()
        .zip(&contexts)
        .map(|(t, c)| -1e4 * ((t[0] - c[0]).powi(2) + t[1..].iter().map(|v| v * v).sum::<f64>()))
        .collect();
    let outcomes: Vec<Vec<f64>> = thetas
        .iter()
        .map(|t| vec![(t[0] * 0.5).tanh(), (t[1] * 0.5).tanh()])
        .collect();
    let l0 = q.cov().clone().cholesky().unwrap().l();
    let batch = ContextualBatch::with_outcomes(&contexts, &thetas, &rewards, &outcomes);
    let cfg = ContextualEmpoweredConfig {
        beta: 1e4,
        ..ContextualEmpoweredConfig::default()
    };
    let start = std::time::Instant::now();
    let up = contextual_empowered_update(&q, &l0, &batch, &cfg, &region, 0).unwrap();
    let r = &up.report;
    println!(
        "{:.1} ms, {} iterations, status {}, KL {:.4}, residual {:.1e}, notes {:?}",
        start.elapsed().as_secs_f64() * 1e3,
        r.solver_iterations,
        r.solver_status,
        r.kl,
        r.feature_residual.unwrap(),
        r.notes
    );
}
