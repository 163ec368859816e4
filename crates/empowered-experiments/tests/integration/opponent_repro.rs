//! `reproduce opponent` on a tiny training budget: table, figures, `skills.json`, the
//! claims in `summary.json`; then resume, and bad input.

use empowered::skills::SkillLibrary;
use empowered_experiments::reproduce::opponent::{experiment_config, reproduce_with};
use empowered_experiments::reproduce::ReproduceOptions;
use empowered_experiments::spec::{AlgorithmSpec, RepsSpec};

fn options(out: std::path::PathBuf, resume: bool) -> ReproduceOptions {
    ReproduceOptions {
        out,
        resume,
        force: false,
        progress: false,
        seed: 5,
        trials: Some(2),
        iterations: Some(3),
        skip_baselines: false,
    }
}

#[test]
fn tiny_opponent_reproduction_writes_everything_and_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("opp");
    let opts = options(out.clone(), false);
    let mut config = experiment_config(&opts);
    config.samples = 8;
    config.final_samples = 8;
    // REPS, three β and three target spreads; the baselines are never part of it.
    assert_eq!(config.settings.len(), 7);
    let report = reproduce_with(&config, &opts).unwrap();
    let table = std::fs::read_to_string(out.join("table_opponent.md")).unwrap();
    assert_eq!(table, report.table);
    for needle in [
        "## Against the naive opponent",
        "## Against the best-responding opponent",
        "| library, EXP3.S |",
        "| library, minimax |",
        "Minimax strategy per trial",
        "## Claims",
    ] {
        assert!(table.contains(needle), "table lacks {needle:?}:\n{table}");
    }
    let library = SkillLibrary::load(&out.join("skills.json")).unwrap();
    assert_eq!(library.skills.len(), 7);
    assert!(library.skills[0].provenance.contains("trial 1"));
    assert_eq!(library.skills[0].distribution.dim(), 18);
    assert!(out.join("skills-trial-2.json").exists());
    for f in [
        "fig_opponent_win_rate.png",
        "fig_opponent_landings.png",
        "summary.json",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let ids: Vec<&str> = summary["claims"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["id"].as_str().unwrap())
        .collect();
    assert_eq!(
        ids,
        [
            "opponent.diverse-wins-more",
            "opponent.selector-at-least-uniform"
        ]
    );
    // Resumed from the stored trials, the matches are played again and agree.
    let again = reproduce_with(&config, &options(out.clone(), true)).unwrap();
    assert_eq!(again.resumed, 14);
    assert_eq!(again.table, table);
}

#[test]
fn a_training_without_reps_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let opts = options(dir.path().join("x"), false);
    let mut config = experiment_config(&opts);
    config
        .settings
        .retain(|s| !matches!(s.algorithm, AlgorithmSpec::Reps(RepsSpec { .. })));
    let e = reproduce_with(&config, &opts).unwrap_err().to_string();
    assert!(e.contains("REPS"), "{e}");
}
