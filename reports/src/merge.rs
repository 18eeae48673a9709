//! One set of trials from several run trees (the shards of a cluster run, or runs made at
//! different times): a trial found twice under the same key counts once; trials the
//! manifests expect but no tree holds are listed as missing, never dropped in silence.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use crate::manifest::{ExpectedTrial, Manifest, locate, point_of};
use crate::{ReportError, TrialData, load_experiment};

/// Why a trial the manifests expect is not in the report.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Absence {
    /// No run tree holds a complete run of it.
    NotRun,
    /// A complete run exists, but under a key no manifest expects (other code or graph).
    OtherKey { dir: PathBuf },
}

#[derive(Clone, Debug)]
pub struct MissingTrial {
    pub expected: ExpectedTrial,
    pub why: Absence,
}

/// Two complete runs of the same trial under different keys, both acceptable: the first
/// one given on the command line is used.
#[derive(Clone, Debug)]
pub struct Conflict {
    pub graph: String,
    pub trial: String,
    pub used: PathBuf,
    pub ignored: PathBuf,
}

/// The merged trials of several run trees.
#[derive(Debug, Default)]
pub struct RunSet {
    /// The `runs/` directories read, in command-line order.
    pub roots: Vec<PathBuf>,
    pub manifests: Vec<(PathBuf, Manifest)>,
    /// Every trial the manifests list, once, by (graph, trial).
    expected: BTreeMap<(String, String), ExpectedTrial>,
    trials: BTreeMap<String, Vec<TrialData>>,
    /// Trials found more than once under the same key (each counted once).
    pub duplicates: usize,
    pub conflicts: Vec<Conflict>,
    /// Expected trials the report lacks.
    pub missing: Vec<MissingTrial>,
    /// Complete runs that no manifest lists (left out when there are manifests).
    pub unlisted: Vec<PathBuf>,
}

impl RunSet {
    /// Reads every complete trial of every graph under each tree (`paper-figures` output
    /// directories or their `runs/` directories).
    pub fn open(trees: &[PathBuf]) -> Result<RunSet, ReportError> {
        let mut set = RunSet::default();
        for tree in trees {
            let (runs, manifest) = locate(tree);
            if !runs.is_dir() {
                return Err(ReportError::Io {
                    path: tree.clone(),
                    message: "not a run tree (expected a directory holding runs/<graph name>/<trial>/, or runs/ itself)".into(),
                });
            }
            if let Some(m) = manifest {
                let parsed = Manifest::read(&m)?;
                set.manifests.push((m, parsed));
            }
            set.roots.push(runs);
        }
        // (graph, trial) -> acceptable keys, from every manifest.
        let mut keys: BTreeMap<(String, String), BTreeSet<String>> = BTreeMap::new();
        for (_, m) in &set.manifests {
            for t in &m.trials {
                let id = (t.graph.clone(), t.trial.clone());
                keys.entry(id.clone()).or_default().insert(t.key.clone());
                set.expected.entry(id).or_insert_with(|| t.clone());
            }
        }
        let listed = !set.manifests.is_empty();
        let mut merged: BTreeMap<String, BTreeMap<String, TrialData>> = BTreeMap::new();
        let mut other_key: BTreeMap<(String, String), PathBuf> = BTreeMap::new();
        for root in set.roots.clone() {
            for graph in graph_dirs(&root)? {
                for t in load_experiment(&root.join(&graph))? {
                    let id = (graph.clone(), t.trial.clone());
                    if listed {
                        match keys.get(&id) {
                            None => {
                                set.unlisted.push(t.dir.clone());
                                continue;
                            }
                            Some(keys) if !t.key.as_ref().is_some_and(|k| keys.contains(k)) => {
                                other_key.entry(id).or_insert(t.dir.clone());
                                continue;
                            }
                            Some(_) => {}
                        }
                    }
                    let trials = merged.entry(graph.clone()).or_default();
                    match trials.get(&t.trial) {
                        None => {
                            trials.insert(t.trial.clone(), t);
                        }
                        Some(first) if first.key == t.key => set.duplicates += 1,
                        Some(first) => set.conflicts.push(Conflict {
                            graph: graph.clone(),
                            trial: t.trial.clone(),
                            used: first.dir.clone(),
                            ignored: t.dir.clone(),
                        }),
                    }
                }
            }
        }
        let mut missing = Vec::new();
        for ((graph, trial), e) in &set.expected {
            if merged.get(graph).is_some_and(|m| m.contains_key(trial)) {
                continue;
            }
            let why = match other_key.get(&(graph.clone(), trial.clone())) {
                Some(dir) => Absence::OtherKey { dir: dir.clone() },
                None => Absence::NotRun,
            };
            missing.push(MissingTrial { expected: e.clone(), why });
        }
        set.missing = missing;
        set.trials = merged.into_iter().map(|(g, m)| (g, m.into_values().collect())).collect();
        Ok(set)
    }

    /// The trials of one graph, sorted by trial name (so the figures do not depend on which
    /// tree a trial came from).
    pub fn trials(&self, graph: &str) -> &[TrialData] {
        self.trials.get(graph).map_or(&[], Vec::as_slice)
    }

    /// How many trials the manifests expect (none without manifests).
    pub fn expected_count(&self) -> Option<usize> {
        (!self.manifests.is_empty()).then_some(self.expected.len())
    }

    pub fn present_count(&self) -> usize {
        self.trials.values().map(Vec::len).sum()
    }

    /// Per graph and sweep point: trials present and (with manifests) expected.
    pub fn per_point(&self) -> Vec<PointCount> {
        let mut counts: BTreeMap<(String, String), PointCount> = BTreeMap::new();
        fn entry<'a>(counts: &'a mut BTreeMap<(String, String), PointCount>, graph: &str, point: String) -> &'a mut PointCount {
            counts.entry((graph.to_string(), point.clone())).or_insert_with(|| PointCount {
                graph: graph.to_string(),
                point,
                present: 0,
                expected: None,
            })
        }
        for (graph, trials) in &self.trials {
            for t in trials {
                entry(&mut counts, graph, point_of(&t.trial)).present += 1;
            }
        }
        for (graph, trial) in self.expected.keys() {
            *entry(&mut counts, graph, point_of(trial)).expected.get_or_insert(0) += 1;
        }
        counts.into_values().collect()
    }
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PointCount {
    pub graph: String,
    pub point: String,
    pub present: usize,
    pub expected: Option<usize>,
}

/// The graph directories under a `runs/` directory, sorted.
fn graph_dirs(root: &Path) -> Result<Vec<String>, ReportError> {
    let entries = std::fs::read_dir(root).map_err(|e| ReportError::Io { path: root.to_path_buf(), message: e.to_string() })?;
    let mut names: Vec<String> =
        entries.flatten().filter(|e| e.path().is_dir()).filter_map(|e| e.file_name().to_str().map(String::from)).collect();
    names.sort();
    Ok(names)
}
