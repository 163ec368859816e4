//! The self-contained `report.html` of `empowered reproduce all`: every claim check with
//! a pass/fail mark, every table, every figure (PNG as data URIs), the settings, seeds,
//! solver statuses, wall times and the commit, in one file that opens from disk with no
//! server and no network.
//!
//! The report is built from what the reproductions already produce and reads it
//! generically: the Markdown tables are rendered as they are (new rows, columns and
//! sections flow in), the claims are the reproductions' typed [`Claim`]s (their verdict
//! is `Claim::holds`; no text is parsed), the configurations and per-iteration metrics
//! are read from the experiment folders. A new reproduction is one more
//! [`ReportSection`].

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Duration;

use base64::Engine as _;
use empowered::SolverStatus;
use pulldown_cmark::{html, Event, HeadingLevel, Options, Parser, Tag, TagEnd};

use super::claim::{Claim, Tally};
use super::ReproduceReport;
use crate::config::ExperimentConfig;
use crate::ExperimentError;

/// One reproduction in the report.
#[derive(Debug, Clone)]
pub struct ReportSection {
    /// Heading, e.g. "Section 5.1: planar reaching".
    pub title: String,
    /// What the reproduction wrote (tables, claim checks, figures, its folder).
    pub report: ReproduceReport,
    /// Its wall time.
    pub wall: Duration,
}

/// Facts about the run as a whole.
#[derive(Debug, Clone)]
pub struct RunInfo {
    /// The commit the binary was built from (or "unknown").
    pub commit: String,
    /// The command line that produced the run.
    pub command: String,
    /// The master seed.
    pub seed: u64,
    /// Worker threads of the run (results do not depend on it).
    pub threads: usize,
    /// Wall time of the whole run.
    pub wall: Duration,
    /// When the run finished, as the caller wants it shown (e.g. RFC 3339, UTC).
    pub finished: String,
}

/// Renders the report. Figures and per-trial metrics are read from disk; a figure that
/// cannot be read is an error rather than a broken image.
pub fn render(sections: &[ReportSection], info: &RunInfo) -> Result<String, ExperimentError> {
    let mut body = String::new();
    let all: Vec<(usize, &Claim)> = sections
        .iter()
        .enumerate()
        .flat_map(|(i, s)| s.report.claims.iter().map(move |c| (i, c)))
        .collect();
    let tally = Tally::of(all.iter().map(|c| c.1));
    let _ = writeln!(
        body,
        "<h1>Empowered Skills: the thesis's chapter 5, reproduced</h1>"
    );
    body.push_str(&banner(&tally));
    body.push_str(&run_table(sections, info));
    body.push_str("<h2 id=\"claims\">Claims</h2>\n");
    body.push_str(
        "<p>Each row is a claim of the thesis checked on our runs, with our numbers and, where the thesis gives one, its number. ✔ holds, ✘ fails, • not checked (a measurement without a criterion, or a check the run's settings do not allow).</p>\n",
    );
    body.push_str("<table class=\"claims\">\n<thead><tr><th></th><th>experiment</th><th>claim</th><th>ours</th><th>the thesis</th></tr></thead>\n<tbody>\n");
    for (i, c) in &all {
        let (class, mark) = match c.holds {
            Some(true) => ("pass", "✔"),
            Some(false) => ("fail", "✘"),
            None => ("info", "•"),
        };
        let _ = writeln!(
            body,
            "<tr class=\"{class}\" id=\"claim-{}\"><td class=\"mark\">{mark}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            escape(&c.id),
            escape(&sections[*i].title),
            escape(&c.statement),
            escape(&c.ours),
            escape(c.thesis.as_deref().unwrap_or("–"))
        );
    }
    body.push_str("</tbody></table>\n");
    let mut toc = String::from("<nav><ul>\n<li><a href=\"#claims\">Claims</a></li>\n");
    for (i, s) in sections.iter().enumerate() {
        let _ = writeln!(
            toc,
            "<li><a href=\"#section-{i}\">{}</a></li>",
            escape(&s.title)
        );
        body.push_str(&section_html(i, s)?);
    }
    toc.push_str("</ul></nav>\n");
    Ok(format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
         <title>Empowered Skills: chapter 5 reproduced</title>\n<style>{STYLE}</style>\n</head>\n\
         <body>\n<main>\n{}{}</main>\n</body>\n</html>\n",
        toc, body
    ))
}

