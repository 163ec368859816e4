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
//! Every file is written to a temporary name in the same folder and renamed into place,
//! so a reader (or an interrupted run) never sees a half-written file.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;
use serde::Serialize;

use crate::config::ExperimentConfig;
use crate::runner::TrialResult;
use crate::ExperimentError;

/// Writes `bytes` to `path` atomically (temporary file + rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), ExperimentError> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("file");
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let io =
        |e: std::io::Error| ExperimentError::Io(format!("cannot write {}: {e}", path.display()));
    {
        let mut f = fs::File::create(&tmp).map_err(io)?;
        f.write_all(bytes).map_err(io)?;
        f.sync_all().map_err(io)?;
    }
    fs::rename(&tmp, path).map_err(|e| {
        let _ = fs::remove_file(&tmp);
        io(e)
    })
}

/// A results folder.
#[derive(Debug, Clone)]
pub struct Store {
    root: PathBuf,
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
        let io = |e: std::io::Error| {
            ExperimentError::Io(format!(
                "cannot create the results folder {}: {e}",
                root.display()
            ))
        };
        let existed = root.exists();
        fs::create_dir_all(root.join("trials")).map_err(io)?;
        // Probe that we can write here before any work is done.
        let probe = root.join(".write-probe");
        if let Err(e) = fs::write(&probe, b"") {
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
        };
        let cfg_path = root.join("config.toml");
        let text =
            toml::to_string_pretty(config).map_err(|e| ExperimentError::Io(e.to_string()))?;
        if cfg_path.exists() {
            let old =
                fs::read_to_string(&cfg_path).map_err(|e| ExperimentError::Io(e.to_string()))?;
            let has_trials = store.count_trials() > 0;
            if !resume && has_trials {
                return Err(ExperimentError::Io(format!(
                    "{} already holds results; pass --resume to continue that run, or choose another --out",
                    root.display()
                )));
            }
            if resume && old != text {
                return Err(ExperimentError::Io(format!(
                    "--resume: {} was written by a different configuration; use another --out",
                    cfg_path.display()
                )));
            }
        }
        write_atomic(&cfg_path, text.as_bytes())?;
        Ok(store)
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

    /// Loads a finished trial, if it is there and readable.
    pub fn load_trial<Tr: DeserializeOwned>(
        &self,
        slug: &str,
        trial: usize,
    ) -> Option<TrialResult<Tr>> {
        let text = fs::read_to_string(self.trial_path(slug, trial, "json")).ok()?;
        serde_json::from_str(&text).ok()
    }

    /// Stores a finished trial atomically (metrics log first, then the trial file that
    /// marks it finished).
    pub fn save_trial<Tr: Serialize>(
        &self,
        slug: &str,
        result: &TrialResult<Tr>,
    ) -> Result<(), ExperimentError> {
        let dir = self.root.join("trials").join(slug);
        fs::create_dir_all(&dir)
            .map_err(|e| ExperimentError::Io(format!("cannot create {}: {e}", dir.display())))?;
        let mut lines = String::new();
        for r in &result.records {
            lines.push_str(
                &serde_json::to_string(r).map_err(|e| ExperimentError::Io(e.to_string()))?,
            );
            lines.push('\n');
        }
        write_atomic(
            &self.trial_path(slug, result.trial, "jsonl"),
            lines.as_bytes(),
        )?;
        let json = serde_json::to_vec(result).map_err(|e| ExperimentError::Io(e.to_string()))?;
        write_atomic(&self.trial_path(slug, result.trial, "json"), &json)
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
