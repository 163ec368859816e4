//! The quadrature of the outcome integral: midpoint tensor grids (d ≤ 3), scrambled
//! Sobol points above, and grids refined around the outcomes.

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use super::{BoxRegion, RbfFeatures};
use crate::dual::NodeFeatures;
use crate::error::Error;

/// ln(volume / M), through the logs of the sides when the volume itself over- or
/// underflows (many dimensions, extreme boxes).
fn log_weight(region: &BoxRegion, m: usize) -> f64 {
    let w = region.volume() / m as f64;
    if w.is_normal() {
        w.ln()
    } else {
        region.log_volume() - (m as f64).ln()
    }
}

/// A refined grid ([`Quadrature::refined_around`]) has at most about this many times the
/// coarse grid's nodes: each of its d axes gets at most n·(4^(1/d) − 1) fine cells (n =
/// the coarse points per dimension).
pub const REFINED_NODE_FACTOR: f64 = 4.0;

/// The most fine cells one axis of a refined d-dimensional grid gets.
pub fn refined_axis_cap(n: usize, dim: usize) -> usize {
    ((REFINED_NODE_FACTOR.powf(1.0 / dim as f64) - 1.0) * n as f64).floor() as usize
}

/// The most cells one axis of a grid of `n` points per dimension has after
/// [`Quadrature::refined_around`]: the coarse cells, the fine ones and the two cut cells.
pub fn refined_axis_len(n: usize, dim: usize) -> usize {
    n + refined_axis_cap(n, dim).max(8) + 2
}

/// How the outcome integral is computed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct QuadratureConfig {
    /// Midpoint-grid resolution per dimension, used for d ≤ 3 (default 64).
    pub grid_points_per_dim: usize,
    /// Number of scrambled Sobol points for d > 3 (default 8192).
    pub sobol_points: usize,
    /// Whether an update whose dual does not converge on the grid is solved again on a
    /// grid refined around the outcomes ([`Quadrature::refined`]; default true).
    ///
    /// When the reweighted outcomes spread over less than a grid cell, exact matching asks
    /// for a density narrower than the grid can hold: the discretised problem is
    /// infeasible although the continuous one is not, and its dual runs to the ν bound.
    pub refine: bool,
}

impl Default for QuadratureConfig {
    fn default() -> Self {
        QuadratureConfig {
            grid_points_per_dim: 64,
            sobol_points: 8192,
            refine: true,
        }
    }
}

impl QuadratureConfig {
    /// Checks the resolution.
    pub fn validate(&self) -> Result<(), Error> {
        if self.grid_points_per_dim < 2 || self.grid_points_per_dim > 4096 {
            return Err(Error::param(
                "grid_points_per_dim",
                self.grid_points_per_dim as f64,
                "must be between 2 and 4096",
            ));
        }
        if self.sobol_points < 16 || self.sobol_points > u32::MAX as usize {
            return Err(Error::param(
                "sobol_points",
                self.sobol_points as f64,
                "must be between 16 and 2^32 − 1",
            ));
        }
        Ok(())
    }
}

/// Quadrature nodes with equal weights over a box.
///
/// A grid keeps only its per-dimension coordinates: the node features factorise over
/// them ([`Quadrature::node_features`]), so the M nodes are materialised only on request
/// ([`Quadrature::nodes`]).
#[derive(Debug, Clone)]
pub struct Quadrature {
    /// ln(volume / M): the log-weight of every node of a uniform grid or point set, the
    /// mean over the nodes of a refined grid (whose weights are
    /// [`Quadrature::node_log_weights`]).
    pub log_weight: f64,
    /// The smallest cell size per dimension for grids (the finest length scale it
    /// resolves).
    pub resolution: Vec<f64>,
    rule: Rule,
}

#[derive(Debug, Clone)]
enum Rule {
    /// Midpoint tensor grid: the cell midpoints of each dimension and the logs of their
    /// cell widths; node index Σ_j t_j·Π_{l>j} n_l, the last dimension fastest.
    Grid {
        axes: Vec<Vec<f64>>,
        log_widths: Vec<Vec<f64>>,
    },
    /// Explicit points (scrambled Sobol).
    Points(Vec<Vec<f64>>),
}

