//! The duals of episodic REPS and Empowered Skills, and their solvers.
//!
//! Everything here works on **standardised** rewards r' = (r − max r)/s (s = std r) with
//! β' = β/s, which leaves the weights unchanged and puts η on a fixed scale
//! (ALGORITHM-NOTES §3). The feature multipliers are parametrised as μ = β'·ν.
//!
//! With x = (t = ln η, ν) the Empowered Skills dual (thesis eq. 3.28) on samples is
//!
//! ```text
//! g(η, ν) = η ε + η ln( (1/N) Σ_i exp(a_i) ) + β' ln Σ_m exp(ln w_m − ν·G_m) [+ β' λ/2 ‖ν‖²]
//!   a_i = (r'_i + β' ν·φ_i) / η
//! ```
//!
//! where (G_m, ln w_m) is the quadrature rule over the outcome region (or the identity
//! and zeros for finite outcomes). It is jointly convex in (η, μ). It is minimised by a
//! projected Newton method with an analytic gradient and Hessian, an Armijo line search
//! and box bounds on ln η and ν; afterwards the KL of the normalised weights is checked
//! against ε and, if it is violated, η is re-solved by bisection with ν fixed.

use nalgebra::{DMatrix, DVector};

use crate::algorithm::SolverStatus;

/// Numerically stable ln Σ exp(x_i); −∞ for an empty slice.
pub fn log_sum_exp(xs: &[f64]) -> f64 {
    let m = xs.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    if !m.is_finite() {
        return m;
    }
    m + xs.iter().map(|x| (x - m).exp()).sum::<f64>().ln()
}

/// softmax(x) written into `out`; returns ln Σ exp(x). The exponentials over the
/// quadrature nodes dominate an update: they run in [`crate::vexp`]'s vectorised kernel.
pub(crate) fn softmax_into(xs: &[f64], out: &mut [f64]) -> f64 {
    // Over the common length, as the kernel always did: no panic on a mismatch.
    let n = xs.len().min(out.len());
    out[..n].copy_from_slice(&xs[..n]);
    softmax_in_place(&mut out[..n])
}

/// [`softmax_into`] overwriting its input, which saves a node-sized buffer per evaluation.
pub(crate) fn softmax_in_place(xs: &mut [f64]) -> f64 {
    #[cfg(test)]
    if tests::REFERENCE_KERNELS.with(std::cell::Cell::get) {
        let logits = xs.to_vec();
        return softmax_into_reference(&logits, xs);
    }
    let m = xs.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let s = crate::vexp::exp_shifted_sum(xs, m);
    crate::vexp::scale(xs, 1.0 / s);
    m + s.ln()
}

/// The scalar softmax the vectorised one replaced (libm `exp`, sequential sum), kept as
/// the reference the tests compare against.
#[cfg(test)]
fn softmax_into_reference(xs: &[f64], out: &mut [f64]) -> f64 {
    let m = xs.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let mut s = 0.0;
    for (o, x) in out.iter_mut().zip(xs) {
        *o = (x - m).exp();
        s += *o;
    }
    let inv = 1.0 / s;
    for o in out.iter_mut() {
        *o *= inv;
    }
    m + s.ln()
}

/// KL(w ‖ uniform) = Σ w_i ln(N w_i) of normalised weights.
pub fn kl_to_uniform(w: &[f64]) -> f64 {
    let n = w.len() as f64;
    w.iter()
        .filter(|&&v| v > 0.0)
        .map(|&v| v * (n * v).ln())
        .sum::<f64>()
        .max(0.0)
}

/// Solver options shared by both duals.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolverOptions {
    /// Newton iteration limit.
    pub max_iterations: usize,
    /// Bound on |ν_i| (μ = β'ν in standardised units).
    pub nu_bound: f64,
    /// ℓ2 relaxation λ of the feature matching (0 = exact matching).
    pub l2: f64,
    /// Lower bound on η in standardised units.
    pub eta_min: f64,
    /// Upper bound on η in standardised units.
    pub eta_max: f64,
    /// Tolerance on |∂g/∂η| = |ε − KL|, relative to max(ε, 1).
    pub tolerance: f64,
    /// Tolerance on the feature residual of the free multipliers (features lie in
    /// [0, 1]; the default 1e-5 is far below the sampling noise of a 50-sample batch).
    pub feature_tolerance: f64,
    /// Tolerance on |ε − KL| in the joint (η, ν) solve, relative to max(ε, 1). A KL
    /// above ε is always repaired afterwards by bisection on η.
    pub joint_kl_tolerance: f64,
    /// Opt-in early stop: the joint solve also ends, as converged, when no sample weight
    /// moves by more than this for two iterations. The default 0 disables it, so that the
    /// dual itself is solved to the tolerances above (about a third faster with 1e-6 on
    /// the reaching task, at weight differences up to a tenth of 1/N).
    pub weight_tolerance: f64,
    /// About this many quadrature nodes estimate the outcome part of the Hessian when more
    /// carry probability (default 1024; `usize::MAX` makes it exact). The estimate only
    /// shapes the Newton steps, never the value or gradient, so it changes how fast the
    /// solve converges, not where to.
    pub hessian_nodes: usize,
}

