//! Experiment descriptions: one serde struct serves TOML files and the built-in
//! reproductions. Unknown keys are rejected with the key's name; values are checked by
//! [`ExperimentConfig::validate`] before anything is written.

use empowered::budget::{format_bytes, update_cost, Cost};
use empowered::error::short;
use empowered::{BoxRegion, Budget, OutcomeSpace};
use serde::{Deserialize, Serialize};

use crate::spec::{AlgorithmConfig, AlgorithmSpec, Defaults, EmpoweredSpec};
use crate::ExperimentError;

/// A whole experiment: one task, several algorithm settings, trials × iterations.
///
/// ```
/// let cfg: empowered_experiments::ExperimentConfig = toml::from_str(r#"
/// name = "demo"
/// trials = 2
/// iterations = 5
/// samples = 20
/// [task]
/// name = "reaching"
/// [[settings]]
/// algorithm = "reps"
/// [[settings]]
/// algorithm = "empowered"
/// beta = 1e4
/// "#).unwrap();
/// cfg.validate().unwrap();
/// assert_eq!(cfg.settings[1].label(), "β=10000");
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentConfig {
    /// Name of the experiment (used for the results folder).
    pub name: String,
    /// Master seed: every random stream derives from it.
    #[serde(default)]
    pub seed: u64,
    /// Independent trials per setting.
    pub trials: usize,
    /// Policy updates per trial.
    pub iterations: usize,
    /// Rollouts per iteration.
    pub samples: usize,
    /// Default KL bound ε for settings that do not set their own.
    #[serde(default = "default_epsilon")]
    pub epsilon: f64,
    /// The task.
    pub task: TaskSpec,
    /// The algorithm settings to compare.
    pub settings: Vec<SettingSpec>,
    /// How many samples of the final policy are rolled out with traces (figures).
    #[serde(default = "default_final_samples")]
    pub final_samples: usize,
    /// Memory and work limits (`[budget]`: `max_memory_bytes`, `max_work_flops`). Not
    /// part of the run's identity: it is not written to `config.toml`, and a resumed run
    /// may raise it.
    #[serde(default, skip_serializing)]
    pub budget: Budget,
}

fn default_epsilon() -> f64 {
    0.5
}

fn default_final_samples() -> usize {
    50
}

/// Which task, with optional overrides of its configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskSpec {
    /// `"reaching"` or `"table-tennis"`.
    pub name: String,
    /// Fields of the task's own configuration (`ReachingConfig`, `TableTennisConfig`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub options: Option<toml::Table>,
}

impl TaskSpec {
    /// A task with its default configuration.
    pub fn named(name: &str) -> Self {
        TaskSpec {
            name: name.into(),
            options: None,
        }
    }

    /// The task's own configuration type (`ReachingConfig`, …): its defaults with
    /// `options` applied; an unknown or ill-typed option is an error that names it.
    pub fn options_as<C: serde::de::DeserializeOwned + Default>(
        &self,
    ) -> Result<C, ExperimentError> {
        match &self.options {
            Some(t) => t.clone().try_into().map_err(|e| {
                ExperimentError::Config(format!("[task.options] for the {} task: {e}", self.name))
            }),
            None => Ok(C::default()),
        }
    }
}

/// One algorithm setting (a row of the thesis's tables): a display label and the
/// algorithm with its options. In TOML a `[[settings]]` table holds `label` beside the
/// keys of [`AlgorithmSpec`]; a key of another algorithm is refused with its name.
///
/// ```
/// use empowered_experiments::SettingSpec;
/// let s: SettingSpec = toml::from_str("algorithm = \"more\"\ngamma = 0.9").unwrap();
/// assert_eq!(s.label(), "MORE");
/// let e = toml::from_str::<SettingSpec>("algorithm = \"reps\"\nbeta = 1.0").unwrap_err();
/// assert!(e.to_string().contains("key `beta` is only valid with algorithm = \"empowered\""), "{e}");
/// ```
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SettingSpec {
    /// Display label; defaults to [`AlgorithmSpec::default_label`].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub label: Option<String>,
    /// The algorithm and its options.
    #[serde(flatten)]
    pub algorithm: AlgorithmSpec,
}

