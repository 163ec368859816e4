//! `reproduce reaching` end to end on a tiny budget, and thread-count independence of
//! whole experiments.

use empowered_experiments::reproduce::{reaching, ReproduceOptions};
use empowered_experiments::{run_experiment, ExperimentConfig, RunOptions};
use empowered_tasks::{ReachingConfig, ReachingTask};

fn opts(out: std::path::PathBuf) -> ReproduceOptions {
    ReproduceOptions {
        out,
        resume: false,
        force: false,
        progress: false,
        seed: 3,
        trials: Some(1),
        iterations: Some(3),
        skip_baselines: false,
    }
}

#[test]
fn reproduce_reaching_writes_the_table_and_figures() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("reaching");
    let report = reaching::reproduce(&opts(out.clone())).unwrap();
    assert!(report.table.contains("Table 5.1"));
    let labels: Vec<String> = ["REPS".to_string()]
        .into_iter()
        .chain(reaching::BETAS.iter().map(|b| format!("β={b}")))
        .chain(reaching::TARGET_STDS.iter().map(|s| format!("σ*={s}")))
        .chain(["MORE".to_string(), "CMA-ES".to_string()])
        .collect();
    for label in &labels {
        assert!(
            report.table.contains(&format!("| {label} |")),
            "{label} missing:\n{}",
            report.table
        );
    }
    // The thesis's numbers are printed beside ours.
    assert!(report.table.contains("-17.394 ± 0.989") && report.table.contains("-2144.0 ± 1946.0"));
    let ids: Vec<&str> = report.claims.iter().map(|c| c.id.as_str()).collect();
    assert_eq!(
        ids,
        [
            "reaching.converged",
            "reaching.target.sigma_0.02",
            "reaching.target.sigma_0.05",
            "reaching.entropy-rises",
            "reaching.entropy-above-baselines",
            "reaching.reward-kept",
            "reaching.policy-entropy-marginal",
            "reaching.policy-entropy-below-more",
            "reaching.reps-hull",
            "reaching.hull-ratio",
        ]
    );
    // The claims are in summary.json as data, beside every setting's summary.
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    let stored: Vec<empowered_experiments::reproduce::Claim> =
        serde_json::from_value(summary["claims"].clone()).unwrap();
    assert_eq!(stored, report.claims);
    assert_eq!(
        summary["experiments"][0]["settings"]
            .as_array()
            .unwrap()
            .len(),
        8
    );
    // The target rows: their table beside the β rows, and β in every update's record.
    assert!(
        report
            .table
            .contains("## Diversity targets beside the β rows"),
        "{}",
        report.table
    );
    let log = std::fs::read_to_string(out.join("trials/sigma_0.02/trial-0.jsonl")).unwrap();
    let updates: Vec<serde_json::Value> = log
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .filter(|r: &serde_json::Value| r["solver_status"].is_string())
        .collect();
    assert_eq!(updates.len(), 3);
    for r in &updates {
        assert!(r["target"]["beta"].as_f64().unwrap() >= 0.0, "{r}");
        assert!(
            r["target"]["target_entropy"].as_f64().unwrap() < -4.9,
            "{r}"
        );
    }
    // The middle joint's area and the solver statuses are reported beside the table.
    assert!(report.table.contains("hull area [mm²]"), "{}", report.table);
    assert!(
        report.table.contains("REPS: solver converged"),
        "{}",
        report.table
    );
    assert!(out.join("table_5_1.md").exists() && out.join("summary.json").exists());
    for stem in [
        "fig5_1_learning_curves",
        "fig5_2_arm_postures",
        "fig5_3_joint_scatter",
        "fig_targets",
    ] {
        for ext in ["png", "svg"] {
            let f = out.join(format!("{stem}.{ext}"));
            assert!(
                std::fs::metadata(&f)
                    .map(|m| m.len() > 1000)
                    .unwrap_or(false),
                "{}",
                f.display()
            );
        }
    }
    // A second run into the same folder is refused; --resume reuses every trial.
    assert!(reaching::reproduce(&opts(out.clone())).is_err());
    let resumed = reaching::reproduce(&ReproduceOptions {
        resume: true,
        ..opts(out)
    })
    .unwrap();
    assert_eq!(resumed.resumed, 8);
    assert_eq!(resumed.table, report.table);
}

#[test]
fn experiments_do_not_depend_on_the_thread_count() {
    let cfg = ExperimentConfig::from_toml(
        r#"
name = "threads"
seed = 11
trials = 2
iterations = 4
samples = 12
[task]
name = "reaching"
[[settings]]
algorithm = "reps"
[[settings]]
algorithm = "empowered"
beta = 300.0
[[settings]]
algorithm = "more"
[[settings]]
algorithm = "cmaes"
"#,
    )
    .unwrap();
    let task = ReachingTask::new(ReachingConfig::default()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let out = dir.path().join(format!("t{threads}"));
        pool.install(|| run_experiment(&cfg, &task, &out, &RunOptions::default()).unwrap());
        std::fs::read(out.join("summary.json")).unwrap()
    };
    assert_eq!(run(1), run(3));
}

/// `docs/adding-an-experiment.md`'s worked example, compiled into this test.
#[allow(dead_code)]
#[path = "../../examples/tiny_reproduction.rs"]
mod tiny_reproduction;

#[test]
fn the_documented_example_reproduction_runs_and_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let opts = ReproduceOptions {
        trials: Some(2),
        iterations: Some(2),
        ..ReproduceOptions::new(dir.path().join("tiny"))
    };
    let repro = tiny_reproduction::reproduction(&opts);
    let report = empowered_experiments::reproduce::driver::run(&repro, &opts).unwrap();
    assert_eq!(report.claims.len(), 1);
    assert!(report.claims[0].holds.is_some());
    assert!(
        report.table.contains("outcome entropy above REPS"),
        "{}",
        report.table
    );
    assert!(report.figures.iter().all(|f| f.exists()));
    let again = ReproduceOptions {
        resume: true,
        ..opts.clone()
    };
    assert_eq!(
        empowered_experiments::reproduce::driver::run(&repro, &again)
            .unwrap()
            .resumed,
        4
    );
    // The document shows the example as it is compiled here.
    let doc = include_str!("../../../../docs/adding-an-experiment.md");
    let source = include_str!("../../examples/tiny_reproduction.rs");
    let body = &source[source.find("use ").unwrap()..];
    assert!(
        doc.contains(body),
        "docs/adding-an-experiment.md shows an outdated example"
    );
}
