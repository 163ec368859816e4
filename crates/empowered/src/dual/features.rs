//! The RBF features at the quadrature nodes, dense or factorised over a grid's
//! coordinates.

use nalgebra::{DMatrix, DVector};

/// The RBF features at the quadrature nodes, in the layout the dual evaluates fastest.
///
/// ```
/// use empowered::dual::NodeFeatures;
/// use empowered::outcome::{BoxRegion, Quadrature, QuadratureConfig, RbfFeatures};
///
/// let region = BoxRegion::new(vec![-1.0, -1.0], vec![1.0, 1.0]).unwrap();
/// let quad = Quadrature::for_region(&region, &QuadratureConfig::default(), 0);
/// let f = RbfFeatures::new(vec![vec![0.0, 0.5], vec![-0.3, 0.1]], vec![0.2, 0.4]).unwrap();
/// let nodes = quad.node_features(&f); // a 64×64 grid factorises
/// assert!(matches!(nodes, NodeFeatures::Grid { .. }));
/// assert_eq!((nodes.k(), nodes.len()), (2, 4096));
/// let dense = quad.feature_matrix_transposed(&f);
/// assert!((nodes.to_dense() - &dense).amax() < 1e-15);
/// let nu = [1.0, -2.0];
/// let fast = nodes.dot_nu(&nu);
/// let slow = dense.tr_mul(&empowered::nalgebra::DVector::from_column_slice(&nu));
/// assert!(fast.iter().zip(slow.iter()).all(|(a, b)| (a - b).abs() < 1e-13));
/// ```
#[derive(Debug, Clone, PartialEq)]
pub enum NodeFeatures {
    /// Gᵀ (k×M): one column of k features per node.
    Dense(DMatrix<f64>),
    /// A 2-D or 3-D tensor grid whose features factorise over the coordinates:
    /// G[m, i] = Π_j F_j[i, t_j] for the node m = Σ_j t_j·Π_{l>j} n_l (the last coordinate
    /// fastest), with `factors[j]` = F_j (k×n_j). The logits G·ν and the expectation
    /// Gᵀp̂ then run as small matrix products on factors that stay in cache, instead of
    /// streaming an M×k matrix.
    Grid {
        /// F_j (k×n_j) per coordinate j, one column per grid value.
        factors: Vec<DMatrix<f64>>,
    },
}

impl NodeFeatures {
    /// A grid from its per-coordinate factors (2 or 3 of them, each k×n_j with the same k).
    pub fn grid(factors: Vec<DMatrix<f64>>) -> Result<Self, crate::Error> {
        let k = factors.first().map_or(0, DMatrix::nrows);
        if !(2..=3).contains(&factors.len()) || factors.iter().any(|f| f.nrows() != k) {
            return Err(crate::Error::InvalidInput(format!(
                "a factorised grid needs 2 or 3 factor matrices with the same number of rows (features), got {:?}",
                factors.iter().map(|f| f.shape()).collect::<Vec<_>>()
            )));
        }
        Ok(NodeFeatures::Grid { factors })
    }

    /// Number of features k.
    pub fn k(&self) -> usize {
        match self {
            NodeFeatures::Dense(gt) => gt.nrows(),
            NodeFeatures::Grid { factors } => factors.first().map_or(0, DMatrix::nrows),
        }
    }

    /// Number of nodes M.
    pub fn len(&self) -> usize {
        match self {
            NodeFeatures::Dense(gt) => gt.ncols(),
            NodeFeatures::Grid { factors } => factors.iter().map(DMatrix::ncols).product(),
        }
    }

    /// Whether there are no nodes.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// On a grid, the nodes of the coarser grid that keeps every s-th value of each
    /// coordinate, with the smallest common s that leaves at most `max` nodes (`None` for
    /// dense nodes).
    pub(super) fn sub_lattice(&self, max: usize) -> Option<Vec<usize>> {
        let NodeFeatures::Grid { factors } = self else {
            return None;
        };
        let sizes: Vec<usize> = factors.iter().map(DMatrix::ncols).collect();
        Some(grid_lattice(&sizes, max))
    }

    /// The dense Gᵀ (k×M), materialised for a grid.
    pub fn to_dense(&self) -> DMatrix<f64> {
        match self {
            NodeFeatures::Dense(gt) => gt.clone(),
            NodeFeatures::Grid { .. } => {
                let (k, m) = (self.k(), self.len());
                let mut gt = DMatrix::zeros(k, m);
                for (i, col) in gt.as_mut_slice().chunks_exact_mut(k.max(1)).enumerate() {
                    self.node_into(i, col);
                }
                gt
            }
        }
    }

