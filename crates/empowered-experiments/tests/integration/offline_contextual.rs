//! `empowered update` with contexts: both algorithms answer, and bad documents are errors.

use empowered_experiments::offline_contextual::{is_contextual, update_json_contextual};

fn document(algorithm: &str, extra: &str) -> String {
    let contexts: Vec<String> = (0..30)
        .map(|i| format!("[{}]", (i % 10) as f64 / 5.0 - 1.0))
        .collect();
    let samples: Vec<String> = (0..30)
        .map(|i| {
            let c = (i % 10) as f64 / 5.0 - 1.0;
            let t0 = ((i * 7) % 11) as f64 / 5.0 - 1.0;
            let t1 = ((i * 3) % 13) as f64 / 6.0 - 1.0;
            let r = -(t0 - c).powi(2) - t1 * t1;
            format!(
                r#"{{"theta": [{t0}, {t1}], "reward": {r}, "outcome": [{}, {}]}}"#,
                0.5 * t0,
                0.5 * t1
            )
        })
        .collect();
    format!(
        r#"{{"algorithm": "{algorithm}", "epsilon": 0.5,
          "policy": {{"offset": [0.0, 0.0], "gain": [[0.0], [0.0]], "cov": [[1.0, 0.0], [0.0, 1.0]]}},
          "contexts": [{}], "samples": [{}]{extra}}}"#,
        contexts.join(","),
        samples.join(",")
    )
}

#[test]
fn both_contextual_algorithms_answer() {
    let reps = document("contextual_reps", "");
    assert!(is_contextual(&reps));
    let out: serde_json::Value =
        serde_json::from_str(&update_json_contextual(&reps).unwrap()).unwrap();
    assert!(out["kl"].as_f64().unwrap() <= 0.5 * (1.0 + 1e-9));
    // θ₀ should follow the context: a positive gain.
    assert!(out["policy"]["gain"][0][0].as_f64().unwrap() > 0.0);
    let es = document(
        "contextual_empowered",
        r#", "beta": 0.1, "outcome_space": {"lower": [-1.0, -1.0], "upper": [1.0, 1.0]}, "grid_points_per_dim": 16"#,
    );
    let out: serde_json::Value =
        serde_json::from_str(&update_json_contextual(&es).unwrap()).unwrap();
    assert_eq!(out["weights"].as_array().unwrap().len(), 30);
    assert!(out["feature_residual"].as_f64().unwrap().is_finite());
    assert!(!is_contextual(r#"{"algorithm": "reps"}"#));
    assert!(!is_contextual("not json"));
}

#[test]
fn bad_contextual_documents_are_errors() {
    // REPS with keys only Empowered Skills uses.
    assert!(update_json_contextual(&document("contextual_reps", r#", "beta": 1.0"#)).is_err());
    // Empowered Skills without its outcome region.
    assert!(update_json_contextual(&document("contextual_empowered", "")).is_err());
    assert!(update_json_contextual(&document("contextual_more", "")).is_err());
    // One context too few.
    let doc = document("contextual_reps", "").replacen("[-1],", "", 1);
    assert!(update_json_contextual(&doc).is_err());
    // A gain of the wrong shape, and an unknown key.
    let doc = document("contextual_reps", "").replace(
        r#""gain": [[0.0], [0.0]]"#,
        r#""gain": [[0.0, 1.0], [0.0]]"#,
    );
    assert!(update_json_contextual(&doc).is_err());
    assert!(update_json_contextual(&document("contextual_reps", r#", "bogus": 1"#)).is_err());
    // A covariance that is not positive definite.
    let doc = document("contextual_reps", "")
        .replace("[[1.0, 0.0], [0.0, 1.0]]", "[[1.0, 2.0], [2.0, 1.0]]");
    assert!(update_json_contextual(&doc).is_err());
}