/// The keys each algorithm takes, for the error on a key of another algorithm.
const KEYS: [(&str, &[&str]); 7] = [
    ("reps", &["epsilon", "covariance_floor"]),
    (
        "empowered",
        &[
            "epsilon",
            "beta",
            "target_outcome_entropy",
            "target_outcome_std",
            "features",
            "quadrature",
            "matching",
            "nu_bound",
            "covariance_floor",
            "outcome_groups",
        ],
    ),
    ("more", &["epsilon", "gamma", "h0", "pool_size"]),
    ("cmaes", &["sigma0"]),
    ("contextual-reps", &["epsilon"]),
    (
        "contextual-empowered",
        &[
            "epsilon",
            "beta",
            "target_outcome_entropy",
            "target_outcome_std",
            "quadrature",
            "nu_bound",
            "features",
            "rollouts_per_context",
        ],
    ),
    (
        "mixture-empowered",
        &[
            "epsilon",
            "beta",
            "target_outcome_entropy",
            "target_outcome_std",
            "components",
            "adaptation",
            "quadrature",
            "outcome_groups",
        ],
    ),
];

impl<'de> Deserialize<'de> for SettingSpec {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error as _;
        let mut table = toml::Table::deserialize(d)?;
        let label = match table.remove("label") {
            None => None,
            Some(toml::Value::String(s)) => Some(s),
            Some(v) => {
                return Err(D::Error::custom(format!(
                    "`label` must be a string, not {}",
                    v.type_str()
                )))
            }
        };
        // A key that belongs to another algorithm gets a more useful message than
        // serde's "unknown field".
        if let Some(name) = table.get("algorithm").and_then(|v| v.as_str()) {
            if let Some((_, own)) = KEYS.iter().find(|(n, _)| *n == name) {
                for key in table.keys().filter(|k| *k != "algorithm") {
                    if own.contains(&key.as_str()) {
                        continue;
                    }
                    let users: Vec<String> = KEYS
                        .iter()
                        .filter(|(_, keys)| keys.contains(&key.as_str()))
                        .map(|(n, _)| format!("algorithm = \"{n}\""))
                        .collect();
                    if !users.is_empty() {
                        return Err(D::Error::custom(format!(
                            "key `{key}` is only valid with {}",
                            users.join(" or ")
                        )));
                    }
                }
            }
        }
        let algorithm = AlgorithmSpec::deserialize(toml::Value::Table(table))
            .map_err(|e| D::Error::custom(e.message()))?;
        Ok(SettingSpec { label, algorithm })
    }
}

impl SettingSpec {
    /// A setting with the default label.
    pub fn new(algorithm: AlgorithmSpec) -> Self {
        SettingSpec {
            label: None,
            algorithm,
        }
    }

    /// An Empowered Skills setting with outcome weight `beta`.
    pub fn empowered(beta: f64) -> Self {
        SettingSpec::new(AlgorithmSpec::Empowered(EmpoweredSpec::new(beta)))
    }

    /// The display label.
    pub fn label(&self) -> String {
        self.label
            .clone()
            .unwrap_or_else(|| self.algorithm.default_label())
    }

    /// A file-system-safe version of the label.
    pub fn slug(&self) -> String {
        let l = self
            .label()
            .replace('β', "beta")
            .replace("σ*", "sigma")
            .replace("H*", "h");
        l.chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || c == '.' || c == '-' {
                    c.to_ascii_lowercase()
                } else {
                    '_'
                }
            })
            .collect()
    }
}

/// The task names this build knows: two plain tasks, then two contextual ones, then
/// the four-goal arm of the mixture reproduction.
pub const TASKS: [&str; 5] = [
    "reaching",
    "table-tennis",
    "contextual-reaching",
    "contextual-table-tennis",
    "four-goal-arm",
];

/// Whether a task name (one of [`TASKS`]) is a contextual task.
pub fn is_contextual_task(name: &str) -> bool {
    name.starts_with("contextual-")
}

impl ExperimentConfig {
    /// What every setting takes from the experiment.
    pub fn defaults(&self) -> Defaults {
        Defaults {
            epsilon: self.epsilon,
            samples: self.samples,
            budget: self.budget,
        }
    }

    /// Parses a TOML document; errors name the offending key and line.
    pub fn from_toml(text: &str) -> Result<Self, ExperimentError> {
        toml::from_str(text).map_err(|e| ExperimentError::Config(e.to_string()))
    }

