//! The Empowered Skills dual on samples (thesis eq. 3.28): its value, gradient and
//! Hessian in x = (ln η, ν), solved by [`super::solver`].

use nalgebra::{DMatrix, DVector};

use super::features::splitmix64;
use super::{gram_into, SolverOptions, HESSIAN_NODES};
use super::{log_sum_exp, softmax_in_place, softmax_into, solver, DualSolution, NodeFeatures};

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
        nodes: Option<&(Vec<f64>, f64)>,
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
        let owned;
        let (p, lse_b): (&[f64], f64) = match nodes {
            Some((p, lse)) => (p, *lse),
            None => {
                owned = self.node_density(nu);
                (&owned.0, owned.1)
            }
        };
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
        let acc = self.nodes.expectation(p, Some(threshold));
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
                gram_into(&centred, k, subset.len(), &mut cov);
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
        let mut x0 = vec![0.0; k + 1];
        x0[0] = eta0.clamp(opts.eta_min, opts.eta_max).ln();
        x0[1..].copy_from_slice(nu0);
        let objective = PlainObjective {
            dual: self,
            hessian_nodes: opts.hessian_nodes,
        };
        let min = solver::minimise(&objective, x0, &lower, &upper, opts);
        let mut notes = Vec::new();
        if let Some(ev) = &min.stalled {
            // The weights, all the update uses, have converged.
            notes.push(format!(
                "stopped after {} iterations: the weights moved by less than {:.0e} (feature residual {:.1e})",
                min.iterations,
                opts.weight_tolerance,
                ev.residual.amax()
            ));
        }
        let mut x = min.x;
        let bound_hit = x[1..]
            .iter()
            .any(|v| v.abs() >= opts.nu_bound * (1.0 - 1e-9));
        if bound_hit {
            notes.push(format!(
                "|ν| reached its bound {} (exact matching asks for a more concentrated outcome density than the region allows)",
                opts.nu_bound
            ));
        }
        let nu = x[1..].to_vec();
        let c = self.combined(&nu);
        let bounded = solver::bound_kl(
            &c,
            self.epsilon,
            x[0].exp(),
            (min.converged, bound_hit),
            opts,
            "ν",
            &mut notes,
        );
        x[0] = bounded.eta.ln();
        // p̂ depends on ν alone, which the bisection left as the last trial had it.
        let fin = self.eval_with_logits(&x, false, min.cache.as_ref(), opts.hessian_nodes);
        DualSolution {
            eta: bounded.eta,
            nu,
            weights: bounded.weights,
            kl: bounded.kl,
            feature_residual: fin.residual.amax(),
            iterations: min.iterations + bounded.steps,
            status: bounded.status,
            notes,
            value: fin.value,
            history: min.history,
        }
    }
}

/// [`EmpoweredDual`] for the solver: trial points keep p̂ for the next evaluation, and
/// the Hessian is estimated on about `hessian_nodes` nodes.
struct PlainObjective<'d, 'a> {
    dual: &'d EmpoweredDual<'a>,
    hessian_nodes: usize,
}

impl solver::Objective for PlainObjective<'_, '_> {
    type Cache = (Vec<f64>, f64);
    type Eval = DualEval;

    fn trial(&self, x: &[f64]) -> (f64, Self::Cache) {
        self.dual.value_and_logits(x)
    }

    fn evaluate(&self, x: &[f64], cache: Option<&Self::Cache>) -> DualEval {
        self.dual
            .eval_with_logits(x, true, cache, self.hessian_nodes)
    }

    fn converged(&self, ev: &DualEval, held: &[bool], opts: &SolverOptions) -> bool {
        let k = self.dual.k();
        let res_ok = (0..k).all(|j| held[j + 1] || ev.residual[j].abs() <= opts.feature_tolerance);
        let eta_ok =
            held[0] || ev.d_eta.abs() <= opts.joint_kl_tolerance * self.dual.epsilon.max(1.0);
        eta_ok && (res_ok || self.dual.beta == 0.0)
    }
}

impl solver::Evaluation for DualEval {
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
        self.residual.amax()
    }
    fn d_eta(&self) -> f64 {
        self.d_eta
    }
}
