//! Event filters (paper section 3.1).
pub mod heatmap;