/// Renders the report and writes it to `path` atomically.
pub fn write(
    path: &Path,
    sections: &[ReportSection],
    info: &RunInfo,
) -> Result<(), ExperimentError> {
    let html = render(sections, info)?;
    crate::store::write_atomic(path, html.as_bytes())
}

/// The verdict banner: how many claims hold, fail, and were not checked.
fn banner(t: &Tally) -> String {
    let class = if t.fails == 0 && t.holds > 0 {
        "banner pass"
    } else {
        "banner fail"
    };
    format!(
        "<p class=\"{class}\" id=\"verdict\"><strong>{} of {} checked claims hold</strong>{}{}</p>\n",
        t.holds,
        t.holds + t.fails,
        if t.fails > 0 {
            format!(", <strong>{} fail</strong>", t.fails)
        } else {
            String::new()
        },
        if t.unchecked > 0 {
            format!("; {} not checked", t.unchecked)
        } else {
            String::new()
        },
    )
}

fn run_table(sections: &[ReportSection], info: &RunInfo) -> String {
    let mut out = String::from("<table class=\"run\">\n");
    let mut row = |k: &str, v: String| {
        let _ = writeln!(out, "<tr><th>{}</th><td>{v}</td></tr>", escape(k));
    };
    row("commit", format!("<code>{}</code>", escape(&info.commit)));
    row("command", format!("<code>{}</code>", escape(&info.command)));
    row("master seed", info.seed.to_string());
    row(
        "wall time",
        format!(
            "{} in all ({})",
            secs(info.wall),
            sections
                .iter()
                .map(|s| format!("{}: {}", escape(&s.title), secs(s.wall)))
                .collect::<Vec<_>>()
                .join("; ")
        ),
    );
    row(
        "threads",
        format!(
            "{} (the results do not depend on the thread count)",
            info.threads
        ),
    );
    row("finished", escape(&info.finished));
    out.push_str("</table>\n");
    out
}

fn secs(d: Duration) -> String {
    format!("{:.1} s", d.as_secs_f64())
}

fn section_html(i: usize, s: &ReportSection) -> Result<String, ExperimentError> {
    let mut out = format!(
        "<section id=\"section-{i}\">\n<h2>{}</h2>\n<p class=\"where\">Results folder <code>{}</code>; wall time {}.</p>\n",
        escape(&s.title),
        escape(&s.report.out.display().to_string()),
        secs(s.wall)
    );
    out.push_str("<div class=\"tables\">\n");
    out.push_str(&markdown(&s.report.table));
    out.push_str("</div>\n");
    let experiments = experiment_folders(&s.report.out);
    let statuses = solver_statuses(&experiments)?;
    if !statuses.is_empty() {
        out.push_str(&statuses);
    }
    out.push_str("<h3>Figures</h3>\n");
    for f in &s.report.figures {
        out.push_str(&figure(f)?);
    }
    out.push_str("<h3>Settings and seeds</h3>\n");
    for dir in &experiments {
        let path = dir.join("config.toml");
        let text = std::fs::read_to_string(&path).map_err(|e| {
            ExperimentError::Io(format!("report: cannot read {}: {e}", path.display()))
        })?;
        let _ = writeln!(
            out,
            "<details><summary><code>{}</code></summary><pre>{}</pre></details>",
            escape(&path.display().to_string()),
            escape(&text)
        );
    }
    out.push_str("</section>\n");
    Ok(out)
}

/// The folders below `root` (itself included, one level down) written by
/// `run_experiment`, recognised by their `config.toml`, in name order.
fn experiment_folders(root: &Path) -> Vec<PathBuf> {
    let mut found = Vec::new();
    if root.join("config.toml").is_file() {
        found.push(root.to_path_buf());
    }
    if let Ok(entries) = std::fs::read_dir(root) {
        let mut subs: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.join("config.toml").is_file())
            .collect();
        subs.sort();
        found.extend(subs);
    }
    found
}

/// The one field of a per-iteration record the report reads.
#[derive(serde::Deserialize)]
struct StatusOnly {
    solver_status: Option<SolverStatus>,
}

