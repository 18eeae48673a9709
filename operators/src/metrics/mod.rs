//! Scoring against ground truth.
pub mod position_error;
pub mod speed_error;
