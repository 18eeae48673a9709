//! Statistics over streams.
pub mod event_rate;