    /// Checks every value that parsing cannot.
    pub fn validate(&self) -> Result<(), ExperimentError> {
        let bad = |m: String| Err(ExperimentError::Config(m));
        // The name becomes one folder below `results/`: `.`, `..`, separators, a drive
        // prefix or control characters would write elsewhere.
        let plain = {
            let mut c = std::path::Path::new(&self.name).components();
            matches!(
                (c.next(), c.next()),
                (Some(std::path::Component::Normal(_)), None)
            )
        };
        if self.name.trim().is_empty()
            || !plain
            || self.name.contains(['/', '\\', ':'])
            || self.name.chars().any(char::is_control)
            || self.name == "."
            || self.name == ".."
        {
            return bad(format!(
                "name = {:?}: must be a single plain folder name (no `.`, `..`, path \
                 separators or control characters)",
                self.name
            ));
        }
        self.budget
            .validate()
            .map_err(|e| ExperimentError::Config(format!("budget: {e}")))?;
        if self.trials == 0 {
            return bad("trials = 0: at least one trial is needed".into());
        }
        if self.iterations == 0 {
            return bad("iterations = 0: at least one iteration is needed".into());
        }
        if self.samples < 2 {
            return bad(format!(
                "samples = {}: at least 2 samples per iteration are needed",
                self.samples
            ));
        }
        if !(self.epsilon.is_finite() && self.epsilon > 0.0) {
            return bad(format!("epsilon = {}: must be > 0", self.epsilon));
        }
        if !TASKS.contains(&self.task.name.as_str()) {
            return bad(format!(
                "task.name = {:?}: unknown task; known tasks are {:?}",
                self.task.name, TASKS
            ));
        }
        if self.final_samples < 2 {
            return bad(format!(
                "final_samples = {}: at least 2 samples of the final policy are needed",
                self.final_samples
            ));
        }
        if self.settings.is_empty() {
            return bad("settings is empty: add at least one [[settings]] table".into());
        }
        let mut slugs = std::collections::HashSet::new();
        let contextual = is_contextual_task(&self.task.name);
        for (i, s) in self.settings.iter().enumerate() {
            if s.algorithm.is_contextual() != contextual {
                return bad(format!(
                    "settings[{i}]: algorithm = \"{}\" cannot run on task {:?} ({})",
                    s.algorithm.name(),
                    self.task.name,
                    if contextual {
                        "a contextual task takes \"contextual-reps\" or \"contextual-empowered\""
                    } else {
                        "the contextual algorithms need a contextual task"
                    }
                ));
            }
            s.algorithm
                .validate(&self.defaults())
                .map_err(|e| ExperimentError::Config(format!("settings[{i}]: {e}")))?;
            let k = s.algorithm.rollouts_per_context();
            if k == 0 || self.samples % k != 0 {
                return bad(format!(
                    "settings[{i}]: rollouts_per_context = {k} must be at least 1 and divide                      samples = {}",
                    self.samples
                ));
            }
            if !slugs.insert(s.slug()) {
                return bad(format!(
                    "settings[{i}]: label {:?} is used twice",
                    s.label()
                ));
            }
        }
        Ok(())
    }
}

/// Bytes of one stored iteration record (its fields and the map of failures).
const RECORD_BYTES: f64 = 512.0;
/// Bytes of one final sample's trace, beyond θ and the outcome (a generous average over
/// the tasks' traces).
const TRACE_BYTES: f64 = 64.0 * 1024.0;

