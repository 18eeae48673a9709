//! From a graph file to run directories: compose, validate, execute, record provenance.
//!
//! ```text
//! runs/<graph name>/<trial>/
//!   graph.resolved.yaml   the graph after extends/set/sweep, every param with its value
//!   provenance.json       seed, git revision, version, host, times, status, data sources
//!   tables/*.parquet|csv  sinks' tables, and `metrics` for every run
//!   logs/*.rrd            Rerun recordings
//! ```

use std::path::{Path, PathBuf};

use crate::compose::{Composed, Trial, compose, trials};
use crate::diag::Diagnostics;
use crate::registry::{Registry, Role};
use crate::runtime::{Progress, RunContext, RunOutcome, execute};
use crate::table::{ColumnData, Table};
use crate::validate::{Plan, validate};
use crate::yaml::{Key, Span, Yaml, YamlKind};

/// What built the program, recorded in every run.
#[derive(Clone, Debug)]
pub struct BuildInfo {
    pub version: String,
    pub git_revision: String,
}

/// A graph file expanded into validated trials.
pub struct Experiment {
    pub composed: Composed,
    pub trials: Vec<Trial>,
}

/// Loads and checks every trial of `path`; all problems of all trials are reported at once.
pub fn load(path: &Path, sets: &[(String, Yaml)], registry: &'static Registry) -> Result<Experiment, Diagnostics> {
    let composed = compose(path, sets)?;
    let trials = trials(&composed)?;
    let mut diags = Diagnostics::default();
    for t in &trials {
        if let Err(d) = plan(&composed, t, registry) {
            diags.extend(d);
        }
    }
    diags.0.sort();
    diags.0.dedup();
    diags.into_result(Experiment { composed, trials })
}

/// Validates one trial into a plan.
pub fn plan(composed: &Composed, trial: &Trial, registry: &'static Registry) -> Result<Plan, Diagnostics> {
    let base_dir = composed.file.parent().map_or_else(|| PathBuf::from("."), Path::to_path_buf);
    let spec = crate::spec::parse(&trial.doc, base_dir)?;
    validate(spec, registry)
}

