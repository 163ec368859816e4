//! `empowered update`: the built binary on good and bad batches.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use serde_json::{json, Value};

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn example(name: &str) -> String {
    let p = repo_root().join("examples").join(name);
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// Runs `empowered update -` with `input` on stdin.
fn update_stdin(input: &str) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_empowered"))
        .args(["update", "-"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the binary starts");
    child
        .stdin
        .take()
        .expect("stdin")
        .write_all(input.as_bytes())
        .expect("write stdin");
    child.wait_with_output().expect("the binary finishes")
}

/// Runs `empowered update FILE`.
fn update_file(path: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_empowered"))
        .arg("update")
        .arg(path)
        .output()
        .expect("the binary runs")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8(bytes.to_vec()).expect("UTF-8 output")
}

/// A 2-D REPS batch of 6 samples.
fn reps_batch() -> Value {
    json!({
        "algorithm": "reps",
        "epsilon": 0.5,
        "distribution": {"mean": [0.0, 0.0], "cov": [[1.0, 0.2], [0.2, 0.5]]},
        "samples": [
            {"theta": [0.1, 0.2], "reward": 1.0},
            {"theta": [-0.3, 0.5], "reward": 0.2},
            {"theta": [0.5, -0.4], "reward": 0.7},
            {"theta": [0.9, 0.1], "reward": -0.5},
            {"theta": [-0.2, -0.8], "reward": 0.3},
            {"theta": [0.4, 0.6], "reward": 1.3}
        ]
    })
}

/// A 2-D Empowered Skills batch with 2-D outcomes in [-2, 2]².
fn empowered_batch() -> Value {
    let mut b = reps_batch();
    b["algorithm"] = json!("empowered");
    b["beta"] = json!(1.0);
    b["outcome_space"] = json!({"lower": [-2.0, -2.0], "upper": [2.0, 2.0]});
    for s in b["samples"].as_array_mut().unwrap() {
        let t = s["theta"].clone();
        s["outcome"] = json!([t[0].as_f64().unwrap() * 1.5, t[1].as_f64().unwrap() - 0.1]);
    }
    b
}

/// A 2-D Empowered Skills batch with three categories.
fn categories_batch() -> Value {
    let mut b = reps_batch();
    b["algorithm"] = json!("empowered");
    b["beta"] = json!(1.0);
    b["categories"] = json!(3);
    for (i, s) in b["samples"].as_array_mut().unwrap().iter_mut().enumerate() {
        s["outcome"] = json!([i % 3]);
    }
    b
}

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap_or_else(|| panic!("{v} is not an array"))
        .iter()
        .map(|x| x.as_f64().unwrap_or_else(|| panic!("{x} is not a number")))
        .collect()
}

/// Checks an answer for `input` and returns it parsed.
fn check_answer(input: &Value, out: &Output) -> Value {
    let stderr = text(&out.stderr);
    assert!(out.status.success(), "exit {:?}: {stderr}", out.status);
    assert!(!stderr.contains("panicked"), "{stderr}");
    let stdout = text(&out.stdout);
    let v: Value = serde_json::from_str(&stdout).expect("stdout is JSON");
    let n = input["samples"].as_array().unwrap().len();
    let d = input["distribution"]["mean"].as_array().unwrap().len();
    let eps = input["epsilon"].as_f64().unwrap_or(0.5);

    let w = numbers(&v["weights"]);
    assert_eq!(w.len(), n);
    assert!(w.iter().all(|&x| x.is_finite() && x >= 0.0), "{w:?}");
    let sum: f64 = w.iter().sum();
    assert!((sum - 1.0).abs() < 1e-9, "weights sum to {sum}");

    let kl = v["kl"].as_f64().expect("kl is a number");
    assert!(
        kl >= -1e-12 && kl <= eps * (1.0 + 1e-3),
        "kl {kl} > ε {eps}"
    );
    assert!(
        v["eta"].as_f64().is_some_and(f64::is_finite),
        "{}",
        v["eta"]
    );
    assert!(v["feature_residual"]
        .as_f64()
        .is_some_and(|r| r.is_finite() && r >= 0.0));
    assert!(numbers(&v["mu"]).iter().all(|x| x.is_finite()));
    assert!(v["converged"].is_boolean());

    let mean = numbers(&v["distribution"]["mean"]);
    assert_eq!(mean.len(), d);
    assert!(mean.iter().all(|x| x.is_finite()));
    let cov: Vec<Vec<f64>> = v["distribution"]["cov"]
        .as_array()
        .unwrap()
        .iter()
        .map(numbers)
        .collect();
    assert_eq!(cov.len(), d);
    for (i, row) in cov.iter().enumerate() {
        assert_eq!(row.len(), d);
        for j in 0..d {
            assert!(row[j].is_finite());
            let scale = row[j].abs().max(cov[j][i].abs()).max(1e-300);
            assert!(
                (row[j] - cov[j][i]).abs() <= 1e-12 * scale,
                "cov not symmetric: {cov:?}"
            );
        }
    }
    assert!(is_positive_definite(&cov), "cov not PD: {cov:?}");
    v
}

/// Cholesky without pivoting succeeds with positive pivots.
fn is_positive_definite(a: &[Vec<f64>]) -> bool {
    let n = a.len();
    let mut l = vec![vec![0.0; n]; n];
    for i in 0..n {
        for j in 0..=i {
            let s: f64 = (0..j).map(|k| l[i][k] * l[j][k]).sum();
            if i == j {
                let p = a[i][i] - s;
                if p.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
                    return false;
                }
                l[i][i] = p.sqrt();
            } else {
                l[i][j] = (a[i][j] - s) / l[j][j];
            }
        }
    }
    true
}

