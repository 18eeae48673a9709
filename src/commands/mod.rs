pub mod classify;
pub mod estimate;
pub mod files;
pub mod fine_tune;
pub mod flight;
pub mod graph;
pub mod ops;
pub mod paper;
pub mod run;
pub mod sim;
pub mod summary;
pub mod train_lstm;
pub mod validate;
pub mod view;

use eventpro_graph::yaml::Yaml;

/// Parses `--set path=value` arguments; the value is YAML (`3`, `[1, 2]`, `fast`).
pub fn parse_sets(sets: &[String]) -> anyhow::Result<Vec<(String, Yaml)>> {
    sets.iter()
        .map(|s| {
            let (k, v) = s.split_once('=').ok_or_else(|| anyhow::anyhow!("--set `{s}`: expected PATH=VALUE, e.g. `rate.window_us=500`"))?;
            let value = Yaml::parse_value(v, &format!("--set {k}"))?;
            Ok((k.trim().to_string(), value))
        })
        .collect()
}

/// Reads a YAML file of an operator's params (a scene, a flight script) into `T`, the error
/// located at the file's line and column and naming the field.
pub fn read_params_file<T: serde::de::DeserializeOwned>(path: &std::path::Path) -> anyhow::Result<T> {
    use anyhow::Context;
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let yaml = Yaml::parse(&text, &path.display().to_string())?;
    eventpro_graph::yaml::from_yaml(&yaml).map_err(|e| {
        let at = e.span.map(|s| format!("{s}: ")).unwrap_or_default();
        let field = if e.path.is_empty() { String::new() } else { format!("`{}`: ", e.path.join(".")) };
        anyhow::anyhow!("{at}{field}{}", e.message)
    })
}

/// The airframe preset `--airframe NAME` names.
pub fn airframe_named(name: &str) -> anyhow::Result<eventpro_flight::AirframeKind> {
    use eventpro_flight::AirframeKind;
    AirframeKind::parse(name).ok_or_else(|| {
        let known: Vec<&str> = AirframeKind::ALL.iter().map(|k| k.name()).collect();
        anyhow::anyhow!("--airframe `{name}`: expected one of {}", known.join(", "))
    })
}

/// Prints a finished trial's node failures and warnings (also in its `provenance.json`) on
/// standard error.
pub fn report_problems(outcome: &eventpro_graph::runtime::RunOutcome) {
    for f in &outcome.failures {
        eprintln!("error: {f}");
    }
    for m in &outcome.metrics {
        for w in &m.warnings {
            eprintln!("warning: {}: {w}", m.node);
        }
    }
}

pub fn build_info() -> eventpro_graph::run::BuildInfo {
    eventpro_graph::run::BuildInfo {
        version: env!("CARGO_PKG_VERSION").to_string(),
        git_revision: env!("EVENTPRO_GIT_REVISION").to_string(),
    }
}

/// A graph that failed validation: `main` prints its located problems and exits with 2.
#[derive(Debug)]
pub struct InvalidGraph(pub eventpro_graph::Diagnostics);

impl std::fmt::Display for InvalidGraph {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.0.fmt(f)
    }
}

impl std::error::Error for InvalidGraph {}
