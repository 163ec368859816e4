//! `empowered reproduce all`: every reproduction of chapter 5 in one run, each in its
//! own folder, and `report.html` beside them ([`super::report`]).

use std::path::PathBuf;
use std::time::{Duration, Instant};

use super::report::{self, ReportSection, RunInfo};
use super::{ReproduceOptions, ReproduceReport};
use crate::ExperimentError;

/// A reproduction: how to run it into a folder.
pub type RunFn = Box<dyn Fn(&ReproduceOptions) -> Result<ReproduceReport, ExperimentError>>;

/// One part of the run.
pub struct Part {
    /// Heading in the report.
    pub title: String,
    /// Folder below the run's folder.
    pub folder: String,
    /// The reproduction, given the run's options with `out` set to its folder.
    pub run: RunFn,
}

/// The parts of chapter 5, section 5.1 (reaching) and section 5.2 (table tennis, both
/// experiments), with the thesis's settings, and the contextual, opponent and mixture experiments
/// beyond it.
pub fn chapter_parts() -> Vec<Part> {
    vec![
        Part {
            title: "Section 5.1: planar reaching".into(),
            folder: "reaching".into(),
            run: Box::new(super::reaching::reproduce),
        },
        Part {
            title: "Section 5.2: robot table tennis".into(),
            folder: "table-tennis".into(),
            run: Box::new(super::table_tennis::reproduce),
        },
        Part {
            title: "Beyond the thesis: contextual Empowered Skills".into(),
            folder: "contextual".into(),
            run: Box::new(super::contextual::reproduce),
        },
        Part {
            title: "Beyond the thesis: skills against an opponent".into(),
            folder: "opponent".into(),
            run: Box::new(super::opponent::reproduce),
        },
        Part {
            title: "Beyond the thesis: mixture Empowered Skills on the four-goal arm".into(),
            folder: "mixture".into(),
            run: Box::new(super::mixture::reproduce),
        },
    ]
}

/// What `reproduce all` wrote.
#[derive(Debug, Clone)]
pub struct AllReport {
    /// The parts, in order, with their wall times.
    pub sections: Vec<ReportSection>,
    /// The path of `report.html`.
    pub html: PathBuf,
    /// The path of `report.md` (every part's Markdown tables, one after the other).
    pub markdown: PathBuf,
    /// Wall time of the whole run.
    pub wall: Duration,
}

/// What the report says about the build and the command (the experiment crate does not
/// know them).
#[derive(Debug, Clone)]
pub struct BuildInfo {
    /// Commit of the build.
    pub commit: String,
    /// The command line.
    pub command: String,
}

/// Runs `parts` one after the other into `opts.out/<folder>` and writes
/// `opts.out/report.html` and `opts.out/report.md`.
pub fn reproduce_parts(
    opts: &ReproduceOptions,
    parts: &[Part],
    build: &BuildInfo,
) -> Result<AllReport, ExperimentError> {
    if parts.is_empty() {
        return Err(ExperimentError::Config("reproduce all: no parts".into()));
    }
    std::fs::create_dir_all(&opts.out).map_err(|e| {
        ExperimentError::Io(format!(
            "cannot create the results folder {}: {e}",
            opts.out.display()
        ))
    })?;
    let start = Instant::now();
    let mut sections = Vec::with_capacity(parts.len());
    for part in parts {
        let sub = ReproduceOptions {
            out: opts.out.join(&part.folder),
            ..opts.clone()
        };
        let t = Instant::now();
        let report = (part.run)(&sub)?;
        sections.push(ReportSection {
            title: part.title.clone(),
            report,
            wall: t.elapsed(),
        });
    }
    let wall = start.elapsed();
    let info = RunInfo {
        commit: build.commit.clone(),
        command: build.command.clone(),
        seed: opts.seed,
        threads: rayon::current_num_threads(),
        wall,
        finished: utc_now(),
    };
    let html = opts.out.join("report.html");
    report::write(&html, &sections, &info)?;
    let mut md = String::new();
    for s in &sections {
        md.push_str(&s.report.table);
        md.push('\n');
    }
    let markdown = opts.out.join("report.md");
    crate::store::write_atomic(&markdown, md.as_bytes())?;
    Ok(AllReport {
        sections,
        html,
        markdown,
        wall,
    })
}

/// Every part of [`chapter_parts`].
pub fn reproduce(opts: &ReproduceOptions, build: &BuildInfo) -> Result<AllReport, ExperimentError> {
    reproduce_parts(opts, &chapter_parts(), build)
}

/// The current time, RFC 3339 in UTC to the second.
fn utc_now() -> String {
    humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string()
}

#[cfg(test)]
mod tests {
    #[test]
    fn utc_now_is_a_plausible_date() {
        let s = super::utc_now();
        assert_eq!(s.len(), 20, "{s}");
        assert!(s.ends_with('Z'), "{s}");
        let year: i32 = s[..4].parse().unwrap();
        assert!((2024..2200).contains(&year), "{s}");
    }
}