#[test]
fn is_positive_definite_can_fail() {
    assert!(is_positive_definite(&[vec![2.0, 1.0], vec![1.0, 2.0]]));
    assert!(!is_positive_definite(&[vec![1.0, 2.0], vec![2.0, 1.0]]));
    assert!(!is_positive_definite(&[vec![0.0]]));
}

#[test]
fn reps_round_trip() {
    let input = reps_batch();
    let v = check_answer(&input, &update_stdin(&input.to_string()));
    assert_eq!(v["report"]["algorithm"], "reps");
    assert_eq!(numbers(&v["mu"]).len(), 0);
    assert_eq!(v["feature_residual"].as_f64(), Some(0.0));
    // The best sample (reward 1.3) gets the largest weight.
    let w = numbers(&v["weights"]);
    let best = (0..w.len()).max_by(|&a, &b| w[a].total_cmp(&w[b])).unwrap();
    assert_eq!(best, 5, "{w:?}");
}

#[test]
fn empowered_round_trip_continuous_outcomes() {
    let input = empowered_batch();
    let v = check_answer(&input, &update_stdin(&input.to_string()));
    assert_eq!(v["report"]["algorithm"], "empowered");
    // Default: 20 features, but at most one centre per distinct outcome.
    let k = numbers(&v["mu"]).len();
    assert!((1..=20).contains(&k), "{k} multipliers");
}

#[test]
fn empowered_round_trip_categories() {
    let input = categories_batch();
    let v = check_answer(&input, &update_stdin(&input.to_string()));
    // One-hot features: one multiplier per category.
    assert_eq!(numbers(&v["mu"]).len(), 3);
}

#[test]
fn same_input_gives_byte_identical_output() {
    for input in [reps_batch(), empowered_batch(), categories_batch()] {
        let a = update_stdin(&input.to_string());
        let b = update_stdin(&input.to_string());
        assert!(a.status.success(), "{}", text(&a.stderr));
        assert!(!a.stdout.is_empty());
        assert_eq!(a.stdout, b.stdout);
    }
}

