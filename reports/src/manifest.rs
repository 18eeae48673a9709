//! What a `paper-figures` run set out to do: every trial of its profile (after `cases`,
//! `sweep` and `repeats` expansion), with the key it must run under and the shard that runs
//! it. Each shard writes the whole list, so a report merged from shards knows every trial
//! that should be there even when a shard's directory never arrives.

use std::path::{Path, PathBuf};

use eventpro_graph::shard::Shard;
use serde::{Deserialize, Serialize};

use crate::ReportError;

/// The file beside `runs/` in a `paper-figures` output directory.
pub const MANIFEST_FILE: &str = "manifest.json";

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// `quick`, `full` or `paper`.
    pub profile: String,
    /// The shard this directory holds; `0/1` for an unsharded run.
    pub shard: Shard,
    pub git_revision: String,
    /// The directory of graph files the trials were expanded from.
    pub experiments: String,
    pub created: String,
    pub trials: Vec<ExpectedTrial>,
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExpectedTrial {
    /// The graph's `name`: the directory under `runs/`.
    pub graph: String,
    /// The trial's directory name under `runs/<graph>/`.
    pub trial: String,
    /// The trial's key (code and resolved graph); a run under another key is another trial.
    pub key: String,
    /// The shard index that runs it.
    pub shard: usize,
}

impl Manifest {
    pub fn read(path: &Path) -> Result<Manifest, ReportError> {
        let io = |message: String| ReportError::Io { path: path.to_path_buf(), message };
        let text = std::fs::read_to_string(path).map_err(|e| io(e.to_string()))?;
        serde_json::from_str(&text).map_err(|e| ReportError::Table { path: path.to_path_buf(), message: e.to_string() })
    }

    pub fn write(&self, path: &Path) -> Result<(), ReportError> {
        let io = |message: String| ReportError::Io { path: path.to_path_buf(), message };
        let text = serde_json::to_string_pretty(self).map_err(|e| io(e.to_string()))?;
        std::fs::write(path, text + "\n").map_err(|e| io(e.to_string()))
    }

    /// How many of the trials this directory's shard runs.
    pub fn owned(&self) -> usize {
        self.trials.iter().filter(|t| t.shard == self.shard.index).count()
    }
}

/// The sweep point of a trial name: the name without its `repeat=r` part (`default` when
/// nothing else is left).
pub fn point_of(trial: &str) -> String {
    let parts: Vec<&str> = trial.split(',').filter(|p| !p.starts_with("repeat=")).collect();
    if parts.is_empty() { "default".to_string() } else { parts.join(",") }
}

/// Where a run tree given on the command line keeps its trials and (if any) its manifest:
/// a `paper-figures` output directory (`DIR/runs/`, `DIR/manifest.json`) or its `runs/`
/// directory itself.
pub fn locate(dir: &Path) -> (PathBuf, Option<PathBuf>) {
    let beside = |d: &Path| Some(d.join(MANIFEST_FILE)).filter(|m| m.is_file());
    if dir.join("runs").is_dir() {
        (dir.join("runs"), beside(dir))
    } else {
        (dir.to_path_buf(), beside(dir).or_else(|| dir.parent().and_then(beside)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn point_drops_only_the_repeat() {
        assert_eq!(point_of("case=indoor,cam.rpm=3000,repeat=2"), "case=indoor,cam.rpm=3000");
        assert_eq!(point_of("repeat=0"), "default");
        assert_eq!(point_of("default"), "default");
        assert_eq!(point_of("case=steady_20"), "case=steady_20");
    }
}
