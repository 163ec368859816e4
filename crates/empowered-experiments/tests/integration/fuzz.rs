//! Fuzz-style property tests of `empowered update` (through the library entry point):
//! random and adversarial batches must get either a clean error or a valid answer
//! (finite numbers, KL ≤ ε(1 + 1e-6), SPD covariance, weights summing to 1), within a
//! time and memory bound. The minimised reproducers of issue 10's defects are kept as
//! regression tests below.
//!
//! `cargo test` runs a few hundred cases; `EMPOWERED_FUZZ_SOAK=1` runs 20,000 per
//! property (and `EMPOWERED_FUZZ_CASES=N` any number).

use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use empowered::{Budget, Gaussian, GaussianRepr, Matching};
use empowered_experiments::offline::{
    update_json_with, update_with, BoxIn, FeaturesIn, SampleIn, UpdateInput, UpdateOutput,
};
use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};

/// A budget well below the default, so that each case is refused or answered fast.
fn fuzz_budget() -> Budget {
    Budget {
        max_memory_bytes: 256.0 * 1024.0 * 1024.0,
        max_work_flops: 2e9,
    }
}

/// A case may take this long: far above what the budget allows.
const TIME_BOUND: Duration = Duration::from_secs(10);
/// Peak resident memory of the whole test process may not exceed this.
const MEMORY_BOUND_KIB: u64 = 2 * 1024 * 1024;

fn cases() -> u32 {
    if let Some(n) = std::env::var("EMPOWERED_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
    {
        return n;
    }
    if std::env::var_os("EMPOWERED_FUZZ_SOAK").is_some() {
        20_000
    } else {
        160
    }
}

fn runner() -> TestRunner {
    TestRunner::new(Config {
        cases: cases(),
        failure_persistence: None,
        ..Config::default()
    })
}

/// Peak resident set size of this process (Linux), in KiB.
fn peak_rss_kib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// Numbers an attacker would try, and ordinary ones.
fn number() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -3.0..3.0f64,
        1 => Just(0.0),
        1 => Just(-0.0),
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(f64::MAX),
        1 => Just(-f64::MAX),
        1 => Just(f64::MIN_POSITIVE),
        1 => Just(5e-324),
        1 => Just(1e-300),
        1 => Just(1e300),
        1 => Just(1e150),
        1 => Just(-1e150),
        1 => (-300i32..300).prop_map(|e| 10f64.powi(e)),
        1 => (-300i32..300).prop_map(|e| -(10f64.powi(e))),
    ]
}

/// Mostly ordinary numbers, sometimes an extreme one.
fn mostly_plain() -> impl Strategy<Value = f64> {
    prop_oneof![8 => -2.0..2.0f64, 1 => number()]
}

fn size() -> impl Strategy<Value = usize> {
    prop_oneof![
        4 => 0usize..6,
        1 => Just(64),
        1 => Just(1000),
        1 => Just(4096),
        1 => Just(1 << 20),
        1 => Just(1usize << 31),
        1 => Just(1usize << 62),
        1 => Just(1usize << 63),
        1 => Just(usize::MAX),
    ]
}

fn vector(len: usize) -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(mostly_plain(), len)
}

/// A covariance: SPD at some scale, or broken (asymmetric, indefinite, wrong shape).
fn covariance(d: usize) -> impl Strategy<Value = Vec<Vec<f64>>> {
    let spd = (prop::collection::vec(-1.0..1.0f64, d * d), number()).prop_map(move |(a, s)| {
        let s = if s.is_finite() && s != 0.0 {
            s.abs()
        } else {
            1.0
        };
        (0..d)
            .map(|i| {
                (0..d)
                    .map(|j| {
                        let dot: f64 = (0..d).map(|k| a[i * d + k] * a[j * d + k]).sum();
                        s * (dot + if i == j { 0.1 } else { 0.0 })
                    })
                    .collect()
            })
            .collect::<Vec<Vec<f64>>>()
    });
    let broken = prop::collection::vec(prop::collection::vec(number(), d), d);
    let wrong_shape = (0..4usize, 0..4usize).prop_map(|(r, c)| vec![vec![1.0; c]; r]);
    prop_oneof![6 => spd, 2 => broken, 1 => wrong_shape]
}

