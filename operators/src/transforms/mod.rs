//! Event-stream transforms that are not specific to a paper method.
pub mod merge;
pub mod roi;
