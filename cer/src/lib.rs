//! Count Every Rotation (paper section 3) as pure computation on event coordinates: the
//! geometry-instructed contrast-maximisation (CMax) speed estimator of section 3.2. Graph
//! operators wrap it; it knows nothing of graphs, files or Rerun.

pub mod brent;
pub mod cmax;

pub use cmax::{Batch, CmaxParams, Direction, Estimate, Objective, Voting, WarpImage, estimate, objective};

#[cfg(test)]
mod tests;