/// A scale: mostly 1, sometimes extreme.
fn scale() -> impl Strategy<Value = f64> {
    prop_oneof![
        6 => Just(1.0),
        2 => (-12i32..12).prop_map(|e| 10f64.powi(e)),
        1 => (-310i32..309).prop_map(|e| 10f64.powi(e)),
    ]
}

/// A well-formed input at random (often extreme) scales.
fn valid_input() -> impl Strategy<Value = UpdateInput> {
    (1usize..5, 2usize..12, 1usize..4, any::<bool>(), any::<bool>()).prop_flat_map(
        |(d, n, m, empowered, finite)| {
            let categories = prop_oneof![3 => 2usize..6, 1 => Just(64usize), 1 => Just(1000usize)];
            (
                (vector(d), covariance(d)),
                prop::collection::vec((prop::collection::vec(-2.0..2.0f64, d), -1.0..1.0f64), n),
                (scale(), scale(), scale(), scale(), mostly_plain()),
                prop::collection::vec(prop::collection::vec(0.0..1.0f64, m), n),
                categories,
                prop_oneof![3 => Just(None), 1 => (1usize..6).prop_map(Some)],
                prop_oneof![2 => Just(None), 1 => prop::sample::select(vec![2usize, 3, 8, 64, 100]).prop_map(Some)],
                (prop_oneof![3 => Just(0.5), 1 => scale()], prop_oneof![1 => Just(0.0), 3 => scale()]),
                prop_oneof![3 => Just(None), 1 => scale().prop_map(|lambda| Some(Matching::L2 { lambda }))],
                any::<u64>(),
            )
                .prop_map(
                    move |((mean, cov), draws, (box_scale, theta_scale, reward_scale, reward_shift, offset), unit_outcomes, c, pinned, grid, (epsilon, beta), matching, seed)| {
                        let lower: Vec<f64> = (0..m).map(|j| offset * (j as f64 + 1.0)).collect();
                        let upper: Vec<f64> = lower.iter().map(|l| l + box_scale).collect();
                        let samples = draws
                            .iter()
                            .zip(&unit_outcomes)
                            .enumerate()
                            .map(|(i, ((z, r), u))| SampleIn {
                                theta: z
                                    .iter()
                                    .zip(&mean)
                                    .map(|(z, m)| m + theta_scale * z)
                                    .collect(),
                                reward: reward_shift + reward_scale * r,
                                outcome: Some(if empowered && !finite {
                                    u.iter().zip(&lower).map(|(u, l)| l + u * box_scale).collect()
                                } else {
                                    vec![(i % c) as f64]
                                }),
                            })
                            .collect();
                        let continuous = empowered && !finite;
                        UpdateInput {
                            algorithm: if empowered { "empowered" } else { "reps" }.into(),
                            epsilon,
                            beta: empowered.then_some(beta),
                            distribution: GaussianRepr { mean, cov },
                            samples,
                            outcome_space: continuous.then(|| BoxIn {
                                lower: lower.clone(),
                                upper: upper.clone(),
                            }),
                            categories: (empowered && finite).then_some(c),
                            features: pinned.filter(|_| continuous).map(|k| FeaturesIn {
                                centers: (0..k)
                                    .map(|i| {
                                        lower
                                            .iter()
                                            .map(|l| l + box_scale * (i as f64 + 0.5) / k as f64)
                                            .collect()
                                    })
                                    .collect(),
                                widths: None,
                            }),
                            feature_count: None,
                            grid_points_per_dim: grid.filter(|_| continuous),
                            matching: matching.filter(|_| empowered),
                            seed,
                            iteration: (seed % 7) as usize,
                        }
                    },
                )
        },
    )
}

