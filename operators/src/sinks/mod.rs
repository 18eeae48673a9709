//! Sinks: the only operators that write files.
pub mod event_frame;
pub mod model;
pub mod rerun;
pub mod rerun_flight;
pub mod rrd_file;
pub mod table;

/// The problem with a sink's `name` (a file stem: lowercase letters, digits and `_`), if any.
pub fn file_stem_problem(name: &str) -> Option<eventpro_graph::ParamProblem> {
    let ok = !name.is_empty() && name.chars().all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_');
    (!ok).then(|| eventpro_graph::ParamProblem::field("name", format!("`{name}`: expected lowercase letters, digits and `_`")))
}