    /// The features of node m, written into `out` (length k).
    pub fn node_into(&self, m: usize, out: &mut [f64]) {
        match self {
            NodeFeatures::Dense(gt) => {
                let k = gt.nrows();
                out.copy_from_slice(&gt.as_slice()[m * k..(m + 1) * k]);
            }
            NodeFeatures::Grid { factors } => {
                let k = self.k();
                let d = factors.len();
                let (fs, ft) = (&factors[d - 2], &factors[d - 1]);
                let (ns, nt) = (fs.ncols(), ft.ncols());
                let (a, b) = (col(fs, (m / nt) % ns, k), col(ft, m % nt, k));
                for ((o, x), y) in out.iter_mut().zip(a).zip(b) {
                    *o = x * y;
                }
                if d == 3 {
                    let c = col(&factors[0], m / (ns * nt), k);
                    for (o, x) in out.iter_mut().zip(c) {
                        *o *= x;
                    }
                }
            }
        }
    }

    /// Appends (G_m − mean)·scale to `out`: one node's centred, weighted features for the
    /// Hessian, with the same arithmetic as [`Self::node_into`] but no intermediate buffer
    /// and one division per coordinate split.
    pub(super) fn push_centred(&self, m: usize, mean: &[f64], scale: f64, out: &mut Vec<f64>) {
        match self {
            NodeFeatures::Dense(gt) => {
                let k = gt.nrows();
                let g = &gt.as_slice()[m * k..(m + 1) * k];
                out.extend(g.iter().zip(mean).map(|(x, mu)| (x - mu) * scale));
            }
            NodeFeatures::Grid { factors } => {
                let k = self.k();
                let d = factors.len();
                let (fs, ft) = (&factors[d - 2], &factors[d - 1]);
                let (ns, nt) = (fs.ncols(), ft.ncols());
                let (q, t) = (m / nt, m % nt);
                let (lead, s_idx) = (q / ns, q % ns);
                let (a, b) = (col(fs, s_idx, k), col(ft, t, k));
                if d == 3 {
                    let c = col(&factors[0], lead, k);
                    out.extend(
                        a.iter()
                            .zip(b)
                            .zip(c)
                            .zip(mean)
                            .map(|(((x, y), z), mu)| (x * y * z - mu) * scale),
                    );
                } else {
                    out.extend(
                        a.iter()
                            .zip(b)
                            .zip(mean)
                            .map(|((x, y), mu)| (x * y - mu) * scale),
                    );
                }
            }
        }
    }

    /// G·ν at every node (length M).
    pub fn dot_nu(&self, nu: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; self.len()];
        self.dot_nu_into(nu, &mut out);
        out
    }

    /// G·ν at every node, written into `out` (length M).
    pub(super) fn dot_nu_into(&self, nu: &[f64], out: &mut [f64]) {
        match self {
            NodeFeatures::Dense(gt) => {
                out.copy_from_slice(gt.tr_mul(&DVector::from_column_slice(nu)).as_slice())
            }
            NodeFeatures::Grid { factors } => {
                // The last two coordinates (s, t) form an n_t×n_s block per value of the
                // leading coordinates; L_block = (F_tᵀ·diag(ν ∘ lead))·F_s, column-major, so
                // that L[t, s] sits at s·n_t + t, the nodes' order.
                let d = factors.len();
                let (fs, ft) = (&factors[d - 2], &factors[d - 1]);
                let (ns, nt) = (fs.ncols(), ft.ncols());
                let ft_t = ft.transpose();
                let leads = lead_products(factors);
                let mut scaled = ft_t.clone();
                for (lead, chunk) in leads.iter().zip(out.chunks_exact_mut(nt * ns)) {
                    let src = ft_t.as_slice().chunks_exact(nt);
                    for (((dst, src), v), l) in scaled
                        .as_mut_slice()
                        .chunks_exact_mut(nt)
                        .zip(src)
                        .zip(nu)
                        .zip(lead)
                    {
                        let c = v * l;
                        for (o, x) in dst.iter_mut().zip(src) {
                            *o = c * x;
                        }
                    }
                    let mut block = nalgebra::DMatrixViewMut::from_slice(chunk, nt, ns);
                    block.gemm(1.0, &scaled, fs, 0.0);
                }
            }
        }
    }

    /// E_p\[φ\] = Σ_m p_m G_m over all nodes (length k).
    pub fn expected(&self, p: &[f64]) -> Vec<f64> {
        self.expectation(p, None)
    }

    /// Σ_m p_m G_m over the nodes (length k); for a dense matrix only the nodes with
    /// p_m above `threshold` are visited, if one is given.
    pub(super) fn expectation(&self, p: &[f64], threshold: Option<f64>) -> Vec<f64> {
        match self {
            NodeFeatures::Dense(gt) => {
                let k = gt.nrows();
                let g = gt.as_slice();
                let mut acc = vec![0.0; k];
                for (m, &pm) in p.iter().enumerate().take(gt.ncols()) {
                    if threshold.is_some_and(|t| pm <= t || pm.is_nan()) {
                        continue;
                    }
                    for (a, x) in acc.iter_mut().zip(&g[m * k..(m + 1) * k]) {
                        *a += pm * x;
                    }
                }
                acc
            }
            NodeFeatures::Grid { factors } => {
                // Per block of the leading coordinates: Qᵀ (k×n_s) = F_t·P_block with
                // P_block (n_t×n_s) the column-major view of p, then
                // E[φ_j] += lead_j · Σ_s F_s[j, s]·Qᵀ[j, s].
                let k = self.k();
                let d = factors.len();
                let (fs, ft) = (&factors[d - 2], &factors[d - 1]);
                let (ns, nt) = (fs.ncols(), ft.ncols());
                let mut acc = vec![0.0; k];
                let mut qt = DMatrix::zeros(k, ns);
                let mut row = vec![0.0; k];
                for (b, lead) in lead_products(factors).into_iter().enumerate() {
                    let pm = nalgebra::DMatrixView::from_slice(
                        &p[b * ns * nt..(b + 1) * ns * nt],
                        nt,
                        ns,
                    );
                    qt.gemm(1.0, ft, &pm, 0.0);
                    row.fill(0.0);
                    for (qc, sc) in qt
                        .as_slice()
                        .chunks_exact(k.max(1))
                        .zip(fs.as_slice().chunks_exact(k.max(1)))
                    {
                        for ((r, q), x) in row.iter_mut().zip(qc).zip(sc) {
                            *r += q * x;
                        }
                    }
                    for ((a, r), l) in acc.iter_mut().zip(&row).zip(&lead) {
                        *a += r * l;
                    }
                }
                acc
            }
        }
    }
}

