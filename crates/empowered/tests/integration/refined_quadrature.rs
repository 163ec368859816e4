//! The refined quadrature: a partition of the region, the same features as a direct
//! evaluation, and duals that converge on it where the coarse grid cannot hold the
//! reweighted outcomes.

use empowered::dual::{solve_reps, SolverOptions};
use empowered::outcome::{BoxRegion, OutcomeSpace, Quadrature, QuadratureConfig, RbfFeatures};
use empowered::rng::stream;
use empowered::{empowered_update, Batch, EmpoweredConfig, Gaussian, SolverStatus};
use rand::RngExt;

fn region() -> BoxRegion {
    BoxRegion::new(vec![-1.0, -2.0, 0.0], vec![1.0, 2.0, 0.5]).unwrap()
}

#[test]
fn a_refined_grid_partitions_the_region() {
    for dim in 1..=3 {
        let r = region();
        let b = BoxRegion::new(r.lower()[..dim].to_vec(), r.upper()[..dim].to_vec()).unwrap();
        let q = Quadrature::for_region(&b, &QuadratureConfig::default(), 0);
        let intervals: Vec<(f64, f64)> = (0..dim)
            .map(|j| (0.013 + 0.1 * j as f64, 0.021 + 0.1 * j as f64))
            .collect();
        let fine: Vec<usize> = (0..dim).map(|j| 17 + j).collect();
        let refined = q.refined(&intervals, &fine).unwrap();
        let lw = refined.node_log_weights();
        assert_eq!(lw.len(), refined.len());
        let volume: f64 = lw.iter().map(|l| l.exp()).sum();
        assert!(
            (volume / b.volume() - 1.0).abs() < 1e-12,
            "{dim}-D: {volume}"
        );
        // Every node lies inside the region, the nodes are distinct, and the fine cells
        // have the asked-for width.
        let nodes = refined.nodes();
        for n in &nodes {
            assert!(n
                .iter()
                .zip(b.lower())
                .zip(b.upper())
                .all(|((x, lo), hi)| x > lo && x < hi));
        }
        for j in 0..dim {
            let h = (intervals[j].1 - intervals[j].0) / fine[j] as f64;
            assert!(
                (refined.resolution[j] - h).abs() < 1e-15,
                "{dim}-D axis {j}"
            );
        }
        let mut sorted = nodes.clone();
        sorted.sort_by(|a, b| a.partial_cmp(b).unwrap());
        sorted.dedup();
        assert_eq!(sorted.len(), nodes.len());
        // A grid refined twice still integrates a smooth bump like the coarse grid.
        let f = RbfFeatures::new(vec![vec![0.1; dim]], vec![0.3]).unwrap();
        let integral = |q: &Quadrature| -> f64 {
            let g = q.feature_matrix(&f);
            let lw = q.node_log_weights();
            (0..q.len()).map(|m| g[(m, 0)] * lw[m].exp()).sum()
        };
        let (a, c) = (integral(&q), integral(&refined));
        assert!((a - c).abs() < 1e-3 * a, "{dim}-D: {a} vs {c}");
    }
}

#[test]
fn refined_grid_features_match_a_direct_evaluation() {
    let b = BoxRegion::new(vec![-1.0, -2.0], vec![1.0, 2.0]).unwrap();
    let q = Quadrature::for_region(
        &b,
        &QuadratureConfig {
            grid_points_per_dim: 16,
            ..Default::default()
        },
        0,
    );
    let refined = q.refined(&[(0.2, 0.25), (-0.31, 0.4)], &[9, 30]).unwrap();
    let f = RbfFeatures::new(
        vec![vec![0.21, 0.0], vec![-0.5, 1.0], vec![0.3, -0.2]],
        vec![0.05, 0.4, 0.2],
    )
    .unwrap();
    let direct = f.matrix(&refined.nodes()).transpose();
    let factorised = refined.node_features(&f).to_dense();
    assert!((direct.clone() - factorised).amax() < 1e-14);
    assert!((direct - refined.feature_matrix_transposed(&f)).amax() < 1e-14);
}

#[test]
fn point_sets_and_mismatched_sizes_are_not_refined() {
    let b = BoxRegion::new(vec![0.0; 4], vec![1.0; 4]).unwrap();
    let q = Quadrature::for_region(&b, &QuadratureConfig::default(), 0);
    assert!(q.refined(&[(0.1, 0.2); 4], &[4; 4]).is_none());
    let b = BoxRegion::new(vec![0.0; 2], vec![1.0; 2]).unwrap();
    let q = Quadrature::for_region(&b, &QuadratureConfig::default(), 0);
    assert!(q.refined(&[(0.1, 0.2)], &[4, 4]).is_none());
    assert!(q.refined(&[(0.1, 0.2); 2], &[4, 0]).is_none());
}

/// The search distribution, θs, rewards and outcomes of a batch.
type Drawn = (Gaussian, Vec<Vec<f64>>, Vec<f64>, Vec<Vec<f64>>);

/// A batch whose outcomes spread over a small fraction of a grid cell.
fn collapsed_batch(seed: u64) -> Drawn {
    let q = Gaussian::isotropic(vec![0.0; 5], 1.0).unwrap();
    let thetas = empowered::sample_population(&q, 50, seed, 0);
    let mut rng = stream(seed, &[7]);
    let rewards: Vec<f64> = thetas
        .iter()
        .map(|t| -t.iter().map(|v| v * v).sum::<f64>() - rng.random_range(0.0..0.1))
        .collect();
    // 64 cells over a side of 4: a cell is 0.0625; the outcomes spread by about 0.002.
    let outcomes: Vec<Vec<f64>> = thetas
        .iter()
        .map(|t| vec![0.31 + 0.002 * t[0], -0.52 + 0.003 * t[1]])
        .collect();
    (q, thetas, rewards, outcomes)
}