/// One corruption of a well-formed input: the classes of issue 10.
#[derive(Debug, Clone)]
enum Mutation {
    Number(usize, f64),
    Categories(usize),
    GridPoints(usize),
    FeatureCount(usize),
    DropSamples(usize),
    ThetaLength(usize, usize),
    OutcomeLength(usize, usize),
    Covariance(Vec<Vec<f64>>),
    Epsilon(f64),
    Beta(f64),
    Box(f64, f64),
    Width(f64),
    Algorithm(String),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        3 => (any::<usize>(), number()).prop_map(|(i, x)| Mutation::Number(i, x)),
        1 => size().prop_map(Mutation::Categories),
        1 => size().prop_map(Mutation::GridPoints),
        1 => size().prop_map(Mutation::FeatureCount),
        1 => (0usize..3).prop_map(Mutation::DropSamples),
        1 => (any::<usize>(), 0usize..6).prop_map(|(i, l)| Mutation::ThetaLength(i, l)),
        1 => (any::<usize>(), 0usize..5).prop_map(|(i, l)| Mutation::OutcomeLength(i, l)),
        1 => (1usize..4).prop_flat_map(|d| prop::collection::vec(prop::collection::vec(number(), d), d)).prop_map(Mutation::Covariance),
        1 => number().prop_map(Mutation::Epsilon),
        1 => number().prop_map(Mutation::Beta),
        1 => (number(), number()).prop_map(|(a, b)| Mutation::Box(a, b)),
        1 => number().prop_map(Mutation::Width),
        1 => prop::sample::select(vec!["cma", "", "REPS", "more"]).prop_map(|s| Mutation::Algorithm(s.into())),
    ]
}

fn apply(mut input: UpdateInput, m: &Mutation) -> UpdateInput {
    let n = input.samples.len();
    match m {
        Mutation::Number(i, x) => {
            // Any number of the document: θ, rewards, outcomes, mean, covariance.
            let mut slots: Vec<&mut f64> = Vec::new();
            for s in &mut input.samples {
                slots.extend(s.theta.iter_mut());
                slots.push(&mut s.reward);
                if let Some(o) = &mut s.outcome {
                    slots.extend(o.iter_mut());
                }
            }
            slots.extend(input.distribution.mean.iter_mut());
            for row in &mut input.distribution.cov {
                slots.extend(row.iter_mut());
            }
            let k = slots.len();
            *slots[i % k] = *x;
        }
        Mutation::Categories(c) => {
            if input.categories.is_some() {
                input.categories = Some(*c);
            }
        }
        Mutation::GridPoints(g) => {
            if input.outcome_space.is_some() {
                input.grid_points_per_dim = Some(*g);
            }
        }
        Mutation::FeatureCount(k) => {
            if input.outcome_space.is_some() {
                input.features = None;
                input.feature_count = Some(*k);
            }
        }
        Mutation::DropSamples(keep) => input.samples.truncate(*keep),
        Mutation::ThetaLength(i, l) => {
            if n > 0 {
                input.samples[i % n].theta.resize(*l, 0.1);
            }
        }
        Mutation::OutcomeLength(i, l) => {
            if let Some(o) = input
                .samples
                .get_mut(i % n.max(1))
                .and_then(|s| s.outcome.as_mut())
            {
                o.resize(*l, 0.1);
            }
        }
        Mutation::Covariance(c) => input.distribution.cov = c.clone(),
        Mutation::Epsilon(e) => input.epsilon = *e,
        Mutation::Beta(b) => {
            if input.beta.is_some() {
                input.beta = Some(*b);
            }
        }
        Mutation::Box(a, b) => {
            if let Some(bx) = &mut input.outcome_space {
                bx.lower[0] = *a;
                bx.upper[0] = *b;
            }
        }
        Mutation::Width(w) => {
            if let Some(f) = &mut input.features {
                f.widths = Some(vec![*w; f.centers.len()]);
            }
        }
        Mutation::Algorithm(a) => input.algorithm = a.clone(),
    }
    input
}

/// Well-formed inputs, a third of them corrupted once or twice.
fn input() -> impl Strategy<Value = UpdateInput> {
    (
        valid_input(),
        prop_oneof![2 => Just(vec![]), 1 => prop::collection::vec(mutation(), 1..3)],
    )
        .prop_map(|(input, ms)| ms.iter().fold(input, apply))
}

