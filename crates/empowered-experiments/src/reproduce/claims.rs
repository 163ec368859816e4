//! Claim functions shared by the reproductions: trends judged against standard errors,
//! the dual's convergence, and the solver notes of the tables.

use super::claim::Claim;
use crate::experiment::{SettingSummary, Stat};

/// How many standard errors (of the means over trials) separate a real trend from noise
/// in the checks "rises with β". With 5 trials the means of neighbouring settings can
/// swap by chance (see `docs/reproductions/table-tennis.md`, "Trend checks").
pub const TREND_SIGNIFICANCE: f64 = 2.0;

/// The share of converged dual solves that the fidelity claim asks of every setting.
pub const CONVERGED_SHARE: f64 = 0.9;

/// A rising trend in (mean, standard error) pairs, in the order of rising β: no step down
/// beyond [`TREND_SIGNIFICANCE`] combined standard errors, and the last above the first
/// by more than that.
///
/// ```
/// use empowered_experiments::reproduce::claims::rises;
/// assert!(rises(&[(0.22, 0.0), (0.231, 0.006), (0.229, 0.006), (0.39, 0.02)]));
/// assert!(!rises(&[(0.22, 0.0), (0.222, 0.005), (0.225, 0.005)]));
/// ```
pub fn rises(points: &[(f64, f64)]) -> bool {
    let tol = |a: (f64, f64), b: (f64, f64)| TREND_SIGNIFICANCE * a.1.hypot(b.1);
    let (Some(&first), Some(&last)) = (points.first(), points.last()) else {
        return false;
    };
    points.len() >= 2
        && points.iter().all(|p| p.0.is_finite() && p.1.is_finite())
        && points
            .windows(2)
            .all(|w| w[1].0 >= w[0].0 - tol(w[0], w[1]))
        && last.0 - first.0 > tol(first, last)
}

/// `mean ± se → mean ± se → …`.
pub fn list_se(points: &[(f64, f64)], digits: usize) -> String {
    points
        .iter()
        .map(|(m, se)| format!("{m:.digits$} ± {se:.digits$}"))
        .collect::<Vec<_>>()
        .join(" → ")
}

/// (mean, standard error of the mean) of a statistic over `trials` trials.
pub fn with_se(s: Stat, trials: usize) -> (f64, f64) {
    (s.mean, s.std / ((trials.max(2) - 1) as f64).sqrt())
}

/// Adds `points` to a claim's numbers as `<name>[i]` (mean) and `<name>[i].se`.
pub fn with_points(mut c: Claim, name: &str, points: &[(f64, f64)]) -> Claim {
    for (i, (m, se)) in points.iter().enumerate() {
        c = c
            .number(format!("{name}[{i}]"), *m)
            .number(format!("{name}[{i}].se"), *se);
    }
    c
}

/// The claim that the dual of every setting with a dual ended converged in at least
/// [`CONVERGED_SHARE`] of the updates, with the lowest share. `labelled` gives each
/// setting's label and (label, converged share, updates).
pub fn converged_claim(id: &str, settings: &[(String, f64, usize)]) -> Claim {
    let statement = format!(
        "the dual converged (not at a bound, not repaired, not at the iteration limit) in ≥ {:.0} % of every setting's updates",
        100.0 * CONVERGED_SHARE
    );
    let with_dual: Vec<&(String, f64, usize)> =
        settings.iter().filter(|(_, _, n)| *n > 0).collect();
    let Some(lowest) = with_dual.iter().min_by(|a, b| a.1.total_cmp(&b.1)) else {
        return Claim::unchecked(id, statement, "no setting has a dual");
    };
    let mut c = Claim::new(id, statement)
        .ours(format!("lowest: {} {:.1} %", lowest.0, 100.0 * lowest.1))
        .holds(with_dual.iter().all(|s| s.1 >= CONVERGED_SHARE));
    for (label, share, _) in &with_dual {
        c = c.number(label.clone(), *share);
    }
    c
}

/// [`converged_claim`] over the settings of a plain experiment (those whose updates
/// report a dual, i.e. not CMA-ES).
pub fn converged_claim_of(id: &str, summaries: &[SettingSummary]) -> Claim {
    let settings: Vec<(String, f64, usize)> = summaries
        .iter()
        .map(|s| {
            let with_dual = s
                .solver_statuses
                .keys()
                .any(|k| *k != empowered::SolverStatus::NotApplicable);
            let n = if with_dual {
                s.solver_statuses.values().sum()
            } else {
                0
            };
            (s.label.clone(), s.converged_fraction(), n)
        })
        .collect();
    converged_claim(id, &settings)
}

/// One line per setting: how its updates' dual solves ended, and how often the
/// covariance floor acted, for the tables' notes.
pub fn solver_notes(summaries: &[SettingSummary]) -> Vec<String> {
    summaries
        .iter()
        .filter(|s| !s.solver_statuses.is_empty())
        .map(|s| {
            format!(
                "{}: solver {}; covariance floor acted in {:.0} % of updates ({:.1} eigen-directions raised on average)",
                s.label,
                s.solver_status_line(),
                100.0 * s.floor_fraction,
                s.floor_directions
            )
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_trend_check_asks_for_a_significant_trend() {
        // Seed 2: the smallest β stays put, the larger ones move clearly.
        assert!(rises(&[
            (0.220, 0.0),
            (0.220, 0.005),
            (0.253, 0.016),
            (0.378, 0.024)
        ]));
        // A significant step back towards the edge fails.
        assert!(!rises(&[
            (0.220, 0.0),
            (0.300, 0.005),
            (0.250, 0.005),
            (0.378, 0.005)
        ]));
        assert!(!rises(&[(0.220, 0.0), (0.222, 0.005), (0.225, 0.005)]));
        assert!(!rises(&[(0.220, 0.0)]));
        assert!(!rises(&[]));
    }

    #[test]
    fn the_converged_claim_skips_settings_without_a_dual() {
        let c = converged_claim(
            "x.converged",
            &[
                ("REPS".into(), 1.0, 10),
                ("CMA-ES".into(), 0.0, 0),
                ("β=1".into(), 0.95, 10),
            ],
        );
        assert_eq!(c.holds, Some(true));
        assert!(c.ours.contains("β=1 95.0 %"), "{}", c.ours);
        assert!(!c.numbers.contains_key("CMA-ES"));
        let none = converged_claim("x.converged", &[("CMA-ES".into(), 0.0, 0)]);
        assert_eq!(none.holds, None);
    }
}
