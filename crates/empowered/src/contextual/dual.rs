//! The contextual dual (docs/contextual.md §2) and its solver.
//!
//! In standardised units, with x = (t = ln η, v, ν),
//!
//! ```text
//! g(x) = η ε + η ln( (1/N) Σ_i exp(a_i) ) + (β'/J) Σ_j ln Σ_m exp( ln w_m − Σ_l ν_l κ_lj G_ml )
//! a_i  = ( r'_i − vᵀψ̃_i + β' νᵀΦ_i ) / η
//! ```
//!
//! with centred, scaled value features ψ̃ (N×p), joint sample features Φ (N×k), outcome
//! features at the quadrature nodes G (M×k) and context factors κ (k×J) of the J contexts
//! the outcome integral averages over. Without the outcome term (or with β' = 0) it is the
//! contextual REPS dual.

use std::collections::HashMap;

use nalgebra::{DMatrix, DVector};

use crate::algorithm::SolverStatus;
use crate::dual::{
    log_sum_exp, softmax_in_place, softmax_into, solver, top_mass_nodes, SolverOptions,
    NALGEBRA_SMALL_DIM,
};

/// Bound on |v| in standardised units: far beyond any baseline of standardised rewards,
/// it only keeps a degenerate batch from running off.
const V_BOUND: f64 = 1e6;

/// The outcome-entropy term of the dual.
#[derive(Debug, Clone, Copy)]
pub struct OutcomeTerm<'a> {
    /// Joint features of the samples Φ (N×k).
    pub phi: &'a DMatrix<f64>,
    /// Outcome features at the quadrature nodes G (M×k).
    pub nodes: &'a DMatrix<f64>,
    /// Quadrature log-weights (M).
    pub log_w: &'a [f64],
    /// Context factors κ (k×J), one column per context of the average.
    pub kappa: &'a DMatrix<f64>,
    /// The nodes that estimate the outcome part of the Hessian (`None`: all). The Hessian
    /// only shapes the solver's steps (value and gradient are exact), so a coarser grid
    /// of the same region serves, as in [`crate::dual`].
    pub hessian_nodes: Option<&'a [usize]>,
}

/// The contextual dual on a batch (standardised units).
#[derive(Debug, Clone, Copy)]
pub struct ContextualDual<'a> {
    /// Standardised rewards r'.
    pub r: &'a [f64],
    /// Centred, scaled value features ψ̃ (N×p).
    pub psi: &'a DMatrix<f64>,
    /// The outcome term (None: contextual REPS).
    pub outcome: Option<OutcomeTerm<'a>>,
    /// β' = β/s.
    pub beta: f64,
    /// KL bound ε.
    pub epsilon: f64,
}

/// Value, gradient and optionally Hessian of the contextual dual.
#[derive(Debug, Clone)]
pub struct ContextualEval {
    /// g(x).
    pub value: f64,
    /// ∇g(x) in x = (ln η, v, ν).
    pub grad: DVector<f64>,
    /// ∇²g(x), if asked for.
    pub hessian: Option<DMatrix<f64>>,
    /// Normalised sample weights.
    pub weights: Vec<f64>,
    /// ∂g/∂η = ε − KL.
    pub d_eta: f64,
    /// −∂g/∂v = Σ w_i ψ̃_i, the context-moment residual.
    pub context_residual: DVector<f64>,
    /// Φᵀw − (1/J) Σ_j κ_j ∘ E_{p̂_j}\[G\], the feature-matching residual.
    pub feature_residual: DVector<f64>,
}

/// The conditional outcome densities p̂_j at one ν and Σ_j lse_j, kept from a trial for
/// the full evaluation at the same point. Contexts that repeat share a density: `p` holds
/// one column per distinct context (M×D) and `col[j]` is context j's column.
pub(crate) struct OutcomeSoftmax {
    p: DMatrix<f64>,
    col: Vec<usize>,
    value: f64,
}

impl OutcomeSoftmax {
    /// p̂_j, the density of context j over the M nodes.
    fn of(&self, j: usize) -> &[f64] {
        let m = self.p.nrows();
        let c = self.col[j];
        &self.p.as_slice()[c * m..(c + 1) * m]
    }
}

