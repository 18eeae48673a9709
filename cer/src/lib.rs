//! Count Every Rotation (paper section 3) as pure computation on event coordinates: the
//! k-means segmentation of section 3.1.2, the geometry-instructed contrast-maximisation (CMax)
//! speed estimator of section 3.2 and the density importance sampling of section 3.3.2 —
//! and the baselines the paper compares against (section 5.2): EEPPR and Ev-Tach. Graph
//! operators wrap it; it knows nothing of graphs, files or Rerun.

pub mod batching;
pub mod brent;
pub mod centre;
pub mod cmax;
pub mod compact;
pub mod disc_fit;
pub mod eeppr;
pub mod evtach;
pub mod kmeans;
pub mod sample;
mod score;
pub mod segmenter;
pub mod spectral;
pub mod turns;

pub use cmax::{Batch, CmaxParams, Coords, Direction, Estimate, GlobalSearch, Nominee, Objective, Voting, WarpImage, estimate, objective};

#[cfg(test)]
mod tests;
