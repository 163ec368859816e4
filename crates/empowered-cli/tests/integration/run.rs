//! `empowered run`: the built binary on a tiny reaching experiment and on bad configs.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

/// Reaching, REPS and Empowered Skills, 2 trials × 3 iterations × 10 samples.
const TINY: &str = r#"
name = "tiny"
seed = 11
trials = 2
iterations = 3
samples = 10
final_samples = 4

[task]
name = "reaching"

[[settings]]
algorithm = "reps"

[[settings]]
algorithm = "empowered"
beta = 1e4
"#;

const SLUGS: [&str; 2] = ["reps", "beta_10000"];

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn run(config: &Path, out: &Path, extra: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_empowered"))
        .arg("run")
        .arg(config)
        .arg("--out")
        .arg(out)
        .arg("--quiet")
        .args(extra)
        .output()
        .expect("the binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn assert_ok(o: &Output) {
    assert!(o.status.success(), "exit {:?}: {}", o.status, stderr(o));
    assert!(!stderr(o).contains("panicked"), "{}", stderr(o));
}

/// A temporary folder holding `config.toml` with `text`.
fn setup(text: &str) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("experiment.toml");
    std::fs::write(&cfg, text).unwrap();
    (dir, cfg)
}

fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// A text file (compared as text, so that a failure prints readably).
fn read_text(p: &Path) -> String {
    String::from_utf8(read(p)).expect("UTF-8")
}

#[test]
fn run_writes_config_summary_and_trials() {
    let (dir, cfg) = setup(TINY);
    let out = dir.path().join("results");
    let o = run(&cfg, &out, &[]);
    assert_ok(&o);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("REPS") && stdout.contains("β=10000"),
        "{stdout}"
    );

    // config.toml is the resolved configuration: it parses back, with defaults filled in.
    let saved = String::from_utf8(read(&out.join("config.toml"))).unwrap();
    let saved: toml::Table = toml::from_str(&saved).unwrap();
    assert_eq!(saved["name"].as_str(), Some("tiny"));
    assert_eq!(saved["samples"].as_integer(), Some(10));
    assert_eq!(saved["epsilon"].as_float(), Some(0.5));

    let summary: Value = serde_json::from_slice(&read(&out.join("summary.json"))).unwrap();
    let rows = summary.as_array().unwrap();
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[0]["label"], "REPS");
    assert_eq!(rows[1]["label"], "β=10000");
    for r in rows {
        // The initial record plus one per iteration.
        assert_eq!(r["curves"].as_array().unwrap().len(), 4, "{r}");
        assert!(r["mean_reward"]["mean"]
            .as_f64()
            .is_some_and(f64::is_finite));
        assert!(r["policy_entropy"]["mean"]
            .as_f64()
            .is_some_and(f64::is_finite));
    }

    for slug in SLUGS {
        for k in 0..2 {
            let base = out.join("trials").join(slug);
            let trial: Value =
                serde_json::from_slice(&read(&base.join(format!("trial-{k}.json")))).unwrap();
            assert_eq!(trial["trial"], k);
            assert_eq!(trial["final_samples"].as_array().unwrap().len(), 4);
            let log = String::from_utf8(read(&base.join(format!("trial-{k}.jsonl")))).unwrap();
            let lines: Vec<Value> = log
                .lines()
                .map(|l| serde_json::from_str(l).expect("each line is JSON"))
                .collect();
            assert_eq!(lines.len(), 4, "{log}");
            for (i, l) in lines.iter().enumerate() {
                assert_eq!(l["iteration"], i);
            }
        }
    }
}

#[test]
fn the_same_seed_gives_the_same_summary() {
    let (dir, cfg) = setup(TINY);
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    assert_ok(&run(&cfg, &a, &[]));
    assert_ok(&run(&cfg, &b, &[]));
    assert_eq!(
        read_text(&a.join("summary.json")),
        read_text(&b.join("summary.json"))
    );
    assert_eq!(
        read_text(&a.join("config.toml")),
        read_text(&b.join("config.toml"))
    );
    for slug in SLUGS {
        let p = format!("trials/{slug}/trial-1.jsonl");
        assert_eq!(read_text(&a.join(&p)), read_text(&b.join(&p)), "{p}");
    }
    // Another seed gives other results: the comparison above can fail.
    let (dir2, cfg2) = setup(&TINY.replace("seed = 11", "seed = 12"));
    let c = dir2.path().join("c");
    assert_ok(&run(&cfg2, &c, &[]));
    assert_ne!(read(&a.join("summary.json")), read(&c.join("summary.json")));
}

