//! Tests of `Gaussian`, its fit and the covariance floor.

use super::*;
use crate::rng::stream;
use approx::assert_relative_eq;

fn spd(d: usize, seed: u64) -> Gaussian {
    let mut r = stream(seed, &[]);
    let a: DMatrix<f64> = DMatrix::from_fn(d, d, |_, _| StandardNormal.sample(&mut r));
    let cov = &a * a.transpose() + DMatrix::identity(d, d) * 0.5;
    let mean: DVector<f64> = DVector::from_fn(d, |_, _| StandardNormal.sample(&mut r));
    Gaussian::new(mean, cov).unwrap()
}

#[test]
fn log_density_matches_closed_form_in_1d() {
    let g = Gaussian::diagonal(vec![1.0], vec![4.0]).unwrap();
    let x = 2.5;
    let want = -0.5 * ((2.0 * std::f64::consts::PI * 4.0).ln() + (x - 1.0f64).powi(2) / 4.0);
    assert_relative_eq!(g.log_density(&[x]).unwrap(), want, epsilon = 1e-12);
}

#[test]
fn kl_matches_monte_carlo_estimate() {
    let p = spd(3, 1);
    let q = spd(3, 2);
    let mut r = stream(9, &[]);
    let n = 200_000;
    let mut acc = 0.0;
    for _ in 0..n {
        let x = p.sample(&mut r);
        acc += p.log_density(&x).unwrap() - q.log_density(&x).unwrap();
    }
    let mc = acc / n as f64;
    let kl = p.kl(&q);
    // Monte-Carlo standard error is well below 2% here for these matrices.
    assert!((mc - kl).abs() < 0.03 * kl.max(1.0), "mc {mc} vs {kl}");
}

#[test]
fn entropy_matches_determinant() {
    let g = spd(4, 3);
    let det = g.cov().determinant();
    let want = 0.5 * (4.0 * (1.0 + LN_2PI) + det.ln());
    assert_relative_eq!(g.entropy(), want, epsilon = 1e-10);
}

#[test]
fn rejects_bad_covariances() {
    assert!(Gaussian::from_rows(vec![0.0, 0.0], &[vec![1.0, 2.0], vec![2.0, 1.0]]).is_err());
    assert!(Gaussian::from_rows(vec![0.0, 0.0], &[vec![1.0, 0.5], vec![0.0, 1.0]]).is_err());
    assert!(Gaussian::from_rows(vec![0.0], &[vec![f64::NAN]]).is_err());
    assert!(Gaussian::diagonal(vec![0.0], vec![0.0]).is_err());
    assert!(Gaussian::from_rows(vec![0.0, 0.0], &[vec![1.0, 0.0]]).is_err());
}

#[test]
fn weighted_fit_with_uniform_weights_is_the_unbiased_sample_covariance() {
    let thetas = vec![vec![0.0, 1.0], vec![2.0, 1.0], vec![1.0, 4.0]];
    let old = Gaussian::isotropic(vec![0.0, 0.0], 1.0).unwrap();
    let (g, rep) =
        Gaussian::weighted_fit(&thetas, &[1.0; 3], &CovarianceFloor::default(), &old).unwrap();
    assert_relative_eq!(g.mean()[0], 1.0, epsilon = 1e-12);
    assert_relative_eq!(g.mean()[1], 2.0, epsilon = 1e-12);
    // unbiased: divide by N − 1 = 2
    assert_relative_eq!(g.cov()[(0, 0)], 1.0, epsilon = 1e-12);
    assert_relative_eq!(g.cov()[(1, 1)], 3.0, epsilon = 1e-12);
    assert_relative_eq!(g.cov()[(0, 1)], 0.0, epsilon = 1e-12);
    assert!(!rep.floor_applied && !rep.fallback_used);
    assert_relative_eq!(rep.effective_sample_size, 3.0, epsilon = 1e-12);
}