/// The answer's promises.
fn check_answer(input: &UpdateInput, out: &UpdateOutput) -> Result<(), String> {
    let repr = &out.distribution;
    let mut numbers: Vec<f64> = repr.mean.clone();
    numbers.extend(repr.cov.concat());
    numbers.extend(&out.weights);
    numbers.extend(&out.mu);
    numbers.extend([
        out.eta,
        out.kl,
        out.feature_residual,
        out.report.gaussian_kl,
    ]);
    numbers.extend([out.report.entropy_before, out.report.entropy_after]);
    numbers.extend(out.report.effective_sample_size);
    if let Some(x) = numbers.iter().find(|x| !x.is_finite()) {
        return Err(format!("non-finite number {x} in a successful answer"));
    }
    if out.kl > input.epsilon * (1.0 + 1e-6) {
        return Err(format!("KL {} above ε = {}", out.kl, input.epsilon));
    }
    let sum: f64 = out.weights.iter().sum();
    if (sum - 1.0).abs() > 1e-9 || out.weights.iter().any(|w| *w < 0.0) {
        return Err(format!("weights sum to {sum} or are negative"));
    }
    if out.weights.len() != input.samples.len() {
        return Err("one weight per sample".into());
    }
    let g = Gaussian::try_from(repr.clone()).map_err(|e| format!("covariance not SPD: {e}"))?;
    check_factorable(&g, &out.cholesky)?;
    if repr.mean.len() != input.distribution.mean.len() {
        return Err("the answer's dimension differs".into());
    }
    // The JSON form must carry no `null` for a documented number.
    let text = serde_json::to_string(out).map_err(|e| e.to_string())?;
    let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| e.to_string())?;
    for key in ["eta", "kl", "feature_residual"] {
        if !v[key].is_number() {
            return Err(format!("`{key}` is {} in the JSON answer", v[key]));
        }
    }
    if !v["report"]["gaussian_kl"].is_number() {
        return Err("`report.gaussian_kl` is not a number".into());
    }
    Ok(())
}

/// LAPACK's unblocked Cholesky (dpotf2: left-looking, one dot product per pivot), the
/// order `numpy.linalg.cholesky` follows; false when a pivot is not positive.
fn lapack_order_cholesky(a: &[Vec<f64>]) -> bool {
    let d = a.len();
    let mut l = vec![vec![0.0; d]; d];
    for j in 0..d {
        let ajj = a[j][j] - (0..j).map(|k| l[j][k] * l[j][k]).sum::<f64>();
        if !(ajj.is_finite() && ajj > 0.0) {
            return false;
        }
        l[j][j] = ajj.sqrt();
        for i in j + 1..d {
            let v = a[i][j] - (0..j).map(|k| l[i][k] * l[j][k]).sum::<f64>();
            l[i][j] = v / l[j][j];
        }
    }
    true
}

/// Issue 22's property: the returned covariance factors with any Cholesky (Demmel's
/// sufficient bound holds, and LAPACK's order succeeds), and the answer's `cholesky` is
/// a lower-triangular factor of it.
fn check_factorable(g: &Gaussian, l: &[Vec<f64>]) -> Result<(), String> {
    let cov = g.cov_rows();
    if !g.factors_safely() {
        return Err(format!(
            "κ₂ of the covariance's unit-diagonal form is {:e}, above the factorisation bound {:e}",
            g.scaled_condition_number(),
            Gaussian::max_factorization_condition(g.dim())
        ));
    }
    if !lapack_order_cholesky(&cov) {
        return Err("LAPACK's Cholesky order fails on the returned covariance".into());
    }
    let d = cov.len();
    if l.len() != d || l.iter().any(|r| r.len() != d) {
        return Err("`cholesky` is not d × d".into());
    }
    if (0..d).any(|i| l[i][i].is_nan() || l[i][i] <= 0.0 || (i + 1..d).any(|j| l[i][j] != 0.0)) {
        return Err("`cholesky` is not lower triangular with a positive diagonal".into());
    }
    let scale = cov.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    for i in 0..d {
        for j in 0..d {
            let llt: f64 = (0..d).map(|k| l[i][k] * l[j][k]).sum();
            if (llt - cov[i][j]).abs() > 1e-12 * d as f64 * scale {
                return Err(format!(
                    "L·Lᵀ differs from Σ at ({i}, {j}): {llt:e} vs {:e}",
                    cov[i][j]
                ));
            }
        }
    }
    Ok(())
}

static ANSWERS: AtomicUsize = AtomicUsize::new(0);
static ERRORS: AtomicUsize = AtomicUsize::new(0);

