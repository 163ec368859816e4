//! A skill library: a saved set of skills, each a Gaussian over a task's parameters with
//! its reward, an outcome summary and where it came from, written as `skills.json`.
//!
//! The library knows no task (the task is a name, the parameters a vector), so a selector
//! over skills ([`crate::selector`]) and any task crate can share it; it is the one place
//! where this crate touches files, through [`SkillLibrary::save`] and
//! [`SkillLibrary::load`].
//!
//! ```
//! use empowered::Gaussian;
//! use empowered::skills::{OutcomeSummary, Skill, SkillLibrary};
//!
//! let skill = Skill {
//!     name: "reps".into(),
//!     distribution: Gaussian::isotropic(vec![0.0, 1.0], 0.01).unwrap(),
//!     mean_reward: 19.5,
//!     outcome: OutcomeSummary { mean: vec![0.4, 1.1], std: vec![0.01, 0.02], successes: 50 },
//!     provenance: "reproduce opponent, setting REPS, trial 1, seed 42".into(),
//! };
//! let library = SkillLibrary { task: "table-tennis".into(), skills: vec![skill] };
//! let dir = std::env::temp_dir().join("empowered-skills-doc");
//! std::fs::create_dir_all(&dir).unwrap();
//! library.save(&dir.join("skills.json")).unwrap();
//! let loaded = SkillLibrary::load(&dir.join("skills.json")).unwrap();
//! assert_eq!(loaded, library);
//! let thetas = loaded.sample(0, 3, 7).unwrap();
//! assert_eq!(thetas.len(), 3);
//! assert_eq!(thetas, loaded.sample(0, 3, 7).unwrap());
//! ```

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::rng::{derive_seed, stream};
use crate::{Error, Gaussian};

/// The largest number of samples [`SkillLibrary::sample`] draws in one call.
pub const MAX_SAMPLES: usize = 10_000_000;

/// The outcomes of a skill's successful rollouts: per-coordinate mean and standard
/// deviation, and how many rollouts they summarise.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutcomeSummary {
    /// Mean outcome.
    pub mean: Vec<f64>,
    /// Standard deviation per coordinate.
    pub std: Vec<f64>,
    /// Successful rollouts summarised.
    pub successes: usize,
}

/// One skill.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Skill {
    /// A short name, e.g. the setting's label.
    pub name: String,
    /// The search distribution over the task's parameters.
    pub distribution: Gaussian,
    /// The mean reward of its final samples.
    pub mean_reward: f64,
    /// Its outcomes.
    pub outcome: OutcomeSummary,
    /// Where it came from: reproduction, setting, trial, seed.
    pub provenance: String,
}

/// A set of skills for one task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SkillLibrary {
    /// The task's name.
    pub task: String,
    /// The skills.
    pub skills: Vec<Skill>,
}

impl SkillLibrary {
    /// The library as the pretty-printed JSON of `skills.json`.
    pub fn to_json(&self) -> Result<String, Error> {
        serde_json::to_string_pretty(self)
            .map_err(|e| Error::Numerical(format!("cannot serialise the skill library: {e}")))
    }

    /// Parses the JSON of [`SkillLibrary::to_json`]; fails on bad JSON, an unknown field
    /// or skills of different dimensions.
    pub fn from_json(text: &str) -> Result<Self, Error> {
        let library: SkillLibrary = serde_json::from_str(text)
            .map_err(|e| Error::InvalidInput(format!("not a skill library: {e}")))?;
        Self::new(library.task, library.skills)
    }

    /// A library of `skills` for `task`; fails when the skills have different dimensions.
    pub fn new(task: String, skills: Vec<Skill>) -> Result<Self, Error> {
        if let Some(first) = skills.first() {
            let d = first.distribution.dim();
            if let Some(s) = skills.iter().find(|s| s.distribution.dim() != d) {
                return Err(Error::InvalidInput(format!(
                    "skill {:?} has {} parameters, the first skill {d}",
                    s.name,
                    s.distribution.dim()
                )));
            }
        }
        Ok(Self { task, skills })
    }

