//! Sources: where events enter a graph.
pub mod file;
pub mod flight;
pub mod sim;
pub mod truth;
pub mod ulog;