fn run_case(input: &UpdateInput) -> Result<(), TestCaseError> {
    let start = Instant::now();
    let result = update_with(input, &fuzz_budget());
    let took = start.elapsed();
    prop_assert!(took < TIME_BOUND, "took {took:?}");
    if let Some(kib) = peak_rss_kib() {
        prop_assert!(kib < MEMORY_BOUND_KIB, "peak RSS {kib} KiB");
    }
    if std::env::var_os("EMPOWERED_FUZZ_SHOW").is_some() {
        eprintln!(
            "{:?}",
            result.as_ref().map(|_| "answer").map_err(|e| e.to_string())
        );
    }
    match result {
        Ok(out) => {
            ANSWERS.fetch_add(1, Ordering::Relaxed);
            if let Err(e) = check_answer(input, &out) {
                return Err(TestCaseError::fail(format!("{e}\ninput: {input:?}")));
            }
        }
        Err(e) => {
            ERRORS.fetch_add(1, Ordering::Relaxed);
            let msg = e.to_string();
            prop_assert!(!msg.trim().is_empty());
            // Numbers are printed short, never with hundreds of digits.
            prop_assert!(
                !msg.split(|c: char| !c.is_ascii_digit())
                    .any(|run| run.len() > 40),
                "long number in {msg}"
            );
        }
    }
    Ok(())
}

#[test]
fn random_and_adversarial_batches_get_a_valid_answer_or_a_clean_error() {
    runner().run(&input(), |input| run_case(&input)).unwrap();
    let (ok, err) = (
        ANSWERS.load(Ordering::Relaxed),
        ERRORS.load(Ordering::Relaxed),
    );
    eprintln!("{ok} answers, {err} errors");
    // The generator must reach the update itself, not only the input checks.
    assert!(ok * 10 >= ok + err, "{ok} answers, {err} errors");
}

#[test]
fn the_same_batches_as_json_text_too() {
    runner()
        .run(&input(), |input| {
            // NaN and ±∞ become `null` in JSON, which the parser refuses.
            let text = serde_json::to_string(&input).unwrap();
            let start = Instant::now();
            let r = update_json_with(&text, &fuzz_budget());
            prop_assert!(start.elapsed() < TIME_BOUND);
            if let Ok(out) = r {
                prop_assert!(!out.contains("null") || out.contains("\"omega\": null"));
                let out: UpdateOutput = serde_json::from_str(&out).unwrap();
                if let Err(e) = check_answer(&input, &out) {
                    return Err(TestCaseError::fail(e));
                }
            }
            Ok(())
        })
        .unwrap();
}

/// A few samples in many dimensions (issue 22's case: 2–3 samples in 50 dimensions put the
/// floor at rounding level), from a Σ₀ that is a random rotation of eigenvalues spanning
/// 10^±k (mostly below the refusal bound): either a clean error (Σ₀ too ill-conditioned)
/// or a covariance that factors.
fn rank_deficient_input() -> impl Strategy<Value = UpdateInput> {
    (
        10usize..60,
        2usize..5,
        prop_oneof![4 => 0.0..4.5f64, 1 => 0.0..150.0f64],
        any::<bool>(),
        any::<u64>(),
    )
        .prop_map(|(d, n, k, empowered, seed)| {
            use rand::SeedableRng;
            let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
            // Q from Gram–Schmidt of a random matrix; Σ₀ = Q·diag(λ)·Qᵀ.
            let mut q: Vec<Vec<f64>> = Vec::new();
            while q.len() < d {
                let mut v: Vec<f64> = (0..d).map(|_| rng.random_range(-1.0..1.0)).collect();
                for u in &q {
                    let dot: f64 = v.iter().zip(u).map(|(a, b)| a * b).sum();
                    v.iter_mut().zip(u).for_each(|(a, b)| *a -= dot * b);
                }
                let norm = v.iter().map(|a| a * a).sum::<f64>().sqrt();
                if norm > 1e-3 {
                    q.push(v.iter().map(|a| a / norm).collect());
                }
            }
            let lambda: Vec<f64> = (0..d)
                .map(|i| 10f64.powf(k * (2.0 * i as f64 / (d - 1) as f64 - 1.0)))
                .collect();
            let cov = (0..d)
                .map(|i| {
                    (0..d)
                        .map(|j| (0..d).map(|l| q[l][i] * lambda[l] * q[l][j]).sum())
                        .collect()
                })
                .collect();
            let samples = (0..n)
                .map(|_| SampleIn {
                    theta: (0..d).map(|_| rng.random_range(-1.0..1.0)).collect(),
                    reward: rng.random_range(-1.0..1.0),
                    outcome: Some(vec![rng.random_range(0.0..1.0)]),
                })
                .collect();
            UpdateInput {
                algorithm: if empowered { "empowered" } else { "reps" }.into(),
                epsilon: 0.5,
                beta: empowered.then_some(1.0),
                distribution: GaussianRepr {
                    mean: vec![0.0; d],
                    cov,
                },
                samples,
                outcome_space: empowered.then(|| BoxIn {
                    lower: vec![0.0],
                    upper: vec![1.0],
                }),
                categories: None,
                features: None,
                feature_count: None,
                grid_points_per_dim: None,
                matching: None,
                seed,
                iteration: 0,
            }
        })
}

