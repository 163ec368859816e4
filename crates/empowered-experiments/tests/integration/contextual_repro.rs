//! A tiny `reproduce contextual`: 2 trials of 2 iterations per setting on both tasks, the
//! table, the summary and the figures written; an interrupted run resumed gives exactly
//! the uninterrupted run's results; the results do not depend on the number of threads;
//! bad options are errors.

use std::path::{Path, PathBuf};

use empowered_experiments::reproduce::contextual::{
    experiment_configs, reproduce, table_tennis_config,
};
use empowered_experiments::reproduce::ReproduceOptions;
use empowered_experiments::{run_contextual_experiment, RunOptions};
use empowered_tasks::contextual::{
    ContextualReaching, ContextualReachingConfig, ContextualTableTennisConfig,
};

fn options(out: PathBuf, trials: usize, iterations: usize) -> ReproduceOptions {
    ReproduceOptions {
        seed: 5,
        trials: Some(trials),
        iterations: Some(iterations),
        ..ReproduceOptions::new(out)
    }
}

/// Every per-iteration log and the evaluation part of every trial file below `root`, by
/// path (the trial files' wall times differ between runs).
fn stored(root: &Path) -> Vec<(PathBuf, String)> {
    let mut out = Vec::new();
    for task in ["reaching", "table-tennis"] {
        let trials = root.join(task).join("trials");
        let mut dirs: Vec<_> = std::fs::read_dir(&trials)
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        dirs.sort();
        for d in dirs {
            let mut files: Vec<_> = std::fs::read_dir(&d)
                .unwrap()
                .map(|e| e.unwrap().path())
                .collect();
            files.sort();
            for f in files {
                let text = std::fs::read_to_string(&f).unwrap();
                let text = if f.extension().is_some_and(|x| x == "json") {
                    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
                    v.as_object_mut().unwrap().remove("seconds");
                    v.to_string()
                } else {
                    text
                };
                out.push((f.strip_prefix(root).unwrap().to_path_buf(), text));
            }
        }
    }
    out
}

