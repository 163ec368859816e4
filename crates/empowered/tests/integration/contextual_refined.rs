//! The contextual dual's refined re-solve: a batch whose outcomes spread over a fraction
//! of a grid cell defeats the coarse grid and converges on the refined one; converged
//! coarse solves are untouched; the KL bound holds either way; the budget counts it.

use empowered::contextual::{
    contextual_empowered_update, ContextualBatch, ContextualEmpoweredConfig, LinearGaussianPolicy,
};
use empowered::rng::stream;
use empowered::{BoxRegion, Budget, Gaussian, QuadratureConfig, SolverStatus};
use rand::RngExt;

fn region() -> BoxRegion {
    BoxRegion::new(vec![-1.0; 2], vec![1.0; 2]).unwrap()
}

/// (policy, contexts, θs, rewards, outcomes).
type Drawn = (
    LinearGaussianPolicy,
    Vec<Vec<f64>>,
    Vec<Vec<f64>>,
    Vec<f64>,
    Vec<Vec<f64>>,
);

/// A batch whose outcomes spread over a few hundredths of a grid cell (32 cells over a
/// side of 2: a cell is 0.0625, the outcomes move by about 0.002), slightly shifted with
/// the context.
fn collapsed_batch(seed: u64) -> Drawn {
    let q =
        LinearGaussianPolicy::constant(Gaussian::isotropic(vec![0.0; 4], 1.0).unwrap(), 1).unwrap();
    let mut rng = stream(seed, &[3]);
    let contexts: Vec<Vec<f64>> = (0..50).map(|_| vec![rng.random_range(-1.0..1.0)]).collect();
    let thetas = q.sample_batch(&contexts, seed, 0).unwrap();
    let rewards: Vec<f64> = thetas
        .iter()
        .zip(&contexts)
        .map(|(t, c)| {
            -(t[0] - c[0]).powi(2)
                - t[1..].iter().map(|v| v * v).sum::<f64>()
                - rng.random_range(0.0..0.1)
        })
        .collect();
    let outcomes: Vec<Vec<f64>> = thetas
        .iter()
        .zip(&contexts)
        .map(|(t, c)| vec![0.31 + 0.002 * t[0] + 0.001 * c[0], -0.52 + 0.003 * t[1]])
        .collect();
    (q, contexts, thetas, rewards, outcomes)
}

fn chol(p: &LinearGaussianPolicy) -> empowered::nalgebra::DMatrix<f64> {
    p.cov().clone().cholesky().unwrap().l()
}

#[test]
fn collapsed_outcomes_converge_on_the_refined_grid() {
    let mut coarse_failed = 0;
    let mut coarse_converged = 0;
    for seed in 0..6 {
        let (q, contexts, thetas, rewards, outcomes) = collapsed_batch(seed);
        let batch = ContextualBatch::with_outcomes(&contexts, &thetas, &rewards, &outcomes);
        let cfg = ContextualEmpoweredConfig {
            beta: 0.05,
            ..Default::default()
        };
        let coarse_cfg = ContextualEmpoweredConfig {
            quadrature: QuadratureConfig {
                refine: false,
                ..cfg.quadrature
            },
            ..cfg.clone()
        };
        let a =
            contextual_empowered_update(&q, &chol(&q), &batch, &coarse_cfg, &region(), 0).unwrap();
        let b = contextual_empowered_update(&q, &chol(&q), &batch, &cfg, &region(), 0).unwrap();
        let (ra, rb) = (&a.report, &b.report);
        assert!(!ra.quadrature_refined);
        assert!(ra.kl <= cfg.epsilon * (1.0 + 1e-9) && rb.kl <= cfg.epsilon * (1.0 + 1e-9));
        if ra.solver_status == SolverStatus::Converged {
            // Nothing to refine: the result is the coarse one, bit for bit.
            coarse_converged += 1;
            assert!(!rb.quadrature_refined);
            assert_eq!(ra.weights, rb.weights);
            assert_eq!(
                (a.policy.offset(), a.policy.gain(), a.policy.cov()),
                (b.policy.offset(), b.policy.gain(), b.policy.cov())
            );
            continue;
        }
        coarse_failed += 1;
        assert!(rb.quadrature_refined, "seed {seed}: {:?}", rb.notes);
        assert_eq!(
            rb.solver_status,
            SolverStatus::Converged,
            "seed {seed}: {:?}",
            rb.notes
        );
        assert!(
            rb.feature_residual.unwrap() <= cfg.feature_tolerance,
            "seed {seed}: {:?}",
            rb.feature_residual
        );
        assert!(
            rb.notes[0].contains("refined around the outcomes"),
            "{:?}",
            rb.notes
        );
        // The weights the fit used are the refined solution's, and they keep the bound.
        let n = rb.weights.len() as f64;
        let kl: f64 = rb
            .weights
            .iter()
            .filter(|&&w| w > 0.0)
            .map(|w| w * (n * w).ln())
            .sum();
        assert!(kl <= cfg.epsilon * (1.0 + 1e-9), "seed {seed}: KL {kl}");
    }
    assert!(
        coarse_failed >= 3,
        "the batches should defeat the coarse grid: {coarse_failed} of 6 did ({coarse_converged} converged)"
    );
}

#[test]
fn the_budget_counts_the_refined_re_solve() {
    let cfg = ContextualEmpoweredConfig::default();
    let without = ContextualEmpoweredConfig {
        quadrature: QuadratureConfig {
            refine: false,
            ..cfg.quadrature
        },
        ..cfg.clone()
    };
    let (with_cost, without_cost) = (
        cfg.update_cost(2, 50, 4, 2).unwrap(),
        without.update_cost(2, 50, 4, 2).unwrap(),
    );
    // Up to about 4× the nodes, a 4× larger Hessian subset and 3× the iterations.
    assert!(
        with_cost.flops > 3.0 * without_cost.flops,
        "{with_cost:?} {without_cost:?}"
    );
    assert!(with_cost.bytes > without_cost.bytes);
    // A budget between the two refuses the refining update before it allocates.
    let tight = Budget {
        max_work_flops: 0.5 * (with_cost.flops + without_cost.flops),
        ..Budget::default()
    };
    let (q, contexts, thetas, rewards, outcomes) = collapsed_batch(0);
    let batch = ContextualBatch::with_outcomes(&contexts, &thetas, &rewards, &outcomes);
    let refused = ContextualEmpoweredConfig {
        budget: tight,
        ..cfg.clone()
    };
    let e = contextual_empowered_update(&q, &chol(&q), &batch, &refused, &region(), 0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("grid_points_per_dim = 32"), "{e}");
    let allowed = ContextualEmpoweredConfig {
        budget: tight,
        ..without
    };
    assert!(contextual_empowered_update(&q, &chol(&q), &batch, &allowed, &region(), 0).is_ok());
}
