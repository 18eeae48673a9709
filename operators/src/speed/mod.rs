//! Propeller speed estimators: ours (`cmax`) and the paper's baselines, and a merge.
pub mod cmax;
pub mod eeppr;
pub mod evtach;
pub mod measured;
pub mod merge;