#[test]
fn weighted_fit_of_fewer_samples_than_dimensions_stays_positive_definite() {
    let old = spd(5, 4);
    let thetas = vec![vec![0.0; 5], vec![1.0; 5]];
    let (g, rep) =
        Gaussian::weighted_fit(&thetas, &[1.0, 2.0], &CovarianceFloor::default(), &old).unwrap();
    assert!(rep.floor_applied);
    assert!(g.log_det().is_finite());
    let (g1, rep1) =
        Gaussian::weighted_fit(&thetas, &[1.0, 0.0], &CovarianceFloor::default(), &old).unwrap();
    assert!(rep1.fallback_used);
    assert_relative_eq!(g1.cov()[(2, 2)], old.cov()[(2, 2)], epsilon = 1e-12);
}

#[test]
fn triangular_solve_is_nalgebras_bit_for_bit() {
    for (d, seed) in [(1, 1), (2, 2), (7, 3), (30, 4)] {
        let a = spd(d, seed).cholesky_factor().clone();
        let b = spd(d, seed + 10).cholesky_factor().clone();
        let ours = lower_solve_lower(&a, &b).unwrap();
        assert_eq!(ours, a.solve_lower_triangular(&b).unwrap(), "d = {d}");
        assert!(ours.norm_squared() > 0.0);
    }
    let singular = DMatrix::from_diagonal(&DVector::from_vec(vec![1.0, 0.0]));
    assert!(lower_solve_lower(&singular, &DMatrix::identity(2, 2)).is_none());
}

/// The floor as it was before the test that skips the eigen-decomposition: every
/// attempt decomposes C = L⁻¹ΣL⁻ᵀ (the reference for the test below).
fn floored_by_eigen(
    mean: DVector<f64>,
    cov: DMatrix<f64>,
    kappa: f64,
    fallback: &Gaussian,
    reference: &Gaussian,
) -> (Gaussian, usize, usize, bool) {
    let cov = (&cov + cov.transpose()) * 0.5;
    let l = reference.cholesky_factor();
    for attempt in 0..8 {
        let k = kappa * 10f64.powi(attempt);
        let a = l.solve_lower_triangular(&cov).unwrap();
        let c = l.solve_lower_triangular(&a.transpose()).unwrap();
        let c = (&c + c.transpose()) * 0.5;
        let eig = nalgebra::SymmetricEigen::try_new(c, 1e-15, 10_000).unwrap();
        let raised = eig.eigenvalues.iter().filter(|&&v| v < k).count();
        let s = if raised == 0 {
            cov.clone()
        } else {
            let lam = eig.eigenvalues.map(|v| v.max(k));
            let v = &eig.eigenvectors;
            let s = l * (v * DMatrix::from_diagonal(&lam) * v.transpose()) * l.transpose();
            (&s + s.transpose()) * 0.5
        };
        if let Ok(g) = Gaussian::new(mean.clone(), s) {
            if g.chol.diagonal().iter().all(|&p| p > 0.0) {
                return (g, raised, attempt as usize, false);
            }
        }
    }
    (
        Gaussian::new(mean, fallback.cov().clone()).unwrap(),
        0,
        0,
        true,
    )
}

