//! Propeller segmentation (paper section 3.1.2).
pub mod count;
pub mod kmeans;