#[test]
fn few_samples_in_many_dimensions_answer_covariances_numpy_can_factor() {
    let answers = AtomicUsize::new(0);
    runner()
        .run(&rank_deficient_input(), |input| {
            let ill = Gaussian::try_from(input.distribution.clone())
                .map(|g| g.condition_number() > Gaussian::max_reference_condition(g.dim()))
                .unwrap_or(true);
            match update_with(&input, &fuzz_budget()) {
                Ok(out) => {
                    prop_assert!(!ill, "an ill-conditioned Σ₀ was accepted");
                    answers.fetch_add(1, Ordering::Relaxed);
                    check_answer(&input, &out).map_err(TestCaseError::fail)?;
                }
                Err(e) => {
                    let msg = e.to_string();
                    prop_assert!(
                        ill || msg.contains("condition number") || msg.contains("budget"),
                        "{msg}"
                    );
                }
            }
            Ok(())
        })
        .unwrap();
    let ok = answers.load(Ordering::Relaxed);
    assert!(ok * 4 >= cases() as usize, "only {ok} answers");
}

const EXAMPLE: &str = include_str!("../../../../examples/update-empowered.json");

#[test]
fn truncated_and_mangled_documents_are_clean_errors() {
    let strategy = (0..EXAMPLE.len(), any::<u8>(), 0..EXAMPLE.len());
    runner()
        .run(&strategy, |(cut, byte, at)| {
            let truncated = &EXAMPLE[..cut];
            prop_assert!(
                update_json_with(truncated, &fuzz_budget()).is_err()
                    || cut > EXAMPLE.trim_end().len() - 1
            );
            let mut mangled = EXAMPLE.as_bytes().to_vec();
            mangled[at] = byte;
            if let Ok(text) = std::str::from_utf8(&mangled) {
                let start = Instant::now();
                let r = update_json_with(text, &fuzz_budget());
                prop_assert!(start.elapsed() < TIME_BOUND);
                if let Ok(out) = r {
                    prop_assert!(!out.contains(": null") || out.contains("\"omega\": null"));
                }
            }
            Ok(())
        })
        .unwrap();
}

#[test]
fn unknown_fields_are_refused_at_every_level() {
    for (from, to) in [
        ("\"algorithm\"", "\"algorithmm\""),
        ("\"mean\"", "\"means\""),
        ("\"theta\"", "\"thetas\""),
        ("\"lower\"", "\"lo\""),
        ("\"centers\"", "\"centres\""),
    ] {
        let text = EXAMPLE.replacen(from, to, 1);
        let e = update_json_with(&text, &fuzz_budget())
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown field"), "{from}: {e}");
    }
}

// ------------------------------------------------------------ regression cases (issue 10)

fn two_categories_batch(categories: usize, n: usize) -> UpdateInput {
    UpdateInput {
        algorithm: "empowered".into(),
        epsilon: 0.5,
        beta: Some(1.0),
        distribution: GaussianRepr {
            mean: vec![0.0],
            cov: vec![vec![1.0]],
        },
        samples: (0..n)
            .map(|i| SampleIn {
                theta: vec![i as f64 * 0.1],
                reward: i as f64,
                outcome: Some(vec![(i % 2) as f64]),
            })
            .collect(),
        outcome_space: None,
        categories: Some(categories),
        features: None,
        feature_count: None,
        grid_points_per_dim: None,
        matching: None,
        seed: 0,
        iteration: 0,
    }
}