#[derive(Debug, thiserror::Error)]
pub enum RunDirError {
    #[error("{}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
    #[error("refusing to replace {}: it exists and is not an eventpro run directory (no provenance.json)", .0.display())]
    NotARunDir(PathBuf),
    #[error(transparent)]
    Table(#[from] crate::table::TableError),
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> RunDirError + '_ {
    move |source| RunDirError::Io { path: path.to_path_buf(), source }
}

/// The outcome of one trial.
pub struct TrialRun {
    pub trial: String,
    pub dir: PathBuf,
    pub outcome: RunOutcome,
}

/// Where runs of this graph go: `out` (command line), else the graph's `out`, else `runs/`.
pub fn runs_root(plan: &Plan, out: Option<&Path>) -> PathBuf {
    match (out, &plan.spec.out) {
        (Some(o), _) => o.to_path_buf(),
        (None, Some(o)) if o.is_absolute() => o.clone(),
        (None, Some(o)) => PathBuf::from(o),
        (None, None) => PathBuf::from("runs"),
    }
}

/// Runs one validated trial into `root/<name>/<trial>/`.
pub fn run_trial(
    composed: &Composed,
    trial: &Trial,
    plan: Plan,
    root: &Path,
    build: &BuildInfo,
    progress: &Progress,
) -> Result<TrialRun, RunDirError> {
    let dir = root.join(&plan.spec.name).join(&trial.name);
    if dir.exists() {
        if !dir.join("provenance.json").exists() {
            return Err(RunDirError::NotARunDir(dir));
        }
        std::fs::remove_dir_all(&dir).map_err(io_err(&dir))?;
    }
    for sub in ["tables", "logs"] {
        let d = dir.join(sub);
        std::fs::create_dir_all(&d).map_err(io_err(&d))?;
    }
    let text = resolved_text(composed, trial, &plan, build);
    write_file(&dir.join("graph.resolved.yaml"), text.as_bytes())?;

    let started = std::time::SystemTime::now();
    let mut provenance = serde_json::json!({
        "graph_file": composed.file.display().to_string(),
        "graph_name": plan.spec.name,
        "trial": trial.name,
        "sweep_point": trial.point.iter().map(|(k, v)| (k.clone(), serde_json::Value::String(v.as_str().map_or_else(|| v.display_short(), String::from)))).collect::<serde_json::Map<_, _>>(),
        "repeat": trial.repeat,
        "seed": plan.spec.seed,
        "pace": plan.spec.pace,
        "duration_s": plan.spec.duration_s,
        "eventpro_version": build.version,
        "git_revision": build.git_revision,
        "host": host_description(),
        "started_at": rfc3339(started),
        "status": "running",
        "data_sources": plan.nodes.iter().filter(|n| n.op.role == Role::Source)
            .map(|n| serde_json::json!({"node": n.id, "op": n.op.name, "params": n.prepared.resolved})).collect::<Vec<_>>(),
    });
    write_file(&dir.join("provenance.json"), provenance.to_string().as_bytes())?;

    let ctx = RunContext { graph_name: plan.spec.name.clone(), trial: trial.name.clone(), run_dir: dir.clone() };
    let outcome = execute(plan, &ctx, progress);
    metrics_table(&outcome, &trial.name).write(&dir.join("tables"), "metrics", true, true)?;

    provenance["finished_at"] = rfc3339(std::time::SystemTime::now()).into();
    provenance["wall_s"] = outcome.wall.as_secs_f64().into();
    provenance["status"] = match (outcome.interrupted, outcome.complete()) {
        (true, _) => "interrupted",
        (false, true) => "complete",
        (false, false) => "incomplete",
    }
    .into();
    provenance["warnings"] = outcome
        .metrics
        .iter()
        .flat_map(|m| m.warnings.iter().map(|w| serde_json::json!({"node": m.node, "op": m.op, "warning": w})))
        .collect::<Vec<_>>()
        .into();
    provenance["failures"] =
        outcome.failures.iter().map(|f| serde_json::json!({"node": f.node, "op": f.op, "error": f.message})).collect::<Vec<_>>().into();
    let pretty = serde_json::to_string_pretty(&provenance).unwrap_or_else(|_| provenance.to_string());
    write_file(&dir.join("provenance.json"), pretty.as_bytes())?;
    Ok(TrialRun { trial: trial.name.clone(), dir, outcome })
}

/// The trial's resolved graph as written to `graph.resolved.yaml` (with a header naming the
/// file it came from and the eventpro build): what a cache key of the trial hashes.
pub fn resolved_text(composed: &Composed, trial: &Trial, plan: &Plan, build: &BuildInfo) -> String {
    format!(
        "# Resolved from {} (trial `{}`) by eventpro {} at {}.\n{}",
        composed.file.display(),
        trial.name,
        build.version,
        build.git_revision,
        resolved_doc(&trial.doc, plan).to_yaml_string()
    )
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<(), RunDirError> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, bytes).map_err(io_err(path))?;
    std::fs::rename(&tmp, path).map_err(io_err(path))
}

