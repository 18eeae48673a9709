//! Scoring against ground truth.
pub mod speed_error;