#[test]
fn stdin_and_file_give_the_same_answer() {
    let dir = tempfile::tempdir().unwrap();
    for (i, input) in [reps_batch(), empowered_batch()].iter().enumerate() {
        let path = dir.path().join(format!("batch-{i}.json"));
        std::fs::write(&path, input.to_string()).unwrap();
        let from_file = update_file(&path);
        let from_stdin = update_stdin(&input.to_string());
        check_answer(input, &from_file);
        assert_eq!(from_file.stdout, from_stdin.stdout);
    }
    // Without an argument, the input is stdin too.
    let input = reps_batch().to_string();
    let mut child = Command::new(env!("CARGO_BIN_EXE_empowered"))
        .arg("update")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(input.as_bytes())
        .unwrap();
    let implicit = child.wait_with_output().unwrap();
    assert_eq!(implicit.stdout, update_stdin(&input).stdout);
}

#[test]
fn pinned_features_are_honoured() {
    let mut input = empowered_batch();
    input["features"] = json!({
        "centers": [[-1.0, -1.0], [1.0, 1.0], [0.0, 0.0]],
        "widths": [0.7, 0.7, 0.7]
    });
    let pinned = check_answer(&input, &update_stdin(&input.to_string()));
    assert_eq!(numbers(&pinned["mu"]).len(), 3, "one multiplier per centre");

    // Other widths change the answer: the widths are used, not just counted.
    input["features"]["widths"] = json!([0.3, 1.5, 0.9]);
    let other = check_answer(&input, &update_stdin(&input.to_string()));
    assert_eq!(numbers(&other["mu"]).len(), 3);
    assert_ne!(pinned["weights"], other["weights"]);

    // Centres without widths use the median rule.
    input["features"] = json!({"centers": [[0.5, 0.5], [-0.5, 0.0]]});
    let median = check_answer(&input, &update_stdin(&input.to_string()));
    assert_eq!(numbers(&median["mu"]).len(), 2);
}

#[test]
fn equal_rewards_still_give_a_valid_update() {
    for mut input in [reps_batch(), empowered_batch(), categories_batch()] {
        for s in input["samples"].as_array_mut().unwrap() {
            s["reward"] = json!(-3.0);
        }
        let v = check_answer(&input, &update_stdin(&input.to_string()));
        if input["algorithm"] == "reps" {
            let w = numbers(&v["weights"]);
            assert!(w.iter().all(|x| (x - 1.0 / 6.0).abs() < 1e-9), "{w:?}");
        }
    }
}

#[test]
fn extreme_but_finite_inputs_give_valid_updates() {
    let cases: Vec<(&str, Value)> = vec![
        (
            "rewards ±1e100",
            with_value(reps_batch(), |v| {
                v["samples"][0]["reward"] = json!(1e100);
                v["samples"][1]["reward"] = json!(-1e100);
            }),
        ),
        (
            "identical thetas",
            with_value(empowered_batch(), |v| {
                for s in v["samples"].as_array_mut().unwrap() {
                    s["theta"] = json!([0.3, -0.2]);
                }
            }),
        ),
        (
            "identical outcomes",
            with_value(empowered_batch(), |v| {
                for s in v["samples"].as_array_mut().unwrap() {
                    s["outcome"] = json!([0.5, 0.5]);
                }
            }),
        ),
        (
            "tiny epsilon",
            with_value(empowered_batch(), |v| v["epsilon"] = json!(1e-6)),
        ),
        (
            "two samples",
            with_value(empowered_batch(), |v| {
                v["samples"].as_array_mut().unwrap().truncate(2)
            }),
        ),
        (
            "tiny covariance",
            with_value(reps_batch(), |v| {
                v["distribution"]["cov"] = json!([[1e-12, 0.0], [0.0, 1e-12]])
            }),
        ),
        (
            "huge beta",
            with_value(empowered_batch(), |v| v["beta"] = json!(1e6)),
        ),
    ];
    for (name, input) in cases {
        let out = update_stdin(&input.to_string());
        assert!(out.status.success(), "{name}: {}", text(&out.stderr));
        check_answer(&input, &out);
    }
    // An outcome outside the box is clamped onto it, and the report says so.
    let input = with_value(empowered_batch(), |v| {
        v["samples"][0]["outcome"] = json!([5.0, 0.0])
    });
    let v = check_answer(&input, &update_stdin(&input.to_string()));
    assert_eq!(v["report"]["clamped_outcomes"], 1);
    assert!(v["report"]["notes"].to_string().contains("clamped"), "{v}");
}

