//! Reading one experiment's trials back from their run directories.

use std::collections::BTreeMap;
use std::path::Path;

use crate::ReportError;

/// One row of a trial's `speed_estimates` table, the columns the figures use.
#[derive(Clone, Debug, PartialEq)]
pub struct Estimate {
    pub method: String,
    pub rel_error: Option<f64>,
    pub compute_us: f64,
    pub latency_us: f64,
}

/// One trial: its sweep point (`case` included), seed and estimates.
#[derive(Clone, Debug)]
pub struct TrialData {
    pub trial: String,
    /// The trial's run directory.
    pub dir: std::path::PathBuf,
    pub point: BTreeMap<String, String>,
    pub seed: i64,
    /// The key it ran under (`trial.key`: code and resolved graph), when it has one.
    pub key: Option<String>,
    pub provenance: serde_json::Value,
    pub estimates: Vec<Estimate>,
}

impl TrialData {
    /// RMAE (%) of one method over this trial's estimates with a truth.
    pub fn rmae(&self, method: &str) -> Option<f64> {
        let e: Vec<f64> = self.estimates.iter().filter(|x| x.method == method).filter_map(|x| x.rel_error).collect();
        (!e.is_empty()).then(|| 100.0 * e.iter().sum::<f64>() / e.len() as f64)
    }
}

/// Every complete trial under `dir` (`<runs>/<graph name>`), sorted by name; none when the
/// directory does not exist.
pub fn load_experiment(dir: &Path) -> Result<Vec<TrialData>, ReportError> {
    let Ok(entries) = std::fs::read_dir(dir) else { return Ok(Vec::new()) };
    let mut trials = Vec::new();
    for entry in entries.flatten() {
        let path = entry.path();
        let prov_path = path.join("provenance.json");
        let Ok(text) = std::fs::read_to_string(&prov_path) else { continue };
        let provenance: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| ReportError::Table { path: prov_path.clone(), message: e.to_string() })?;
        if provenance["status"] != "complete" {
            continue;
        }
        // Experiments without speed estimates (command inference) read their own tables.
        let table = path.join("tables/speed_estimates.parquet");
        let estimates = if table.exists() { read_estimates(&table)? } else { Vec::new() };
        let point = provenance["sweep_point"]
            .as_object()
            .map(|m| m.iter().map(|(k, v)| (k.clone(), v.as_str().unwrap_or_default().trim_matches('"').to_string())).collect())
            .unwrap_or_default();
        trials.push(TrialData {
            trial: provenance["trial"].as_str().unwrap_or_default().to_string(),
            dir: path.clone(),
            point,
            seed: provenance["seed"].as_i64().unwrap_or(0),
            key: std::fs::read_to_string(path.join("trial.key")).ok().map(|k| k.trim().to_string()),
            provenance,
            estimates,
        });
    }
    trials.sort_by(|a, b| a.trial.cmp(&b.trial));
    Ok(trials)
}

fn read_estimates(path: &Path) -> Result<Vec<Estimate>, ReportError> {
    let err = |message: String| ReportError::Table { path: path.to_path_buf(), message };
    let df = eventpro_graph::table::read_parquet(path).map_err(|e| err(e.to_string()))?;
    let col = |name: &str| df.column(name).map(|c| c.as_materialized_series().clone()).map_err(|e| err(format!("column `{name}`: {e}")));
    let (method, rel, compute, latency) = (col("method")?, col("rel_error")?, col("compute_us")?, col("latency_us")?);
    let method = method.str().map_err(|e| err(e.to_string()))?;
    let (rel, compute, latency) = (
        rel.f64().map_err(|e| err(e.to_string()))?,
        compute.f64().map_err(|e| err(e.to_string()))?,
        latency.f64().map_err(|e| err(e.to_string()))?,
    );
    Ok((0..df.height())
        .map(|i| Estimate {
            method: method.get(i).unwrap_or_default().to_string(),
            rel_error: rel.get(i),
            compute_us: compute.get(i).unwrap_or(f64::NAN),
            latency_us: latency.get(i).unwrap_or(f64::NAN),
        })
        .collect())
}

/// What made these trials, for the report: graph file, scenes, seeds, git revisions.
pub fn provenance_summary(trials: &[TrialData]) -> String {
    let set = |f: &dyn Fn(&TrialData) -> String| {
        let mut v: Vec<String> = trials.iter().map(f).collect();
        v.sort();
        v.dedup();
        v
    };
    let graphs = set(&|t| t.provenance["graph_file"].as_str().unwrap_or("?").to_string());
    let revisions = set(&|t| t.provenance["git_revision"].as_str().unwrap_or("?").to_string());
    let scenes = set(&|t| {
        t.provenance["data_sources"]
            .as_array()
            .into_iter()
            .flatten()
            .map(|s| {
                let p = &s["params"];
                match p["scene"].as_str().or(p["airframe"].as_str()) {
                    Some(scene) => format!("simulator `{}` ({scene})", s["op"].as_str().unwrap_or("?")),
                    None => format!("`{}` {}", s["op"].as_str().unwrap_or("?"), p["path"].as_str().unwrap_or("")),
                }
            })
            .collect::<Vec<_>>()
            .join(", ")
    });
    let mut seeds: Vec<i64> = trials.iter().map(|t| t.seed).collect();
    seeds.sort();
    seeds.dedup();
    let hosts = set(&|t| host_text(&t.provenance["host"]));
    format!(
        "Data: {} trials from {}; seeds {}; graph `{}`; git revision {}; host {}.",
        trials.len(),
        scenes.join("; "),
        seeds.iter().map(|s| s.to_string()).collect::<Vec<_>>().join(", "),
        graphs.join("`, `"),
        revisions.iter().map(|r| format!("`{r}`")).collect::<Vec<_>>().join(", "),
        hosts.join("; ")
    )
}

/// Median of the finite values.
pub fn median(v: &[f64]) -> Option<f64> {
    let mut v: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 { v[n / 2] } else { (v[n / 2 - 1] + v[n / 2]) / 2.0 })
}

pub fn mean(v: &[f64]) -> Option<f64> {
    let v: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

/// Writes rows as CSV (header first), quoting the fields that need it (trial names hold
/// commas).
pub fn write_csv(path: &Path, header: &[&str], rows: &[Vec<String>]) -> Result<(), ReportError> {
    let field = |v: &str| if v.contains([',', '"', '\n']) { format!("\"{}\"", v.replace('"', "\"\"")) } else { v.to_string() };
    let line = |fields: &mut dyn Iterator<Item = &str>| fields.map(field).collect::<Vec<_>>().join(",") + "\n";
    let mut s = line(&mut header.iter().copied());
    for r in rows {
        s.push_str(&line(&mut r.iter().map(String::as_str)));
    }
    std::fs::write(path, s).map_err(|e| ReportError::Io { path: path.to_path_buf(), message: e.to_string() })
}

/// `v` with 3 significant decimals, or empty for none.
pub fn fmt(v: Option<f64>) -> String {
    v.map(|x| format!("{x:.4}")).unwrap_or_default()
}

/// `hostname (cpu model, N cpus, os/arch)` from a provenance `host` object.
pub fn host_text(h: &serde_json::Value) -> String {
    format!(
        "{} ({}, {} cpus, {}/{})",
        h["hostname"].as_str().unwrap_or("?"),
        h["cpu_model"].as_str().unwrap_or("cpu unknown"),
        h["cpus"].as_i64().unwrap_or(0),
        h["os"].as_str().unwrap_or("?"),
        h["arch"].as_str().unwrap_or("?")
    )
}