/// The outcome term at ν: (1/J) Σ_j lse_j, (1/J) Σ_j κ_j ∘ ḡ_j and optionally its Hessian.
struct OutcomeEval {
    value: f64,
    expected: DVector<f64>,
    hessian: Option<DMatrix<f64>>,
}

/// The solution of the contextual dual, in standardised units.
#[derive(Debug, Clone)]
pub struct ContextualSolution {
    /// η.
    pub eta: f64,
    /// The baseline parameters v (for the centred, scaled value features).
    pub v: Vec<f64>,
    /// ν with μ = β'ν (empty without outcome term).
    pub nu: Vec<f64>,
    /// Normalised sample weights.
    pub weights: Vec<f64>,
    /// KL(w ‖ uniform).
    pub kl: f64,
    /// ‖Σ w_i ψ̃_i‖_∞.
    pub context_residual: f64,
    /// ‖feature residual‖_∞ (0 without outcome term).
    pub feature_residual: f64,
    /// Newton iterations plus bisection steps.
    pub iterations: usize,
    /// How the solve ended.
    pub status: SolverStatus,
    /// What happened.
    pub notes: Vec<String>,
    /// Dual value at the solution.
    pub value: f64,
}

impl ContextualDual<'_> {
    /// Number of value features p.
    pub fn p(&self) -> usize {
        self.psi.ncols()
    }

    /// Number of joint features k (0 without outcome term).
    pub fn k(&self) -> usize {
        self.outcome.map_or(0, |o| o.phi.ncols())
    }

    /// Length of x = (ln η, v, ν).
    pub fn len(&self) -> usize {
        1 + self.p() + self.k()
    }

    /// Whether x has only η (no value features, no outcome features).
    pub fn is_empty(&self) -> bool {
        self.len() == 1
    }

    fn combined(&self, v: &[f64], nu: &[f64]) -> Vec<f64> {
        let n = self.r.len();
        let mut c = self.r.to_vec();
        if !v.is_empty() {
            let pv = self.psi * DVector::from_column_slice(v);
            for i in 0..n {
                c[i] -= pv[i];
            }
        }
        if let Some(o) = self.outcome {
            if self.beta != 0.0 {
                let fv = o.phi * DVector::from_column_slice(nu);
                for i in 0..n {
                    c[i] += self.beta * fv[i];
                }
            }
        }
        c
    }

    /// p̂_j = softmax(ln w − G(ν∘κ_j)) for every context j and Σ_j ln Σ_m exp(·).
    ///
    /// Contexts whose ν∘κ_j are equal have the same p̂_j: a batch that rolls each context
    /// out several times repeats columns of κ, and at ν = 0, where every solve starts,
    /// all J columns are one. Each density is computed once, and every sum over j below
    /// runs in the order of j over the shared columns, so the results are the same to the
    /// bit as with one column per context.
    fn outcome_softmax(&self, nu: &[f64]) -> Option<OutcomeSoftmax> {
        let o = self.outcome?;
        let (k, j_count) = (o.kappa.nrows(), o.kappa.ncols());
        let scaled = DMatrix::from_fn(k, j_count, |l, j| o.kappa[(l, j)] * nu[l]);
        let (mut distinct, col) = match first_equal_columns(&scaled) {
            None => ((0..j_count).collect(), (0..j_count).collect()),
            Some(first) => {
                let distinct: Vec<usize> = (0..j_count).filter(|&j| first[j] == j).collect();
                let mut at = vec![0; j_count];
                for (c, &j) in distinct.iter().enumerate() {
                    at[j] = c;
                }
                let col: Vec<usize> = first.iter().map(|&f| at[f]).collect();
                (distinct, col)
            }
        };
        // nalgebra multiplies by a matrix of at most 5 columns with another kernel (one
        // matrix–vector product per column) that sums in another order: where J columns
        // would take `matrixmultiply`'s kernel, copies of the first density, which no
        // context reads, keep every product on it.
        if j_count > NALGEBRA_SMALL_DIM {
            while distinct.len() <= NALGEBRA_SMALL_DIM {
                distinct.push(distinct[0]);
            }
        }
        let (p, lse) = softmax_columns(o, &scaled, &distinct);
        let value = col.iter().map(|&c| lse[c]).sum();
        Some(OutcomeSoftmax { p, col, value })
    }

    /// The outcome term; `moments` asks for E_{p̂_j}\[G\] (the gradient), `hessian` for
    /// the Hessian too (which needs the moments). `softmax` is the one a trial computed
    /// at the same ν, reused bit for bit.
    fn outcome_eval_with(
        &self,
        nu: &[f64],
        moments: bool,
        hessian: bool,
        softmax: Option<&OutcomeSoftmax>,
    ) -> Option<OutcomeEval> {
        let o = self.outcome?;
        let (k, j_count) = (o.kappa.nrows(), o.kappa.ncols());
        let owned;
        let sm = match softmax {
            Some(s) => s,
            None => {
                owned = self.outcome_softmax(nu)?;
                &owned
            }
        };
        let value = sm.value;
        let inv_j = 1.0 / j_count as f64;
        if !moments {
            return Some(OutcomeEval {
                value: value * inv_j,
                expected: DVector::zeros(k),
                hessian: None,
            });
        }
        let gt = o.nodes.transpose(); // k×M, node features contiguous
        let mut e = DMatrix::zeros(k, sm.p.ncols()); // ḡ of each distinct context
        e.gemm(1.0, &gt, &sm.p, 0.0);
        let mut expected = DVector::zeros(k);
        for (j, &c) in sm.col.iter().enumerate() {
            for l in 0..k {
                expected[l] += o.kappa[(l, j)] * e[(l, c)] * inv_j;
            }
        }
        let hessian = hessian.then(|| subset_hessian(o, &gt, sm, &e, inv_j));
        Some(OutcomeEval {
            value: value * inv_j,
            expected,
            hessian,
        })
    }

    /// The dual value at x (for line searches and finite differences).
    pub fn value(&self, x: &[f64]) -> f64 {
        self.value_keeping(x).0
    }

    /// [`ContextualDual::value`] and the outcome densities it computed on the way.
    fn value_keeping(&self, x: &[f64]) -> (f64, Option<OutcomeSoftmax>) {
        let (p, k) = (self.p(), self.k());
        let eta = x[0].exp();
        let (v, nu) = (&x[1..1 + p], &x[1 + p..1 + p + k]);
        let a: Vec<f64> = self.combined(v, nu).iter().map(|c| c / eta).collect();
        let n = self.r.len() as f64;
        let mut value = eta * self.epsilon + eta * (log_sum_exp(&a) - n.ln());
        let softmax = self.outcome_softmax(nu);
        if let (Some(s), Some(o)) = (&softmax, self.outcome) {
            value += self.beta * (s.value * (1.0 / o.kappa.ncols() as f64));
        }
        (value, softmax)
    }

    /// Value, gradient and (optionally) Hessian at x = (ln η, v, ν).
    pub fn eval(&self, x: &[f64], hessian: bool) -> ContextualEval {
        self.eval_reusing(x, hessian, None)
    }

    /// [`ContextualDual::eval`] with the outcome densities of a trial at the same x.
    fn eval_reusing(
        &self,
        x: &[f64],
        hessian: bool,
        softmax: Option<&OutcomeSoftmax>,
    ) -> ContextualEval {
        let (p, k) = (self.p(), self.k());
        let n = self.r.len();
        let eta = x[0].exp();
        let (v, nu) = (&x[1..1 + p], &x[1 + p..1 + p + k]);
        let c = self.combined(v, nu);
        let a: Vec<f64> = c.iter().map(|c| c / eta).collect();
        let mut w = vec![0.0; n];
        let lse = softmax_into(&a, &mut w);
        let ln_n = (n as f64).ln();
        let mean_a: f64 = w.iter().zip(&a).map(|(w, a)| w * a).sum();
        let d_eta = self.epsilon + lse - ln_n - mean_a;
        let wv = DVector::from_column_slice(&w);
        let psi_w = self.psi.tr_mul(&wv);
        let out = self.outcome_eval_with(nu, true, hessian, softmax);
        let mut value = eta * self.epsilon + eta * (lse - ln_n);
        let (phi_w, feature_residual) = match (self.outcome, &out) {
            (Some(o), Some(e)) => {
                value += self.beta * e.value;
                let phi_w = o.phi.tr_mul(&wv);
                let res = &phi_w - &e.expected;
                (phi_w, res)
            }
            _ => (DVector::zeros(0), DVector::zeros(0)),
        };
        let dim = 1 + p + k;
        let mut grad = DVector::zeros(dim);
        grad[0] = eta * d_eta;
        for j in 0..p {
            grad[1 + j] = -psi_w[j];
        }
        for l in 0..k {
            grad[1 + p + l] = self.beta * feature_residual[l];
        }
        let hess = hessian.then(|| {
            // Sample part (1/η) Σ w_i (b_i − b̄)(b_i − b̄)ᵀ, b_i = (−a_i, −ψ̃_i, β'Φ_i).
            let mut b = DMatrix::zeros(n, dim);
            for i in 0..n {
                let sw = w[i].sqrt();
                b[(i, 0)] = -(a[i] - mean_a) * sw;
                for j in 0..p {
                    b[(i, 1 + j)] = -(self.psi[(i, j)] - psi_w[j]) * sw;
                }
                if let Some(o) = self.outcome {
                    for l in 0..k {
                        b[(i, 1 + p + l)] = self.beta * (o.phi[(i, l)] - phi_w[l]) * sw;
                    }
                }
            }
            let mut h = b.tr_mul(&b) / eta;
            if let Some(ho) = out.as_ref().and_then(|e| e.hessian.as_ref()) {
                for l in 0..k {
                    for m in 0..k {
                        h[(1 + p + l, 1 + p + m)] += self.beta * ho[(l, m)];
                    }
                }
            }
            for j in 0..dim {
                h[(0, j)] *= eta;
                h[(j, 0)] *= eta;
            }
            h[(0, 0)] += eta * d_eta;
            h
        });
        ContextualEval {
            value,
            grad,
            hessian: hess,
            weights: w,
            d_eta,
            context_residual: psi_w,
            feature_residual,
        }
    }

    /// Minimises the dual from η₀ (e.g. the REPS solution), v = 0, ν = 0 by a projected
    /// Levenberg–Marquardt-damped Newton method, then checks KL ≤ ε and, if needed,
    /// re-solves η by bisection with (v, ν) fixed.
    pub fn solve(&self, eta0: f64, opts: &SolverOptions) -> ContextualSolution {
        let mut x0 = vec![0.0; self.len()];
        x0[0] = eta0.clamp(opts.eta_min, opts.eta_max).ln();
        self.solve_from(x0, opts)
    }

    /// [`ContextualDual::solve`] from x₀ = (ln η, v, ν) (projected onto the bounds), e.g.
    /// the end of an earlier solve that ran out of iterations.
    pub fn solve_from(&self, x0: Vec<f64>, opts: &SolverOptions) -> ContextualSolution {
        let (p, k) = (self.p(), self.k());
        let dim = 1 + p + k;
        assert_eq!(x0.len(), dim, "x0 must have length 1 + p + k");
        let bound = |i: usize| -> (f64, f64) {
            if i == 0 {
                (opts.eta_min.ln(), opts.eta_max.ln())
            } else if i <= p {
                (-V_BOUND, V_BOUND)
            } else {
                (-opts.nu_bound, opts.nu_bound)
            }
        };
        let (lower, upper): (Vec<f64>, Vec<f64>) = (0..dim).map(bound).unzip();
        let min = solver::minimise(self, x0, &lower, &upper, opts);
        let mut notes = Vec::new();
        if let Some(ev) = &min.stalled {
            notes.push(format!(
                "stopped after {} iterations: the dual value stalled (feature residual {:.1e}, context residual {:.1e})",
                min.iterations,
                ev.feature_residual.amax(),
                ev.context_residual.amax()
            ));
        }
        let mut x = min.x;
        let bound_hit = (1 + p..dim).any(|i| x[i].abs() >= opts.nu_bound * (1.0 - 1e-9));
        if bound_hit {
            notes.push(format!(
                "|ν| reached its bound {} (exact matching asks for more concentrated conditional outcome densities than the region allows)",
                opts.nu_bound
            ));
        }
        let c = self.combined(&x[1..1 + p], &x[1 + p..]);
        let bounded = solver::bound_kl(
            &c,
            self.epsilon,
            x[0].exp(),
            (min.converged, bound_hit),
            opts,
            "(v, ν)",
            &mut notes,
        );
        x[0] = bounded.eta.ln();
        // The outcome densities depend on ν alone, which the bisection left as the last
        // trial had it.
        let fin = self.eval_reusing(&x, false, min.cache.as_ref().and_then(Option::as_ref));
        ContextualSolution {
            eta: bounded.eta,
            v: x[1..1 + p].to_vec(),
            nu: x[1 + p..].to_vec(),
            weights: bounded.weights,
            kl: bounded.kl,
            context_residual: fin.context_residual.amax(),
            feature_residual: if k > 0 {
                fin.feature_residual.amax()
            } else {
                0.0
            },
            iterations: min.iterations + bounded.steps,
            status: bounded.status,
            notes,
            value: fin.value,
        }
    }
}