#[cfg(unix)]
fn inode(p: &Path) -> u64 {
    use std::os::unix::fs::MetadataExt;
    std::fs::metadata(p).unwrap().ino()
}

#[test]
fn a_second_run_is_refused_and_resume_loads_the_trials() {
    let (dir, cfg) = setup(TINY);
    let out = dir.path().join("results");
    assert_ok(&run(&cfg, &out, &[]));
    let summary = read_text(&out.join("summary.json"));
    let kept = out.join("trials/reps/trial-0.json");
    let kept_bytes = read(&kept);

    let again = run(&cfg, &out, &[]);
    assert!(!again.status.success());
    let e = stderr(&again);
    assert!(
        e.contains("already holds results") && e.contains("--resume"),
        "{e}"
    );
    assert!(!e.contains("panicked"));
    assert_eq!(
        read(&kept),
        kept_bytes,
        "a refused run must not touch the results"
    );

    // Drop one trial, as if the run had been interrupted, and resume.
    let dropped = out.join("trials/beta_10000/trial-1.json");
    let dropped_bytes = read(&dropped);
    std::fs::remove_file(&dropped).unwrap();
    #[cfg(unix)]
    let before = inode(&kept);
    assert_ok(&run(&cfg, &out, &["--resume"]));
    // The finished trial was loaded, not rewritten (files are renamed into place, so a
    // rewrite would change the inode)...
    #[cfg(unix)]
    assert_eq!(inode(&kept), before, "a finished trial was recomputed");
    assert_eq!(read(&kept), kept_bytes);
    // ...the missing one was recomputed identically, except for its wall time.
    let strip = |b: &[u8]| {
        let mut v: Value = serde_json::from_slice(b).unwrap();
        v.as_object_mut().unwrap().remove("seconds");
        v
    };
    assert_eq!(strip(&read(&dropped)), strip(&dropped_bytes));
    // Loaded trials must summarise exactly as fresh ones (this needs exact float
    // round trips through JSON: serde_json's `float_roundtrip` feature).
    assert_eq!(read_text(&out.join("summary.json")), summary);

    // Resuming with another configuration is refused.
    let (_d2, other) = setup(&TINY.replace("seed = 11", "seed = 5"));
    let o = run(&other, &out, &["--resume"]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("different configuration"),
        "{}",
        stderr(&o)
    );
}

/// A bad config fails with every word of `expect` in the message and leaves no folder.
fn assert_config_refused(name: &str, text: &str, expect: &[&str]) {
    let (dir, cfg) = setup(text);
    let out = dir.path().join("results");
    let o = run(&cfg, &out, &[]);
    let e = stderr(&o);
    assert!(!o.status.success(), "{name}: accepted");
    assert_eq!(o.status.code(), Some(1), "{name}: {e}");
    assert!(!e.contains("panicked"), "{name}: {e}");
    assert!(e.starts_with("error: "), "{name}: {e}");
    for w in expect {
        assert!(e.contains(w), "{name}: {w:?} missing in: {e}");
    }
    assert!(!out.exists(), "{name}: a results folder was left behind");
}

