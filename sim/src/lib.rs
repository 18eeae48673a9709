//! An event-camera simulator of rotating propellers, with ground truth: what every
//! Count-Every-Rotation experiment runs on (paper sections 3 and 5.2; rain from 5.4).
//!
//! Events are computed analytically where blade, body and rain edges pass pixels, never by
//! rendering frames, then noise processes are added: see [`render`], [`noise`],
//! [`simulator`]. Same seed and parameters give the same events, whatever the packet size.

pub mod config;
pub mod flight_view;
pub mod noise;
pub mod profile;
pub mod render;
pub mod scene;
pub mod simulator;

pub use config::{CameraParams, Problem, Profile, Rain, Resolved, SceneKind, SimParams};
pub use simulator::{CHUNK_US, Simulator, TruthSample};

#[cfg(test)]
mod tests;