#[test]
fn floor_without_eigen_decomposition_is_bit_identical() {
    // Fits of N samples in d dimensions with peaked weights (as REPS makes them),
    // against isotropic and correlated references, at floors that bind in some
    // fits (N < d, or κ above the smallest whitened eigenvalue) and not in others.
    let mut fast = 0;
    let mut cases = 0;
    for (case, &(d, n)) in [(2, 3), (5, 4), (5, 50), (12, 8), (30, 50), (30, 20)]
        .iter()
        .enumerate()
    {
        for seed in 0..6u64 {
            let reference = if seed % 2 == 0 {
                Gaussian::isotropic(vec![0.3; d], 2.0).unwrap()
            } else {
                spd(d, 100 + seed)
            };
            let mut r = stream(seed, &[case as u64]);
            let thetas: Vec<Vec<f64>> = (0..n).map(|_| reference.sample(&mut r)).collect();
            let w: Vec<f64> = (0..n)
                .map(|_| {
                    let z: f64 = StandardNormal.sample(&mut r);
                    (3.0 * z).exp()
                })
                .collect();
            for kappa in [1e-14, 1e-6, 1e-2, 0.5] {
                let floor = CovarianceFloor {
                    relative_to_reference: kappa,
                    ..Default::default()
                };
                let (g, rep) = Gaussian::weighted_fit_with_reference(
                    &thetas, &w, &floor, &reference, &reference,
                )
                .unwrap();
                let (want, raised, retries, fell_back) = floored_by_eigen(
                    g.mean().clone(),
                    fitted_cov(&thetas, &w),
                    kappa,
                    &reference,
                    &reference,
                );
                assert_eq!(g, want, "d {d}, N {n}, seed {seed}, κ {kappa}");
                assert_eq!(rep.floored_directions, raised);
                assert_eq!(rep.floor_retries, retries);
                assert_eq!(rep.fallback_used, fell_back);
                cases += 1;
                if raised == 0 && retries == 0 && !fell_back {
                    fast += 1;
                }
            }
        }
    }
    // Both paths were taken: fits the floor left alone and fits it raised.
    assert!(
        fast > 20 && cases - fast > 20,
        "{fast} of {cases} unfloored"
    );
}

/// The unfloored weighted covariance, computed as the fit computes it.
fn fitted_cov(thetas: &[Vec<f64>], weights: &[f64]) -> DMatrix<f64> {
    let d = thetas[0].len();
    let total: f64 = weights.iter().sum();
    let w: Vec<f64> = weights.iter().map(|v| v / total).collect();
    let mut mean: DVector<f64> = DVector::zeros(d);
    for (t, &wi) in thetas.iter().zip(&w) {
        for (m, x) in mean.iter_mut().zip(t) {
            *m += wi * x;
        }
    }
    let z = 1.0 - w.iter().map(|v| v * v).sum::<f64>();
    let x: DMatrix<f64> = DMatrix::from_fn(d, thetas.len(), |r, c| {
        w[c].sqrt() * (thetas[c][r] - mean[r])
    });
    (&x * x.transpose()) / z
}

/// Fits `n` points drawn with covariance `cov` (unit weights, seeded).
fn fit_of(
    cov: &DMatrix<f64>,
    n: usize,
    seed: u64,
    floor: &CovarianceFloor,
    reference: &Gaussian,
) -> (Gaussian, FitReport) {
    let src = Gaussian::new(DVector::zeros(cov.nrows()), cov.clone()).unwrap();
    let mut r = stream(seed, &[]);
    let thetas: Vec<Vec<f64>> = (0..n).map(|_| src.sample(&mut r)).collect();
    let w: Vec<f64> = (0..n).map(|i| 1.0 + (i % 3) as f64).collect();
    Gaussian::weighted_fit_with_reference(&thetas, &w, floor, reference, reference).unwrap()
}