/// For each column the first column bit-equal to it; `None` when all are distinct.
fn first_equal_columns(kappa: &DMatrix<f64>) -> Option<Vec<usize>> {
    let k = kappa.nrows();
    let mut seen: HashMap<Vec<u64>, usize> = HashMap::new();
    let first: Vec<usize> = kappa
        .as_slice()
        .chunks_exact(k.max(1))
        .take(kappa.ncols())
        .enumerate()
        .map(|(j, col)| {
            *seen
                .entry(col.iter().map(|v| v.to_bits()).collect())
                .or_insert(j)
        })
        .collect();
    (seen.len() < first.len()).then_some(first)
}

/// p̂ (M × |cols|) and lse for the contexts `cols`: logits ln w − G (ν ∘ κ_j), all at once
/// as one M×k·k×|cols| product, then the softmax of each column in place, in the
/// vectorised kernel of the plain dual. `scaled` holds ν ∘ κ_j for every context j.
fn softmax_columns(
    o: OutcomeTerm<'_>,
    scaled: &DMatrix<f64>,
    cols: &[usize],
) -> (DMatrix<f64>, Vec<f64>) {
    let m = o.nodes.nrows();
    let scaled = scaled.select_columns(cols);
    let mut p = DMatrix::zeros(m, cols.len());
    p.gemm(-1.0, o.nodes, &scaled, 0.0);
    let lse = p
        .as_mut_slice()
        .chunks_exact_mut(m.max(1))
        .take(cols.len())
        .map(|col| {
            for (x, lw) in col.iter_mut().zip(o.log_w) {
                *x += lw;
            }
            softmax_in_place(col)
        })
        .collect();
    (p, lse)
}

