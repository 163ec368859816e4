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

/// A configuration whose updates can be costed before they allocate: the configurations
/// of the outcome-matching algorithms ([`crate::EmpoweredConfig`],
/// [`crate::contextual::ContextualEmpoweredConfig`]) implement it beside their fields.
pub trait CostModel {
    /// The estimated worst-case memory and work of one update with `n` samples of
    /// dimension `d` on `space`; sizes that overflow are refused.
    fn update_cost(&self, space: &OutcomeSpace, n: usize, d: usize) -> Result<Cost, Error>;
    /// Names the parameters that set the size of such an update, with their values, for
    /// [`Budget::check`].
    fn describe(&self, space: &OutcomeSpace, n: usize, d: usize) -> String;
}

/// The estimated worst-case memory and work of one update of `config`'s algorithm with
/// `n` samples of dimension `d` ([`CostModel::update_cost`]).
pub fn update_cost<C: CostModel + ?Sized>(
    space: &OutcomeSpace,
    config: &C,
    n: usize,
    d: usize,
) -> Result<Cost, Error> {
    config.update_cost(space, n, d)
}

/// Names the parameters that set the size of an update ([`CostModel::describe`]).
pub fn describe<C: CostModel + ?Sized>(
    space: &OutcomeSpace,
    config: &C,
    n: usize,
    d: usize,
) -> String {
    config.describe(space, n, d)
}

/// The number of nodes of a `points`-per-dimension grid in `dim` dimensions, refused if
/// it overflows.
pub fn grid_nodes(points: usize, dim: usize) -> Result<usize, Error> {
    points.checked_pow(dim as u32).ok_or_else(|| {
        Error::param(
            "grid_points_per_dim",
            points as f64,
            "the grid's node count overflows",
        )
    })
}