#[test]
fn defect_1_huge_categories_are_refused_not_written_out_of_bounds() {
    // 2^63 with 2 samples wrote out of bounds; 2^62 with 4 too; others panicked with
    // `capacity overflow`.
    for (c, n) in [
        (1usize << 63, 2),
        (1 << 62, 4),
        (usize::MAX, 3),
        (1 << 40, 2),
    ] {
        let e = update_with(&two_categories_batch(c, n), &Budget::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("categories"), "{c}: {e}");
        assert!(!e.contains("9223372036854776000"), "{e}");
        // Even with an unlimited budget the checked sizes refuse it.
        let unlimited = Budget {
            max_memory_bytes: f64::INFINITY,
            max_work_flops: f64::INFINITY,
        };
        assert!(update_with(&two_categories_batch(c, n), &unlimited).is_err());
    }
}

#[test]
fn defect_2_unbounded_work_is_refused_before_allocating() {
    let start = Instant::now();
    // 10^5 categories asked for 80 GB; 10^4 ran over a minute.
    for c in [10_000, 100_000, 1_000_000] {
        let e = update_with(&two_categories_batch(c, 3), &Budget::default())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(&format!("categories = {c}")) && e.contains("budget"),
            "{e}"
        );
    }
    // 3-D grids of 256³ … 4096³ took 37 s or asked for 8.6 GB – 512 GiB.
    for n in [256, 1024, 4096] {
        let mut input = two_categories_batch(2, 4);
        input.categories = None;
        input.outcome_space = Some(BoxIn {
            lower: vec![-1.0; 3],
            upper: vec![1.0; 3],
        });
        for s in &mut input.samples {
            s.outcome = Some(vec![s.theta[0]; 3]);
        }
        input.grid_points_per_dim = Some(n);
        let e = update_with(&input, &Budget::default())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(&format!("grid_points_per_dim = {n}")) && e.contains("budget"),
            "{e}"
        );
    }
    // 1,000 pinned features took about 50 s.
    let mut input = two_categories_batch(2, 4);
    input.categories = None;
    input.outcome_space = Some(BoxIn {
        lower: vec![-1.0; 2],
        upper: vec![1.0; 2],
    });
    for s in &mut input.samples {
        s.outcome = Some(vec![s.theta[0]; 2]);
    }
    input.features = Some(FeaturesIn {
        centers: (0..1000)
            .map(|i| vec![-1.0 + 0.002 * i as f64, 0.0])
            .collect(),
        widths: None,
    });
    let e = update_with(&input, &Budget::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("1000 pinned features") && e.contains("budget"),
        "{e}"
    );
    assert!(
        start.elapsed() < Duration::from_secs(5),
        "{:?}",
        start.elapsed()
    );
}

#[test]
fn defect_3_extreme_boxes_and_covariances_give_numbers_or_errors_never_null() {
    let base = |lower: f64, upper: f64, var: f64, beta: f64| {
        let mut input = two_categories_batch(2, 6);
        input.categories = None;
        input.beta = Some(beta);
        input.distribution.cov = vec![vec![var]];
        input.outcome_space = Some(BoxIn {
            lower: vec![lower; 2],
            upper: vec![upper; 2],
        });
        for (i, s) in input.samples.iter_mut().enumerate() {
            let t = i as f64 / 5.0;
            s.theta = vec![var.sqrt() * (t - 0.5)];
            s.outcome = Some(vec![
                lower + (upper - lower) * t,
                lower + (upper - lower) * (1.0 - t),
            ]);
        }
        input
    };
    for (lower, upper, var, beta) in [
        (0.0, 1e-12, 1.0, 1.0),    // tiny box
        (0.0, 1e-120, 1.0, 1.0),   // tinier than the documented range
        (-1e200, 1e200, 1.0, 1.0), // huge box
        (-1e308, 1e308, 1.0, 0.0), // β = 0 with a 1e308 bound
        (-1.0, 1.0, 1e-300, 1.0),  // tiny covariance
        (-1.0, 1.0, 1e-320, 1.0),  // subnormal covariance
        (-1.0, 1.0, 1e300, 1.0),   // huge covariance
    ] {
        let input = base(lower, upper, var, beta);
        match update_with(&input, &Budget::default()) {
            Ok(out) => check_answer(&input, &out)
                .unwrap_or_else(|e| panic!("[{lower}, {upper}], var {var}: {e}")),
            Err(e) => {
                let e = e.to_string();
                assert!(!e.contains("weights must be finite"), "{e}");
            }
        }
    }
    // Samples far outside the distribution: the Gaussian KL overflows; refused by name.
    let mut input = base(-1.0, 1.0, 1e-300, 1.0);
    for (i, s) in input.samples.iter_mut().enumerate() {
        s.theta = vec![1e150 * i as f64];
    }
    if let Err(e) = update_with(&input, &Budget::default()) {
        let e = e.to_string();
        assert!(!e.contains("rewards are too large"), "{e}");
    }
}

