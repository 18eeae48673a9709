//! Sinks: the only operators that write files.
pub mod model;
pub mod rerun;
pub mod rerun_flight;
pub mod table;
