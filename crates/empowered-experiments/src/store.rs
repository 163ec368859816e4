//! The results folder: atomic writes, finished trials kept, `--resume`.
//!
//! Layout:
//!
//! ```text
//! <out>/config.toml                      the resolved experiment configuration
//! <out>/trials/<setting>/trial-<k>.json  one finished trial (records, final samples)
//! <out>/trials/<setting>/trial-<k>.jsonl its per-iteration metrics, one JSON object a line
//! <out>/summary.json, tables and figures written at the end
//! ```
//!
//! Every file, figures included, is written to a temporary name in the same folder and
//! renamed into place, so a reader (or an interrupted run) never sees a half-written
//! file; temporaries left by a kill are removed when the folder is next opened. Each
//! trial file records the configuration it was run with (`provenance`), and `--resume`
//! refuses a trial whose configuration differs, even when `config.toml` was deleted.

use std::fs;
use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::config::ExperimentConfig;
use crate::runner::{IterationRecord, TrialResult};
use crate::ExperimentError;

/// A finished trial as the store keeps it: one JSON file, and its per-iteration metrics
/// as JSON lines beside it.
pub trait StoredTrial: Serialize + DeserializeOwned {
    /// The trial's index.
    fn trial(&self) -> usize;
    /// Its per-iteration metrics.
    fn records(&self) -> &[IterationRecord];
}

impl<Tr: Serialize + DeserializeOwned> StoredTrial for TrialResult<Tr> {
    fn trial(&self) -> usize {
        self.trial
    }
    fn records(&self) -> &[IterationRecord] {
        &self.records
    }
}

/// Writes `bytes` to `path` atomically (temporary file + rename), through the same path
/// as the figures ([`empowered_io::write_atomic`]).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), ExperimentError> {
    empowered_io::write_atomic(path, bytes)
        .map_err(|e| ExperimentError::Io(format!("cannot write {}: {e}", path.display())))
}

/// How [`Store::open_with`] treats a folder that already holds results.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum OpenMode {
    /// Refuse a folder that holds finished trials.
    #[default]
    Fresh,
    /// Continue: finished trials are kept if they were run with the same configuration.
    Resume,
    /// Replace: the folder's trials, `config.toml` and `summary.json` are deleted first.
    Force,
}

/// What each trial file records about the run that produced it, so that `--resume`
/// can refuse a trial run with another configuration even when `config.toml` is gone.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    /// The resolved experiment configuration (TOML), seed included.
    pub config: String,
    /// The setting's folder name.
    pub setting: String,
    /// The trial index.
    pub trial: usize,
}

#[derive(Serialize)]
struct WithProvenance<'a, R: Serialize> {
    provenance: &'a Provenance,
    #[serde(flatten)]
    result: &'a R,
}

#[derive(Deserialize)]
struct StoredHead {
    provenance: Option<Provenance>,
}

/// Removes temporary files of interrupted writes (`.<name>.tmp-<pid>`, `.write-probe`)
/// in `dir` and its sub-folders, at most two levels down. Returns how many were removed.
fn remove_stale_temporaries(dir: &Path, depth: usize) -> usize {
    let Ok(entries) = fs::read_dir(dir) else {
        return 0;
    };
    let mut removed = 0;
    for e in entries.flatten() {
        let name = e.file_name();
        let name = name.to_string_lossy();
        let Ok(kind) = e.file_type() else { continue };
        if kind.is_dir() && depth > 0 {
            removed += remove_stale_temporaries(&e.path(), depth - 1);
        } else if kind.is_file()
            && (empowered_io::is_temporary(&name) || name == ".write-probe")
            && fs::remove_file(e.path()).is_ok()
        {
            removed += 1;
        }
    }
    removed
}

/// A results folder.
#[derive(Debug, Clone)]
pub struct Store {
    root: PathBuf,
    config_text: String,
}

impl Store {
    /// Opens (and creates) the folder for `config`. Without `resume`, a folder that
    /// already holds trials is refused, so that finished work is never overwritten; with
    /// `resume` its `config.toml` must match.
    pub fn open(
        root: &Path,
        config: &ExperimentConfig,
        resume: bool,
    ) -> Result<Self, ExperimentError> {
        let mode = if resume {
            OpenMode::Resume
        } else {
            OpenMode::Fresh
        };
        Store::open_with(root, config, mode)
    }

