//! A multirotor flight simulator: what the paper's second half ("Every Rotation Counts",
//! section 4, evaluated in 5.3-5.4) trains and is scored on, since we have no drone.
//!
//! A 6-DOF rigid body ([`dynamics`]) with first-order motor lag, rotor and body drag, flown by
//! an SE(3) geometric controller with pseudo-inverse allocation ([`control`]) along labelled
//! basic motions or missions ([`reference`]), in Dryden turbulence ([`wind`]), observed by a
//! GPS receiver ([`gps`]). Airframe presets with their sources are in [`airframe`]. Pure
//! computation: no graph, file or viewer dependencies. Same seed, same flight.

pub mod airframe;
pub mod config;
pub mod control;
pub mod dynamics;
pub mod gps;
pub mod reference;
pub mod sim;
pub mod wind;

pub use airframe::{Airframe, AirframeKind, GRAVITY, MAX_ROTORS};
pub use config::{FlightConfig, FlightParams, GpsPreset, MissionKind, Problem, WindParams};
pub use control::Setpoint;
pub use dynamics::State;
pub use gps::{Fix, GpsModel};
pub use reference::{Motion, Plan, Segment, SpeedClass};
pub use sim::{FlightChunk, FlightError, FlightSim, TruthRow, rpm};

#[cfg(test)]
mod tests;