#[test]
fn config_errors_are_clear_and_leave_nothing_behind() {
    let cases: Vec<(&str, String, Vec<&str>)> = vec![
        (
            "malformed",
            TINY.replace("name = \"tiny\"", "name = \"tiny"),
            vec!["TOML parse error", "line 2"],
        ),
        (
            "unknown key",
            TINY.replace("seed = 11", "seed = 11\nsampels = 4"),
            vec!["unknown field `sampels`"],
        ),
        (
            "unknown setting key",
            TINY.replace("beta = 1e4", "beta = 1e4\nbetta = 2"),
            vec!["unknown field `betta`"],
        ),
        (
            "unknown task",
            TINY.replace("name = \"reaching\"", "name = \"juggling\""),
            vec!["\"juggling\"", "unknown task", "reaching"],
        ),
        (
            "unknown task option",
            TINY.replace(
                "name = \"reaching\"",
                "name = \"reaching\"\noptions = { n_lnks = 3 }",
            ),
            vec!["unknown field `n_lnks`"],
        ),
        (
            "unknown algorithm",
            TINY.replace("algorithm = \"reps\"", "algorithm = \"ppo\""),
            vec!["unknown variant `ppo`", "reps", "empowered"],
        ),
        (
            "samples = 0",
            TINY.replace("samples = 10", "samples = 0"),
            vec!["samples = 0", "at least 2"],
        ),
        (
            "samples = -3",
            TINY.replace("samples = 10", "samples = -3"),
            vec!["-3", "samples"],
        ),
        (
            "trials = 0",
            TINY.replace("trials = 2", "trials = 0"),
            vec!["trials = 0"],
        ),
        (
            "beta on reps",
            TINY.replace("algorithm = \"reps\"", "algorithm = \"reps\"\nbeta = 1.0"),
            vec![
                "line",
                "key `beta` is only valid with algorithm = \"empowered\"",
            ],
        ),
        (
            "missing beta",
            TINY.replace("beta = 1e4", ""),
            vec!["line", "missing field `beta`"],
        ),
        (
            "epsilon = 0",
            TINY.replace("seed = 11", "seed = 11\nepsilon = 0.0"),
            vec!["epsilon = 0", "> 0"],
        ),
        (
            "no features",
            TINY.replace("beta = 1e4", "beta = 1e4\nfeatures = { count = 0 }"),
            vec!["settings[1]", "features.count"],
        ),
        (
            "final_samples = 1",
            TINY.replace("final_samples = 4", "final_samples = 1"),
            vec!["final_samples = 1"],
        ),
        (
            "missing settings",
            TINY.split("[[settings]]").next().unwrap().to_string(),
            vec!["missing field `settings`"],
        ),
    ];
    for (name, text, expect) in &cases {
        assert_config_refused(name, text, expect);
    }
}

#[test]
fn a_missing_config_file_is_reported() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("results");
    let o = run(&dir.path().join("nope.toml"), &out, &[]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("cannot read"), "{}", stderr(&o));
    assert!(!out.exists());
}

#[test]
fn an_unwritable_results_folder_fails_cleanly() {
    let (dir, cfg) = setup(TINY);
    let file = dir.path().join("a-file");
    std::fs::write(&file, b"not a folder").unwrap();
    for out in [file.join("x"), PathBuf::from("/proc/forbidden/x")] {
        let o = run(&cfg, &out, &[]);
        let e = stderr(&o);
        assert!(!o.status.success(), "{}: accepted", out.display());
        assert!(!e.contains("panicked"), "{e}");
        assert!(
            e.contains("cannot create the results folder") && e.contains(&*out.to_string_lossy()),
            "{e}"
        );
        assert!(!out.exists());
    }
    assert_eq!(read(&file), b"not a folder");
}

/// The setting labels in a run's `summary.json`, in order.
fn summary_labels(out: &Path) -> Vec<String> {
    let summary: Value = serde_json::from_slice(&read(&out.join("summary.json"))).unwrap();
    summary
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["label"].as_str().unwrap().to_string())
        .collect()
}

#[test]
fn the_example_file_runs_and_is_quoted_in_the_docs() {
    let path = repo_root().join("examples/reaching-small.toml");
    let body = std::fs::read_to_string(&path).unwrap();
    let docs = std::fs::read_to_string(repo_root().join("docs/experiment-format.md")).unwrap();
    assert!(
        docs.contains(&format!("```toml\n{body}```")),
        "docs/experiment-format.md does not quote examples/reaching-small.toml verbatim"
    );
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("results");
    assert_ok(&run(&path, &out, &[]));
    assert_eq!(
        summary_labels(&out),
        ["REPS", "ES beta=1e4", "MORE", "CMA-ES"]
    );
    for slug in ["reps", "es_beta_1e4", "more", "cma-es"] {
        for k in 0..2 {
            assert!(out.join(format!("trials/{slug}/trial-{k}.json")).is_file());
            assert!(out.join(format!("trials/{slug}/trial-{k}.jsonl")).is_file());
        }
    }
}