/// The `metrics` table: one row per node. Columns: `trial`, `node`, `op`, `role`,
/// `messages_in`, `items_in`, `messages_out`, `items_out` (counts; items are events or rows),
/// `busy_ms` (wall ms inside the operator), `cpu_ms` (CPU ms of its thread, and of the threads
/// it started: [`crate::registry::Operator::helper_cpu`]), `queue_high_water` (messages),
/// `latency_p50_us`, `latency_p99_us` (wall µs per call), `cpu_p50_us`,
/// `cpu_p99_us` (CPU µs per call, from a sample of the calls past the first 256: [`crate::runtime::CPU_SAMPLE_EVERY`]).
pub fn metrics_table(outcome: &RunOutcome, trial: &str) -> Table {
    let m = &outcome.metrics;
    let col_u64 = |f: fn(&crate::runtime::NodeMetrics) -> u64| ColumnData::U64(m.iter().map(f).collect());
    Table::new()
        .with("trial", "", ColumnData::Str(vec![trial.to_string(); m.len()]))
        .with("node", "", ColumnData::Str(m.iter().map(|x| x.node.clone()).collect()))
        .with("op", "", ColumnData::Str(m.iter().map(|x| x.op.clone()).collect()))
        .with("role", "", ColumnData::Str(m.iter().map(|x| x.role.clone()).collect()))
        .with("messages_in", "messages", col_u64(|x| x.messages_in))
        .with("items_in", "items", col_u64(|x| x.items_in))
        .with("messages_out", "messages", col_u64(|x| x.messages_out))
        .with("items_out", "items", col_u64(|x| x.items_out))
        .with("busy_ms", "ms", ColumnData::F64(m.iter().map(|x| x.busy.as_secs_f64() * 1e3).collect()))
        .with("cpu_ms", "ms", ColumnData::OptF64(m.iter().map(|x| x.cpu.map(|c| c.as_secs_f64() * 1e3)).collect()))
        .with("queue_high_water", "messages", col_u64(|x| x.queue_high_water))
        .with("latency_p50_us", "us", ColumnData::OptF64(m.iter().map(|x| x.latency_quantile_us(0.5)).collect()))
        .with("latency_p99_us", "us", ColumnData::OptF64(m.iter().map(|x| x.latency_quantile_us(0.99)).collect()))
        .with("cpu_p50_us", "us", ColumnData::OptF64(m.iter().map(|x| x.cpu_quantile_us(0.5)).collect()))
        .with("cpu_p99_us", "us", ColumnData::OptF64(m.iter().map(|x| x.cpu_quantile_us(0.99)).collect()))
}

/// The trial's document with every node's params replaced by its resolved params.
fn resolved_doc(doc: &Yaml, plan: &Plan) -> Yaml {
    let mut doc = doc.clone();
    let resolved = plan.resolved_params();
    doc.insert(Key { name: "seed".into(), span: Span::unknown() }, Yaml::new(YamlKind::Int(plan.spec.seed as i64), Span::unknown()));
    if let Some(YamlKind::Seq(nodes)) = doc.get_mut("nodes").map(|n| &mut n.kind) {
        for node in nodes {
            let Some(id) = node.get("id").and_then(Yaml::as_str).map(String::from) else { continue };
            if let Some(params) = resolved.get(&id) {
                node.insert(Key { name: "params".into(), span: Span::unknown() }, json_to_yaml(params));
            }
        }
    }
    doc
}

/// Converts JSON (resolved params) to a YAML tree.
pub fn json_to_yaml(v: &serde_json::Value) -> Yaml {
    let kind = match v {
        serde_json::Value::Null => YamlKind::Null,
        serde_json::Value::Bool(b) => YamlKind::Bool(*b),
        serde_json::Value::Number(n) => match n.as_i64() {
            Some(i) => YamlKind::Int(i),
            None => YamlKind::Float(n.as_f64().unwrap_or(f64::NAN)),
        },
        serde_json::Value::String(s) => YamlKind::Str(s.clone()),
        serde_json::Value::Array(a) => YamlKind::Seq(a.iter().map(json_to_yaml).collect()),
        serde_json::Value::Object(o) => {
            YamlKind::Map(o.iter().map(|(k, v)| (Key { name: k.clone(), span: Span::unknown() }, json_to_yaml(v))).collect())
        }
    };
    Yaml::new(kind, Span::unknown())
}

pub fn host_description() -> serde_json::Value {
    let hostname = gethostname::gethostname().into_string().unwrap_or_else(|raw| raw.to_string_lossy().into_owned());
    let cpus = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    let cpu_model = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| s.lines().find(|l| l.starts_with("model name")).and_then(|l| l.split_once(':')).map(|(_, v)| v.trim().to_string()))
        .unwrap_or_else(|| "unknown".into());
    serde_json::json!({ "hostname": hostname, "os": std::env::consts::OS, "arch": std::env::consts::ARCH, "cpus": cpus, "cpu_model": cpu_model })
}

/// UTC timestamp `YYYY-MM-DDTHH:MM:SSZ`.
pub fn rfc3339(t: std::time::SystemTime) -> String {
    humantime::format_rfc3339_seconds(t).to_string()
}