/// The distribution of the dual solver's statuses over every update of every trial, per
/// setting, from the per-iteration metrics (`trials/<setting>/trial-<k>.jsonl`).
fn solver_statuses(experiments: &[PathBuf]) -> Result<String, ExperimentError> {
    let mut out = String::new();
    for dir in experiments {
        let path = dir.join("config.toml");
        let text = std::fs::read_to_string(&path).map_err(|e| {
            ExperimentError::Io(format!("report: cannot read {}: {e}", path.display()))
        })?;
        let config = ExperimentConfig::from_toml(&text)?;
        let mut rows: Vec<(String, BTreeMap<SolverStatus, usize>)> = Vec::new();
        let mut names = std::collections::BTreeSet::new();
        for setting in &config.settings {
            let mut counts = BTreeMap::new();
            for t in 0..config.trials {
                let log = dir
                    .join("trials")
                    .join(setting.slug())
                    .join(format!("trial-{t}.jsonl"));
                let Ok(lines) = std::fs::read_to_string(&log) else {
                    continue;
                };
                for line in lines.lines().filter(|l| !l.trim().is_empty()) {
                    let r: StatusOnly = serde_json::from_str(line).map_err(|e| {
                        ExperimentError::Io(format!("report: {}: {e}", log.display()))
                    })?;
                    if let Some(s) = r.solver_status {
                        *counts.entry(s).or_insert(0) += 1;
                        names.insert(s);
                    }
                }
            }
            rows.push((setting.label(), counts));
        }
        if names.is_empty() {
            continue;
        }
        let _ = write!(
            out,
            "<h3>Solver statuses: {}</h3>\n<p>Updates of all {} trials × {} iterations, by the status the update reported.</p>\n<table>\n<thead><tr><th>setting</th>",
            escape(&config.name),
            config.trials,
            config.iterations
        );
        for n in &names {
            let _ = write!(out, "<th>{n}</th>");
        }
        out.push_str("</tr></thead>\n<tbody>\n");
        for (label, counts) in &rows {
            let _ = write!(out, "<tr><td>{}</td>", escape(label));
            for n in &names {
                let _ = write!(out, "<td>{}</td>", counts.get(n).copied().unwrap_or(0));
            }
            out.push_str("</tr>\n");
        }
        out.push_str("</tbody></table>\n");
    }
    Ok(out)
}

