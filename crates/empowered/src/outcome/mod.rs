//! Outcome spaces, RBF features and the quadrature of the outcome integral.
//!
//! The Empowered Skills dual needs two feature matrices: Φ, the features of the N sample
//! outcomes (N×k), and G, the features at the M nodes of a quadrature rule over the
//! outcome region, with log-weights `log_w` (M), so that
//! ∫_O f(φ(o)) do ≈ Σ_m exp(log_w_m) f(G_m). For finite outcomes G is the identity and
//! the "integral" is the sum over categories.

use nalgebra::DMatrix;
use rand::seq::index::sample as sample_indices;
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::error::{check_finite, check_len, short, Error};

mod groups;
mod quadrature;

pub use groups::OutcomeGroups;
pub use quadrature::{
    refined_axis_cap, refined_axis_len, Quadrature, QuadratureConfig, REFINED_NODE_FACTOR,
};

/// The smallest side of an outcome box.
pub const MIN_SIDE: f64 = 1e-100;
/// The largest side of an outcome box.
pub const MAX_SIDE: f64 = 1e100;
/// The largest |coordinate| of an outcome box's corners.
pub const MAX_COORDINATE: f64 = 1e150;
/// The range of RBF widths: their squares stay normal floats.
pub const WIDTH_RANGE: (f64, f64) = (1e-150, 1e150);

/// A bounded, axis-aligned outcome region whose sides lie in
/// [`MIN_SIDE`, `MAX_SIDE`] and whose corners lie within ±[`MAX_COORDINATE`].
///
/// ```
/// use empowered::outcome::BoxRegion;
/// let b = BoxRegion::new(vec![-1.0, 0.0], vec![1.0, 2.0]).unwrap();
/// assert_eq!(b.volume(), 4.0);
/// assert!(BoxRegion::new(vec![1.0], vec![0.0]).is_err());
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "BoxRepr", into = "BoxRepr")]
pub struct BoxRegion {
    lower: Vec<f64>,
    upper: Vec<f64>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct BoxRepr {
    lower: Vec<f64>,
    upper: Vec<f64>,
}

impl TryFrom<BoxRepr> for BoxRegion {
    type Error = Error;
    fn try_from(r: BoxRepr) -> Result<Self, Error> {
        BoxRegion::new(r.lower, r.upper)
    }
}

impl From<BoxRegion> for BoxRepr {
    fn from(b: BoxRegion) -> Self {
        BoxRepr {
            lower: b.lower,
            upper: b.upper,
        }
    }
}

impl BoxRegion {
    /// A box with `lower[i] < upper[i]` for every dimension.
    pub fn new(lower: Vec<f64>, upper: Vec<f64>) -> Result<Self, Error> {
        if lower.is_empty() {
            return Err(Error::InvalidRegion(
                "the outcome box has no dimensions".into(),
            ));
        }
        check_len("outcome box upper corner", lower.len(), upper.len())?;
        check_finite("outcome box lower corner", &lower)?;
        check_finite("outcome box upper corner", &upper)?;
        for (i, (l, u)) in lower.iter().zip(&upper).enumerate() {
            if l.partial_cmp(u) != Some(std::cmp::Ordering::Less) {
                return Err(Error::InvalidRegion(format!(
                    "dimension {i} is empty or inverted: lower {} must be below upper {}",
                    short(*l),
                    short(*u)
                )));
            }
            // Squared distances and widths must stay normal floats: beyond these scales
            // the features underflow to 0/0 or the volume overflows.
            let side = u - l;
            if l.abs().max(u.abs()) > MAX_COORDINATE || !(MIN_SIDE..=MAX_SIDE).contains(&side) {
                return Err(Error::InvalidRegion(format!(
                    "dimension {i} spans [{}, {}]: every side must lie between {} and {} \
                     and every corner within ±{} (rescale the outcomes)",
                    short(*l),
                    short(*u),
                    short(MIN_SIDE),
                    short(MAX_SIDE),
                    short(MAX_COORDINATE)
                )));
            }
        }
        Ok(BoxRegion { lower, upper })
    }

    /// Number of dimensions.
    pub fn dim(&self) -> usize {
        self.lower.len()
    }

    /// Lower corner.
    pub fn lower(&self) -> &[f64] {
        &self.lower
    }

    /// Upper corner.
    pub fn upper(&self) -> &[f64] {
        &self.upper
    }

    /// ln of the box's volume (finite for every valid box, where the volume itself may
    /// overflow or underflow in many dimensions).
    pub fn log_volume(&self) -> f64 {
        self.lower
            .iter()
            .zip(&self.upper)
            .map(|(l, u)| (u - l).ln())
            .sum()
    }

