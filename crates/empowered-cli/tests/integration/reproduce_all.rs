//! `empowered reproduce all` from the built binary on a tiny budget: every part in its
//! folder, `report.html` and `report.md` beside them, the commit in the report; then
//! `--resume` reuses every trial, the contextual experiment's included.

use std::process::Command;

#[test]
fn reproduce_all_writes_the_report() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("all");
    let run = Command::new(env!("CARGO_BIN_EXE_empowered"))
        .args([
            "reproduce",
            "all",
            "--trials",
            "1",
            "--iterations",
            "2",
            "--quiet",
        ])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(stdout.contains("checked claims hold ("), "{stdout}");
    for f in [
        "report.html",
        "report.md",
        "reaching/table_5_1.md",
        "table-tennis/table_5_2.md",
        "contextual/table_contextual.md",
        "contextual/reaching/trials/creps/trial-0.jsonl",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let commit = env!("EMPOWERED_COMMIT");
    assert!(!commit.is_empty() && html.contains(commit.split(' ').next().unwrap()));
    assert!(html.contains("reproduce all --trials 1 --iterations 2"));

    // Run again without --resume: refused; with it, nothing is run again.
    let again = |extra: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_empowered"))
            .args([
                "reproduce",
                "contextual",
                "--trials",
                "1",
                "--iterations",
                "2",
            ])
            .args(extra)
            .arg("--out")
            .arg(out.join("contextual"))
            .output()
            .unwrap()
    };
    let refused = again(&["--quiet"]);
    assert!(!refused.status.success());
    assert!(String::from_utf8_lossy(&refused.stderr).contains("--resume"));
    let resumed = again(&["--quiet", "--resume"]);
    let stdout = String::from_utf8_lossy(&resumed.stdout);
    assert!(
        resumed.status.success(),
        "{}",
        String::from_utf8_lossy(&resumed.stderr)
    );
    assert!(stdout.contains("10 trials resumed"), "{stdout}");

    // Bad input is refused before anything runs.
    let bad = Command::new(env!("CARGO_BIN_EXE_empowered"))
        .args(["reproduce", "all", "--trials", "0", "--quiet", "--out"])
        .arg(dir.path().join("bad"))
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--trials must be at least 1"));
    assert!(!dir.path().join("bad").exists());
}
