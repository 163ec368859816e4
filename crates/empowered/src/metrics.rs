//! Entropy estimates used to compare algorithms.
//!
//! The thesis's tables report the **policy entropy** ½·ln det(2πe·Σ)
//! ([`Gaussian::entropy`](crate::Gaussian::entropy)) and the **outcome entropy**, the
//! differential entropy of a Gaussian fitted to the outcomes sampled in an iteration
//! ([`gaussian_fit_entropy`]). A Gaussian fit understates arc-shaped outcome sets, so the
//! non-parametric Kozachenko–Leonenko estimate ([`knn_entropy`]) is offered beside it.

use nalgebra::DMatrix;

const LN_2PI: f64 = 1.837_877_066_409_345_3;
const EULER_GAMMA: f64 = 0.577_215_664_901_532_9;

/// Differential entropy (nats) of the Gaussian with the points' mean and unbiased
/// covariance. Collapsed point sets give a very negative but finite number: the
/// covariance eigenvalues are floored at 1e-300.
///
/// ```
/// let pts: Vec<Vec<f64>> = (0..1000).map(|i| vec![(i as f64 * 0.618).fract(), (i as f64 * 0.382).fract()]).collect();
/// let h = empowered::metrics::gaussian_fit_entropy(&pts);
/// assert!(h.is_finite());
/// ```
pub fn gaussian_fit_entropy(points: &[Vec<f64>]) -> f64 {
    let n = points.len();
    if n < 2 {
        return f64::NEG_INFINITY;
    }
    let d = points[0].len();
    let mut mean = vec![0.0; d];
    for p in points {
        for (m, x) in mean.iter_mut().zip(p) {
            *m += x / n as f64;
        }
    }
    let x = DMatrix::from_fn(d, n, |r, c| points[c][r] - mean[r]);
    let cov = (&x * x.transpose()) / (n as f64 - 1.0);
    let eig = cov.symmetric_eigenvalues();
    let log_det: f64 = eig.iter().map(|v| v.max(1e-300).ln()).sum();
    0.5 * (d as f64 * (1.0 + LN_2PI) + log_det)
}

fn digamma_int(n: usize) -> f64 {
    -EULER_GAMMA + (1..n).map(|j| 1.0 / j as f64).sum::<f64>()
}

/// ψ(m/2) for m ≥ 1: ψ(n) = −γ + Σ_{j<n} 1/j and ψ(n + ½) = −γ − 2 ln 2 + Σ_{j≤n} 2/(2j − 1),
/// the closed forms the Wishart moments below need (no special-function crate for two sums).
fn digamma_half(m: usize) -> f64 {
    if m % 2 == 0 {
        digamma_int(m / 2)
    } else {
        -EULER_GAMMA - 2.0 * std::f64::consts::LN_2
            + (1..=m / 2).map(|j| 2.0 / (2 * j - 1) as f64).sum::<f64>()
    }
}

/// E\[ln det S\] − ln det Σ for the unbiased covariance S of Gaussian points in `d`
/// dimensions with `dof` ≥ `d` degrees of freedom (n − 1 for n points around their mean):
/// kS is Wishart(Σ, k), so the difference is Σ_{i=1}^{d} ψ((k − i + 1)/2) + d·ln(2/k),
/// whatever Σ is. Negative: a sample covariance's log-determinant is too small on average
/// (−0.93 for d = 2 and 4 degrees of freedom).
///
/// ```
/// let b = empowered::metrics::log_det_bias(2, 4);
/// assert!((b - (-0.927_0)).abs() < 1e-4);
/// assert!(empowered::metrics::log_det_bias(2, 10_000).abs() < 1e-3);
/// ```
///
/// # Panics
///
/// If `dof < d` or `d == 0` (the expectation is −∞ or empty); callers check.
pub fn log_det_bias(d: usize, dof: usize) -> f64 {
    assert!(
        d > 0 && dof >= d,
        "log_det_bias needs 0 < d ≤ dof, got d = {d}, dof = {dof}"
    );
    (1..=d).map(|i| digamma_half(dof - i + 1)).sum::<f64>() + d as f64 * (2.0 / dof as f64).ln()
}