    /// The box's volume.
    pub fn volume(&self) -> f64 {
        self.lower
            .iter()
            .zip(&self.upper)
            .map(|(l, u)| u - l)
            .product()
    }

    /// Clamps `o` into the box; returns whether anything moved.
    pub fn clamp(&self, o: &mut [f64]) -> bool {
        let mut moved = false;
        for ((x, l), u) in o.iter_mut().zip(&self.lower).zip(&self.upper) {
            let c = x.clamp(*l, *u);
            if c != *x {
                moved = true;
                *x = c;
            }
        }
        moved
    }
}

/// Gaussian RBF features φ_i(o) = exp(−‖o − c_i‖² / (2 w_i²)).
///
/// ```
/// use empowered::outcome::RbfFeatures;
/// let f = RbfFeatures::new(vec![vec![0.0, 0.0]], vec![1.0]).unwrap();
/// let mut out = [0.0];
/// f.eval(&[1.0, 0.0], &mut out);
/// assert!((out[0] - (-0.5f64).exp()).abs() < 1e-15);
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RbfFeatures {
    centers: Vec<Vec<f64>>,
    widths: Vec<f64>,
}

impl RbfFeatures {
    /// Features with the given centres and widths (all widths > 0).
    pub fn new(centers: Vec<Vec<f64>>, widths: Vec<f64>) -> Result<Self, Error> {
        if centers.is_empty() {
            return Err(Error::InvalidInput(
                "at least one RBF centre is needed".into(),
            ));
        }
        check_len("RBF widths", centers.len(), widths.len())?;
        let d = centers[0].len();
        for (i, c) in centers.iter().enumerate() {
            check_len(&format!("RBF centre {i}"), d, c.len())?;
            check_finite(&format!("RBF centre {i}"), c)?;
        }
        let (lo, hi) = WIDTH_RANGE;
        if let Some(i) = widths.iter().position(|w| !(lo..=hi).contains(w)) {
            return Err(Error::InvalidInput(format!(
                "RBF width {i} is {}; widths must lie between {} and {}",
                short(widths[i]),
                short(lo),
                short(hi)
            )));
        }
        Ok(RbfFeatures { centers, widths })
    }

    /// The thesis's choice (4.2.2): `k` centres drawn without replacement from the
    /// outcomes, each with width² = median_j ‖o_j − c_i‖², floored at `min_width²`.
    ///
    /// Centres that coincide (collapsed outcomes) are merged, so Φ never has duplicate
    /// columns; the floor keeps widths resolvable by the quadrature grid.
    pub fn from_outcomes<R: Rng + ?Sized>(
        outcomes: &[Vec<f64>],
        k: usize,
        min_width: f64,
        rng: &mut R,
    ) -> Result<Self, Error> {
        if outcomes.is_empty() || k == 0 {
            return Err(Error::InvalidInput(
                "RBF centres need at least one outcome and k ≥ 1".into(),
            ));
        }
        let picked = sample_indices(rng, outcomes.len(), k.min(outcomes.len()));
        let mut centers: Vec<Vec<f64>> = Vec::new();
        // Keep the draw order (it is seeded) but drop exact duplicates.
        for i in picked.iter() {
            let c = &outcomes[i];
            let dup = centers.iter().any(|e| {
                e.iter()
                    .zip(c)
                    .all(|(a, b)| (a - b).abs() <= 1e-12 * (1.0 + a.abs()))
            });
            if !dup {
                centers.push(c.clone());
            }
        }
        let mut d2 = vec![0.0; outcomes.len()];
        let widths = centers
            .iter()
            .map(|c| {
                for (slot, o) in d2.iter_mut().zip(outcomes) {
                    *slot = sq_dist(o, c);
                }
                let med = median(&mut d2);
                med.sqrt().max(min_width)
            })
            .collect();
        RbfFeatures::new(centers, widths)
    }

    /// Number of features k.
    pub fn len(&self) -> usize {
        self.centers.len()
    }

    /// Whether there are no features (never true for a constructed value).
    pub fn is_empty(&self) -> bool {
        self.centers.is_empty()
    }

    /// Outcome dimension.
    pub fn dim(&self) -> usize {
        self.centers[0].len()
    }

    /// The centres.
    pub fn centers(&self) -> &[Vec<f64>] {
        &self.centers
    }

    /// The widths w_i.
    pub fn widths(&self) -> &[f64] {
        &self.widths
    }

    /// Writes φ(o) into `out` (length k).
    pub fn eval(&self, o: &[f64], out: &mut [f64]) {
        for ((slot, c), w) in out.iter_mut().zip(&self.centers).zip(&self.widths) {
            *slot = (-sq_dist(o, c) / (2.0 * w * w)).exp();
        }
    }