impl Default for SolverOptions {
    fn default() -> Self {
        SolverOptions {
            max_iterations: 100,
            nu_bound: 1e3,
            l2: 0.0,
            eta_min: 1e-8,
            eta_max: 1e8,
            tolerance: 1e-9,
            feature_tolerance: 1e-5,
            joint_kl_tolerance: 1e-6,
            weight_tolerance: 0.0,
            hessian_nodes: HESSIAN_NODES,
        }
    }
}

/// The solution of a dual, in standardised units.
#[derive(Debug, Clone)]
pub struct DualSolution {
    /// η (standardised).
    pub eta: f64,
    /// ν, with μ = β'ν (standardised). Empty for REPS.
    pub nu: Vec<f64>,
    /// Normalised sample weights.
    pub weights: Vec<f64>,
    /// KL(w ‖ uniform).
    pub kl: f64,
    /// ‖Φᵀw − E_p̂\[φ\]‖_∞ (0 for REPS).
    pub feature_residual: f64,
    /// Newton iterations (plus bisection steps, if any).
    pub iterations: usize,
    /// How the solve ended.
    pub status: SolverStatus,
    /// What happened, for the report.
    pub notes: Vec<String>,
    /// The dual value at the solution.
    pub value: f64,
    /// Per Newton iteration: (dual value, max feature residual, |∂g/∂η|, LM trials).
    pub history: Vec<(f64, f64, f64, usize)>,
}

/// The episodic REPS dual g(η) = ηε + η ln((1/N) Σ exp(r'_i/η)).
///
/// Returns (g, ∂g/∂η, ∂²g/∂η²).
pub fn reps_dual(r: &[f64], epsilon: f64, eta: f64) -> (f64, f64, f64) {
    let n = r.len() as f64;
    let a: Vec<f64> = r.iter().map(|v| v / eta).collect();
    let mut w = vec![0.0; a.len()];
    let lse = softmax_into(&a, &mut w);
    let mean_a: f64 = w.iter().zip(&a).map(|(w, a)| w * a).sum();
    let var_a: f64 = w
        .iter()
        .zip(&a)
        .map(|(w, a)| w * (a - mean_a).powi(2))
        .sum();
    let g = eta * epsilon + eta * (lse - n.ln());
    let dg = epsilon + lse - n.ln() - mean_a;
    let d2g = var_a / eta;
    (g, dg, d2g)
}

pub(crate) fn weights_for(c: &[f64], eta: f64) -> Vec<f64> {
    let a: Vec<f64> = c.iter().map(|v| v / eta).collect();
    let mut w = vec![0.0; a.len()];
    softmax_into(&a, &mut w);
    w
}