/// The outcome part of the Hessian, H = (1/J) Σ_j diag(κ_j) C_j diag(κ_j), with C_j the
/// covariance of G about ḡ_j (the full grid's mean) under p̂_j restricted to the Hessian
/// nodes S and renormalised there.
///
/// C_j = E_S[G Gᵀ] − ḡ_j m_jᵀ − m_j ḡ_jᵀ + ḡ_j ḡ_jᵀ with m_j = E_S[G]: the second moments
/// of all J contexts come from one (k(k+1)/2)×S·S×J product of the nodes' feature pairs,
/// instead of J products of centred, weighted copies of the S nodes. The expansion
/// loses digits where p̂_j is narrow (C_j ≪ E[GGᵀ]); the Hessian only shapes the
/// solver's steps (value and gradient are exact), so that costs at most a step.
fn subset_hessian(
    o: OutcomeTerm<'_>,
    gt: &DMatrix<f64>,
    sm: &OutcomeSoftmax,
    e: &DMatrix<f64>,
    inv_j: f64,
) -> DMatrix<f64> {
    let k = o.kappa.nrows();
    let distinct = sm.p.ncols();
    let m = o.nodes.nrows();
    let all: Vec<usize>;
    let top: Option<Vec<usize>>;
    let subset = match o.hessian_nodes {
        Some(s) => {
            // p̂ averaged over the contexts: where it has narrowed onto fewer nodes than
            // the subset has, those nodes give the Hessian almost exactly.
            let mut mean = vec![0.0; m];
            for j in 0..sm.col.len() {
                for (a, v) in mean.iter_mut().zip(sm.of(j)) {
                    *a += v;
                }
            }
            top = top_mass_nodes(&mean, s.len());
            top.as_deref().unwrap_or(s)
        }
        None => {
            all = (0..m).collect();
            &all
        }
    };
    let s_len = subset.len();
    let pairs = k * (k + 1) / 2;
    // Feature pairs G_l·G_l' (l ≤ l') and features G_l of the Hessian nodes, one column
    // per node, from the node-major copy Gᵀ (k×M).
    let mut qt = DMatrix::zeros(pairs + k, s_len);
    for (dst, &i) in qt.as_mut_slice().chunks_exact_mut(pairs + k).zip(subset) {
        let g = &gt.as_slice()[i * k..(i + 1) * k];
        let mut c = 0;
        for (l, &gl) in g.iter().enumerate() {
            for &gl2 in &g[l..] {
                dst[c] = gl * gl2;
                c += 1;
            }
        }
        dst[pairs..].copy_from_slice(g);
    }
    // p̂_j on S, renormalised; a context without mass on S adds nothing.
    let mut ps = DMatrix::zeros(s_len, distinct);
    let mut has_mass = vec![false; distinct];
    for ((dst, pj), has) in ps
        .as_mut_slice()
        .chunks_exact_mut(s_len.max(1))
        .zip(sm.p.as_slice().chunks_exact(m.max(1)))
        .zip(has_mass.iter_mut())
    {
        let mass: f64 = subset.iter().map(|&i| pj[i]).sum();
        if mass.is_nan() || mass <= 0.0 {
            continue;
        }
        *has = true;
        let inv = 1.0 / mass;
        for (d, &i) in dst.iter_mut().zip(subset) {
            *d = pj[i] * inv;
        }
    }
    let mut moments = DMatrix::zeros(pairs + k, distinct);
    moments.gemm(1.0, &qt, &ps, 0.0);
    let mut h = DMatrix::zeros(k, k);
    for (j, &col) in sm.col.iter().enumerate() {
        if !has_mass[col] {
            continue;
        }
        let mut c = 0;
        for l in 0..k {
            let (el, ml) = (e[(l, col)], moments[(pairs + l, col)]);
            for l2 in l..k {
                let (el2, ml2) = (e[(l2, col)], moments[(pairs + l2, col)]);
                let cov = moments[(c, col)] - el * ml2 - ml * el2 + el * el2;
                let v = inv_j * o.kappa[(l, j)] * o.kappa[(l2, j)] * cov;
                h[(l, l2)] += v;
                c += 1;
            }
        }
    }
    for l in 0..k {
        for l2 in 0..l {
            h[(l, l2)] = h[(l2, l)];
        }
    }
    h
}