#[test]
fn tiny_reproduction_resumes_after_an_interrupt() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ctx");
    let report = reproduce(&options(out.clone(), 2, 2)).unwrap();

    let table = std::fs::read_to_string(out.join("table_contextual.md")).unwrap();
    assert_eq!(table, report.table);
    for needle in [
        "## contextual_reaching",
        "## contextual_table_tennis",
        "| cREPS |",
        "| cES β=1000 |",
        "| cES β=2.5 |",
        "cES β=1000 vs cREPS: per-context outcome entropy",
        "cES β=2.5 keeps ≥ 90 % of cREPS's reward improvement",
        "| cES σ*=0.05 5/context |",
        "| cES σ*=0.06 5/context |",
        "Diversity target: a spread σ* per outcome dimension within a context",
        "covariance floor acted in",
        "effective sample size",
        "Wall time of the task's runs",
    ] {
        assert!(table.contains(needle), "table lacks {needle:?}:\n{table}");
    }
    // The overshoot's parts, per target trial (2 per task): final − reached is the fit's
    // widening less the gap's error, to the table's rounding.
    let parts: Vec<Vec<f64>> = table
        .lines()
        .skip_while(|l| !l.starts_with("Where the final entropy parts"))
        // Rows of the parts' tables: a target setting, then a trial index.
        .filter(|l| {
            l.starts_with("| cES σ*")
                && l.split('|')
                    .nth(2)
                    .is_some_and(|c| c.trim().parse::<usize>().is_ok())
        })
        .map(|l| {
            l.split('|')
                .skip(3)
                .filter_map(|c| c.trim().parse::<f64>().ok())
                .collect()
        })
        .collect();
    assert_eq!(parts.len(), 4, "{table}");
    for p in parts.iter().filter(|p| p.len() == 7) {
        let (widening, error, overshoot) = (p[4], p[5], p[6]);
        assert!((widening - error - overshoot).abs() <= 0.015, "{p:?}");
        assert!((overshoot - (p[2] - p[0])).abs() <= 0.015, "{p:?}");
    }
    assert!(parts.iter().any(|p| p.len() == 7), "{parts:?}");
    // Per task: the dual's convergence, the entropy, the reward and the target claims,
    // each judged.
    let ids: Vec<&str> = report.claims.iter().map(|c| c.id.as_str()).collect();
    assert_eq!(
        ids,
        [
            "contextual.contextual-reaching.converged",
            "contextual.contextual-reaching.entropy-above-reps",
            "contextual.contextual-reaching.reward-kept",
            "contextual.contextual-reaching.target.ces_sigma_0.05_5_context",
            "contextual.contextual-table-tennis.converged",
            "contextual.contextual-table-tennis.entropy-above-reps",
            "contextual.contextual-table-tennis.reward-kept",
            "contextual.contextual-table-tennis.target.ces_sigma_0.06_5_context",
        ]
    );
    assert!(
        report.claims.iter().all(|c| c.holds.is_some()),
        "{:?}",
        report.claims
    );

    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["claims"].as_array().unwrap().len(), 8);
    let tasks = summary["experiments"].as_array().unwrap();
    assert_eq!(tasks.len(), 2);
    for t in tasks {
        let rows = t["settings"]["summaries"].as_array().unwrap();
        assert_eq!(rows.len(), 5, "cREPS, three β and the target");
        for row in rows {
            // Every update keeps the KL bound on the weights.
            assert!(row["max_kl"].as_f64().unwrap() <= 0.5 * (1.0 + 1e-6));
            let updates: u64 = row["statuses"]
                .as_object()
                .unwrap()
                .values()
                .map(|v| v.as_u64().unwrap())
                .sum();
            assert_eq!(updates, 2 * 2, "2 trials × 2 updates");
            assert!(row["mean_reward"]["mean"].as_f64().unwrap().is_finite());
        }
        assert_eq!(t["settings"]["test_contexts"].as_array().unwrap().len(), 10);
    }
    assert_eq!(
        report.figures.len(),
        4,
        "outcomes ×2, learning curves, targets"
    );
    for png in &report.figures {
        let bytes = std::fs::read(png).unwrap();
        let reader = png::Decoder::new(std::io::Cursor::new(bytes))
            .read_info()
            .unwrap();
        let info = reader.info();
        assert!(info.width > 300 && info.height > 200, "{}", png.display());
        assert!(png.with_extension("svg").exists());
    }

    // An interrupt leaves the finished trials stored and the others absent: remove a
    // few, as a kill after the other trials would have left the folder.
    let full = stored(&out);
    let interrupted = dir.path().join("interrupted");
    copy_dir(&out, &interrupted);
    for f in [
        "reaching/trials/creps/trial-1",
        "reaching/trials/ces_beta_10000/trial-0",
        "table-tennis/trials/ces_beta_2.5/trial-1",
    ] {
        for ext in ["json", "jsonl"] {
            std::fs::remove_file(interrupted.join(format!("{f}.{ext}"))).unwrap();
        }
    }
    std::fs::remove_file(interrupted.join("summary.json")).unwrap();
    // Without --resume the folder is refused; with it the missing trials are run.
    assert!(reproduce(&options(interrupted.clone(), 2, 2)).is_err());
    let resumed = reproduce(&ReproduceOptions {
        resume: true,
        ..options(interrupted.clone(), 2, 2)
    })
    .unwrap();
    assert_eq!(
        resumed.resumed,
        2 * 5 * 2 - 3,
        "2 tasks × 5 settings × 2 trials"
    );
    assert_eq!(stored(&interrupted), full, "the resumed run's trials");
    assert_eq!(resumed.claims, report.claims);
    let strip = |t: &str| {
        t.lines()
            .filter(|l| !l.starts_with("Wall time"))
            .collect::<Vec<_>>()
            .join("\n")
    };
    assert_eq!(strip(&resumed.table), strip(&report.table));
    // A resume with other settings is refused.
    let err = reproduce(&ReproduceOptions {
        resume: true,
        ..options(interrupted, 2, 3)
    })
    .unwrap_err();
    assert!(err.to_string().contains("different configuration"), "{err}");
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &to.join(e.file_name()));
        } else {
            std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
        }
    }
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let [mut config, _] = experiment_configs(&options(PathBuf::new(), 2, 2));
    config.seed = 9;
    let task = ContextualReaching::new(ContextualReachingConfig::default()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let out = dir.path().join(format!("t{threads}"));
        pool.install(|| {
            run_contextual_experiment(&config, &task, &out, &RunOptions::default()).unwrap()
        });
        std::fs::read(out.join("summary.json")).unwrap()
    };
    let (one, two) = (run(1), run(2));
    // The summary carries the run's wall time: compare everything else.
    let strip = |b: &[u8]| {
        let mut v: serde_json::Value = serde_json::from_slice(b).unwrap();
        v.as_object_mut().unwrap().remove("seconds");
        v
    };
    assert_eq!(strip(&one), strip(&two));
}

#[test]
fn the_table_tennis_options_are_the_reproductions_task() {
    let [_, tt] = experiment_configs(&options(PathBuf::new(), 1, 1));
    let c: ContextualTableTennisConfig = tt.task.options_as().unwrap();
    assert_eq!(c, table_tennis_config());
}

#[test]
fn zero_trials_or_iterations_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let e = reproduce(&options(dir.path().join("a"), 0, 2)).unwrap_err();
    assert!(e.to_string().contains("trials = 0"), "{e}");
    assert!(reproduce(&options(dir.path().join("b"), 2, 0)).is_err());
    assert!(!dir.path().join("a").exists() && !dir.path().join("b").exists());
}