fn figure(path: &Path) -> Result<String, ExperimentError> {
    let bytes = std::fs::read(path).map_err(|e| {
        ExperimentError::Io(format!(
            "report: cannot read figure {}: {e}",
            path.display()
        ))
    })?;
    let mime = match path.extension().and_then(|e| e.to_str()) {
        Some("png") => "image/png",
        Some("svg") => "image/svg+xml",
        _ => {
            return Err(ExperimentError::Io(format!(
                "report: {} is neither PNG nor SVG",
                path.display()
            )))
        }
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    Ok(format!(
        "<figure><img alt=\"{}\" src=\"data:{mime};base64,{}\"><figcaption>{}</figcaption></figure>\n",
        escape(&name),
        base64::engine::general_purpose::STANDARD.encode(&bytes),
        escape(&name)
    ))
}

/// Markdown (with tables) to HTML, headings moved two levels down below the section's.
fn markdown(text: &str) -> String {
    let shift = |l: HeadingLevel| match l {
        HeadingLevel::H1 => HeadingLevel::H3,
        HeadingLevel::H2 => HeadingLevel::H4,
        HeadingLevel::H3 => HeadingLevel::H5,
        _ => HeadingLevel::H6,
    };
    let events = Parser::new_ext(text, Options::ENABLE_TABLES).map(|e| match e {
        Event::Start(Tag::Heading {
            level,
            id,
            classes,
            attrs,
        }) => Event::Start(Tag::Heading {
            level: shift(level),
            id,
            classes,
            attrs,
        }),
        Event::End(TagEnd::Heading(level)) => Event::End(TagEnd::Heading(shift(level))),
        // Raw HTML in a table would be pasted into the page unescaped.
        Event::Html(h) | Event::InlineHtml(h) => Event::Text(h),
        other => other,
    });
    let mut out = String::new();
    html::push_html(&mut out, events);
    out
}

fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

const STYLE: &str = "
body { font-family: 'DejaVu Sans', 'Helvetica Neue', Arial, sans-serif; margin: 0; color: #1b1b1b; background: #fafafa; }
main { max-width: 1200px; margin: 0 auto; padding: 1rem 2rem 4rem; background: #fff; }
nav ul { list-style: none; padding: 0; display: flex; flex-wrap: wrap; gap: 1.5rem; font-size: 0.95rem; }
h1 { font-size: 1.7rem; margin-bottom: 0.4rem; }
h2 { border-bottom: 2px solid #ddd; padding-bottom: 0.2rem; margin-top: 2.5rem; }
.banner { font-size: 1.25rem; padding: 0.7rem 1rem; border-radius: 6px; }
.banner.pass { background: #e3f4e1; border-left: 8px solid #2e7d32; }
.banner.fail { background: #fde7e7; border-left: 8px solid #c62828; }
table { border-collapse: collapse; margin: 0.8rem 0; font-size: 0.88rem; }
th, td { border: 1px solid #d0d0d0; padding: 0.25rem 0.5rem; text-align: left; vertical-align: top; }
thead th { background: #f0f0f0; }
table.run th { background: #f6f6f6; width: 9rem; }
table.claims td.mark { font-size: 1.2rem; font-weight: bold; text-align: center; width: 2rem; }
tr.pass td.mark { color: #fff; background: #2e7d32; }
tr.fail td.mark { color: #fff; background: #c62828; }
tr.fail td { background: #fdeeee; }
tr.info td.mark { color: #555; background: #e8e8e8; }
b.yes { color: #2e7d32; }
b.no { color: #c62828; }
.tables { overflow-x: auto; }
figure { margin: 1.2rem 0; }
figure img { max-width: 100%; height: auto; border: 1px solid #e0e0e0; }
figcaption { font-size: 0.8rem; color: #666; }
pre { background: #f6f6f6; padding: 0.6rem; overflow-x: auto; font-size: 0.8rem; }
code { font-size: 0.85rem; }
.where { color: #555; font-size: 0.9rem; }
";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_banner_counts_typed_claims() {
        let c = |h: Option<bool>| Claim {
            holds: h,
            ..Claim::new("x.y", "a claim")
        };
        let claims = [c(Some(true)), c(Some(true)), c(Some(false)), c(None)];
        let b = banner(&Tally::of(&claims));
        assert!(b.contains("banner fail"), "{b}");
        assert!(b.contains("2 of 3 checked claims hold"), "{b}");
        assert!(b.contains("<strong>1 fail</strong>; 1 not checked"), "{b}");
        let b = banner(&Tally::of(&claims[..2]));
        assert!(
            b.contains("banner pass") && !b.contains("fail</strong>"),
            "{b}"
        );
        // Nothing checked is no pass.
        assert!(banner(&Tally::of(&claims[3..])).contains("banner fail"));
    }

    #[test]
    fn claim_rows_are_escaped_and_marked_by_their_verdict() {
        let report = ReproduceReport {
            out: std::env::temp_dir().join("no-such-empowered-report"),
            table: String::new(),
            figures: Vec::new(),
            resumed: 0,
            claims: vec![
                Claim::new("a.one", "entropy <rises>")
                    .ours("1 → 2")
                    .holds(true),
                // Text that once read as a mark is only text now.
                Claim::new("a.two", "x: yes").ours("y: NO"),
            ],
        };
        let section = ReportSection {
            title: "T".into(),
            report,
            wall: Duration::from_secs(1),
        };
        let info = RunInfo {
            commit: "c".into(),
            command: "cmd".into(),
            seed: 1,
            threads: 1,
            wall: Duration::from_secs(1),
            finished: "now".into(),
        };
        let html = render(&[section], &info).unwrap();
        assert!(
            html.contains("<tr class=\"pass\" id=\"claim-a.one\">"),
            "{html}"
        );
        assert!(
            html.contains("<tr class=\"info\" id=\"claim-a.two\">"),
            "{html}"
        );
        assert!(html.contains("entropy &lt;rises&gt;") && !html.contains("<rises>"));
        assert!(html.contains("1 of 1 checked claims hold</strong>; 1 not checked"));
    }

    #[test]
    fn markdown_tables_become_html_and_raw_html_is_escaped() {
        let h = markdown("# T\n\n| a | b |\n|---|---|\n| 1 <script>x</script> | 2 |\n");
        assert!(h.contains("<h3>T</h3>"), "{h}");
        assert!(h.contains("<table>") && h.contains("<td>2</td>"), "{h}");
        assert!(!h.contains("<script>"), "{h}");
    }
}