impl solver::Objective for ContextualDual<'_> {
    type Cache = Option<OutcomeSoftmax>;
    type Eval = ContextualEval;

    fn trial(&self, x: &[f64]) -> (f64, Option<OutcomeSoftmax>) {
        self.value_keeping(x)
    }

    fn evaluate(&self, x: &[f64], cache: Option<&Option<OutcomeSoftmax>>) -> ContextualEval {
        self.eval_reusing(x, true, cache.and_then(Option::as_ref))
    }

    fn converged(&self, ev: &ContextualEval, held: &[bool], opts: &SolverOptions) -> bool {
        let (p, k) = (self.p(), self.k());
        let eta_ok = held[0] || ev.d_eta.abs() <= opts.joint_kl_tolerance * self.epsilon.max(1.0);
        let v_ok =
            (0..p).all(|j| held[1 + j] || ev.context_residual[j].abs() <= opts.feature_tolerance);
        let nu_ok = self.beta == 0.0
            || (0..k)
                .all(|l| held[1 + p + l] || ev.feature_residual[l].abs() <= opts.feature_tolerance);
        eta_ok && v_ok && nu_ok
    }
}

impl solver::Evaluation for ContextualEval {
    fn value(&self) -> f64 {
        self.value
    }
    fn grad(&self) -> &DVector<f64> {
        &self.grad
    }
    fn take_hessian(&mut self) -> Option<DMatrix<f64>> {
        self.hessian.take()
    }
    fn weights(&self) -> &[f64] {
        &self.weights
    }
    fn residual(&self) -> f64 {
        self.feature_residual
            .amax()
            .max(self.context_residual.amax())
    }
    fn d_eta(&self) -> f64 {
        self.d_eta
    }
}

#[cfg(test)]
mod tests;
