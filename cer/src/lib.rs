//! Count Every Rotation (paper section 3) as pure computation on event coordinates: the
//! k-means segmentation of section 3.1.2, the geometry-instructed contrast-maximisation (CMax)
//! speed estimator of section 3.2 and the density importance sampling of section 3.3.2. Graph
//! operators wrap it; it knows nothing of graphs, files or Rerun.

pub mod brent;
pub mod cmax;
pub mod kmeans;
pub mod sample;

pub use cmax::{Batch, CmaxParams, Coords, Direction, Estimate, Objective, Voting, WarpImage, estimate, objective};

#[cfg(test)]
mod tests;
