//! Propeller speed estimators.
pub mod cmax;