#[test]
fn defect_4_messages_name_the_cause_and_print_numbers_short() {
    let mut input = two_categories_batch(2, 3);
    input.epsilon = f64::MAX;
    let e = update_with(&input, &Budget::default())
        .map(|_| String::new())
        .unwrap_or_else(|e| e.to_string());
    assert!(!e.contains("79769313486231570000"), "{e}");
    let mut input = two_categories_batch(2, 3);
    input.distribution.cov = vec![vec![-1.0]];
    let e = update_with(&input, &Budget::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("`distribution.cov`"), "{e}");
}

/// Experiment files with random (often huge or zero) sizes, unknown keys and bad names:
/// parsing, validation and the budget check answer cleanly and fast, before any run.
#[test]
fn experiment_configs_are_checked_cleanly() {
    use empowered_experiments::ExperimentConfig;
    let big = || {
        prop_oneof![
            3 => 0u64..100,
            1 => Just(1_000_000_000u64),
            1 => Just(u32::MAX as u64),
            1 => Just(i64::MAX as u64),
        ]
    };
    let strategy = (
        (big(), big(), big(), big(), big()),
        prop::sample::select(vec!["tiny", "..", ".", "a/b", "", "ok-name", "c:x"]),
        prop::sample::select(vec!["reps", "empowered", "more", "cmaes", "pso"]),
        prop::sample::select(vec![
            "",
            "grid_points_per_dim = 4096",
            "grid_points_per_dim = 256",
            "count = 1000000000",
        ]),
        any::<bool>(),
    );
    runner()
        .run(&strategy, |((trials, iterations, samples, finals, pool), name, alg, quad, unknown)| {
            let mut text = format!(
                "name = \"{name}\"\ntrials = {trials}\niterations = {iterations}\nsamples = {samples}\nfinal_samples = {finals}\n{}[task]\nname = \"reaching\"\n[[settings]]\nalgorithm = \"{alg}\"\n",
                if unknown { "sampels = 3\n" } else { "" }
            );
            match alg {
                "empowered" => {
                    text.push_str("beta = 1.0\n");
                    if quad.starts_with("grid") {
                        text.push_str(&format!("[settings.quadrature]\n{quad}\n"));
                    } else if !quad.is_empty() {
                        text.push_str(&format!("[settings.features]\n{quad}\n"));
                    }
                }
                "more" => text.push_str(&format!("pool_size = {pool}\n")),
                _ => {}
            }
            let start = Instant::now();
            let checked = ExperimentConfig::from_toml(&text).and_then(|c| {
                c.validate()?;
                let region = empowered::BoxRegion::new(vec![-5.0; 2], vec![5.0; 2]).unwrap();
                c.check_budget(30, Some(&region), 2)?;
                Ok(c)
            });
            prop_assert!(start.elapsed() < Duration::from_secs(1));
            match checked {
                Ok(c) => {
                    prop_assert!(!unknown && !matches!(name, ".." | "." | "a/b" | "" | "c:x"));
                    prop_assert!(c.samples < 1_000_000_000 && c.iterations < 1_000_000_000);
                }
                Err(e) => prop_assert!(!e.to_string().is_empty()),
            }
            Ok(())
        })
        .unwrap();
}
