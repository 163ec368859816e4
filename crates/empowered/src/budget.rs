//! Resource budgets: an Empowered Skills update estimates its memory and work from its
//! sizes *before* it allocates, and refuses what exceeds the [`Budget`], so that no input
//! (a huge `categories`, a 4096³ grid, a thousand pinned features) can exhaust memory or
//! run for minutes unasked.
//!
//! The estimates are upper bounds of the dominant terms: every solver iteration is
//! counted, and every matrix the update builds. Sizes that do not fit a `usize` at all
//! are refused by checked arithmetic before any estimate.
//!
//! ```
//! use empowered::budget::{update_cost, Budget};
//! use empowered::{EmpoweredConfig, OutcomeSpace};
//! let cfg = EmpoweredConfig::default();
//! let small = update_cost(&OutcomeSpace::Finite { categories: 10 }, &cfg, 50, 5).unwrap();
//! assert!(Budget::default().check(&small, "categories = 10").is_ok());
//! let huge = update_cost(&OutcomeSpace::Finite { categories: 100_000 }, &cfg, 50, 5).unwrap();
//! let e = Budget::default().check(&huge, "categories = 100000").unwrap_err();
//! assert!(e.to_string().contains("categories = 100000"));
//! ```

use serde::{Deserialize, Serialize};

use crate::empowered::EmpoweredConfig;
use crate::error::{short, Error};
use crate::outcome::OutcomeSpace;

/// Limits on the memory and the work of one computation.
///
/// Defaults: 4 GiB and 2·10¹¹ estimated floating-point operations, which fit a 2-core,
/// 24 GB machine comfortably: there an update estimated at 6.6·10¹⁰ (600 categories)
/// took 6.1 s and one at 3.0·10¹¹ (1,000 categories) 18 s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Budget {
    /// Largest estimated allocation, in bytes.
    pub max_memory_bytes: f64,
    /// Largest estimated number of floating-point operations.
    pub max_work_flops: f64,
}

/// The default memory budget: 4 GiB.
pub const DEFAULT_MAX_MEMORY_BYTES: f64 = 4.0 * 1024.0 * 1024.0 * 1024.0;
/// The default work budget: 2·10¹¹ floating-point operations.
pub const DEFAULT_MAX_WORK_FLOPS: f64 = 2e11;

impl Default for Budget {
    fn default() -> Self {
        Budget {
            max_memory_bytes: DEFAULT_MAX_MEMORY_BYTES,
            max_work_flops: DEFAULT_MAX_WORK_FLOPS,
        }
    }
}

/// Estimated memory and work of a computation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Cost {
    /// Bytes allocated at the peak.
    pub bytes: f64,
    /// Floating-point operations.
    pub flops: f64,
}

impl Cost {
    /// The cost of holding `words` f64 values.
    pub fn words(words: f64) -> Self {
        Cost {
            bytes: 8.0 * words,
            flops: 0.0,
        }
    }
}

impl std::ops::Add for Cost {
    type Output = Cost;
    fn add(self, o: Cost) -> Cost {
        Cost {
            bytes: self.bytes + o.bytes,
            flops: self.flops + o.flops,
        }
    }
}

/// Formats a byte count as B, KiB, MiB, GiB or TiB (three significant digits).
///
/// ```
/// assert_eq!(empowered::budget::format_bytes(4.0 * 1024.0 * 1024.0 * 1024.0), "4.00 GiB");
/// ```
pub fn format_bytes(b: f64) -> String {
    const UNITS: [&str; 5] = ["B", "KiB", "MiB", "GiB", "TiB"];
    let mut v = b;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < UNITS.len() {
        v /= 1024.0;
        u += 1;
    }
    if u == 0 {
        format!("{v:.0} B")
    } else if v >= 1e4 {
        format!("{} {}", short(v), UNITS[u])
    } else {
        format!("{v:.2} {}", UNITS[u])
    }
}

impl Budget {
    /// Checks the limits' own range.
    pub fn validate(&self) -> Result<(), Error> {
        for (name, v) in [
            ("max_memory_bytes", self.max_memory_bytes),
            ("max_work_flops", self.max_work_flops),
        ] {
            if v.is_nan() || v <= 0.0 {
                return Err(Error::param(name, v, "a budget must be a positive number"));
            }
        }
        Ok(())
    }

    /// Refuses `cost` if it exceeds either limit; `what` names the parameter(s) that set
    /// the size, with their values.
    pub fn check(&self, cost: &Cost, what: &str) -> Result<(), Error> {
        if cost.bytes.is_nan() || cost.bytes > self.max_memory_bytes {
            return Err(Error::OverBudget {
                what: what.to_string(),
                estimate: format!(
                    "{} of memory, above the budget of {}",
                    format_bytes(cost.bytes),
                    format_bytes(self.max_memory_bytes)
                ),
                hint:
                    "`--max-memory` on the command line, `Budget::max_memory_bytes` in the library",
            });
        }
        if cost.flops.is_nan() || cost.flops > self.max_work_flops {
            return Err(Error::OverBudget {
                what: what.to_string(),
                estimate: format!(
                    "{} floating-point operations, above the budget of {}",
                    short(cost.flops),
                    short(self.max_work_flops)
                ),
                hint: "`--max-work` on the command line, `Budget::max_work_flops` in the library",
            });
        }
        Ok(())
    }
}

