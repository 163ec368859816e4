//! One contextual REPS and one contextual Empowered Skills update at the experiment's size:
//! N = 50 samples and contexts, 30 parameters, 2-D contexts (reaching) or 6-D (table
//! tennis), k = 20 joint features, 2-D outcomes on a 32×32 grid per context; and the
//! non-contextual Empowered Skills update on the same batch for the ratio; and the
//! contextual update on a batch of 10 contexts rolled out 5 times each, as the diversity
//! target rows of the reproduction roll them.

use criterion::{criterion_group, criterion_main, Criterion};
use empowered::contextual::{
    contextual_empowered_update, contextual_reps_update, ContextualBatch,
    ContextualEmpoweredConfig, ContextualRepsConfig, LinearGaussianPolicy,
};
use empowered::outcome::{BoxRegion, OutcomeSpace};
use empowered::rng::stream;
use empowered::{empowered_update, Batch, EmpoweredConfig, Gaussian, QuadratureConfig};
use rand::RngExt;

/// θ drawn from `q` in each of `contexts`, a reward that tracks the first context
/// coordinate, and 2-D outcomes squashed into the box.
fn rollouts(
    q: &LinearGaussianPolicy,
    contexts: &[Vec<f64>],
) -> (Vec<Vec<f64>>, Vec<f64>, Vec<Vec<f64>>) {
    let thetas = q.sample_batch(contexts, 3, 0).unwrap();
    let rewards = thetas
        .iter()
        .zip(contexts)
        .map(|(t, c)| -1e4 * ((t[0] - c[0]).powi(2) + t[1..].iter().map(|v| v * v).sum::<f64>()))
        .collect();
    let outcomes = thetas
        .iter()
        .map(|t| vec![(t[0] * 0.5).tanh(), (t[1] * 0.5).tanh()])
        .collect();
    (thetas, rewards, outcomes)
}

fn bench(c: &mut Criterion) {
    let region = BoxRegion::new(vec![-1.0; 2], vec![1.0; 2]).unwrap();
    for dc in [2usize, 6] {
        let q =
            LinearGaussianPolicy::constant(Gaussian::isotropic(vec![0.0; 30], 1.0).unwrap(), dc)
                .unwrap();
        let mut rng = stream(5, &[dc as u64]);
        let contexts: Vec<Vec<f64>> = (0..50)
            .map(|_| (0..dc).map(|_| rng.random::<f64>()).collect())
            .collect();
        let (thetas, rewards, outcomes) = rollouts(&q, &contexts);
        let l0 = q.cov().clone().cholesky().unwrap().l();
        let batch = ContextualBatch::with_outcomes(&contexts, &thetas, &rewards, &outcomes);
        let reps_cfg = ContextualRepsConfig::default();
        c.bench_function(&format!("contextual_reps_update_c{dc}"), |b| {
            b.iter(|| contextual_reps_update(&q, &l0, &batch, &reps_cfg, 0).unwrap())
        });
        let es_cfg = ContextualEmpoweredConfig {
            beta: 1e4,
            ..ContextualEmpoweredConfig::default()
        };
        c.bench_function(&format!("contextual_empowered_update_c{dc}"), |b| {
            b.iter(|| contextual_empowered_update(&q, &l0, &batch, &es_cfg, &region, 0).unwrap())
        });
        // The diversity-target rows' batches: 10 contexts, each rolled out 5 times.
        let repeated: Vec<Vec<f64>> = (0..50).map(|i| contexts[i % 10].clone()).collect();
        let (thetas_r, rewards_r, outcomes_r) = rollouts(&q, &repeated);
        let batch_r = ContextualBatch::with_outcomes(&repeated, &thetas_r, &rewards_r, &outcomes_r);
        c.bench_function(
            &format!("contextual_empowered_update_c{dc}_5_per_context"),
            |b| {
                b.iter(|| {
                    contextual_empowered_update(&q, &l0, &batch_r, &es_cfg, &region, 0).unwrap()
                })
            },
        );
        if dc == 2 {
            let g = q.conditional(&contexts[0]).unwrap();
            let cfg = EmpoweredConfig {
                beta: 1e4,
                quadrature: QuadratureConfig {
                    grid_points_per_dim: 32,
                    ..QuadratureConfig::default()
                },
                ..EmpoweredConfig::default()
            };
            let space = OutcomeSpace::Continuous(region.clone());
            let plain = Batch::with_outcomes(&thetas, &rewards, &outcomes);
            c.bench_function("empowered_update_same_batch_32grid", |b| {
                b.iter(|| empowered_update(&g, &plain, &cfg, &space, 0).unwrap())
            });
        }
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10).measurement_time(std::time::Duration::from_secs(3));
    targets = bench
}
criterion_main!(benches);