/// ln of the volume of the unit d-ball, π^{d/2}/Γ(d/2 + 1).
fn ln_unit_ball(d: usize) -> f64 {
    let half = d as f64 / 2.0;
    half * std::f64::consts::PI.ln() - ln_gamma(half + 1.0)
}

/// ln Γ(x) for x > 0 (Lanczos, g = 7), accurate to ~1e-13 relative.
fn ln_gamma(x: f64) -> f64 {
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        return std::f64::consts::PI.ln()
            - (std::f64::consts::PI * x).sin().ln()
            - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = C[0];
    let t = x + 7.5;
    for (i, c) in C.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// Kozachenko–Leonenko k-nearest-neighbour entropy estimate (nats):
/// Ĥ = ψ(N) − ψ(k) + ln V_d + (d/N)·Σ ln ρ_i, with ρ_i the distance from point i to its
/// k-th nearest neighbour. Coincident points are floored at ρ = 1e-300 (finite result).
///
/// ```
/// use rand::RngExt;
/// // Uniform random points on [0, 1]² have entropy 0.
/// let mut rng = empowered::rng::stream(1, &[]);
/// let pts: Vec<Vec<f64>> = (0..2000).map(|_| vec![rng.random::<f64>(), rng.random::<f64>()]).collect();
/// assert!(empowered::metrics::knn_entropy(&pts, 3).abs() < 0.1);
/// ```
pub fn knn_entropy(points: &[Vec<f64>], k: usize) -> f64 {
    let n = points.len();
    if n <= k || k == 0 {
        return f64::NEG_INFINITY;
    }
    let d = points[0].len();
    let mut dists = vec![0.0; n - 1];
    let mut sum_ln = 0.0;
    for i in 0..n {
        let mut c = 0;
        for j in 0..n {
            if i != j {
                dists[c] = points[i]
                    .iter()
                    .zip(&points[j])
                    .map(|(a, b)| (a - b) * (a - b))
                    .sum::<f64>();
                c += 1;
            }
        }
        let (_, kth, _) = dists.select_nth_unstable_by(k - 1, |a, b| a.total_cmp(b));
        sum_ln += kth.sqrt().max(1e-300).ln();
    }
    digamma_int(n) - digamma_int(k) + ln_unit_ball(d) + d as f64 * sum_ln / n as f64
}

/// Area of the convex hull of planar points (Andrew's monotone chain), in the points'
/// units squared. Fewer than three distinct points, or collinear points, have area 0.
/// Non-finite points are ignored.
///
/// The thesis measures the spread of the reaching arm's middle joint this way ("for REPS
/// the middle joint positions cover an area smaller than 0.01 mm²").
///
/// ```
/// use empowered::metrics::convex_hull_area;
/// let square = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.5, 0.5]];
/// assert!((convex_hull_area(&square) - 1.0).abs() < 1e-12);
/// assert_eq!(convex_hull_area(&[[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]), 0.0);
/// ```
pub fn convex_hull_area(points: &[[f64; 2]]) -> f64 {
    let mut p: Vec<[f64; 2]> = points
        .iter()
        .copied()
        .filter(|q| q[0].is_finite() && q[1].is_finite())
        .collect();
    if p.len() < 3 {
        return 0.0;
    }
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    p.dedup();
    if p.len() < 3 {
        return 0.0;
    }
    // Coordinates relative to the first point keep the cross products accurate for
    // millimetre hulls far from the origin.
    let o = p[0];
    let p: Vec<[f64; 2]> = p.iter().map(|q| [q[0] - o[0], q[1] - o[1]]).collect();
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for &q in iter {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0
            {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    let n = hull.len();
    if n < 3 {
        return 0.0;
    }
    let twice: f64 = (0..n)
        .map(|i| {
            let (a, b) = (hull[i], hull[(i + 1) % n]);
            a[0] * b[1] - a[1] * b[0]
        })
        .sum();
    0.5 * twice.abs()
}

/// The χ² probability up to which [`robust_gaussian_fit_entropy`] keeps a point: the
/// conventional level of the reweighting step of the MCD (Rousseeuw & Van Driessen, 1999).
pub const ROBUST_FIT_QUANTILE: f64 = 0.975;

/// The weighted Gaussian fit: mean Σ w_i o_i / Σ w_i and covariance
/// Σ w_i (o_i − ō)(o_i − ō)ᵀ / (1 − Σ w_i²) with w normalised, the normalisation of the
/// policy's weighted fit (uniform weights give the unbiased covariance). `None` when no
/// weight is positive or their sum is not finite.
fn weighted_fit(points: &[Vec<f64>], weights: &[f64]) -> Option<(Vec<f64>, DMatrix<f64>)> {
    let d = points.first()?.len();
    let total: f64 = weights.iter().filter(|w| **w > 0.0).sum();
    if total <= 0.0 || !total.is_finite() {
        return None;
    }
    let w: Vec<f64> = weights.iter().map(|w| w.max(0.0) / total).collect();
    let mut mean = vec![0.0; d];
    for (o, wi) in points.iter().zip(&w) {
        for (m, x) in mean.iter_mut().zip(o) {
            *m += wi * x;
        }
    }
    let mut cov = DMatrix::<f64>::zeros(d, d);
    for (o, wi) in points.iter().zip(&w) {
        for r in 0..d {
            for c in 0..d {
                cov[(r, c)] += wi * (o[r] - mean[r]) * (o[c] - mean[c]);
            }
        }
    }
    let z = 1.0 - w.iter().map(|v| v * v).sum::<f64>();
    if z > 1e-12 {
        cov /= z;
    }
    Some((mean, cov))
}

fn entropy_of_cov(cov: &DMatrix<f64>) -> f64 {
    let log_det: f64 = cov
        .symmetric_eigenvalues()
        .iter()
        .map(|v| v.max(1e-300).ln())
        .sum();
    0.5 * (cov.nrows() as f64 * (1.0 + LN_2PI) + log_det)
}

/// Differential entropy (nats) of the Gaussian fitted to weighted points (see
/// [`robust_gaussian_fit_entropy`] for the normalisation); −∞ without positive weight.
///
/// ```
/// use empowered::metrics::{gaussian_fit_entropy, weighted_gaussian_fit_entropy};
/// let pts: Vec<Vec<f64>> = (0..40).map(|i| vec![(i as f64 * 0.618).fract(), (i as f64 * 0.382).fract()]).collect();
/// let h = weighted_gaussian_fit_entropy(&pts, &vec![1.0 / 40.0; 40]);
/// assert!((h - gaussian_fit_entropy(&pts)).abs() < 1e-12);
/// ```
pub fn weighted_gaussian_fit_entropy(points: &[Vec<f64>], weights: &[f64]) -> f64 {
    weighted_fit(points, weights).map_or(f64::NEG_INFINITY, |(_, cov)| entropy_of_cov(&cov))
}

/// Differential entropy (nats) of a Gaussian fitted robustly to weighted points: the
/// one-step reweighted fit.
///
/// First the weighted fit (mean ō, covariance C normalised by 1 − Σ w_i², w summing to
/// one); then every point whose squared Mahalanobis distance (o_i − ō)ᵀC⁻¹(o_i − ō)
/// exceeds q = χ²_d([`ROBUST_FIT_QUANTILE`]) is dropped, the rest are fitted again with
/// their weights renormalised, and the covariance is scaled by the Gaussian consistency
/// factor α / F_{χ²_{d+2}}(q), which undoes the shrinkage that cutting a Gaussian's tails
/// at q causes. On Gaussian points it estimates the same entropy as the plain fit; a few
/// points far from the rest (failed rollouts, whose outcomes sit on the region's border)
/// no longer decide it: in the plain fit one point of weight w at distance D from a
/// cloud of spread σ adds ½·ln(1 + w·D²/σ²) nats per direction. A singular first fit is
/// kept as it is.
///
/// ```
/// use empowered::metrics::{robust_gaussian_fit_entropy, weighted_gaussian_fit_entropy};
/// // 49 points in a 1 cm cloud and one failed rollout 1 m away.
/// let mut pts: Vec<Vec<f64>> = (0..49)
///     .map(|i| vec![0.01 * ((i as f64 * 0.618).fract() - 0.5), 0.01 * ((i as f64 * 0.382).fract() - 0.5)])
///     .collect();
/// pts.push(vec![1.0, 1.0]);
/// let w = vec![1.0 / 50.0; 50];
/// let plain = weighted_gaussian_fit_entropy(&pts, &w);
/// let robust = robust_gaussian_fit_entropy(&pts, &w);
/// let cloud = weighted_gaussian_fit_entropy(&pts[..49], &w[..49]);
/// assert!(plain - cloud > 5.0);
/// assert!((robust - cloud).abs() < 0.3);
/// ```
pub fn robust_gaussian_fit_entropy(points: &[Vec<f64>], weights: &[f64]) -> f64 {
    let Some((mean, cov)) = weighted_fit(points, weights) else {
        return f64::NEG_INFINITY;
    };
    let d = cov.nrows();
    let Some(chol) = cov.clone().cholesky() else {
        return entropy_of_cov(&cov);
    };
    let (q, factor) = robust_cut(d);
    let kept: Vec<f64> = points
        .iter()
        .zip(weights)
        .map(|(o, &w)| {
            let x = nalgebra::DVector::from_iterator(d, o.iter().zip(&mean).map(|(a, m)| a - m));
            let y = chol.l().solve_lower_triangular(&x);
            match y {
                Some(y) if y.norm_squared() <= q => w.max(0.0),
                _ => 0.0,
            }
        })
        .collect();
    match weighted_fit(points, &kept) {
        Some((_, c)) => entropy_of_cov(&(c * factor)),
        None => entropy_of_cov(&cov),
    }
}

/// The cut-off q = χ²_d(α) and the consistency factor α / F_{χ²_{d+2}}(q) for dimension d.
fn robust_cut(d: usize) -> (f64, f64) {
    let a = d as f64 / 2.0;
    let q = 2.0 * puruspe::invgammp(ROBUST_FIT_QUANTILE, a);
    let factor = ROBUST_FIT_QUANTILE / puruspe::gammp(a + 1.0, q / 2.0);
    (q, factor)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::stream;
    use crate::Gaussian;

    #[test]
    fn gaussian_fit_recovers_the_entropy_of_gaussian_samples() {
        let g = Gaussian::from_rows(vec![0.0, 1.0], &[vec![2.0, 0.5], vec![0.5, 1.0]]).unwrap();
        let mut r = stream(3, &[]);
        let pts: Vec<Vec<f64>> = (0..20_000).map(|_| g.sample(&mut r)).collect();
        assert!((gaussian_fit_entropy(&pts) - g.entropy()).abs() < 0.02);
        // k-NN on a subset: O(N²), and its bias at N = 4000 in 2-D is a few hundredths.
        assert!((knn_entropy(&pts[..4000], 3) - g.entropy()).abs() < 0.08);
    }

    #[test]
    fn ln_gamma_known_values() {
        assert!((ln_gamma(1.0)).abs() < 1e-12);
        assert!((ln_gamma(5.0) - 24f64.ln()).abs() < 1e-12);
        assert!((ln_gamma(0.5) - std::f64::consts::PI.sqrt().ln()).abs() < 1e-12);
    }

    #[test]
    fn digamma_at_half_integers() {
        assert!((digamma_half(1) - (-1.963_510_026_021_423_5)).abs() < 1e-12);
        assert!((digamma_half(3) - 0.036_489_973_978_576_52).abs() < 1e-12);
        assert!((digamma_half(4) - 0.422_784_335_098_467_1).abs() < 1e-12);
    }

    #[test]
    fn the_log_det_bias_is_the_sample_covariances() {
        // Five points of a correlated 2-D Gaussian, 20,000 draws: the mean of
        // ln det S − ln det Σ matches the Wishart formula within three standard errors.
        use rand_distr::{Distribution, StandardNormal};
        let mut rng = crate::rng::stream(5, &[2]);
        let (n, draws) = (5, 20_000);
        let (a, b, c) = (0.3, 0.2, 0.05); // Σ = L Lᵀ with L = [[a, 0], [b, c]]
        let mut diffs = Vec::with_capacity(draws);
        for _ in 0..draws {
            let pts: Vec<Vec<f64>> = (0..n)
                .map(|_| {
                    let (u, v): (f64, f64) = (
                        StandardNormal.sample(&mut rng),
                        StandardNormal.sample(&mut rng),
                    );
                    vec![a * u, b * u + c * v]
                })
                .collect();
            let h = gaussian_fit_entropy(&pts);
            diffs.push(2.0 * h - 2.0 * (1.0 + LN_2PI) - 2.0 * (a * c).ln());
        }
        let mean = diffs.iter().sum::<f64>() / draws as f64;
        let var = diffs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (draws - 1) as f64;
        let se = (var / draws as f64).sqrt();
        let b = log_det_bias(2, n - 1);
        assert!(
            (mean - b).abs() < 3.0 * se,
            "mean {mean}, formula {b}, se {se}"
        );
    }

    #[test]
    fn collapsed_points_are_finite() {
        let pts = vec![vec![1.0, 1.0]; 10];
        assert!(gaussian_fit_entropy(&pts).is_finite());
        assert!(knn_entropy(&pts, 3).is_finite());
    }

    #[test]
    fn robust_cut_matches_the_closed_form_in_two_dimensions() {
        // χ²₂ is exponential: q = −2 ln(1 − α); F_{χ²₄}(q) = 1 − e^{−q/2}(1 + q/2).
        let (q, factor) = robust_cut(2);
        let q2 = -2.0 * (1.0 - ROBUST_FIT_QUANTILE).ln();
        assert!((q - q2).abs() < 1e-9, "{q} {q2}");
        let f4 = 1.0 - (-q2 / 2.0).exp() * (1.0 + q2 / 2.0);
        assert!((factor - ROBUST_FIT_QUANTILE / f4).abs() < 1e-9);
    }

    #[test]
    fn robust_fit_is_consistent_on_gaussian_samples() {
        for (d, seed) in [(1usize, 1u64), (2, 2), (3, 3)] {
            let rows: Vec<Vec<f64>> = (0..d)
                .map(|r| {
                    (0..d)
                        .map(|c| if r == c { 1.0 + r as f64 } else { 0.3 })
                        .collect()
                })
                .collect();
            let g = Gaussian::from_rows(vec![0.5; d], &rows).unwrap();
            let mut r = stream(seed, &[]);
            let pts: Vec<Vec<f64>> = (0..20_000).map(|_| g.sample(&mut r)).collect();
            let w = vec![1.0 / 20_000.0; 20_000];
            let h = robust_gaussian_fit_entropy(&pts, &w);
            assert!(
                (h - g.entropy()).abs() < 0.03,
                "d = {d}: {h} against {}",
                g.entropy()
            );
        }
    }

    #[test]
    fn robust_fit_ignores_zero_weights_and_far_points() {
        let g = Gaussian::isotropic(vec![0.0, 0.0], 1e-4).unwrap();
        let mut r = stream(7, &[]);
        let mut pts: Vec<Vec<f64>> = (0..200).map(|_| g.sample(&mut r)).collect();
        let mut w = vec![1.0; 200];
        let cloud = robust_gaussian_fit_entropy(&pts, &w);
        // Two failed rollouts on the border, one with weight, one without.
        pts.push(vec![1.0, -1.0]);
        w.push(2.0);
        pts.push(vec![-1.0, 1.0]);
        w.push(0.0);
        let with = robust_gaussian_fit_entropy(&pts, &w);
        assert!((with - cloud).abs() < 0.05, "{with} {cloud}");
        // The plain fit: ½·ln(1 + w·D²/σ²) ≈ 2.6 nats along (1, −1), w = 2/202, D² = 2.
        assert!(weighted_gaussian_fit_entropy(&pts, &w) - cloud > 2.0);
        assert_eq!(
            robust_gaussian_fit_entropy(&pts, &vec![0.0; 202]),
            f64::NEG_INFINITY
        );
    }
}
