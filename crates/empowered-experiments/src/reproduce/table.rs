//! Markdown tables with the thesis's numbers beside ours.

use crate::experiment::{SettingSummary, Stat};

/// A thesis table row: (policy entropy, outcome entropy, average reward), each mean ± std.
pub type ThesisRow = Option<[(f64, f64); 3]>;

fn fmt(s: &Stat, digits: usize) -> String {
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

/// Renders the comparison table. `thesis[i]` is the thesis row for `summaries[i]`.
pub fn comparison_table(
    title: &str,
    summaries: &[SettingSummary],
    thesis: &[(String, ThesisRow)],
    notes: &[String],
) -> String {
    let mut out = format!("# {title}\n\n");
    out.push_str("Final policy, mean ± std over trials. Ours are measured on the final policy's samples; the thesis's numbers are from its table.\n\n");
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
            fmt(&s.policy_entropy, 2),
            fmt_thesis(row.map(|r| r[0]), 2),
            fmt(&s.outcome_entropy, 3),
            fmt_thesis(row.map(|r| r[1]), 3),
            fmt(&s.outcome_entropy_knn, 3),
            fmt(&s.mean_reward, 1),
            fmt_thesis(row.map(|r| r[2]), 1),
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
