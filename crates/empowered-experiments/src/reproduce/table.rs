//! Markdown tables with the thesis's numbers beside ours, and the one rule that matches
//! a thesis row to a setting ([`ThesisTable::rows_for`]).

use crate::config::SettingSpec;
use crate::experiment::{SettingSummary, Stat};
use crate::spec::AlgorithmSpec;

/// A thesis table row: (policy entropy, outcome entropy, average reward), each mean ± std.
pub type ThesisRow = [(f64, f64); 3];

/// A table of the thesis, its rows by role.
#[derive(Debug, Clone, PartialEq)]
pub struct ThesisTable {
    /// The REPS row.
    pub reps: Option<ThesisRow>,
    /// The MORE row.
    pub more: Option<ThesisRow>,
    /// The Empowered Skills rows, in the thesis's order of rising β.
    pub empowered: Vec<ThesisRow>,
}

impl ThesisTable {
    /// The thesis's row for each setting: REPS and MORE by algorithm, the k-th Empowered
    /// Skills setting (ours in rising β) against the thesis's k-th; none for the others.
    ///
    /// ```
    /// use empowered_experiments::reproduce::table::ThesisTable;
    /// use empowered_experiments::{AlgorithmSpec, SettingSpec};
    /// use empowered_experiments::spec::RepsSpec;
    /// let t = ThesisTable { reps: Some([(1.0, 0.0); 3]), more: None, empowered: vec![[(2.0, 0.0); 3]] };
    /// let s = [SettingSpec::empowered(5.0), SettingSpec::new(AlgorithmSpec::Reps(RepsSpec::default()))];
    /// assert_eq!(t.rows_for(&s), vec![Some([(2.0, 0.0); 3]), Some([(1.0, 0.0); 3])]);
    /// ```
    pub fn rows_for(&self, settings: &[SettingSpec]) -> Vec<Option<ThesisRow>> {
        let mut k = 0;
        settings
            .iter()
            .map(|s| match s.algorithm {
                AlgorithmSpec::Reps(_) => self.reps,
                AlgorithmSpec::More(_) => self.more,
                AlgorithmSpec::Empowered(_) if !s.algorithm.has_target() => {
                    k += 1;
                    self.empowered.get(k - 1).copied()
                }
                _ => None,
            })
            .collect()
    }
}

/// `mean ± std` with `digits` decimals, or `–` for a missing value.
pub fn fmt(s: &Stat, digits: usize) -> String {
    if !s.mean.is_finite() {
        return "–".into();
    }
    format!("{:.*} ± {:.*}", digits, s.mean, digits, s.std)
}

fn fmt_thesis(v: Option<(f64, f64)>, digits: usize) -> String {
    match v {
        Some((m, s)) => format!("{:.*} ± {:.*}", digits, m, digits, s),
        None => "–".into(),
    }
}

/// Renders the comparison table: `thesis[i]` is the thesis's row for `summaries[i]`;
/// `digits` are the decimals of (policy entropy, outcome entropy, reward) and `source`
/// names the thesis's table.
pub fn comparison_table(
    title: &str,
    summaries: &[SettingSummary],
    thesis: &[Option<ThesisRow>],
    notes: &[String],
    digits: [usize; 3],
    source: &str,
) -> String {
    let mut out = format!("# {title}\n\n");
    out.push_str(&format!(
        "Final policy, mean ± std over trials. Ours are measured on the final policy's samples; the thesis's numbers are from {source}.\n\n"
    ));
    out.push_str("| setting | policy entropy | (thesis) | outcome entropy, Gaussian fit | (thesis) | outcome entropy, k-NN | average reward | (thesis) |\n");
    out.push_str("|---|---|---|---|---|---|---|---|\n");
    for (i, s) in summaries.iter().enumerate() {
        let row = thesis.get(i).copied().flatten();
        out.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} |\n",
            s.label,
            fmt(&s.policy_entropy, digits[0]),
            fmt_thesis(row.map(|r| r[0]), digits[0]),
            fmt(&s.outcome_entropy, digits[1]),
            fmt_thesis(row.map(|r| r[1]), digits[1]),
            fmt(&s.outcome_entropy_knn, digits[1]),
            fmt(&s.mean_reward, digits[2]),
            fmt_thesis(row.map(|r| r[2]), digits[2]),
        ));
    }
    if !notes.is_empty() {
        out.push('\n');
        for n in notes {
            out.push_str(&format!("- {n}\n"));
        }
    }
    out
}
