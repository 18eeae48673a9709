//! What a finished run wrote, in a few lines a person reads at a glance: each table with its
//! row count, each Rerun log with the command that opens it, and, when the run estimated
//! propeller speeds, one line per propeller (true and estimated speed, RMAE, CPU per
//! estimate, the number of estimates).

use std::collections::BTreeMap;
use std::path::Path;

use polars::prelude::DataFrame;

/// The lines for run directory `dir`: tables, logs and (with a `speed_estimates` table) speeds.
pub fn run_summary(dir: &Path) -> anyhow::Result<Vec<String>> {
    let mut lines = Vec::new();
    let mut tables = Vec::new();
    let mut speeds = None;
    for entry in sorted_entries(&dir.join("tables"), "parquet") {
        let name = entry.file_stem().and_then(|s| s.to_str()).unwrap_or("?").to_string();
        match eventpro_graph::table::read_parquet(&entry) {
            Ok(df) => {
                tables.push(format!("{name} ({} rows)", df.height()));
                if name == "speed_estimates" {
                    speeds = Some(df);
                }
            }
            Err(_) => tables.push(format!("{name} (unreadable)")),
        }
    }
    if !tables.is_empty() {
        lines.push(format!("tables: {} (tables/*.parquet, *.csv)", tables.join(", ")));
    }
    for log in sorted_entries(&dir.join("logs"), "rrd") {
        lines.push(format!("log: {}  (open: rerun {})", log.display(), log.display()));
    }
    if let Some(df) = speeds {
        lines.extend(speed_lines(&df)?);
    }
    Ok(lines)
}

/// Files with extension `ext` in `dir`, sorted; none when `dir` does not exist.
fn sorted_entries(dir: &Path, ext: &str) -> Vec<std::path::PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else { return Vec::new() };
    let mut files: Vec<_> = entries.flatten().map(|e| e.path()).filter(|p| p.extension().is_some_and(|e| e == ext)).collect();
    files.sort();
    files
}

/// Per propeller of a `speed_estimates` table: estimates, median estimated speed and, with a
/// truth, median true speed, RMAE and the first estimate's error; median CPU per estimate.
pub fn speed_lines(df: &DataFrame) -> anyhow::Result<Vec<String>> {
    let f64s = |name: &str| -> anyhow::Result<Vec<Option<f64>>> {
        let s = df.column(name)?.as_materialized_series().cast(&polars::prelude::DataType::Float64)?;
        let v = s.f64()?;
        Ok((0..v.len()).map(|i| v.get(i)).collect())
    };
    let (prop, t, rpm, truth, error, cpu) =
        (f64s("propeller")?, f64s("t_us")?, f64s("rpm")?, f64s("rpm_truth")?, f64s("rel_error")?, f64s("compute_us")?);
    // Per propeller, in time order: (t, rpm, truth, rel_error, cpu µs).
    type Row = (f64, f64, Option<f64>, Option<f64>, Option<f64>);
    let mut by: BTreeMap<u32, Vec<Row>> = BTreeMap::new();
    for i in 0..df.height() {
        if let (Some(p), Some(t), Some(r)) = (prop[i], t[i], rpm[i]) {
            by.entry(p as u32).or_default().push((t, r, truth[i], error[i], cpu[i].filter(|c| c.is_finite())));
        }
    }
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied()
    };
    let mut lines = Vec::new();
    for (p, mut rows) in by {
        rows.sort_by(|a, b| a.0.total_cmp(&b.0));
        let estimated = median(rows.iter().map(|r| r.1).collect()).unwrap_or(f64::NAN);
        let mut line = format!("propeller {p}: {} estimates, median {estimated:.1} RPM", rows.len());
        let errors: Vec<f64> = rows.iter().filter_map(|r| r.3).collect();
        if let Some(true_rpm) = median(rows.iter().filter_map(|r| r.2).collect()) {
            let rmae = 100.0 * errors.iter().sum::<f64>() / errors.len().max(1) as f64;
            let first = errors.first().map_or(String::new(), |e| format!(", first estimate off by {:.3} %", 100.0 * e));
            line.push_str(&format!(" (truth {true_rpm:.1} RPM): RMAE {rmae:.3} %{first}"));
        }
        if let Some(c) = median(rows.iter().filter_map(|r| r.4).collect()) {
            line.push_str(&format!(", CPU per estimate {:.2} ms (median)", c / 1000.0));
        }
        lines.push(line);
    }
    Ok(lines)
}