fn huge_rewards() -> Value {
    with_value(reps_batch(), |v| {
        v["samples"][0]["reward"] = json!(1e300);
        v["samples"][1]["reward"] = json!(-1e300);
    })
}

#[test]
fn rewards_too_large_to_standardise_are_refused_not_answered_with_null() {
    // The reward scale overflows (the variance of ±1e300 is infinite), and the answer
    // would carry `"eta": null`. Until `standardize` is fixed, it is refused.
    let input = huge_rewards();
    let out = update_stdin(&input.to_string());
    if out.status.success() {
        // Once the algorithm crate copes, this must be a valid update.
        check_answer(&input, &out);
    } else {
        assert_refused("±1e300", &input.to_string(), &["non-finite", "rescale"]);
    }
}

#[test]
fn huge_rewards_give_a_valid_update() {
    let input = huge_rewards();
    let v = check_answer(&input, &update_stdin(&input.to_string()));
    assert!(v["kl"].as_f64().unwrap() > 0.1, "uniform weights: {v}");
}

#[test]
fn every_example_file_runs_and_is_quoted_in_the_docs() {
    let docs = std::fs::read_to_string(repo_root().join("docs/update-format.md")).unwrap();
    for name in [
        "update-reps.json",
        "update-empowered.json",
        "update-categories.json",
    ] {
        let body = example(name);
        assert!(
            docs.contains(&format!("```json\n{body}```")),
            "docs/update-format.md does not quote examples/{name} verbatim"
        );
        let input: Value = serde_json::from_str(&body).unwrap();
        let out = update_file(&repo_root().join("examples").join(name));
        let v = check_answer(&input, &out);
        if name == "update-empowered.json" {
            assert_eq!(numbers(&v["mu"]).len(), 5, "the docs promise 5 multipliers");
        }
    }
}

// ---------------------------------------------------------------- bad inputs

/// Runs a bad input and checks that it fails cleanly with every word of `expect`
/// in the message.
fn assert_refused(name: &str, input: &str, expect: &[&str]) {
    let out = update_stdin(input);
    let stderr = text(&out.stderr);
    let stdout = text(&out.stdout);
    assert!(!out.status.success(), "{name}: accepted: {stdout}");
    assert_eq!(out.status.code(), Some(1), "{name}: {stderr}");
    assert!(!stderr.contains("panicked"), "{name}: {stderr}");
    assert!(stdout.is_empty(), "{name}: stdout {stdout}");
    assert!(stderr.starts_with("error: "), "{name}: {stderr}");
    for word in expect {
        assert!(
            stderr.contains(word),
            "{name}: {word:?} missing in: {stderr}"
        );
    }
}

fn with(v: Value, f: impl FnOnce(&mut Value)) -> String {
    with_value(v, f).to_string()
}

fn with_value(mut v: Value, f: impl FnOnce(&mut Value)) -> Value {
    f(&mut v);
    v
}

