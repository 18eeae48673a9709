//! Every Rotation Counts (paper section 4): what propeller speeds say about a flight.
pub mod commands;