    /// Opens (and creates) the folder for `config` in the given mode. Temporary files
    /// left by an interrupted run are removed.
    pub fn open_with(
        root: &Path,
        config: &ExperimentConfig,
        mode: OpenMode,
    ) -> Result<Self, ExperimentError> {
        let io = |e: std::io::Error| {
            ExperimentError::Io(format!(
                "cannot create the results folder {}: {e}",
                root.display()
            ))
        };
        let text =
            toml::to_string_pretty(config).map_err(|e| ExperimentError::Io(e.to_string()))?;
        let existed = root.exists();
        fs::create_dir_all(root.join("trials")).map_err(io)?;
        remove_stale_temporaries(root, 2);
        // Probe that we can write here before any work is done; the probe carries the
        // temporary marker, so that a kill right here leaves nothing the next run keeps.
        let probe = root.join(format!(
            ".write-probe{}{}",
            empowered_io::TEMP_MARKER,
            std::process::id()
        ));
        if let Err(e) = fs::write(&probe, b"") {
            let _ = fs::remove_file(&probe);
            if !existed {
                let _ = fs::remove_dir_all(root);
            }
            return Err(ExperimentError::Io(format!(
                "the results folder {} is not writable: {e}",
                root.display()
            )));
        }
        let _ = fs::remove_file(&probe);
        let store = Store {
            root: root.to_path_buf(),
            config_text: text.clone(),
        };
        let cfg_path = root.join("config.toml");
        if mode == OpenMode::Force {
            let rm = |p: PathBuf, dir: bool| {
                let r = if dir {
                    fs::remove_dir_all(&p)
                } else {
                    fs::remove_file(&p)
                };
                match r {
                    Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(ExperimentError::Io(
                        format!("--force: cannot remove {}: {e}", p.display()),
                    )),
                    _ => Ok(()),
                }
            };
            rm(root.join("trials"), true)?;
            rm(cfg_path.clone(), false)?;
            rm(root.join("summary.json"), false)?;
            fs::create_dir_all(root.join("trials")).map_err(io)?;
        }
        let has_trials = store.count_trials() > 0;
        if mode == OpenMode::Fresh && has_trials {
            return Err(ExperimentError::Io(format!(
                "{} already holds results; pass --resume to continue that run, --force to \
                 replace it, or choose another --out",
                root.display()
            )));
        }
        if mode == OpenMode::Resume && cfg_path.exists() {
            let old =
                fs::read_to_string(&cfg_path).map_err(|e| ExperimentError::Io(e.to_string()))?;
            if old != text {
                return Err(ExperimentError::Io(format!(
                    "--resume: {} was written by a different configuration; pass --force to \
                     replace that run, or use another --out",
                    cfg_path.display()
                )));
            }
        }
        if mode == OpenMode::Resume {
            // Every kept trial must have been run with this configuration; checked before
            // config.toml is (re)written, so a refused resume changes nothing.
            store.check_provenance()?;
        }
        write_atomic(&cfg_path, text.as_bytes())?;
        Ok(store)
    }

    /// Refuses the folder if any finished trial was run with another configuration.
    fn check_provenance(&self) -> Result<(), ExperimentError> {
        let Ok(settings) = fs::read_dir(self.root.join("trials")) else {
            return Ok(());
        };
        for dir in settings.flatten() {
            let slug = dir.file_name().to_string_lossy().into_owned();
            let Ok(files) = fs::read_dir(dir.path()) else {
                continue;
            };
            for f in files.flatten() {
                let name = f.file_name().to_string_lossy().into_owned();
                let trial = name
                    .strip_prefix("trial-")
                    .and_then(|n| n.strip_suffix(".json"))
                    .and_then(|n| n.parse::<usize>().ok());
                if let Some(t) = trial {
                    self.load::<serde::de::IgnoredAny>(&slug, t)?;
                }
            }
        }
        Ok(())
    }
    /// The folder.
    pub fn root(&self) -> &Path {
        &self.root
    }