/// The number of quadrature nodes of a continuous space, refused if it overflows.
pub(crate) fn node_count(space: &OutcomeSpace, config: &EmpoweredConfig) -> Result<usize, Error> {
    match space {
        OutcomeSpace::Finite { categories } => Ok(*categories),
        OutcomeSpace::Continuous(b) if b.dim() <= 3 => {
            let n = config.quadrature.grid_points_per_dim;
            n.checked_pow(b.dim() as u32).ok_or_else(|| {
                Error::param(
                    "grid_points_per_dim",
                    n as f64,
                    "the grid's node count overflows",
                )
            })
        }
        OutcomeSpace::Continuous(_) => Ok(config.quadrature.sobol_points),
    }
}

/// The estimated worst-case memory and work of one Empowered Skills update with `n`
/// samples of dimension `d`: the feature matrices Φ (N×k) and the node features, the
/// vectors over the M nodes, the (k+1)² Hessian and its Cholesky factor, all solver
/// iterations, and the weighted fit (N·d², d³).
pub fn update_cost(
    space: &OutcomeSpace,
    config: &EmpoweredConfig,
    n: usize,
    d: usize,
) -> Result<Cost, Error> {
    let m = node_count(space, config)? as f64;
    let (k, node_words) = match space {
        OutcomeSpace::Finite { categories } => {
            let c = *categories as f64;
            // One-hot features on the identity: k = c and a dense c×c Gᵀ.
            (c, c * c)
        }
        OutcomeSpace::Continuous(b) => {
            let k = match &config.features.centers {
                Some(c) => c.len(),
                None => config.features.count.min(n),
            } as f64;
            let dim = b.dim() as f64;
            let words = if (2..=3).contains(&b.dim()) {
                // Per-coordinate factors only.
                dim * config.quadrature.grid_points_per_dim as f64 * k
            } else if b.dim() == 1 {
                m * k
            } else {
                // Sobol points and the dense Gᵀ.
                m * dim + m * k
            };
            (k, words)
        }
    };
    let nf = n as f64;
    let df = d as f64;
    let sub = m.min(1024.0);
    // b, p, the significant-node list and a few more vectors over the nodes.
    let memory = Cost::words(
        nf * k
            + node_words
            + 6.0 * m
            + 4.0 * (k + 1.0).powi(2)
            + nf * (k + 1.0)
            + sub * k
            + nf * df
            + 4.0 * df * df,
    );
    // Per iteration: up to 3 evaluations of G·ν and E_p̂[φ] (2·M·k each), the exponentials
    // over the nodes, the Hessian on the node subset and the Newton solve.
    let per_iteration =
        3.0 * (4.0 * m * k + 30.0 * m + 4.0 * nf * k) + 2.0 * sub * k * k + (k + 1.0).powi(3);
    let iterations = config.max_iterations as f64 + 1.0;
    let fit = nf * df * df + 2.0 * df * df * df;
    let refined = match space {
        OutcomeSpace::Continuous(b) if config.quadrature.refine && b.dim() <= 3 => {
            refined_cost(b.dim(), config, k, nf)
        }
        _ => Cost::default(),
    };
    Ok(memory
        + refined
        + Cost {
            bytes: 0.0,
            flops: iterations * per_iteration + fit,
        })
}

/// The worst case of the re-solve on a refined grid ([`crate::QuadratureConfig::refine`]),
/// which runs while the coarse grid's setup is still held: at most n + the axis cap + 2
/// cells per axis (about 4× the coarse nodes), the Hessian on up to 2^15 nodes, and 3×
/// the iterations.
fn refined_cost(dim: usize, config: &EmpoweredConfig, k: f64, nf: f64) -> Cost {
    use crate::empowered::{refined_axis_cap, REFINED_HESSIAN_NODES, REFINED_ITERATION_FACTOR};
    let n = config.quadrature.grid_points_per_dim;
    let axis = (n + refined_axis_cap(n, dim).max(8) + 2) as f64;
    let m = axis.powi(dim as i32);
    let sub = m.min(REFINED_HESSIAN_NODES as f64);
    let node_words = if dim == 1 {
        m * k
    } else {
        dim as f64 * axis * k
    };
    let per_iteration =
        3.0 * (4.0 * m * k + 30.0 * m + 4.0 * nf * k) + 2.0 * sub * k * k + (k + 1.0).powi(3);
    let iterations = (REFINED_ITERATION_FACTOR * config.max_iterations) as f64 + 1.0;
    Cost::words(node_words + 7.0 * m + sub * k)
        + Cost {
            bytes: 0.0,
            flops: iterations * per_iteration,
        }
}

/// Names the parameters that set the size of an update, for [`Budget::check`].
pub fn describe(space: &OutcomeSpace, config: &EmpoweredConfig, n: usize, d: usize) -> String {
    match space {
        OutcomeSpace::Finite { categories } => {
            format!("categories = {categories} (with {n} samples of dimension {d})")
        }
        OutcomeSpace::Continuous(b) => {
            let k = match &config.features.centers {
                Some(c) => format!("{} pinned features", c.len()),
                None => format!("feature_count = {}", config.features.count),
            };
            let nodes = if b.dim() <= 3 {
                format!(
                    "grid_points_per_dim = {} in {} dimension(s)",
                    config.quadrature.grid_points_per_dim,
                    b.dim()
                )
            } else {
                format!("sobol_points = {}", config.quadrature.sobol_points)
            };
            format!("{nodes} with {k} (and {n} samples of dimension {d})")
        }
    }
}
