//! A tiny `reproduce contextual`: 2 trials of 2 iterations per setting on both tasks, the
//! table, the summary and the figures written; the results do not depend on the number
//! of threads; bad options are errors.

use empowered_experiments::reproduce::contextual::{
    reproduce, run_task, settings, table_tennis_config,
};
use empowered_experiments::reproduce::ReproduceOptions;
use empowered_tasks::contextual::{
    ContextualReaching, ContextualReachingConfig, ContextualTableTennis,
};

fn options(out: std::path::PathBuf, trials: usize, iterations: usize) -> ReproduceOptions {
    ReproduceOptions {
        out,
        resume: false,
        force: false,
        progress: false,
        seed: 5,
        trials: Some(trials),
        iterations: Some(iterations),
        skip_baselines: false,
    }
}

#[test]
fn tiny_reproduction_writes_table_summary_and_figures() {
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
        "Claim: cES β=1000 vs cREPS",
        "Claim: cES β=2.5 vs cREPS",
        "covariance floor acted in",
        "effective sample size",
        "Wall time of the task's runs",
    ] {
        assert!(table.contains(needle), "table lacks {needle:?}:\n{table}");
    }
    assert_eq!(report.checks.len(), 2);
    // The report marks each claim as holding or failing, never as a bare measurement.
    for c in &report.checks {
        assert_ne!(
            empowered_experiments::reproduce::report::verdict(c),
            empowered_experiments::reproduce::report::Verdict::Info,
            "{c}"
        );
    }

    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    let tasks = summary.as_array().unwrap();
    assert_eq!(tasks.len(), 2);
    for t in tasks {
        let rows = t["rows"].as_array().unwrap();
        assert_eq!(rows.len(), 4);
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
        assert_eq!(t["test_contexts"].as_array().unwrap().len(), 10);
    }

    assert_eq!(report.figures.len(), 3);
    for png in &report.figures {
        let bytes = std::fs::read(png).unwrap();
        let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
        let reader = decoder.read_info().unwrap();
        let info = reader.info();
        assert!(info.width > 300 && info.height > 200, "{}", png.display());
        assert!(png.with_extension("svg").exists());
    }
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let reaching = ContextualReaching::new(ContextualReachingConfig::default()).unwrap();
    let tt = ContextualTableTennis::new(table_tennis_config()).unwrap();
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let a = run_task(&reaching, &settings(&[100.0, 1000.0, 10000.0]), 2, 2, 9).unwrap();
            let b = run_task(&tt, &settings(&[1.0, 2.5, 4.0]), 1, 2, 9).unwrap();
            serde_json::to_string(&(&a.rows, &b.rows)).unwrap()
        })
    };
    assert_eq!(run(1), run(2));
}

#[test]
fn zero_trials_or_iterations_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    assert!(reproduce(&options(dir.path().join("a"), 0, 2)).is_err());
    assert!(reproduce(&options(dir.path().join("b"), 2, 0)).is_err());
}