impl Quadrature {
    /// The midpoint tensor grid for d ≤ 3, scrambled Sobol points above.
    pub fn for_region(region: &BoxRegion, config: &QuadratureConfig, seed: u32) -> Self {
        let d = region.dim();
        let sides: Vec<f64> = (0..d).map(|i| region.upper[i] - region.lower[i]).collect();
        if d <= 3 {
            let n = config.grid_points_per_dim;
            let m = n.pow(d as u32);
            let axes = (0..d)
                .map(|j| {
                    (0..n)
                        .map(|t| region.lower[j] + (t as f64 + 0.5) * sides[j] / n as f64)
                        .collect()
                })
                .collect();
            let log_widths = sides.iter().map(|s| vec![(s / n as f64).ln(); n]).collect();
            Quadrature {
                log_weight: log_weight(region, m),
                resolution: sides.iter().map(|s| s / n as f64).collect(),
                rule: Rule::Grid { axes, log_widths },
            }
        } else {
            let m = config.sobol_points;
            let nodes: Vec<Vec<f64>> = (0..m as u32)
                .map(|i| {
                    (0..d)
                        .map(|j| {
                            let u = sobol_burley::sample(i, j as u32, seed) as f64;
                            region.lower[j] + u * sides[j]
                        })
                        .collect()
                })
                .collect();
            let log_weight = log_weight(region, m);
            let h = (region.volume() / m as f64).powf(1.0 / d as f64);
            let h = if h.is_normal() {
                h
            } else {
                (log_weight / d as f64).exp()
            };
            Quadrature {
                log_weight,
                resolution: vec![h; d],
                rule: Rule::Points(nodes),
            }
        }
    }

    /// Number of nodes M.
    pub fn len(&self) -> usize {
        match &self.rule {
            Rule::Grid { axes, .. } => axes.iter().map(Vec::len).product(),
            Rule::Points(p) => p.len(),
        }
    }

    /// Whether the rule has no nodes.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The nodes, one outcome-space point each (materialised for a grid).
    pub fn nodes(&self) -> Vec<Vec<f64>> {
        match &self.rule {
            Rule::Grid { axes, .. } => (0..self.len())
                .map(|idx| {
                    let mut rem = idx;
                    let mut p = vec![0.0; axes.len()];
                    for j in (0..axes.len()).rev() {
                        let n = axes[j].len();
                        p[j] = axes[j][rem % n];
                        rem /= n;
                    }
                    p
                })
                .collect(),
            Rule::Points(p) => p.clone(),
        }
    }

    /// The log-weight of every node, in node order (all equal to
    /// [`Quadrature::log_weight`] unless the grid was [refined](Quadrature::refined)).
    pub fn node_log_weights(&self) -> Vec<f64> {
        match &self.rule {
            Rule::Grid { log_widths, .. } => {
                let mut out = vec![0.0];
                for lw in log_widths {
                    out = out
                        .iter()
                        .flat_map(|base| lw.iter().map(move |l| base + l))
                        .collect();
                }
                out
            }
            Rule::Points(p) => vec![self.log_weight; p.len()],
        }
    }

    /// The cells per axis of a grid, in node order (`None` for a point set).
    pub fn grid_shape(&self) -> Option<Vec<usize>> {
        match &self.rule {
            Rule::Grid { axes, .. } => Some(axes.iter().map(Vec::len).collect()),
            Rule::Points(_) => None,
        }
    }

