//! Markdown tables with the thesis's numbers beside ours.

use crate::experiment::{SettingSummary, Stat};

/// A thesis table row: (policy entropy, outcome entropy, average reward), each mean ± std.
pub type ThesisRow = Option<[(f64, f64); 3]>;

/// `mean ± std` with `digits` decimals, or `–` for a missing value.
pub(crate) fn fmt(s: &Stat, digits: usize) -> String {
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

/// Renders the comparison table. `thesis[i]` is the thesis row for `summaries[i]`;
/// policy entropy, outcome entropy and reward get 2, 3 and 1 decimals.
pub fn comparison_table(
    title: &str,
    summaries: &[SettingSummary],
    thesis: &[(String, ThesisRow)],
    notes: &[String],
) -> String {
    comparison_table_with(title, summaries, thesis, notes, [2, 3, 1], "its table")
}

/// [`comparison_table`] with the decimals of (policy entropy, outcome entropy, reward)
/// and the name of the thesis's table.
pub fn comparison_table_with(
    title: &str,
    summaries: &[SettingSummary],
    thesis: &[(String, ThesisRow)],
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
    for s in summaries {
        let row = thesis
            .iter()
            .find(|(l, _)| *l == s.label)
            .and_then(|(_, r)| *r);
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