#[test]
fn non_finite_and_non_numeric_rewards_are_refused() {
    // JSON has no NaN: an overflowing literal is the closest a client can send.
    let overflow = reps_batch()
        .to_string()
        .replacen("\"reward\":1.0", "\"reward\":1e400", 1);
    assert!(overflow.contains("1e400"));
    assert_refused("1e400", &overflow, &["number out of range", "finite"]);
    let neg = overflow.replacen("1e400", "-1e400", 1);
    assert_refused("-1e400", &neg, &["number out of range", "finite"]);
    let nan = overflow.replacen("1e400", "NaN", 1);
    assert_refused("NaN literal", &nan, &["invalid update input"]);
    for (name, bad) in [("string", json!("1.0")), ("null", Value::Null)] {
        let input = with(reps_batch(), |v| v["samples"][2]["reward"] = bad);
        assert_refused(name, &input, &["invalid type", "expected f64"]);
    }
    let input = with(reps_batch(), |v| {
        v["samples"][2].as_object_mut().unwrap().remove("reward");
    });
    assert_refused("missing reward", &input, &["missing field `reward`"]);
}

#[test]
fn non_finite_outcomes_and_parameters_are_refused() {
    let overflow =
        empowered_batch()
            .to_string()
            .replacen("\"outcome\":[", "\"outcome\":[1e400,", 1);
    assert_refused("outcome 1e400", &overflow, &["number out of range"]);
    let input = with(empowered_batch(), |v| {
        v["samples"][0]["outcome"] = json!([null, 0.0])
    });
    assert_refused("outcome null", &input, &["invalid type: null"]);
    let overflow = reps_batch()
        .to_string()
        .replacen("\"theta\":[", "\"theta\":[-1e999,", 1);
    assert_refused("theta -1e999", &overflow, &["number out of range"]);
    let overflow = reps_batch()
        .to_string()
        .replacen("\"mean\":[0.0", "\"mean\":[1e400", 1);
    assert_refused("mean 1e400", &overflow, &["number out of range"]);
}