impl ExperimentConfig {
    /// Estimates the peak memory of the run on a task with parameters of dimension
    /// `theta_dim` and outcomes in `region`, with `threads` trials running at once, and
    /// checks it and every update's cost against [`ExperimentConfig::budget`]. Nothing is
    /// allocated or written before this check.
    pub fn check_budget(
        &self,
        theta_dim: usize,
        region: Option<&BoxRegion>,
        threads: usize,
    ) -> Result<(), ExperimentError> {
        let over = |e: empowered::Error| ExperimentError::Config(e.to_string());
        let d = theta_dim as f64;
        let o = region.map_or(1, BoxRegion::dim) as f64;
        let jobs = self.settings.len() as f64 * self.trials as f64;
        let concurrent = jobs.min(threads.max(1) as f64);
        let kept_per_job = Cost::words((self.iterations as f64 + 1.0) * RECORD_BYTES / 8.0)
            + Cost::words(self.final_samples as f64 * (d + o + TRACE_BYTES / 8.0))
            + Cost::words(2.0 * d * d);
        let batch = Cost::words(3.0 * self.samples as f64 * (d + o + 2.0) + 6.0 * d * d);
        let mut working = Cost::default();
        for (i, s) in self.settings.iter().enumerate() {
            let w = match s.algorithm.config(&self.defaults(), 0) {
                AlgorithmConfig::More(c) => {
                    let pool = c.pool_size.unwrap_or(0).max(self.samples) as f64;
                    let p = (d + 1.0) * (d + 2.0) / 2.0;
                    Cost::words(pool * (d + 2.0) + 2.0 * pool * p.min(pool.max(1.0)) + 3.0 * p * p)
                }
                AlgorithmConfig::Empowered(cfg) => {
                    let space = match region {
                        Some(r) => OutcomeSpace::Continuous(r.clone()),
                        None => continue,
                    };
                    let c = update_cost(&space, &cfg, self.samples, theta_dim).map_err(over)?;
                    self.budget
                        .check(
                            &c,
                            &format!(
                                "settings[{i}]: one update ({})",
                                empowered::budget::describe(&space, &cfg, self.samples, theta_dim)
                            ),
                        )
                        .map_err(over)?;
                    Cost::words(c.bytes / 8.0)
                }
                _ => Cost::default(),
            };
            if w.bytes > working.bytes {
                working = w;
            }
        }
        let total_bytes = jobs * kept_per_job.bytes + concurrent * (batch.bytes + working.bytes);
        if total_bytes.is_nan() || total_bytes > self.budget.max_memory_bytes {
            return Err(ExperimentError::Config(format!(
                "the run would need about {} of memory (settings × trials = {}, iterations = \
                 {}, samples = {}, final_samples = {}, parameter dimension {theta_dim}{}), \
                 above the budget of {}; reduce these, or raise the budget (`--max-memory`, or \
                 `[budget] max_memory_bytes` in the experiment file)",
                format_bytes(total_bytes),
                short(jobs),
                self.iterations,
                self.samples,
                self.final_samples,
                self.settings
                    .iter()
                    .filter_map(|s| match &s.algorithm {
                        AlgorithmSpec::More(m) => m.pool_size,
                        _ => None,
                    })
                    .max()
                    .map(|p| format!(", pool_size = {p}"))
                    .unwrap_or_default(),
                format_bytes(self.budget.max_memory_bytes),
            )));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(settings: &str) -> ExperimentConfig {
        ExperimentConfig::from_toml(&format!(
            "name = \"t\"\ntrials = 1\niterations = 2\nsamples = 10\n[task]\nname = \"reaching\"\n{settings}"
        ))
        .unwrap()
    }

    #[test]
    fn algorithm_parameters_are_checked_before_running() {
        let cases = [
            ("[[settings]]\nalgorithm = \"empowered\"\nbeta = 1.0\n[settings.features]\ncount = 0", "features.count"),
            ("[[settings]]\nalgorithm = \"empowered\"\nbeta = 1.0\n[settings.quadrature]\ngrid_points_per_dim = 1", "grid_points_per_dim"),
            ("[[settings]]\nalgorithm = \"more\"\ngamma = 1.5", "gamma"),
            ("[[settings]]\nalgorithm = \"more\"\nh0 = inf", "h0"),
        ];
        for (toml, key) in cases {
            let e = parse(toml).validate().unwrap_err().to_string();
            assert!(e.contains("settings[0]") && e.contains(key), "{toml}: {e}");
        }
        parse("[[settings]]\nalgorithm = \"more\"\n[[settings]]\nalgorithm = \"cmaes\"")
            .validate()
            .unwrap();
    }

    /// `config.toml` is written by the store and read back on resume and by the report:
    /// every reproduction's own configuration must survive that trip, whatever keys its
    /// settings use (a key missing from `KEYS` is refused on the way back).
    #[test]
    fn every_reproduction_config_reads_back_from_its_toml() {
        use crate::reproduce::{
            contextual, mixture, opponent, reaching, table_tennis, ReproduceOptions,
        };
        let opts = ReproduceOptions::new("unused");
        let mut configs = vec![
            reaching::reaching_config(&opts),
            table_tennis::experiment_config(&opts, table_tennis::Experiment::LandingPoint),
            table_tennis::experiment_config(&opts, table_tennis::Experiment::ImpactSpeed),
            mixture::config(&opts),
            mixture::inverse::config(&opts),
            opponent::experiment_config(&opts),
        ];
        configs.extend(contextual::experiment_configs(&opts));
        for config in configs {
            let text = toml::to_string_pretty(&config).unwrap();
            let back = ExperimentConfig::from_toml(&text)
                .unwrap_or_else(|e| panic!("{}: {e}\n{text}", config.name));
            assert_eq!(back, config, "{}", config.name);
        }
    }

    #[test]
    fn too_few_final_samples_are_refused() {
        let mut cfg = parse("[[settings]]\nalgorithm = \"reps\"");
        cfg.final_samples = 1;
        let e = cfg.validate().unwrap_err().to_string();
        assert!(e.contains("final_samples = 1"), "{e}");
        cfg.final_samples = 2;
        cfg.validate().unwrap();
    }
}