/// Finds the smallest η in [lo, hi] (log-bisection) with KL(softmax(c/η)) ≤ ε.
///
/// KL(softmax(c/η) ‖ uniform) falls monotonically in η, so this is well defined.
pub(crate) fn bisect_eta(c: &[f64], epsilon: f64, mut lo: f64, mut hi: f64) -> (f64, usize) {
    let mut steps = 0;
    if kl_to_uniform(&weights_for(c, lo)) <= epsilon {
        return (lo, 0);
    }
    while kl_to_uniform(&weights_for(c, hi)) > epsilon && steps < 200 {
        hi *= 10.0;
        steps += 1;
    }
    for _ in 0..200 {
        if hi / lo < 1.0 + 1e-12 {
            break;
        }
        let mid = (lo * hi).sqrt();
        steps += 1;
        if kl_to_uniform(&weights_for(c, mid)) > epsilon {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    (hi, steps)
}

/// Solves the REPS dual in t = ln η by safeguarded Newton, then checks KL ≤ ε and falls
/// back to bisection if the check fails.
pub fn solve_reps(r: &[f64], epsilon: f64, opts: &SolverOptions) -> DualSolution {
    let (lo_t, hi_t) = (opts.eta_min.ln(), opts.eta_max.ln());
    let max_kl = {
        let m = r.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let ties = r
            .iter()
            .filter(|&&v| v >= m - 1e-14 * (1.0 + m.abs()))
            .count();
        (r.len() as f64 / ties as f64).ln()
    };
    let mut notes = Vec::new();
    if max_kl <= epsilon {
        // ∂g/∂η = ε − KL > 0 everywhere: the bound cannot bind and η goes to its floor.
        let eta = opts.eta_min;
        let w = weights_for(r, eta);
        notes.push(format!(
            "the KL bound cannot bind (largest reachable KL {max_kl:.3} ≤ ε): η at its lower bound"
        ));
        let (value, _, _) = reps_dual(r, epsilon, eta);
        return DualSolution {
            eta,
            nu: Vec::new(),
            kl: kl_to_uniform(&w),
            weights: w,
            feature_residual: 0.0,
            iterations: 0,
            status: SolverStatus::BoundHit,
            notes,
            value,
            history: Vec::new(),
        };
    }
    let mut t: f64 = 0.0;
    let mut iterations = 0;
    let mut converged = false;
    for _ in 0..opts.max_iterations {
        iterations += 1;
        let eta = t.exp();
        let (g, dg, d2g) = reps_dual(r, epsilon, eta);
        let gt = eta * dg;
        let gtt = eta * eta * d2g + eta * dg;
        if dg.abs() <= opts.tolerance * epsilon.max(1.0) {
            converged = true;
            break;
        }
        let step = if gtt > 0.0 { -gt / gtt } else { -gt.signum() };
        let step = step.clamp(-2.0, 2.0);
        // Near the optimum the decrease a Newton step predicts, ½·g_t²/g_tt, falls below
        // the rounding of g itself, so Armijo's test compares noise and rejects it: take
        // such a step whole.
        let negligible = gtt > 0.0 && 0.5 * gt * gt / gtt <= 1e-13 * g.abs().max(1e-300);
        let mut s = 1.0;
        let mut moved = false;
        for _ in 0..50 {
            let tn = (t + s * step).clamp(lo_t, hi_t);
            let (gn, _, _) = reps_dual(r, epsilon, tn.exp());
            if gn <= g + 1e-4 * s * step * gt || negligible {
                t = tn;
                moved = true;
                break;
            }
            s *= 0.5;
        }
        if !moved {
            break;
        }
    }
    let mut eta = t.exp();
    let mut w = weights_for(r, eta);
    let mut kl = kl_to_uniform(&w);
    let mut status = if converged {
        SolverStatus::Converged
    } else {
        SolverStatus::MaxIterations
    };
    if kl > epsilon * (1.0 + 1e-9) || !converged {
        let (e, steps) = bisect_eta(r, epsilon, opts.eta_min, eta.max(opts.eta_min) * 2.0);
        if kl > epsilon * (1.0 + 1e-9) {
            // A converged Newton solve ends within its tolerance of KL = ε, on either side;
            // bisection then only polishes it onto the safe side. Otherwise it is a repair.
            if converged {
                notes.push(format!(
                    "η polished by bisection (KL was {kl:.10}, ε = {epsilon})"
                ));
            } else {
                notes.push(format!(
                    "Newton ended with KL {kl:.6} > ε; η re-solved by bisection"
                ));
                status = SolverStatus::Fallback;
            }
            eta = e;
        } else if e < eta {
            // Newton stopped early on the safe side: bisection tightens it.
            eta = e;
        }
        iterations += steps;
        w = weights_for(r, eta);
        kl = kl_to_uniform(&w);
    }
    let (value, _, _) = reps_dual(r, epsilon, eta);
    DualSolution {
        eta,
        nu: Vec::new(),
        weights: w,
        kl,
        feature_residual: 0.0,
        iterations,
        status,
        notes,
        value,
        history: Vec::new(),
    }
}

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
    fn sub_lattice(&self, max: usize) -> Option<Vec<usize>> {
        let NodeFeatures::Grid { factors } = self else {
            return None;
        };
        let sizes: Vec<usize> = factors.iter().map(DMatrix::ncols).collect();
        let count = |s: usize| sizes.iter().map(|n| n.div_ceil(s)).product::<usize>();
        let s = (1..).find(|&s| count(s) <= max.max(1))?;
        let mut nodes = vec![0usize];
        for &n in &sizes {
            nodes = nodes
                .iter()
                .flat_map(|&base| (0..n).step_by(s).map(move |t| base * n + t))
                .collect();
        }
        Some(nodes)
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
    fn push_centred(&self, m: usize, mean: &[f64], scale: f64, out: &mut Vec<f64>) {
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
    fn dot_nu_into(&self, nu: &[f64], out: &mut [f64]) {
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
    fn expectation(&self, p: &[f64], threshold: Option<f64>) -> Vec<f64> {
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

/// Column t (length k) of a k×n factor matrix.
fn col(f: &DMatrix<f64>, t: usize, k: usize) -> &[f64] {
    &f.as_slice()[t * k..(t + 1) * k]
}

/// About this many quadrature nodes estimate the outcome part of the dual's Hessian.
const HESSIAN_NODES: usize = 1024;

/// A fixed 64-bit mix (splitmix64's finaliser): a uniform-looking, reproducible hash.
fn splitmix64(x: u64) -> u64 {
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

/// The Empowered Skills dual on samples: features Φ (N×k) of the sample outcomes, the
/// quadrature rule (node features G for M nodes, ln w: M) and the standardised rewards.
pub struct EmpoweredDual<'a> {
    /// Standardised rewards r'.
    pub r: &'a [f64],
    /// Sample features Φ (N×k).
    pub phi: &'a DMatrix<f64>,
    /// The features at the quadrature nodes (M nodes).
    pub nodes: &'a NodeFeatures,
    /// Quadrature log-weights (M).
    pub log_w: &'a [f64],
    /// β' = β/s.
    pub beta: f64,
    /// KL bound ε.
    pub epsilon: f64,
    /// ℓ2 relaxation λ (0 = exact matching).
    pub l2: f64,
}

/// Value, gradient and (optionally) Hessian of the dual at x = (ln η, ν).
pub struct DualEval {
    /// g(x).
    pub value: f64,
    /// ∇g(x), length k + 1, η-entry first (w.r.t. ln η).
    pub grad: DVector<f64>,
    /// ∇²g(x), if asked for.
    pub hessian: Option<DMatrix<f64>>,
    /// Normalised sample weights.
    pub weights: Vec<f64>,
    /// ∂g/∂η (not ln η).
    pub d_eta: f64,
    /// Φᵀw − E_p̂\[φ\].
    pub residual: DVector<f64>,
}

impl EmpoweredDual<'_> {
    fn k(&self) -> usize {
        self.phi.ncols()
    }

    /// The combined standardised "rewards" c_i = r'_i + β' ν·φ_i.
    fn combined(&self, nu: &[f64]) -> Vec<f64> {
        (0..self.r.len())
            .map(|i| {
                let s: f64 = nu
                    .iter()
                    .enumerate()
                    .map(|(j, v)| self.phi[(i, j)] * v)
                    .sum();
                self.r[i] + self.beta * s
            })
            .collect()
    }

    /// The node logits ln w_m − ν·G_m of the outcome integral.
    fn node_logits(&self, nu: &[f64]) -> Vec<f64> {
        if self.k() == 0 {
            return self.log_w.to_vec();
        }
        let mut b = vec![0.0; self.nodes.len()];
        self.nodes.dot_nu_into(nu, &mut b);
        for (v, lw) in b.iter_mut().zip(self.log_w) {
            *v = lw - *v;
        }
        b
    }

    /// p̂ on the nodes (softmax of the node logits) and its log-normaliser.
    fn node_density(&self, nu: &[f64]) -> (Vec<f64>, f64) {
        let mut p = self.node_logits(nu);
        let lse = softmax_in_place(&mut p);
        (p, lse)
    }

    /// The dual value alone at (ln η, ν), for line searches.
    pub fn value(&self, x: &[f64]) -> f64 {
        self.value_and_logits(x).0
    }

    /// The value and p̂ on the nodes with its log-normaliser, which the next evaluation at
    /// the same point reuses.
    fn value_and_logits(&self, x: &[f64]) -> (f64, (Vec<f64>, f64)) {
        let eta = x[0].exp();
        let nu = &x[1..];
        let n = self.r.len();
        let a: Vec<f64> = self.combined(nu).iter().map(|v| v / eta).collect();
        let (p, lse_b) = self.node_density(nu);
        let nu2: f64 = nu.iter().map(|v| v * v).sum();
        let value = eta * self.epsilon
            + eta * (log_sum_exp(&a) - (n as f64).ln())
            + self.beta * lse_b
            + 0.5 * self.beta * self.l2 * nu2;
        (value, (p, lse_b))
    }

    /// Evaluates the dual at (ln η, ν).
    pub fn eval(&self, x: &[f64], hessian: bool) -> DualEval {
        self.eval_with_logits(x, hessian, None, HESSIAN_NODES)
    }

    fn eval_with_logits(
        &self,
        x: &[f64],
        hessian: bool,
        nodes: Option<(Vec<f64>, f64)>,
        hessian_nodes: usize,
    ) -> DualEval {
        let k = self.k();
        let n = self.r.len();
        let eta = x[0].exp();
        let nu = &x[1..];
        let c = self.combined(nu);
        let a: Vec<f64> = c.iter().map(|v| v / eta).collect();
        let mut w = vec![0.0; n];
        let lse_a = softmax_into(&a, &mut w);
        let mean_a: f64 = w.iter().zip(&a).map(|(w, a)| w * a).sum();
        let nu_v = DVector::from_column_slice(nu);
        let m_nodes = self.nodes.len();
        let (p, lse_b) = nodes.unwrap_or_else(|| self.node_density(nu));
        // Nodes whose probability is below 1e-17 of the largest contribute less than
        // M·1e-17 to any expectation: skip them (p̂ is often very peaked). They are only
        // counted here; the list is built below only where it is used.
        let p_max = p.iter().cloned().fold(0.0, f64::max);
        let threshold = 1e-17 * p_max;
        let n_significant = p.iter().filter(|&&v| v > threshold).count();
        let ln_n = (n as f64).ln();
        let value = eta * self.epsilon
            + eta * (lse_a - ln_n)
            + self.beta * lse_b
            + 0.5 * self.beta * self.l2 * nu_v.norm_squared();
        let d_eta = self.epsilon + lse_a - ln_n - mean_a;
        let wv = DVector::from_column_slice(&w);
        let phi_w = self.phi.transpose() * &wv;
        let acc = self.nodes.expectation(&p, Some(threshold));
        let g_p = DVector::from_vec(acc);
        let residual = &phi_w - &g_p;
        let mut grad = DVector::zeros(k + 1);
        grad[0] = eta * d_eta;
        for j in 0..k {
            grad[j + 1] = self.beta * (residual[j] + self.l2 * nu[j]);
        }
        let hess = hessian.then(|| {
            // Sample part: (1/η) Bᵀ(diag w − wwᵀ)B with B = [−a | β'Φ] in (η, ν), then
            // the chain rule for t = ln η.
            let mut bm = DMatrix::zeros(n, k + 1);
            for i in 0..n {
                let sw = w[i].sqrt();
                bm[(i, 0)] = -(a[i] - mean_a) * sw;
                for j in 0..k {
                    bm[(i, j + 1)] = self.beta * (self.phi[(i, j)] - phi_w[j]) * sw;
                }
            }
            let mut h = (bm.transpose() * &bm) / eta;
            // Outcome part: β' Cov_p̂(φ) (+ β'λ I) in the ν block, with
            // Cov = Σ_m p_m (g_m − ḡ)(g_m − ḡ)ᵀ as one k×S·S×k product (SIMD gemm; the
            // S×k factor is a strided view of the same buffer, not a copy).
            // The Hessian only shapes the steps (value and gradient are exact), so when p̂
            // is spread over many nodes it is estimated from a subset of about 1024 of them,
            // reweighted; the trust region absorbs the difference. On a grid whose nodes all
            // count that is a coarser grid; otherwise the significant nodes are thinned by
            // a fixed hash of their index, not by a stride: a regular stride over the flat
            // index aliases (on a 64³ grid a stride of 256 sampled one value of the fastest
            // coordinate, and the solver no longer converged).
            let gp = g_p.as_slice();
            let significant = |m: &usize| p[*m] > threshold;
            let subset: Vec<usize> = if n_significant <= hessian_nodes {
                (0..m_nodes).filter(significant).collect()
            } else if let (true, Some(lattice)) = (
                n_significant == m_nodes,
                self.nodes.sub_lattice(hessian_nodes),
            ) {
                // p̂ spread over the whole grid: a coarser grid of the same shape.
                lattice
            } else {
                let keep = (hessian_nodes as f64 / n_significant as f64 * u64::MAX as f64) as u64;
                (0..m_nodes)
                    .filter(significant)
                    .filter(|&m| splitmix64(m as u64) <= keep)
                    .collect()
            };
            let sub_mass: f64 = subset.iter().map(|&m| p[m]).sum();
            let scale = if sub_mass > 0.0 { 1.0 / sub_mass } else { 1.0 };
            // Filled node by node without zeroing first (a k×1024 buffer per Hessian).
            let mut centred = Vec::with_capacity(k * subset.len());
            for &m in &subset {
                self.nodes
                    .push_centred(m, gp, (p[m] * scale).sqrt(), &mut centred);
            }
            let mut cov = DMatrix::<f64>::zeros(k, k);
            if !subset.is_empty() && k > 0 {
                let s_len = subset.len();
                let dm = nalgebra::DMatrixView::from_slice(&centred, k, s_len);
                let dt = nalgebra::DMatrixView::from_slice_with_strides(&centred, s_len, k, k, 1);
                cov.gemm(1.0, &dm, &dt, 0.0);
            }
            for i in 0..k {
                for j in 0..k {
                    h[(i + 1, j + 1)] += self.beta * cov[(i, j)];
                }
                h[(i + 1, i + 1)] += self.beta * self.l2;
            }
            // d/dt = η d/dη: scale the η row/column, add the first-order term.
            for j in 0..=k {
                h[(0, j)] *= eta;
                h[(j, 0)] *= eta;
            }
            h[(0, 0)] += eta * d_eta;
            h
        });
        DualEval {
            value,
            grad,
            hessian: hess,
            weights: w,
            d_eta,
            residual,
        }
    }

    /// Minimises the dual by projected Newton from η₀ (e.g. the REPS solution) and ν = 0.
    pub fn solve(&self, eta0: f64, opts: &SolverOptions) -> DualSolution {
        self.solve_from(eta0, &vec![0.0; self.k()], opts)
    }

    /// [`EmpoweredDual::solve`] from (η₀, ν₀), with ν₀ projected onto its bounds: a warm
    /// start, for example from the solution of the same dual on a coarser quadrature.
    ///
    /// # Panics
    ///
    /// If `nu0` does not have one entry per feature.
    pub fn solve_from(&self, eta0: f64, nu0: &[f64], opts: &SolverOptions) -> DualSolution {
        let k = self.k();
        assert_eq!(nu0.len(), k, "solve_from: one starting ν per feature");
        let lower: Vec<f64> = std::iter::once(opts.eta_min.ln())
            .chain(std::iter::repeat_n(-opts.nu_bound, k))
            .collect();
        let upper: Vec<f64> = std::iter::once(opts.eta_max.ln())
            .chain(std::iter::repeat_n(opts.nu_bound, k))
            .collect();
        let project = |x: &mut [f64]| {
            for (i, v) in x.iter_mut().enumerate() {
                *v = v.clamp(lower[i], upper[i]);
            }
        };
        let mut x = vec![0.0; k + 1];
        x[0] = eta0.clamp(opts.eta_min, opts.eta_max).ln();
        x[1..].copy_from_slice(nu0);
        project(&mut x);
        let mut notes = Vec::new();
        let mut iterations = 0;
        let mut converged = false;
        let mut ev = self.eval_with_logits(&x, true, None, opts.hessian_nodes);
        // Levenberg–Marquardt damping with a trust-region style update: RBF features are
        // nearly collinear, so the Hessian has flat directions in which a plain Newton
        // step would jump far out; the damping keeps steps where the model is trusted.
        let mut lambda: Option<f64> = None;
        let mut stalled = 0;
        let mut history = Vec::new();
        for _ in 0..opts.max_iterations {
            iterations += 1;
            // Variables at a bound whose gradient pushes outwards are held fixed.
            let active: Vec<bool> = (0..=k)
                .map(|i| {
                    let at_lo =
                        x[i] <= lower[i] + 1e-12 * (1.0 + lower[i].abs()) && ev.grad[i] > 0.0;
                    let at_hi =
                        x[i] >= upper[i] - 1e-12 * (1.0 + upper[i].abs()) && ev.grad[i] < 0.0;
                    at_lo || at_hi
                })
                .collect();
            let res_ok =
                (0..k).all(|j| active[j + 1] || ev.residual[j].abs() <= opts.feature_tolerance);
            let eta_ok =
                active[0] || ev.d_eta.abs() <= opts.joint_kl_tolerance * self.epsilon.max(1.0);
            if eta_ok && (res_ok || self.beta == 0.0) {
                converged = true;
                break;
            }
            let h = match ev.hessian.take() {
                Some(h) => h,
                None => self
                    .eval_with_logits(&x, true, None, opts.hessian_nodes)
                    .hessian
                    .unwrap_or_else(|| DMatrix::identity(k + 1, k + 1)),
            };
            let mut active = active;
            let scale_all = (0..=k).map(|i| h[(i, i)]).fold(0.0, f64::max).max(1e-300);
            let mut lam = lambda.unwrap_or(1e-3).max(1e-12);
            let mut accepted = false;
            let mut nf;
            let mut trials = 0;
            let mut accepted_logits = None;
            for _ in 0..40 {
                trials += 1;
                // Two-metric projection: a variable sitting on its bound whose step points
                // outwards joins the active set, and the step is recomputed without it.
                let mut solved = None;
                for _ in 0..=k {
                    let free: Vec<usize> = (0..=k).filter(|&i| !active[i]).collect();
                    let n_free = free.len();
                    let mut hd = DMatrix::zeros(n_free, n_free);
                    let mut gf = DVector::zeros(n_free);
                    for (a, &i) in free.iter().enumerate() {
                        gf[a] = ev.grad[i];
                        for (b, &j) in free.iter().enumerate() {
                            hd[(a, b)] = h[(i, j)];
                        }
                        // Marquardt scaling: damp each variable by its own curvature, so
                        // that badly scaled features are treated alike.
                        hd[(a, a)] += lam * (h[(i, i)].max(0.0) + 1e-9 * scale_all);
                    }
                    let Some(ch) = hd.clone().cholesky() else {
                        break;
                    };
                    let step = ch.solve(&(-&gf));
                    let mut grew = false;
                    for (a, &i) in free.iter().enumerate() {
                        let on_lo = x[i] <= lower[i] + 1e-12 * (1.0 + lower[i].abs());
                        let on_hi = x[i] >= upper[i] - 1e-12 * (1.0 + upper[i].abs());
                        if (on_lo && step[a] < 0.0) || (on_hi && step[a] > 0.0) {
                            active[i] = true;
                            grew = true;
                        }
                    }
                    if !grew {
                        solved = Some((free, step, gf, hd));
                        break;
                    }
                }
                let Some((free, step, gf, hd)) = solved else {
                    lam *= 10.0;
                    continue;
                };
                nf = free.len();
                let mut xn = x.clone();
                for (a, &i) in free.iter().enumerate() {
                    xn[i] += step[a];
                }
                project(&mut xn);
                let dx = DVector::from_iterator(nf, free.iter().map(|&i| xn[i] - x[i]));
                let mut hf = hd;
                for (a, &i) in free.iter().enumerate() {
                    hf[(a, a)] -= lam * (h[(i, i)].max(0.0) + 1e-9 * scale_all);
                }
                let predicted = -(gf.dot(&dx) + 0.5 * dx.dot(&(&hf * &dx)));
                let (en_value, en_logits) = self.value_and_logits(&xn);
                let actual = ev.value - en_value;
                let rho = if predicted > 0.0 {
                    actual / predicted
                } else {
                    -1.0
                };
                if en_value.is_finite()
                    && actual >= -1e-14 * ev.value.abs()
                    && (rho > 0.1 || predicted <= 1e-15 * ev.value.abs().max(1e-300))
                {
                    if rho > 0.75 {
                        lam /= 4.0;
                    } else if rho < 0.25 {
                        lam *= 2.0;
                    }
                    let moved = xn
                        .iter()
                        .zip(&x)
                        .any(|(a, b)| (a - b).abs() > 1e-15 * (1.0 + b.abs()));
                    x = xn;
                    accepted_logits = Some(en_logits);
                    accepted = moved;
                    break;
                }
                lam *= 8.0;
            }
            lambda = Some(lam);
            history.push((ev.value, ev.residual.amax(), ev.d_eta.abs(), trials));
            let previous = ev.value;
            let previous_weights = std::mem::take(&mut ev.weights);
            // The accepted trial evaluated p̂ at the new point already: reuse it.
            ev = self.eval_with_logits(&x, true, accepted_logits.take(), opts.hessian_nodes);
            if !accepted {
                break;
            }
            // In the flat directions left at a bound, progress no longer changes what the
            // update uses: stop once the sample weights (mean 1/N) move by less than
            // `weight_tolerance`, or the dual value stalls, for two steps in a row.
            let dw = ev
                .weights
                .iter()
                .zip(&previous_weights)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            if (opts.weight_tolerance > 0.0 && dw <= opts.weight_tolerance)
                || previous - ev.value <= 1e-13 * ev.value.abs().max(1e-3)
            {
                stalled += 1;
                if stalled >= 2 {
                    // The weights, all the update uses, have converged.
                    converged = true;
                    notes.push(format!(
                        "stopped after {iterations} iterations: the weights moved by less than {:.0e} (feature residual {:.1e})",
                        opts.weight_tolerance,
                        ev.residual.amax()
                    ));
                    break;
                }
            } else {
                stalled = 0;
            }
        }
        let bound_hit = x[1..]
            .iter()
            .any(|v| v.abs() >= opts.nu_bound * (1.0 - 1e-9));
        if bound_hit {
            notes.push(format!(
                "|ν| reached its bound {} (exact matching asks for a more concentrated outcome density than the region allows)",
                opts.nu_bound
            ));
        }
        let mut status = if bound_hit {
            SolverStatus::BoundHit
        } else if converged {
            SolverStatus::Converged
        } else {
            SolverStatus::MaxIterations
        };
        let mut eta = x[0].exp();
        let nu = x[1..].to_vec();
        let c = self.combined(&nu);
        let mut w = weights_for(&c, eta);
        let mut kl = kl_to_uniform(&w);
        if kl > self.epsilon * (1.0 + 1e-9) {
            // With ν fixed, KL(w(η)) falls monotonically in η: bisection finds the η on
            // the bound. After a converged solve this only polishes the last digits.
            let (e, steps) = bisect_eta(&c, self.epsilon, opts.eta_min, eta * 2.0);
            if converged || bound_hit {
                notes.push(format!(
                    "η polished by bisection (KL was {kl:.8}, ε = {})",
                    self.epsilon
                ));
            } else {
                notes.push(format!(
                    "the solve stopped early with KL {kl:.6} > ε = {}; η re-solved by bisection with ν fixed",
                    self.epsilon
                ));
                status = SolverStatus::Fallback;
            }
            iterations += steps;
            eta = e;
            w = weights_for(&c, eta);
            kl = kl_to_uniform(&w);
        }
        x[0] = eta.ln();
        let fin = self.eval(&x, false);
        DualSolution {
            eta,
            nu,
            weights: w,
            kl,
            feature_residual: fin.residual.amax(),
            iterations,
            status,
            notes,
            value: fin.value,
            history,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    std::thread_local! {
        /// Makes this thread's softmax use the scalar reference kernel.
        pub(super) static REFERENCE_KERNELS: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
    }

    /// The benchmark's batch: N = 50, d = 30, 2-D (64×64 grid) or 3-D (64³) outcomes.
    fn bench_update(dims: usize, reference: bool) -> crate::UpdateReport {
        use crate::outcome::{BoxRegion, OutcomeSpace};
        let q = crate::Gaussian::isotropic(vec![0.0; 30], 1.0).unwrap();
        let thetas = crate::sample_population(&q, 50, 3, 0);
        let rewards: Vec<f64> = thetas
            .iter()
            .map(|t| -1e4 * t.iter().map(|v| v * v).sum::<f64>())
            .collect();
        let outcomes: Vec<Vec<f64>> = thetas
            .iter()
            .map(|t| (0..dims).map(|j| (t[j] * 0.5).tanh()).collect())
            .collect();
        let space =
            OutcomeSpace::Continuous(BoxRegion::new(vec![-1.0; dims], vec![1.0; dims]).unwrap());
        let cfg = crate::EmpoweredConfig {
            beta: 1e4,
            ..Default::default()
        };
        REFERENCE_KERNELS.with(|r| r.set(reference));
        let up = crate::empowered_update(
            &q,
            &crate::Batch::with_outcomes(&thetas, &rewards, &outcomes),
            &cfg,
            &space,
            0,
        );
        REFERENCE_KERNELS.with(|r| r.set(false));
        up.unwrap().report
    }

    #[test]
    fn vectorised_kernels_leave_the_weights_within_1e9() {
        for dims in [2, 3] {
            let (fast, slow) = (bench_update(dims, false), bench_update(dims, true));
            assert_eq!(fast.solver_status, slow.solver_status, "{dims}-D");
            assert_eq!(fast.weights.len(), 50);
            let worst = fast
                .weights
                .iter()
                .zip(&slow.weights)
                .map(|(a, b)| (a - b).abs() / b.abs().max(1e-300))
                .fold(0.0, f64::max);
            assert!(
                worst <= 1e-9,
                "{dims}-D: weights differ by {worst:e} relative"
            );
        }
    }

    #[test]
    fn vectorised_softmax_matches_the_reference() {
        // Peaked and flat logits over a 64×64 grid's worth of nodes.
        for spread in [1e-3, 1.0, 50.0, 800.0] {
            let xs: Vec<f64> = (0..4099)
                .map(|i| spread * ((i as f64 * 0.7).sin() - 0.3 * (i as f64 * 0.013).cos()))
                .collect();
            let (mut a, mut b) = (vec![0.0; xs.len()], vec![0.0; xs.len()]);
            let (la, lb) = (
                softmax_into(&xs, &mut a),
                softmax_into_reference(&xs, &mut b),
            );
            assert!((la - lb).abs() <= 1e-14 * lb.abs().max(1.0), "{la} {lb}");
            for (x, y) in a.iter().zip(&b) {
                assert!((x - y).abs() <= 1e-14 * y + 1e-300, "{x:e} {y:e}");
            }
        }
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

    #[test]
    fn log_sum_exp_is_stable() {
        assert!((log_sum_exp(&[1000.0, 1000.0]) - (1000.0 + 2f64.ln())).abs() < 1e-12);
        assert_eq!(log_sum_exp(&[]), f64::NEG_INFINITY);
    }

    #[test]
    fn reps_solution_meets_the_bound() {
        let r: Vec<f64> = (0..50).map(|i| -((i * 7 % 13) as f64)).collect();
        let m = r.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let s = 3.0;
        let r: Vec<f64> = r.iter().map(|v| (v - m) / s).collect();
        let sol = solve_reps(&r, 0.5, &SolverOptions::default());
        assert!(sol.kl <= 0.5 * (1.0 + 1e-9), "{}", sol.kl);
        assert!((sol.kl - 0.5).abs() < 1e-6, "{}", sol.kl);
    }
}
