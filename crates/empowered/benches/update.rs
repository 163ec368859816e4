//! One REPS and one Empowered Skills update at the reference size:
//! N = 50 samples, 30 parameters, k = 20 RBF features, 2-D outcomes, a 64×64 grid; and
//! the same with 3-D outcomes on the default 64³ grid; and the 2-D update under a diversity
//! target (σ = 0.5 per outcome dimension, above the REPS weights' spread); and a batch
//! recorded from the table-tennis reproduction whose dual needs the refined re-solve
//! (`benches/data/table_tennis_update_11.json`), where that reproduction spends its time.

use criterion::{criterion_group, criterion_main, Criterion};
use empowered::outcome::{BoxRegion, OutcomeSpace};
use empowered::rng::stream;
use empowered::{
    empowered_update, reps_update, sample_population, Batch, EmpoweredConfig, Gaussian, RepsConfig,
};
use rand::RngExt;

#[path = "data/recorded_batch.rs"]
mod recorded_batch;

/// (distribution, thetas, rewards, outcomes)
type Fixture = (Gaussian, Vec<Vec<f64>>, Vec<f64>, Vec<Vec<f64>>);

fn batch() -> Fixture {
    let q = Gaussian::isotropic(vec![0.0; 30], 1.0).unwrap();
    let thetas = sample_population(&q, 50, 3, 0);
    let mut rng = stream(4, &[]);
    let rewards: Vec<f64> = thetas
        .iter()
        .map(|t| -1e4 * t.iter().map(|v| v * v).sum::<f64>())
        .collect();
    let outcomes: Vec<Vec<f64>> = thetas
        .iter()
        .map(|t| {
            vec![
                (t[0] * 0.5).tanh() + 0.01 * rng.random::<f64>(),
                (t[1] * 0.5).tanh(),
            ]
        })
        .collect();
    (q, thetas, rewards, outcomes)
}

fn bench(c: &mut Criterion) {
    let (q, thetas, rewards, outcomes) = batch();
    let space = OutcomeSpace::Continuous(BoxRegion::new(vec![-1.0; 2], vec![1.0; 2]).unwrap());
    let cfg = EmpoweredConfig {
        beta: 1e4,
        ..Default::default()
    };
    let b = Batch::with_outcomes(&thetas, &rewards, &outcomes);
    let up = empowered_update(&q, &b, &cfg, &space, 0).unwrap();
    eprintln!(
        "empowered: {} solver iterations, status {}, residual {:.2e}, kl {:.6}",
        up.report.solver_iterations,
        up.report.solver_status,
        up.report.feature_residual.unwrap(),
        up.report.kl
    );
    c.bench_function("empowered_update_n50_d30_k20_grid64x64", |bch| {
        bch.iter(|| empowered_update(&q, &b, &cfg, &space, 0).unwrap())
    });
    // A diversity target: the same batch and dual, β found by the target's search (a REPS
    // solve and several fixed-β solves per update).
    let tcfg = EmpoweredConfig {
        target_outcome_std: Some(vec![0.5, 0.5]),
        ..Default::default()
    };
    let up = empowered_update(&q, &b, &tcfg, &space, 0).unwrap();
    let t = up.report.target.as_ref().unwrap();
    eprintln!(
        "empowered target: {} fixed-β solves, {} solver iterations, β {:.4e}, entropy {:.4} (target {:.4}), status {}",
        t.evaluations,
        up.report.solver_iterations,
        t.beta,
        t.achieved_entropy,
        t.target_entropy,
        up.report.solver_status
    );
    c.bench_function("empowered_target_update_n50_d30_k20_grid64x64", |bch| {
        bch.iter(|| empowered_update(&q, &b, &tcfg, &space, 0).unwrap())
    });
    // Three outcome dimensions: the default 64³ grid (262,144 nodes).
    let outcomes3: Vec<Vec<f64>> = outcomes
        .iter()
        .zip(&thetas)
        .map(|(o, t)| vec![o[0], o[1], (t[2] * 0.5).tanh()])
        .collect();
    let space3 = OutcomeSpace::Continuous(BoxRegion::new(vec![-1.0; 3], vec![1.0; 3]).unwrap());
    let b3 = Batch::with_outcomes(&thetas, &rewards, &outcomes3);
    let mut group = c.benchmark_group("empowered_3d");
    group.sample_size(10);
    group.bench_function("empowered_update_n50_d30_k20_grid64x64x64", |bch| {
        bch.iter(|| empowered_update(&q, &b3, &cfg, &space3, 0).unwrap())
    });
    group.finish();
    let rcfg = RepsConfig::default();
    let rb = Batch::new(&thetas, &rewards);
    // The REPS batch for `benches/compare/reps_mushroom.py`, which times MushroomRL's
    // REPS core on the same numbers.
    let dump = serde_json::json!({ "thetas": thetas, "rewards": rewards, "epsilon": rcfg.epsilon });
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../target/compare-reps-batch.json"
    );
    if let Err(e) = std::fs::write(path, dump.to_string()) {
        eprintln!("could not write {path}: {e}");
    }
    c.bench_function("reps_update_n50_d30", |bch| {
        bch.iter(|| reps_update(&q, &rb, &rcfg, 0).unwrap())
    });
}

/// A recorded table-tennis batch whose dual needs the refined re-solve
/// ([`recorded_batch::Recorded`]).
fn recorded(c: &mut Criterion) {
    let r = recorded_batch::Recorded::load();
    let (q, cfg, space, iteration) = (&r.dist, &r.config, &r.space, r.iteration);
    let b = Batch::with_outcomes(&r.thetas, &r.rewards, &r.outcomes);
    let up = empowered_update(q, &b, cfg, space, iteration).unwrap();
    eprintln!(
        "empowered recorded: {} solver iterations, refined {}, status {}, kl {:.6}",
        up.report.solver_iterations,
        up.report.quadrature_refined,
        up.report.solver_status,
        up.report.kl
    );
    let mut group = c.benchmark_group("empowered_recorded");
    group.sample_size(20);
    group.bench_function("empowered_update_table_tennis_refined", |bch| {
        bch.iter(|| empowered_update(q, &b, cfg, space, iteration).unwrap())
    });
    group.finish();
}

criterion_group!(benches, bench, recorded);
criterion_main!(benches);