/// The node indices of the coarser grid that keeps every s-th value of each coordinate of
/// a grid with `sizes` values per coordinate (node index Σ_j t_j·Π_{l>j} n_l), with the
/// smallest common s that leaves at most `max` nodes. A common stride per coordinate,
/// not over the flat index: a flat stride aliases (on a 64³ grid a stride of 256 sampled
/// one value of the fastest coordinate).
pub(crate) fn grid_lattice(sizes: &[usize], max: usize) -> Vec<usize> {
    let count = |s: usize| sizes.iter().map(|n| n.div_ceil(s)).product::<usize>();
    let largest = sizes.iter().copied().max().unwrap_or(1).max(1);
    let s = (1..=largest)
        .find(|&s| count(s) <= max.max(1))
        .unwrap_or(largest);
    let mut nodes = vec![0usize];
    for &n in sizes {
        nodes = nodes
            .iter()
            .flat_map(|&base| (0..n).step_by(s).map(move |t| base * n + t))
            .collect();
    }
    nodes
}

/// The share of p̂'s mass that the Hessian's nodes may leave out when they are chosen by
/// mass ([`top_mass_nodes`]): the outcome part of the Hessian, a covariance of features
/// bounded by 1, is then off by about this much, which keeps Newton's steps nearly exact.
pub(crate) const HESSIAN_MISSING_MASS: f64 = 1e-3;

/// The `max` nodes of largest `mass` (ascending index order), when they hold all but
/// [`HESSIAN_MISSING_MASS`] of the total; `None` when there are at most `max` nodes or
/// p̂ is too spread for that.
///
/// A fixed coarser grid estimates the Hessian well where p̂ is spread over the grid, and
/// badly where it has narrowed to a few cells between the coarse grid's nodes: then the
/// solver's steps follow a wrong curvature and Newton's iterations grow from about ten to
/// a hundred or more (measured on the reaching reproduction at β = 100). The nodes that
/// carry the mass give the Hessian almost exactly at the same cost.
pub(crate) fn top_mass_nodes(mass: &[f64], max: usize) -> Option<Vec<usize>> {
    let m = mass.len();
    if max == 0 || m <= max {
        return None;
    }
    let total: f64 = mass.iter().sum();
    if !(total.is_finite() && total > 0.0) {
        return None;
    }
    let mut idx: Vec<usize> = (0..m).collect();
    // Largest first; ties broken by the index, so that the choice is reproducible.
    idx.select_nth_unstable_by(max - 1, |&a, &b| {
        mass[b].total_cmp(&mass[a]).then(a.cmp(&b))
    });
    idx.truncate(max);
    let kept: f64 = idx.iter().map(|&i| mass[i]).sum();
    if kept < (1.0 - HESSIAN_MISSING_MASS) * total {
        return None;
    }
    idx.sort_unstable();
    Some(idx)
}

