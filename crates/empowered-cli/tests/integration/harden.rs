//! Regression tests of issue 10 through the built binary: budgets refuse before anything
//! is written, result names stay inside `results/`, `--force`, resume provenance, stale
//! temporaries, progress without a terminal, and `update`'s first-run behaviour.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

const TINY: &str = r#"
name = "tiny"
seed = 11
trials = 2
iterations = 2
samples = 8
final_samples = 3

[task]
name = "reaching"

[[settings]]
algorithm = "reps"
"#;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_empowered"))
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn assert_ok(o: &Output) {
    assert!(o.status.success(), "exit {:?}: {}", o.status, stderr(o));
}

fn setup(text: &str) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("experiment.toml");
    std::fs::write(&cfg, text).unwrap();
    (dir, cfg)
}

fn run(config: &Path, out: &Path, extra: &[&str]) -> Output {
    bin()
        .arg("run")
        .arg(config)
        .arg("--out")
        .arg(out)
        .args(extra)
        .stdin(Stdio::null())
        .output()
        .unwrap()
}

#[test]
fn huge_sizes_are_refused_before_any_file_is_written() {
    // 10^9 samples, iterations, trials, final samples or pool size, or n_basis = 10^8,
    // aborted on memory and left a config.toml behind.
    let cases = [
        ("samples = 8", "samples = 1000000000"),
        ("iterations = 2", "iterations = 1000000000"),
        ("trials = 2", "trials = 1000000000"),
        ("final_samples = 3", "final_samples = 1000000000"),
        (
            "algorithm = \"reps\"",
            "algorithm = \"more\"\npool_size = 1000000000",
        ),
        (
            "name = \"reaching\"",
            "name = \"reaching\"\n[task.options.dmp]\nn_basis = 100000000",
        ),
    ];
    for (from, to) in cases {
        let (dir, cfg) = setup(&TINY.replace(from, to));
        let out = dir.path().join("out");
        let start = std::time::Instant::now();
        let o = run(&cfg, &out, &["--quiet"]);
        assert!(!o.status.success(), "{to}");
        let e = stderr(&o);
        assert!(
            !e.contains("panicked") && !e.contains("memory allocation"),
            "{e}"
        );
        assert!(
            e.contains("budget") || e.contains("limit"),
            "{to}: the message names the limit: {e}"
        );
        assert!(!out.exists(), "{to}: nothing is created before the check");
        assert!(start.elapsed().as_secs() < 10, "{to}");
    }
}

#[test]
fn a_raised_budget_is_accepted() {
    let (dir, cfg) = setup(&TINY.replace("final_samples = 3", "final_samples = 60000"));
    let out = dir.path().join("out");
    let o = run(&cfg, &out, &["--quiet", "--max-memory", "1MiB"]);
    assert!(
        stderr(&o).contains("above the budget of 1.00 MiB"),
        "{}",
        stderr(&o)
    );
    assert!(!out.exists());
    let (dir, cfg) = setup(TINY);
    let o = run(
        &cfg,
        &dir.path().join("out"),
        &["--quiet", "--max-memory", "2GiB"],
    );
    assert_ok(&o);
    let o = run(&cfg, &dir.path().join("o2"), &["--max-memory", "lots"]);
    assert!(stderr(&o).contains("unknown unit"), "{}", stderr(&o));
}

#[test]
fn names_that_are_not_one_plain_folder_are_refused() {
    // `..` wrote into the current folder and `.` straight into results/.
    for name in ["..", ".", "a/b", "../x", "/abs", "a\\\\b", "c:d", ""] {
        let (dir, cfg) = setup(&TINY.replace("name = \"tiny\"", &format!("name = \"{name}\"")));
        let o = bin()
            .current_dir(dir.path())
            .arg("run")
            .arg(&cfg)
            .arg("--quiet")
            .output()
            .unwrap();
        assert!(!o.status.success(), "name {name:?} was accepted");
        assert!(stderr(&o).contains("name ="), "{name:?}: {}", stderr(&o));
        assert!(!dir.path().join("results").exists(), "{name:?}");
        assert!(!dir.path().join("trials").exists(), "{name:?}");
    }
}

#[test]
fn rerunning_asks_for_resume_or_force_and_force_replaces() {
    let (dir, cfg) = setup(TINY);
    let out = dir.path().join("out");
    assert_ok(&run(&cfg, &out, &["--quiet"]));
    let o = run(&cfg, &out, &["--quiet"]);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(e.contains("--resume") && e.contains("--force"), "{e}");
    // A stray file of ours from the old run is replaced, the user's own files stay.
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let records = |p: &Path| {
        let v: serde_json::Value = serde_json::from_slice(&std::fs::read(p).unwrap()).unwrap();
        v["records"].clone()
    };
    let trial = out.join("trials/reps/trial-0.json");
    let before = records(&trial);
    std::fs::write(out.join("trials/reps/trial-7.json"), b"{}").unwrap();
    assert_ok(&run(&cfg, &out, &["--quiet", "--force"]));
    assert_eq!(records(&trial), before);
    assert!(
        !out.join("trials/reps/trial-7.json").exists(),
        "--force replaces old trials"
    );
    assert!(out.join("notes.txt").exists());
    let o = run(&cfg, &out, &["--quiet", "--force", "--resume"]);
    assert!(!o.status.success());
}