#[test]
fn reference_floor_does_not_decide_entropy_differences() {
    // 30 parameters, 20 samples: every fit has 11 unseen directions. A "narrow"
    // policy that keeps three directions wide (as Empowered Skills does) against a
    // narrow one that does not; the floor must not change their entropy difference.
    let d = 30;
    let reference = spd(d, 11);
    // Seen eigenvalues stay far above both floors and above the rounding noise of
    // the unseen ones (about 1e-16 of the largest), so the identity is exact to
    // floating point.
    let narrow = reference.cov() * 1e-2;
    let mut wide3 = narrow.clone();
    let l = reference.cholesky_factor().clone();
    for k in 0..3 {
        let v = l.column(k).into_owned();
        wide3 += &v * v.transpose() * 0.5;
    }
    let diff = |kappa: f64| {
        let f = CovarianceFloor {
            relative_to_reference: kappa,
            ..CovarianceFloor::default()
        };
        let (a, ra) = fit_of(&wide3, 20, 1, &f, &reference);
        let (b, rb) = fit_of(&narrow, 20, 2, &f, &reference);
        assert_eq!((ra.floored_directions, rb.floored_directions), (11, 11));
        assert_eq!((ra.floor_retries, rb.floor_retries), (0, 0));
        a.entropy() - b.entropy()
    };
    let (d1, d2) = (diff(1e-6), diff(1e-8));
    // The margin: 1e-6 nats, while each fit's entropy moves by 11·ln(100)/2 ≈ 25 nats.
    assert!((d1 - d2).abs() < 1e-6, "{d1} vs {d2}");
    // The trace-relative floor is what this replaces: it inflates the unseen
    // directions of the setting with wide directions.
    let trace = |rel: f64| {
        let f = CovarianceFloor {
            relative_to_reference: 0.0,
            relative_to_trace: rel,
            ..CovarianceFloor::default()
        };
        fit_of(&wide3, 20, 1, &f, &reference).0.entropy()
            - fit_of(&narrow, 20, 2, &f, &reference).0.entropy()
    };
    assert!(
        trace(1e-10) - d1 > 5.0,
        "trace floor {} vs {}",
        trace(1e-10),
        d1
    ); // 12.5 nats here
}

#[test]
fn reference_floor_is_affine_invariant() {
    // θ → Aθ + b maps the fit and the reference alike; the floored fit must follow.
    let d = 6;
    let reference = spd(d, 21);
    let cov = reference.cov() * 1e-3;
    let f = CovarianceFloor {
        relative_to_reference: 1e-4,
        ..CovarianceFloor::default()
    };
    let src = Gaussian::new(DVector::zeros(d), cov).unwrap();
    let mut r = stream(5, &[]);
    let thetas: Vec<Vec<f64>> = (0..4).map(|_| src.sample(&mut r)).collect();
    let w = [1.0, 2.0, 0.5, 1.5];
    let (g, rep) =
        Gaussian::weighted_fit_with_reference(&thetas, &w, &f, &reference, &reference).unwrap();
    assert_eq!(rep.floored_directions, 3);
    let mut r2 = stream(6, &[]);
    let a: DMatrix<f64> = DMatrix::from_fn(d, d, |i, j| {
        let z: f64 = StandardNormal.sample(&mut r2);
        if i == j {
            2.0 + 0.3 * z
        } else {
            0.3 * z
        }
    });
    let b: DVector<f64> = DVector::from_fn(d, |i, _| i as f64);
    let map = |t: &Vec<f64>| -> Vec<f64> {
        let x: DVector<f64> = &a * DVector::from_column_slice(t) + &b;
        x.as_slice().to_vec()
    };
    let thetas2: Vec<Vec<f64>> = thetas.iter().map(map).collect();
    let ref2 = Gaussian::new(
        &a * reference.mean() + &b,
        &a * reference.cov() * a.transpose(),
    )
    .unwrap();
    let (g2, _) = Gaussian::weighted_fit_with_reference(&thetas2, &w, &f, &ref2, &ref2).unwrap();
    let want = &a * g.cov() * a.transpose();
    assert!(
        (g2.cov() - &want).amax() < 1e-9 * want.amax(),
        "{}",
        (g2.cov() - &want).amax()
    );
}

#[test]
fn serde_round_trip() {
    let g = spd(3, 5);
    let s = serde_json::to_string(&g).unwrap();
    let h: Gaussian = serde_json::from_str(&s).unwrap();
    assert_relative_eq!(g.kl(&h), 0.0, epsilon = 1e-9);
    assert!(serde_json::from_str::<Gaussian>(r#"{"mean":[0],"cov":[[-1]]}"#).is_err());
}