#[test]
fn length_mismatches_are_refused() {
    let input = with(reps_batch(), |v| v["samples"][3]["theta"] = json!([0.1]));
    assert_refused("short theta", &input, &["length mismatch", "theta 3"]);
    let input = with(empowered_batch(), |v| {
        v["samples"][0]["theta"] = json!([0.1, 0.2, 0.3])
    });
    assert_refused("long theta", &input, &["length mismatch", "theta 0"]);
    let input = with(reps_batch(), |v| {
        v["distribution"]["cov"] = json!([[1.0, 0.0]])
    });
    assert_refused("cov 1x2", &input, &["length mismatch", "covariance"]);
    let input = with(reps_batch(), |v| {
        v["distribution"]["cov"] = json!([[1.0, 0.0], [0.0]])
    });
    assert_refused(
        "ragged cov",
        &input,
        &["length mismatch", "covariance row 1"],
    );
    let input = with(reps_batch(), |v| {
        v["distribution"]["cov"] = json!([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    });
    assert_refused("cov 3x3", &input, &["length mismatch", "covariance"]);
    let input = with(empowered_batch(), |v| {
        v["samples"][4]["outcome"] = json!([0.1])
    });
    assert_refused("outcome dim", &input, &["length mismatch", "outcome 4"]);
    let input = with(empowered_batch(), |v| {
        v["outcome_space"]["upper"] = json!([2.0])
    });
    assert_refused("box dims", &input, &["length mismatch", "upper"]);
    let input = with(empowered_batch(), |v| {
        v["features"] = json!({"centers": [[0.0]]})
    });
    assert_refused(
        "centre dim",
        &input,
        &["length mismatch", "features.centers[0]"],
    );
    let input = with(empowered_batch(), |v| {
        v["features"] = json!({"centers": [[0.0, 0.0], [1.0, 1.0]], "widths": [1.0]})
    });
    assert_refused("widths", &input, &["length mismatch", "widths"]);
}

#[test]
fn too_few_samples_are_refused() {
    for n in [0, 1] {
        for batch in [reps_batch(), empowered_batch()] {
            let input = with(batch, |v| v["samples"].as_array_mut().unwrap().truncate(n));
            assert_refused(&format!("{n} samples"), &input, &["at least 2 samples"]);
        }
    }
}

#[test]
fn bad_covariances_are_refused() {
    let input = with(reps_batch(), |v| {
        v["distribution"]["cov"] = json!([[1.0, 2.0], [2.0, 1.0]])
    });
    assert_refused("indefinite", &input, &["not symmetric positive definite"]);
    let input = with(reps_batch(), |v| {
        v["distribution"]["cov"] = json!([[0.0, 0.0], [0.0, 1.0]])
    });
    assert_refused("singular", &input, &["not symmetric positive definite"]);
    let input = with(reps_batch(), |v| {
        v["distribution"]["cov"] = json!([[1.0, 0.5], [0.0, 1.0]])
    });
    assert_refused("asymmetric", &input, &["not symmetric"]);
    let input = with(reps_batch(), |v| {
        v["distribution"] = json!({"mean": [], "cov": []});
        for s in v["samples"].as_array_mut().unwrap() {
            s["theta"] = json!([]);
        }
    });
    assert_refused("dimension 0", &input, &["dimension"]);
}

#[test]
fn bad_epsilon_and_beta_are_refused() {
    for eps in [0.0, -0.5] {
        for batch in [reps_batch(), empowered_batch()] {
            let input = with(batch, |v| v["epsilon"] = json!(eps));
            assert_refused(&format!("ε = {eps}"), &input, &["`epsilon`", "> 0"]);
        }
    }
    let input = with(empowered_batch(), |v| v["beta"] = json!(-1.0));
    assert_refused("β < 0", &input, &["`beta`", "≥ 0"]);
    // β means nothing to REPS: refused rather than ignored.
    let input = with(reps_batch(), |v| v["beta"] = json!(-1.0));
    assert_refused("β with reps", &input, &["`beta`", "empowered"]);
}

#[test]
fn bad_outcome_boxes_are_refused() {
    let input = with(empowered_batch(), |v| {
        v["outcome_space"] = json!({"lower": [], "upper": []})
    });
    assert_refused("empty box", &input, &["outcome", "no dimensions"]);
    let input = with(empowered_batch(), |v| {
        v["outcome_space"] = json!({"lower": [2.0, -2.0], "upper": [-2.0, 2.0]})
    });
    assert_refused("inverted box", &input, &["dimension 0", "inverted"]);
    let input = with(empowered_batch(), |v| {
        v["outcome_space"] = json!({"lower": [-2.0, 1.0], "upper": [2.0, 1.0]})
    });
    assert_refused("flat box", &input, &["dimension 1", "empty"]);
    let input = with(empowered_batch(), |v| v["categories"] = json!(3));
    assert_refused("box and categories", &input, &["not both"]);
    let input = with(empowered_batch(), |v| {
        v.as_object_mut().unwrap().remove("outcome_space");
    });
    assert_refused(
        "no outcome space",
        &input,
        &["`outcome_space`", "`categories`"],
    );
    let input = with(categories_batch(), |v| v["categories"] = json!(1));
    assert_refused("one category", &input, &["`categories`", "at least 2"]);
    let input = with(categories_batch(), |v| {
        v["samples"][1]["outcome"] = json!([3])
    });
    assert_refused("category index", &input, &["outcome 1 is 3", "0..3"]);
    let input = with(categories_batch(), |v| {
        v["features"] = json!({"centers": [[0.0]]})
    });
    assert_refused(
        "features with categories",
        &input,
        &["`features`", "continuous"],
    );
}

#[test]
fn unknown_algorithm_and_unknown_keys_are_refused() {
    let input = with(reps_batch(), |v| v["algorithm"] = json!("ppo"));
    assert_refused(
        "algorithm",
        &input,
        &["\"ppo\"", "\"reps\"", "\"empowered\""],
    );
    let input = with(reps_batch(), |v| v["epsilom"] = json!(0.3));
    assert_refused("top-level key", &input, &["unknown field `epsilom`"]);
    let input = with(reps_batch(), |v| v["samples"][0]["rewrd"] = json!(0.3));
    assert_refused("sample key", &input, &["unknown field `rewrd`"]);
    let input = with(reps_batch(), |v| v["distribution"]["covariance"] = json!(1));
    assert_refused("distribution key", &input, &["unknown field `covariance`"]);
    let input = with(empowered_batch(), |v| v["matching"] = json!("fuzzy"));
    assert_refused("matching", &input, &["unknown variant `fuzzy`"]);
    let input = with(reps_batch(), |v| {
        v.as_object_mut().unwrap().remove("algorithm");
    });
    assert_refused("no algorithm", &input, &["missing field `algorithm`"]);
}

#[test]
fn keys_the_algorithm_would_ignore_are_refused() {
    let empowered_only = [
        ("beta", json!(1.0)),
        ("outcome_space", json!({"lower": [-1.0], "upper": [1.0]})),
        ("categories", json!(3)),
        ("features", json!({"centers": [[0.0]]})),
        ("feature_count", json!(5)),
        ("grid_points_per_dim", json!(16)),
        ("matching", json!("exact")),
    ];
    for (key, value) in empowered_only {
        let input = with(reps_batch(), |v| v[key] = value);
        assert_refused(key, &input, &[&format!("`{key}`"), "\"empowered\""]);
    }
    for (key, value) in [
        ("features", json!({"centers": [[0.0]]})),
        ("feature_count", json!(5)),
        ("grid_points_per_dim", json!(16)),
    ] {
        let input = with(categories_batch(), |v| v[key] = value);
        assert_refused(key, &input, &[&format!("`{key}`"), "continuous"]);
    }
    let input = with(empowered_batch(), |v| {
        v["features"] = json!({"centers": [[0.0, 0.0]]});
        v["feature_count"] = json!(5);
    });
    assert_refused(
        "feature_count and features",
        &input,
        &["`feature_count`", "pins"],
    );
    // Outcomes are allowed with REPS (the same batch can feed both algorithms).
    let mut input = empowered_batch();
    input["algorithm"] = json!("reps");
    input.as_object_mut().unwrap().remove("beta");
    input.as_object_mut().unwrap().remove("outcome_space");
    check_answer(&input, &update_stdin(&input.to_string()));
}

#[test]
fn missing_outcome_for_empowered_is_refused() {
    let input = with(empowered_batch(), |v| {
        v["samples"][2].as_object_mut().unwrap().remove("outcome");
    });
    assert_refused("missing outcome", &input, &["samples[2]", "`outcome`"]);
}

#[test]
fn malformed_documents_and_missing_files_are_refused() {
    assert_refused("empty", "", &["invalid update input", "EOF"]);
    assert_refused(
        "truncated",
        "{\"algorithm\": \"reps\"",
        &["invalid update input"],
    );
    assert_refused("array", "[1, 2]", &["invalid update input"]);
    let out = update_file(Path::new("/nonexistent/batch.json"));
    let stderr = text(&out.stderr);
    assert!(!out.status.success());
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(
        stderr.contains("cannot read /nonexistent/batch.json"),
        "{stderr}"
    );
}

#[test]
fn a_closed_stdout_is_not_a_panic() {
    let mut child = Command::new(env!("CARGO_BIN_EXE_empowered"))
        .args(["update", "-"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Close the reading end first; the binary blocks on stdin until then, so it always
    // writes into a closed pipe.
    drop(child.stdout.take());
    let mut stdin = child.stdin.take().unwrap();
    stdin
        .write_all(reps_batch().to_string().as_bytes())
        .unwrap();
    drop(stdin);
    let out = child.wait_with_output().unwrap();
    let stderr = text(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_ne!(out.status.code(), Some(101), "{stderr}");
}