    fn count_trials(&self) -> usize {
        fs::read_dir(self.root.join("trials"))
            .map(|d| {
                d.filter_map(|e| e.ok())
                    .filter_map(|e| fs::read_dir(e.path()).ok())
                    .map(|d| {
                        d.filter(|f| {
                            f.as_ref()
                                .is_ok_and(|f| f.path().extension().is_some_and(|x| x == "json"))
                        })
                        .count()
                    })
                    .sum()
            })
            .unwrap_or(0)
    }

    fn trial_path(&self, slug: &str, trial: usize, ext: &str) -> PathBuf {
        self.root
            .join("trials")
            .join(slug)
            .join(format!("trial-{trial}.{ext}"))
    }

    /// Loads a finished trial, if it is there and readable. A trial that was run with
    /// another configuration (or carries no provenance) is an error, never reused.
    pub fn load_trial<Tr: DeserializeOwned>(
        &self,
        slug: &str,
        trial: usize,
    ) -> Result<Option<TrialResult<Tr>>, ExperimentError> {
        self.load(slug, trial)
    }

    /// [`Store::load_trial`] for any stored trial type.
    pub fn load<R: DeserializeOwned>(
        &self,
        slug: &str,
        trial: usize,
    ) -> Result<Option<R>, ExperimentError> {
        let path = self.trial_path(slug, trial, "json");
        let Ok(text) = fs::read_to_string(&path) else {
            return Ok(None);
        };
        let Ok(head) = serde_json::from_str::<StoredHead>(&text) else {
            // An unreadable trial file is not a finished trial: it is run again.
            return Ok(None);
        };
        let refuse = |why: &str| {
            Err(ExperimentError::Io(format!(
                "--resume: {} {why}; pass --force to replace that run, or use another --out",
                path.display()
            )))
        };
        match head.provenance {
            None => return refuse("records no configuration"),
            Some(p) if p.config != self.config_text => {
                let seed = |t: &str| {
                    toml::from_str::<ExperimentConfig>(t)
                        .map(|c| c.seed.to_string())
                        .unwrap_or_else(|_| "?".into())
                };
                return refuse(&format!(
                    "was run with a different configuration (seed {} there, {} now)",
                    seed(&p.config),
                    seed(&self.config_text)
                ));
            }
            Some(p) if p.setting != slug || p.trial != trial => {
                return refuse(&format!(
                    "belongs to setting {} trial {}",
                    p.setting, p.trial
                ))
            }
            Some(_) => {}
        }
        Ok(serde_json::from_str(&text).ok())
    }

    /// Stores a finished trial atomically (metrics log first, then the trial file that
    /// marks it finished).
    pub fn save_trial<R: StoredTrial>(
        &self,
        slug: &str,
        result: &R,
    ) -> Result<(), ExperimentError> {
        let dir = self.root.join("trials").join(slug);
        fs::create_dir_all(&dir)
            .map_err(|e| ExperimentError::Io(format!("cannot create {}: {e}", dir.display())))?;
        let mut lines = String::new();
        for r in result.records() {
            lines.push_str(
                &serde_json::to_string(r).map_err(|e| ExperimentError::Io(e.to_string()))?,
            );
            lines.push('\n');
        }
        write_atomic(
            &self.trial_path(slug, result.trial(), "jsonl"),
            lines.as_bytes(),
        )?;
        let provenance = Provenance {
            config: self.config_text.clone(),
            setting: slug.to_string(),
            trial: result.trial(),
        };
        let json = serde_json::to_vec(&WithProvenance {
            provenance: &provenance,
            result,
        })
        .map_err(|e| ExperimentError::Io(e.to_string()))?;
        write_atomic(&self.trial_path(slug, result.trial(), "json"), &json)
    }

    /// Writes a file below the folder atomically.
    pub fn write(&self, name: &str, bytes: &[u8]) -> Result<PathBuf, ExperimentError> {
        let p = self.root.join(name);
        if let Some(d) = p.parent() {
            fs::create_dir_all(d)
                .map_err(|e| ExperimentError::Io(format!("cannot create {}: {e}", d.display())))?;
        }
        write_atomic(&p, bytes)?;
        Ok(p)
    }
}
