//! Sinks: the only operators that write files.
pub mod rerun;
pub mod table;