/// The table-tennis example runs through `empowered run`; its final samples carry the
/// landing outcome inside the opponent's half, and its rewards are the task's.
#[test]
fn the_table_tennis_example_runs() {
    let path = repo_root().join("examples/table-tennis-small.toml");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("results");
    assert_ok(&run(&path, &out, &[]));
    assert_eq!(summary_labels(&out), ["REPS", "ES beta=1"]);
    let trial: Value =
        serde_json::from_slice(&read(&out.join("trials/es_beta_1/trial-1.json"))).unwrap();
    let samples = trial["final_samples"].as_array().unwrap();
    assert_eq!(samples.len(), 10);
    for s in samples {
        let o = s["outcome"].as_array().unwrap();
        let (x, y) = (o[0].as_f64().unwrap(), o[1].as_f64().unwrap());
        assert!(x.abs() <= 0.7625 && (0.0..=1.37).contains(&y), "{x} {y}");
        let r = s["reward"].as_f64().unwrap();
        assert!(r <= 20.0 && r.is_finite(), "{r}");
    }
}

/// The contextual example runs through `empowered run` with the store of every run: its
/// trials, their metrics (solver status in snake_case) and the held-out evaluation;
/// `--resume` reuses every trial; a contextual algorithm on a plain task is refused.
#[test]
fn the_contextual_example_runs_and_resumes() {
    let path = repo_root().join("examples/contextual-reaching-small.toml");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("results");
    let o = run(&path, &out, &[]);
    assert_ok(&o);
    assert!(String::from_utf8_lossy(&o.stdout).contains("cES β=1000"));
    let summary: Value = serde_json::from_slice(&read(&out.join("summary.json"))).unwrap();
    let labels: Vec<&str> = summary["summaries"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["label"].as_str().unwrap())
        .collect();
    assert_eq!(labels, ["cREPS", "cES β=1000"]);
    let log = String::from_utf8(read(&out.join("trials/ces_beta_1000/trial-1.jsonl"))).unwrap();
    assert_eq!(log.lines().count(), 3);
    for line in log.lines() {
        let r: Value = serde_json::from_str(line).unwrap();
        let status = r["solver_status"].as_str().unwrap();
        assert!(
            status.parse::<empowered::SolverStatus>().is_ok(),
            "{status}"
        );
        assert!(r["effective_sample_size"].as_f64().is_some());
    }
    let again = run(&path, &out, &["--resume"]);
    assert_ok(&again);
    let text = read_to_string_lossy(&path)
        .replace("name = \"contextual-reaching\"", "name = \"reaching\"");
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, text).unwrap();
    let o = run(&bad, &dir.path().join("bad"), &[]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("algorithm = \"contextual-reps\" cannot run on task \"reaching\""),
        "{}",
        stderr(&o)
    );
}

fn read_to_string_lossy(p: &Path) -> String {
    String::from_utf8_lossy(&read(p)).into_owned()
}

/// Pinned centres of the wrong dimension (reaching outcomes are 2-D).
const WRONG_CENTRES: &str = r#"
name = "pin"
trials = 1
iterations = 2
samples = 10
[task]
name = "reaching"
[[settings]]
algorithm = "empowered"
beta = 1.0
[settings.features]
centers = [[0.0, 0.0, 0.0]]
"#;

#[test]
fn task_dependent_errors_fail_cleanly() {
    let (dir, cfg) = setup(WRONG_CENTRES);
    let o = run(&cfg, &dir.path().join("results"), &[]);
    let e = stderr(&o);
    assert!(!o.status.success());
    assert!(!e.contains("panicked"), "{e}");
    assert!(
        e.contains("features.centers[0] has length 3, expected 2"),
        "{e}"
    );
}

#[test]
fn task_dependent_errors_leave_nothing_behind() {
    let (dir, cfg) = setup(WRONG_CENTRES);
    let out = dir.path().join("results");
    assert!(!run(&cfg, &out, &[]).status.success());
    assert!(!out.exists(), "a results folder was left behind");
}

#[test]
fn update_errors_are_reported_once() {
    let (dir, cfg) = setup(WRONG_CENTRES);
    let e = stderr(&run(&cfg, &dir.path().join("results"), &[]));
    assert_eq!(e.matches("has length 3").count(), 1, "{e}");
}