    /// Writes the library as JSON, atomically (a crash leaves the old file or the new).
    pub fn save(&self, path: &Path) -> Result<(), Error> {
        let text = self.to_json()?;
        empowered_io::write_atomic(path, text.as_bytes())
            .map_err(|e| Error::Io(format!("cannot write {}: {e}", path.display())))
    }

    /// Reads a library written by [`SkillLibrary::save`]; fails with the file's name on a
    /// missing file, bad JSON, or skills of different dimensions.
    pub fn load(path: &Path) -> Result<Self, Error> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| Error::Io(format!("{}: {e}", path.display())))?;
        Self::from_json(&text).map_err(|e| match e {
            Error::InvalidInput(m) => Error::InvalidInput(format!("{}: {m}", path.display())),
            e => e,
        })
    }

    /// `n` parameter vectors of skill `i`, sample k from the stream (seed, i, k).
    pub fn sample(&self, i: usize, n: usize, seed: u64) -> Result<Vec<Vec<f64>>, Error> {
        let skill = self.skills.get(i).ok_or_else(|| {
            Error::InvalidInput(format!(
                "skill {i} does not exist: the library has {} skills",
                self.skills.len()
            ))
        })?;
        if n > MAX_SAMPLES {
            return Err(Error::InvalidInput(format!(
                "at most {MAX_SAMPLES} samples per call, asked for {n}"
            )));
        }
        Ok((0..n)
            .map(|k| {
                let mut rng = stream(derive_seed(seed, &[i as u64]), &[k as u64]);
                skill.distribution.sample(&mut rng)
            })
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn library() -> SkillLibrary {
        let skill = |name: &str, d: usize| Skill {
            name: name.into(),
            distribution: Gaussian::isotropic(vec![0.0; d], 1.0).unwrap(),
            mean_reward: 1.0,
            outcome: OutcomeSummary {
                mean: vec![0.0],
                std: vec![1.0],
                successes: 1,
            },
            provenance: "test".into(),
        };
        SkillLibrary {
            task: "t".into(),
            skills: vec![skill("a", 2), skill("b", 3)],
        }
    }

    #[test]
    fn the_file_is_the_pretty_json_of_the_library_and_reads_back_equal() {
        let mut lib = library();
        lib.skills.truncate(1);
        let dir = std::env::temp_dir().join(format!("empowered-skills-rt-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("skills.json");
        lib.save(&path).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text, lib.to_json().unwrap());
        assert!(text
            .starts_with("{\n  \"task\": \"t\",\n  \"skills\": [\n    {\n      \"name\": \"a\","));
        assert_eq!(SkillLibrary::load(&path).unwrap(), lib);
        assert_eq!(
            SkillLibrary::from_json(&text).unwrap().to_json().unwrap(),
            text
        );
        let unknown = text.replacen("\"task\"", "\"tusk\"", 1);
        assert!(SkillLibrary::from_json(&unknown).is_err());
    }

    #[test]
    fn mixed_dimensions_and_bad_indices_are_refused() {
        let dir = std::env::temp_dir().join(format!("empowered-skills-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("skills.json");
        library().save(&path).unwrap();
        let e = SkillLibrary::load(&path).unwrap_err().to_string();
        assert!(e.contains("has 3 parameters"), "{e}");
        assert!(SkillLibrary::load(&dir.join("missing.json")).is_err());
        std::fs::write(&path, "{").unwrap();
        assert!(SkillLibrary::load(&path).is_err());
        let lib = library();
        assert!(lib.sample(2, 1, 0).is_err());
        assert!(lib.sample(0, MAX_SAMPLES + 1, 0).is_err());
        // The samples of one skill do not depend on how many are drawn.
        assert_eq!(
            lib.sample(0, 5, 1).unwrap()[..2],
            lib.sample(0, 2, 1).unwrap()[..]
        );
    }
}