    /// The grid refined around weighted outcomes, for a dual re-solve when the outcomes
    /// spread over a fraction of a cell (`None` for a point set or no outcomes).
    ///
    /// Along each dimension j, the range where the reweighted outcomes lie (their weighted
    /// mean ± 4 weighted standard deviations, within their range) is split
    /// ([`Quadrature::refined`]) into cells of at most a quarter of that standard deviation
    /// and an eighth of a coarse cell, between 8 and [`refined_axis_cap`] of them, with
    /// `n` the coarse grid's points per dimension.
    ///
    /// ```
    /// use empowered::outcome::{BoxRegion, Quadrature, QuadratureConfig};
    /// let region = BoxRegion::new(vec![0.0, 0.0], vec![1.0, 1.0]).unwrap();
    /// let q = Quadrature::for_region(&region, &QuadratureConfig::default(), 0);
    /// let outcomes = vec![vec![0.5, 0.5], vec![0.5001, 0.5], vec![0.5, 0.5002]];
    /// let r = q.refined_around(&outcomes, &[0.4, 0.3, 0.3], 64).unwrap();
    /// assert!(r.len() > q.len() && r.len() <= 4 * q.len());
    /// assert!(r.resolution[0] < 1e-3 * q.resolution[0]);
    /// ```
    pub fn refined_around(
        &self,
        outcomes: &[Vec<f64>],
        weights: &[f64],
        n: usize,
    ) -> Option<Quadrature> {
        let dim = self.grid_shape()?.len();
        if outcomes.is_empty() || outcomes.len() != weights.len() {
            return None;
        }
        let mut intervals = Vec::with_capacity(dim);
        let mut fine = Vec::with_capacity(dim);
        for j in 0..dim {
            let (lo, hi) = outcomes
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), o| {
                    (a.min(o[j]), b.max(o[j]))
                });
            let mean: f64 = outcomes.iter().zip(weights).map(|(o, w)| w * o[j]).sum();
            let sd = outcomes
                .iter()
                .zip(weights)
                .map(|(o, w)| w * (o[j] - mean).powi(2))
                .sum::<f64>()
                .sqrt();
            let (lo, hi) = (lo.max(mean - 4.0 * sd), hi.min(mean + 4.0 * sd));
            let target = (0.25 * sd).min(self.resolution[j] / 8.0);
            let want = if target > 0.0 {
                ((hi - lo) / target).ceil()
            } else {
                8.0
            };
            let cap = refined_axis_cap(n, dim).max(8) as f64;
            fine.push(want.clamp(8.0, cap) as usize);
            intervals.push((lo, hi));
        }
        self.refined(&intervals, &fine)
    }

    /// The grid with `[lo_j, hi_j]` (clipped to the region) split into `fine[j]` equal
    /// cells along each dimension j; the cells it cuts keep their parts outside it as one
    /// cell each. `None` for a point set, or when a size does not match. The result is
    /// again a midpoint rule on a partition of the region, so it integrates the same
    /// function, finely where the outcomes are.
    ///
    /// ```
    /// use empowered::outcome::{BoxRegion, Quadrature, QuadratureConfig};
    /// let region = BoxRegion::new(vec![0.0, 0.0], vec![1.0, 1.0]).unwrap();
    /// let q = Quadrature::for_region(&region, &QuadratureConfig { grid_points_per_dim: 4, ..Default::default() }, 0);
    /// // [0.3, 0.4] becomes 10 cells; the cell [0.25, 0.5) it cuts keeps [0.25, 0.3)
    /// // and (0.4, 0.5) as one cell each, so every axis has 3 + 2 + 10 cells.
    /// let r = q.refined(&[(0.3, 0.4), (0.3, 0.4)], &[10, 10]).unwrap();
    /// assert_eq!(r.len(), 15 * 15);
    /// let total: f64 = r.node_log_weights().iter().map(|l| l.exp()).sum();
    /// assert!((total - 1.0).abs() < 1e-12);
    /// assert!((r.resolution[0] - 0.01).abs() < 1e-15);
    /// ```
    pub fn refined(&self, intervals: &[(f64, f64)], fine: &[usize]) -> Option<Quadrature> {
        let Rule::Grid { axes, log_widths } = &self.rule else {
            return None;
        };
        if intervals.len() != axes.len() || fine.len() != axes.len() || fine.contains(&0) {
            return None;
        }
        let (mut new_axes, mut new_widths, mut resolution) = (vec![], vec![], vec![]);
        for ((axis, lw), (&(lo, hi), &n_fine)) in
            axes.iter().zip(log_widths).zip(intervals.iter().zip(fine))
        {
            let cells: Vec<(f64, f64)> = axis
                .iter()
                .zip(lw)
                .map(|(x, l)| {
                    let w = l.exp();
                    (x - 0.5 * w, x + 0.5 * w)
                })
                .collect();
            let hit: Vec<usize> = (0..cells.len())
                .filter(|&t| cells[t].1 >= lo && cells[t].0 <= hi)
                .collect();
            let (ax, ws) = match (hit.first(), hit.last()) {
                (Some(&a), Some(&b)) => {
                    let (start, end) = (cells[a].0, cells[b].1);
                    let (lo, hi) = (lo.max(start), hi.min(end));
                    let mut ax: Vec<f64> = axis[..a].to_vec();
                    let mut ws: Vec<f64> = lw[..a].to_vec();
                    let mut piece = |x0: f64, x1: f64, n: usize| {
                        let h = (x1 - x0) / n as f64;
                        if h > 0.0 {
                            ax.extend((0..n).map(|t| x0 + (t as f64 + 0.5) * h));
                            ws.extend(std::iter::repeat_n(h.ln(), n));
                        }
                    };
                    piece(start, lo, 1);
                    piece(lo, hi, n_fine);
                    piece(hi, end, 1);
                    ax.extend_from_slice(&axis[b + 1..]);
                    ws.extend_from_slice(&lw[b + 1..]);
                    (ax, ws)
                }
                _ => (axis.clone(), lw.clone()),
            };
            resolution.push(ws.iter().cloned().fold(f64::INFINITY, f64::min).exp());
            new_axes.push(ax);
            new_widths.push(ws);
        }
        let m: usize = new_axes.iter().map(Vec::len).product();
        let rule = Rule::Grid {
            axes: new_axes,
            log_widths: new_widths,
        };
        let mut q = Quadrature {
            log_weight: 0.0,
            resolution,
            rule,
        };
        q.log_weight = q.node_log_weights().iter().sum::<f64>() / m as f64;
        Some(q)
    }

    /// The M×k feature matrix at the nodes. On a tensor grid Gaussian RBFs factorise
    /// over dimensions, so it costs M·k·d multiplications and only n·k·d exponentials.
    pub fn feature_matrix(&self, f: &RbfFeatures) -> DMatrix<f64> {
        self.feature_matrix_transposed(f).transpose()
    }

    /// The node features in the layout [`crate::dual::EmpoweredDual`] evaluates fastest:
    /// the per-coordinate factors on a 2-D or 3-D grid, the dense Gᵀ otherwise.
    ///
    /// # Panics
    ///
    /// If the features' dimension is not the region's.
    pub fn node_features(&self, f: &RbfFeatures) -> NodeFeatures {
        match &self.rule {
            Rule::Grid { axes, .. } if (2..=3).contains(&f.dim()) => {
                let k = f.len();
                let factors = self
                    .grid_factors(f, axes)
                    .into_iter()
                    .zip(axes)
                    .map(|(v, axis)| DMatrix::from_vec(k, axis.len(), v))
                    .collect();
                NodeFeatures::Grid { factors }
            }
            _ => NodeFeatures::Dense(self.feature_matrix_transposed(f)),
        }
    }

    /// Per grid coordinate j, the k×n factor matrix (column-major, one column per grid
    /// value t): `exp(−(x_t^j − c_ij)²/(2w_i²))`.
    fn grid_factors(&self, f: &RbfFeatures, axes: &[Vec<f64>]) -> Vec<Vec<f64>> {
        let k = f.len();
        axes.iter()
            .enumerate()
            .map(|(j, axis)| {
                let n = axis.len();
                let mut v = vec![0.0; n * k];
                for (t, &x) in axis.iter().enumerate() {
                    for i in 0..k {
                        let dx = x - f.centers[i][j];
                        v[t * k + i] = (-dx * dx / (2.0 * f.widths[i] * f.widths[i])).exp();
                    }
                }
                v
            })
            .collect()
    }

    /// The transposed k×M feature matrix (one column per node).
    ///
    /// # Panics
    ///
    /// If the features' dimension is not the region's.
    pub fn feature_matrix_transposed(&self, f: &RbfFeatures) -> DMatrix<f64> {
        let k = f.len();
        let m = self.len();
        match &self.rule {
            Rule::Grid { axes, .. } => {
                let d = f.dim();
                let factors = self.grid_factors(f, axes);
                let mut g = DMatrix::zeros(k, m);
                let data = g.as_mut_slice();
                for (idx, col) in data.chunks_exact_mut(k).enumerate() {
                    let mut rem = idx;
                    let mut coords = [0usize; 3];
                    for j in (0..d).rev() {
                        coords[j] = rem % axes[j].len();
                        rem /= axes[j].len();
                    }
                    col.copy_from_slice(&factors[0][coords[0] * k..(coords[0] + 1) * k]);
                    for (j, fj) in factors.iter().enumerate().skip(1) {
                        for (v, x) in col.iter_mut().zip(&fj[coords[j] * k..(coords[j] + 1) * k]) {
                            *v *= x;
                        }
                    }
                }
                g
            }
            Rule::Points(p) => f.matrix(p).transpose(),
        }
    }
}