#[test]
fn collapsed_outcomes_converge_on_the_refined_grid() {
    let space = OutcomeSpace::Continuous(BoxRegion::new(vec![-2.0, -2.0], vec![2.0, 2.0]).unwrap());
    let mut coarse_failed = 0;
    for seed in 0..6 {
        let (q, thetas, rewards, outcomes) = collapsed_batch(seed);
        let batch = Batch::with_outcomes(&thetas, &rewards, &outcomes);
        let cfg = EmpoweredConfig {
            beta: 0.05,
            ..Default::default()
        };
        let coarse = EmpoweredConfig {
            quadrature: QuadratureConfig {
                refine: false,
                ..Default::default()
            },
            ..cfg.clone()
        };
        let a = empowered_update(&q, &batch, &coarse, &space, 0)
            .unwrap()
            .report;
        let b = empowered_update(&q, &batch, &cfg, &space, 0)
            .unwrap()
            .report;
        assert!(!a.quadrature_refined);
        if a.solver_status == SolverStatus::Converged {
            // Nothing to refine: the result is the coarse one, bit for bit.
            assert!(!b.quadrature_refined);
            assert_eq!(a.weights, b.weights);
            continue;
        }
        coarse_failed += 1;
        assert!(b.quadrature_refined, "seed {seed}: {:?}", b.notes);
        assert_eq!(
            b.solver_status,
            SolverStatus::Converged,
            "seed {seed}: {:?}",
            b.notes
        );
        assert!(b.kl <= cfg.epsilon * (1.0 + 1e-9));
        assert!(
            b.feature_residual.unwrap() <= 1e-5,
            "seed {seed}: {:?}",
            b.feature_residual
        );
        assert!(
            b.notes[0].contains("refined around the outcomes"),
            "{:?}",
            b.notes
        );
    }
    assert!(
        coarse_failed >= 3,
        "the batches should defeat the coarse grid: {coarse_failed} of 6 did"
    );
}

#[test]
fn the_reps_dual_converges_when_armijo_meets_rounding() {
    // A batch from the reaching task on which Newton reached |∂g/∂η| ≈ 2e-9 and then
    // could not pass Armijo's test, whose decrease lay below the rounding of g: it ran to
    // the iteration limit and ended by bisection.
    let r = REPS_ROUNDING_BATCH;
    let sol = solve_reps(&r, 0.5, &SolverOptions::default());
    assert_eq!(sol.status, SolverStatus::Converged, "{:?}", sol.notes);
    assert!(sol.iterations < 20, "{}", sol.iterations);
    assert!((sol.kl - 0.5).abs() < 1e-9 && sol.kl <= 0.5 * (1.0 + 1e-9));
}

/// Standardised rewards of update 2 of the reaching task's REPS trial 0 (seed 2017).
const REPS_ROUNDING_BATCH: [f64; 50] = [
    -1.6632026995272953,
    -1.4974152281988165,
    -1.3722221965637704,
    -0.22042999990407264,
    -0.23057540024819217,
    -0.2872129600897737,
    -0.023556161328611023,
    -1.347035250004294,
    -2.7107975759993637,
    -0.09841685363711998,
    -0.08955534966114538,
    -0.6540179752546362,
    -1.5894677414079748,
    -3.6593688143359677,
    -0.20208112117116775,
    -0.5834520545502787,
    -0.45279232519045237,
    -1.329382059580881,
    -0.4023674889081427,
    -3.301537544856226,
    -0.027227679031660623,
    -2.117212332963765,
    -0.14958626932461003,
    -2.9507319923960464,
    -0.7692088872793068,
    -3.254194051689958,
    -0.49029519884027806,
    -0.08214186121075075,
    -0.09629152945341947,
    -0.04449181603961897,
    -2.052634823165237,
    -0.1451867983354042,
    -0.1345399060704324,
    0.0,
    -0.5676652588220549,
    -0.0815557683997847,
    -1.5748930881888847,
    -2.5991205098954175,
    -0.9262954395450772,
    -0.09120183620519581,
    -0.8108169473707875,
    -0.00545467561563892,
    -1.5370942054727328,
    -0.8386376422814593,
    -0.49381794878208574,
    -0.042153960583398084,
    -0.172866464592625,
    -0.002164484248144265,
    -0.18999465819573175,
    -1.1322516393352897,
];

#[path = "../../benches/data/recorded_batch.rs"]
mod recorded_batch;

/// The `update` bench's recorded table-tennis batch keeps measuring what it says: the
/// coarse grid's solve fails, the refined re-solve converges within the KL bound, as in
/// the reproduction it came from (189 solver iterations there).
#[test]
fn the_recorded_table_tennis_batch_needs_the_refined_re_solve() {
    let r = recorded_batch::Recorded::load();
    let b = Batch::with_outcomes(&r.thetas, &r.rewards, &r.outcomes);
    let up = empowered_update(&r.dist, &b, &r.config, &r.space, r.iteration).unwrap();
    assert!(up.report.quadrature_refined);
    assert_eq!(up.report.solver_status, SolverStatus::Converged);
    assert!(
        up.report.kl <= r.config.epsilon * (1.0 + 1e-9),
        "{}",
        up.report.kl
    );
    assert_eq!(up.report.solver_iterations, 189);
}
