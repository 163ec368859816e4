//! A tiny table-tennis reproduction: 1 trial of 3 iterations with 8 samples per setting,
//! both experiments, every table section and figure written; then resume and bad input.

use empowered_experiments::reproduce::table_tennis::{
    experiment_config, reproduce_with, task_for, Experiment, BETAS,
};
use empowered_experiments::reproduce::ReproduceOptions;
use empowered_experiments::ExperimentError;

fn options(out: std::path::PathBuf, resume: bool) -> ReproduceOptions {
    ReproduceOptions {
        out,
        resume,
        force: false,
        progress: false,
        seed: 3,
        trials: Some(1),
        iterations: Some(3),
        skip_baselines: false,
    }
}

fn tiny(opts: &ReproduceOptions, e: Experiment) -> empowered_experiments::ExperimentConfig {
    let mut c = experiment_config(opts, e);
    c.samples = 8;
    c.final_samples = 8;
    c
}

#[test]
fn tiny_reproduction_writes_tables_and_figures() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("tt");
    let opts = options(out.clone(), false);
    let landing = tiny(&opts, Experiment::LandingPoint);
    let speed = tiny(&opts, Experiment::ImpactSpeed);
    // REPS, three β, three target spreads, MORE, CMA-ES; no targets in experiment 2.
    assert_eq!(landing.settings.len(), 9);
    assert_eq!(speed.settings.len(), 6);
    assert_eq!(landing.iterations, 3);
    let report = reproduce_with(&landing, &speed, &opts).unwrap();

    let table = std::fs::read_to_string(out.join("table_5_2.md")).unwrap();
    assert_eq!(table, report.table);
    for needle in [
        "# Table 5.2",
        "-217.805 ± 1.463",
        "17.694 ± 0.190",
        "18.124 ± 0.017",
        "impact speed (no thesis numbers)",
        "Failure reasons of the final policies (experiment 1)",
        "Failure reasons of the final policies (experiment 2)",
        "# Claim checks",
        "MORE ε = 0.05",
        "launch velocity carries Gaussian noise",
        "REPS: solver converged",
        "## Diversity targets beside the β rows",
        "| σ*=0.06 |",
    ] {
        assert!(table.contains(needle), "table lacks {needle:?}:\n{table}");
    }
    for b in BETAS {
        let beta_label = format!("| β={b} |");
        assert!(table.contains(&beta_label), "table lacks {beta_label:?}");
    }
    let ids: Vec<&str> = report.claims.iter().map(|c| c.id.as_str()).collect();
    assert_eq!(
        ids,
        [
            "table-tennis.exp1.converged",
            "table-tennis.exp2.converged",
            "table-tennis.exp1.target.sigma_0.03",
            "table-tennis.exp1.target.sigma_0.06",
            "table-tennis.exp1.target.sigma_0.1",
            "table-tennis.exp1.entropy-rises",
            "table-tennis.exp1.entropy-far-above-reps",
            "table-tennis.exp1.reward-within-margin",
            "table-tennis.exp1.largest-beta-pays",
            "table-tennis.exp1.away-from-edge",
            "table-tennis.exp1.reps-entropy-near-thesis",
            "table-tennis.exp1.policy-entropies-close",
            "table-tennis.exp2.speeds-spread",
            "table-tennis.exp2.landings-spread-less",
        ]
    );
    // A measurement without a criterion is not checked; every other claim is.
    for c in &report.claims {
        assert_eq!(
            c.holds.is_none(),
            c.id.ends_with("largest-beta-pays"),
            "{c:?}"
        );
    }

    for stem in [
        "fig5_4_robot",
        "fig5_4_robot_closeup",
        "fig5_5_learning_curves",
        "fig5_6_landing_points",
        "fig5_6b_landing_points_zoom",
        "fig5_7_ball_trajectories",
        "fig5_8_impact_speeds",
        "fig5_9_speed_landing_points",
        "fig5_9b_speed_landing_points_zoom",
        "fig5_8b_speed_learning_curves",
        "fig_targets",
    ] {
        assert!(out.join(format!("{stem}.png")).exists(), "{stem}.png");
        assert!(out.join(format!("{stem}.svg")).exists(), "{stem}.svg");
    }
    assert!(report.figures.iter().all(|f| f.exists()));
    for sub in ["landing-point", "impact-speed"] {
        assert!(out.join(sub).join("config.toml").exists());
        assert!(out.join(sub).join("summary.json").exists());
    }

    // A second run into the same folder is refused; --resume loads every trial.
    let again = reproduce_with(&landing, &speed, &opts);
    assert!(matches!(again, Err(ExperimentError::Io(_))), "{again:?}");
    let resumed = reproduce_with(&landing, &speed, &options(out, true)).unwrap();
    assert_eq!(resumed.resumed, 15);
    assert_eq!(resumed.table, report.table);
}

#[test]
fn swapped_experiments_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let opts = options(dir.path().join("tt"), false);
    let landing = tiny(&opts, Experiment::LandingPoint);
    let speed = tiny(&opts, Experiment::ImpactSpeed);
    let err = reproduce_with(&speed, &landing, &opts).unwrap_err();
    assert!(err.to_string().contains("outcome"), "{err}");
    let mut reaching = landing.clone();
    reaching.task.name = "reaching".into();
    let err = task_for(&reaching, Experiment::LandingPoint).unwrap_err();
    assert!(err.to_string().contains("table-tennis"), "{err}");
    // Nothing was written for a refused run.
    assert!(!dir.path().join("tt").join("landing-point").exists());
}