#[test]
fn resume_refuses_trials_of_another_seed_even_without_config_toml() {
    let (dir, cfg) = setup(TINY);
    let out = dir.path().join("out");
    assert_ok(&run(&cfg, &out, &["--quiet"]));
    std::fs::remove_file(out.join("config.toml")).unwrap();
    let other = dir.path().join("other.toml");
    std::fs::write(&other, TINY.replace("seed = 11", "seed = 5")).unwrap();
    let o = run(&other, &out, &["--quiet", "--resume"]);
    assert!(!o.status.success(), "reused trials of seed 11 as seed 5");
    let e = stderr(&o);
    assert!(e.contains("seed 11 there, 5 now"), "{e}");
    // The same configuration resumes.
    assert_ok(&run(&cfg, &out, &["--quiet", "--resume"]));
}

#[test]
fn stale_temporaries_are_removed_on_the_next_run() {
    let (dir, cfg) = setup(TINY);
    let out = dir.path().join("out");
    assert_ok(&run(&cfg, &out, &["--quiet"]));
    let stale = [
        out.join(".summary.json.tmp-999999"),
        out.join("trials/reps/.trial-1.json.tmp-424242"),
        out.join(".write-probe"),
    ];
    for p in &stale {
        std::fs::write(p, b"half").unwrap();
    }
    std::fs::remove_file(out.join("trials/reps/trial-1.json")).unwrap();
    assert_ok(&run(&cfg, &out, &["--quiet", "--resume"]));
    for p in &stale {
        assert!(!p.exists(), "{} was left behind", p.display());
    }
    assert!(out.join("trials/reps/trial-1.json").exists());
}

#[test]
fn without_a_terminal_each_finished_trial_prints_a_line() {
    let (dir, cfg) = setup(TINY);
    let o = run(&cfg, &dir.path().join("out"), &[]);
    assert_ok(&o);
    let e = stderr(&o);
    assert_eq!(e.matches("finished: REPS trial").count(), 2, "{e}");
    assert!(e.contains("trial 2/2"), "{e}");
}

#[test]
fn update_reads_a_pipe_refuses_non_utf8_and_points_to_the_docs() {
    let mut child = bin()
        .arg("update")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    use std::io::Write;
    child
        .stdin
        .take()
        .unwrap()
        .write_all(&[b'{', 0xff, 0xfe, b'}'])
        .unwrap();
    let o = child.wait_with_output().unwrap();
    assert!(!o.status.success());
    assert!(stderr(&o).contains("not UTF-8"), "{}", stderr(&o));
    let help = bin().args(["update", "--help"]).output().unwrap();
    let text = String::from_utf8_lossy(&help.stdout);
    assert!(text.contains("docs/update-format.md") && text.contains("--max-memory"));
    let help = bin().args(["run", "--help"]).output().unwrap();
    let text = String::from_utf8_lossy(&help.stdout);
    assert!(text.contains("docs/experiment-format.md") && text.contains("--force"));
    assert!(text.contains("default: results/<name>"), "{text}");
}

#[test]
fn update_budget_flags_apply() {
    let batch = r#"{"algorithm": "empowered", "beta": 1.0, "categories": 1000,
        "distribution": {"mean": [0.0], "cov": [[1.0]]},
        "samples": [{"theta": [0.1], "reward": 1.0, "outcome": [0]},
                    {"theta": [0.2], "reward": 0.5, "outcome": [1]},
                    {"theta": [0.3], "reward": 0.1, "outcome": [2]}]}"#;
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("b.json");
    std::fs::write(&p, batch).unwrap();
    let o = bin().arg("update").arg(&p).output().unwrap();
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(
        e.contains("categories = 1000") && e.contains("--max-work"),
        "{e}"
    );
    let o = bin()
        .arg("update")
        .arg(&p)
        .args(["--max-memory", "100"])
        .output()
        .unwrap();
    assert!(stderr(&o).contains("memory budget"), "{}", stderr(&o));
}

/// `reproduce table-tennis --reward` takes the two readings only, and says so.
#[test]
fn table_tennis_reward_flag() {
    let help = bin()
        .args(["reproduce", "table-tennis", "--help"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&help.stdout);
    assert!(
        text.contains("--reward") && text.contains("capped") && text.contains("offset"),
        "{text}"
    );
    let o = bin()
        .args(["reproduce", "table-tennis", "--reward", "flat", "--quiet"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(
        e.contains("invalid value 'flat'") && e.contains("capped"),
        "{e}"
    );
}