/// Column t (length k) of a k×n factor matrix.
fn col(f: &DMatrix<f64>, t: usize, k: usize) -> &[f64] {
    &f.as_slice()[t * k..(t + 1) * k]
}

/// A fixed 64-bit mix (splitmix64's finaliser): a uniform-looking, reproducible hash.
pub(super) fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// For the coordinates before the last two, the products Π_j F_j[·, t_j] of every
/// combination of their values, in node order (a single vector of ones on a 2-D grid).
fn lead_products(factors: &[DMatrix<f64>]) -> Vec<Vec<f64>> {
    let k = factors.first().map_or(0, DMatrix::nrows);
    let mut leads = vec![vec![1.0; k]];
    for f in &factors[..factors.len().saturating_sub(2)] {
        let mut next = Vec::with_capacity(leads.len() * f.ncols());
        for lead in &leads {
            for col in f.as_slice().chunks_exact(k.max(1)) {
                next.push(lead.iter().zip(col).map(|(a, b)| a * b).collect());
            }
        }
        leads = next;
    }
    leads
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn top_mass_nodes_hold_the_mass_or_decline() {
        // A peak of 5 nodes in 1,000 holds all but 1e-6 of the mass: those 5 and the
        // largest of the rest, in index order.
        let mut p = vec![1e-9; 1000];
        for (i, v) in [(400, 0.3), (401, 0.2), (402, 0.2), (700, 0.1), (999, 0.2)] {
            p[i] = v;
        }
        p[3] = 2e-9;
        assert_eq!(
            top_mass_nodes(&p, 6),
            Some(vec![3, 400, 401, 402, 700, 999])
        );
        // Spread evenly, 6 of 1,000 nodes hold 0.6 %: declined.
        assert_eq!(top_mass_nodes(&[1.0; 1000], 6), None);
        // Just below the missing-mass bound: declined; within it: kept.
        let mut q = vec![0.0; 10];
        q[0] = 1.0 - 2.0 * HESSIAN_MISSING_MASS;
        q[1] = 2.0 * HESSIAN_MISSING_MASS;
        assert_eq!(top_mass_nodes(&q, 1), None);
        q[0] = 1.0 - 0.5 * HESSIAN_MISSING_MASS;
        q[1] = 0.5 * HESSIAN_MISSING_MASS;
        assert_eq!(top_mass_nodes(&q, 1), Some(vec![0]));
        // Not more nodes than asked for, or no mass: nothing to choose.
        assert_eq!(top_mass_nodes(&[0.5, 0.5], 2), None);
        assert_eq!(top_mass_nodes(&[0.0; 4], 2), None);
        assert_eq!(top_mass_nodes(&[f64::NAN; 4], 2), None);
    }

    #[test]
    fn hessian_subsets_cover_every_coordinate() {
        let grid = |sizes: &[usize]| NodeFeatures::Grid {
            factors: sizes.iter().map(|&n| DMatrix::zeros(2, n)).collect(),
        };
        let g2 = grid(&[64, 64]);
        let sub = g2.sub_lattice(1024).unwrap();
        assert_eq!(sub.len(), 1024);
        assert!(sub.iter().all(|m| (m / 64) % 2 == 0 && (m % 64) % 2 == 0));
        // 64³: every 7th value of each coordinate, 10³ nodes, all 10 values of each.
        let sub = grid(&[64, 64, 64]).sub_lattice(1024).unwrap();
        assert_eq!(sub.len(), 1000);
        let fastest: std::collections::BTreeSet<usize> = sub.iter().map(|m| m % 64).collect();
        assert_eq!(fastest.len(), 10);
        assert!(sub.windows(2).all(|w| w[1] > w[0]) && *sub.last().unwrap() < 64 * 64 * 64);
        assert_eq!(grid(&[5, 7]).sub_lattice(1024).unwrap().len(), 35);
        assert!(NodeFeatures::Dense(DMatrix::zeros(2, 10))
            .sub_lattice(4)
            .is_none());
        // The hash thins evenly: about the asked share of 262,144 indices.
        let keep = (1024.0 / 262_144.0 * u64::MAX as f64) as u64;
        let kept = (0..262_144u64).filter(|&m| splitmix64(m) <= keep).count();
        assert!((900..1150).contains(&kept), "{kept}");
    }
}
