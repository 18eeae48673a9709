//! The report's account of its trials: where they came from, how many each point has,
//! and which expected ones are missing (`data/trials_per_point.csv`,
//! `data/missing_trials.csv`).

use std::path::Path;

use crate::ReportError;
use crate::data::write_csv;
use crate::merge::{Absence, RunSet};

/// Lists longer than this fold into a `<details>` block.
const FOLD_AFTER: usize = 30;

/// Writes the two tables into `data` and returns the report's "Trials" section.
pub fn write(runs: &RunSet, data: &Path) -> Result<String, ReportError> {
    let points = runs.per_point();
    let rows: Vec<Vec<String>> = points
        .iter()
        .map(|p| vec![p.graph.clone(), p.point.clone(), p.present.to_string(), p.expected.map(|e| e.to_string()).unwrap_or_default()])
        .collect();
    write_csv(&data.join("trials_per_point.csv"), &["experiment", "point", "trials", "expected"], &rows)?;
    let why = |a: &Absence| match a {
        Absence::NotRun => "not run".to_string(),
        Absence::OtherKey { dir } => format!("{} ran under another key (other code or graph)", dir.display()),
    };
    let rows: Vec<Vec<String>> = runs
        .missing
        .iter()
        .map(|m| vec![m.expected.graph.clone(), m.expected.trial.clone(), m.expected.shard.to_string(), why(&m.why)])
        .collect();
    write_csv(&data.join("missing_trials.csv"), &["experiment", "trial", "shard", "why"], &rows)?;

    let mut s = String::from("## Trials\n\n");
    let shards: Vec<String> = runs.manifests.iter().map(|(_, m)| format!("{} (profile `{}`)", m.shard, m.profile)).collect();
    s.push_str(&format!("Merged from {} run tree(s)", runs.roots.len()));
    if shards.is_empty() {
        s.push_str(
            ". None holds a manifest (made before manifests, or not by `eventpro paper-figures`), so the trials that \
             should be here are unknown and a missing one cannot be named.\n",
        );
    } else {
        s.push_str(&format!("; manifests of shard(s) {}.\n", shards.join(", ")));
    }
    let mut counts = vec![format!("{} trial(s) in this report", runs.present_count())];
    if let Some(e) = runs.expected_count() {
        counts.insert(0, format!("{e} trial(s) expected"));
    }
    if runs.duplicates > 0 {
        counts.push(format!("{} found twice under the same key (counted once)", runs.duplicates));
    }
    s.push_str(&format!("{}.\n\n", counts.join("; ")));
    if !runs.missing.is_empty() {
        s.push_str(&format!("**Missing: {} trial(s)** (also in `data/missing_trials.csv`):\n\n", runs.missing.len()));
        let lines: Vec<String> = runs
            .missing
            .iter()
            .map(|m| format!("- `{}/{}` (shard {}): {}", m.expected.graph, m.expected.trial, m.expected.shard, why(&m.why)))
            .collect();
        s.push_str(&fold(format!("{} missing trials", lines.len()), &lines));
    } else if runs.expected_count().is_some() {
        s.push_str("No expected trial is missing.\n\n");
    }
    if !runs.conflicts.is_empty() {
        let lines: Vec<String> = runs
            .conflicts
            .iter()
            .map(|c| format!("- `{}/{}`: used {}, left out {} (another key)", c.graph, c.trial, c.used.display(), c.ignored.display()))
            .collect();
        s.push_str(&format!("{} trial(s) ran twice under different keys; the first run tree given wins:\n\n", lines.len()));
        s.push_str(&fold(format!("{} conflicting trials", lines.len()), &lines));
    }
    if !runs.unlisted.is_empty() {
        let lines: Vec<String> = runs.unlisted.iter().map(|d| format!("- {}", d.display())).collect();
        s.push_str(&format!("{} complete run(s) that no manifest lists were left out:\n\n", lines.len()));
        s.push_str(&fold(format!("{} unlisted runs", lines.len()), &lines));
    }
    let table: Vec<String> = std::iter::once("| experiment | point | trials | expected |\n|---|---|---|---|".to_string())
        .chain(points.iter().map(|p| {
            let expected = p.expected.map(|e| e.to_string()).unwrap_or_else(|| "?".into());
            format!("| {} | `{}` | {} | {expected} |", p.graph, p.point, p.present)
        }))
        .collect();
    s.push_str("Trials per point (`data/trials_per_point.csv`):\n\n");
    s.push_str(&fold(format!("{} points", points.len()), &table));
    Ok(s)
}

/// The lines as a block, folded under `summary` when they are many.
fn fold(summary: String, lines: &[String]) -> String {
    let body = lines.join("\n");
    if lines.len() > FOLD_AFTER {
        format!("<details><summary>{summary}</summary>\n\n{body}\n\n</details>\n\n")
    } else {
        format!("{body}\n\n")
    }
}