    /// The N×k feature matrix of a set of points.
    pub fn matrix(&self, points: &[Vec<f64>]) -> DMatrix<f64> {
        let k = self.len();
        let mut m = DMatrix::zeros(points.len(), k);
        let mut row = vec![0.0; k];
        for (i, p) in points.iter().enumerate() {
            self.eval(p, &mut row);
            for j in 0..k {
                m[(i, j)] = row[j];
            }
        }
        m
    }
}

fn sq_dist(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

/// The median of `xs` (sorted in place; the mean of the middle two for an even count).
pub(crate) fn median(xs: &mut [f64]) -> f64 {
    xs.sort_by(|a, b| a.total_cmp(b));
    let n = xs.len();
    if n % 2 == 1 {
        xs[n / 2]
    } else {
        0.5 * (xs[n / 2 - 1] + xs[n / 2])
    }
}

/// The outcome space an Empowered Skills update works on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OutcomeSpace {
    /// Continuous outcomes in a bounded box, with RBF feature matching.
    Continuous(BoxRegion),
    /// Finite outcomes: `categories` labels 0..categories, one-hot features.
    Finite {
        /// Number of categories.
        categories: usize,
    },
}

impl OutcomeSpace {
    /// The length of one outcome vector (1 for finite outcomes: the category index).
    pub fn outcome_dim(&self) -> usize {
        match self {
            OutcomeSpace::Continuous(b) => b.dim(),
            OutcomeSpace::Finite { .. } => 1,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::stream;
    use approx::assert_relative_eq;

    #[test]
    fn separable_grid_features_match_direct_evaluation() {
        for d in 1..=3 {
            let region = BoxRegion::new(vec![-1.0; d], vec![2.0; d]).unwrap();
            let q = Quadrature::for_region(
                &region,
                &QuadratureConfig {
                    grid_points_per_dim: 7,
                    ..Default::default()
                },
                0,
            );
            let centers: Vec<Vec<f64>> = (0..4).map(|i| vec![0.3 * i as f64 - 0.5; d]).collect();
            let f = RbfFeatures::new(centers, vec![0.4, 0.7, 1.1, 0.2]).unwrap();
            let fast = q.feature_matrix(&f);
            let slow = f.matrix(&q.nodes());
            assert_relative_eq!(fast, slow, epsilon = 1e-14);
        }
    }

    #[test]
    fn grid_integrates_a_gaussian_bump() {
        let region = BoxRegion::new(vec![-5.0, -5.0], vec![5.0, 5.0]).unwrap();
        let q = Quadrature::for_region(&region, &QuadratureConfig::default(), 0);
        let f = RbfFeatures::new(vec![vec![0.5, -0.2]], vec![0.8]).unwrap();
        let g = q.feature_matrix(&f);
        let integral: f64 = g.iter().map(|v| v * q.log_weight.exp()).sum();
        let exact = 2.0 * std::f64::consts::PI * 0.8 * 0.8;
        assert_relative_eq!(integral, exact, max_relative = 1e-4);
    }

    #[test]
    fn sobol_integrates_a_bump_in_4d() {
        let region = BoxRegion::new(vec![-4.0; 4], vec![4.0; 4]).unwrap();
        let q = Quadrature::for_region(&region, &QuadratureConfig::default(), 7);
        let f = RbfFeatures::new(vec![vec![0.0; 4]], vec![1.0]).unwrap();
        let g = q.feature_matrix(&f);
        let integral: f64 = g.iter().map(|v| v * q.log_weight.exp()).sum();
        let exact = (2.0 * std::f64::consts::PI).powi(2);
        assert_relative_eq!(integral, exact, max_relative = 0.02);
    }

    #[test]
    fn centres_from_collapsed_outcomes_are_merged_and_floored() {
        let outcomes = vec![vec![0.1, 0.1]; 30];
        let f = RbfFeatures::from_outcomes(&outcomes, 20, 0.05, &mut stream(0, &[])).unwrap();
        assert_eq!(f.len(), 1);
        assert_eq!(f.widths()[0], 0.05);
    }

    #[test]
    fn median_width_rule() {
        let outcomes = vec![vec![0.0], vec![1.0], vec![3.0]];
        let f = RbfFeatures::from_outcomes(&outcomes, 3, 1e-9, &mut stream(0, &[])).unwrap();
        for (c, w) in f.centers().iter().zip(f.widths()) {
            let mut d2: Vec<f64> = outcomes.iter().map(|o| (o[0] - c[0]).powi(2)).collect();
            d2.sort_by(|a, b| a.total_cmp(b));
            assert_relative_eq!(*w, d2[1].sqrt(), epsilon = 1e-12);
        }
    }
}
