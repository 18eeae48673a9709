//! Sources: where events enter a graph.
pub mod file;
pub mod sim;
