//! Every Rotation Counts, localization (paper section 4.2, evaluated in 5.4): a drone's
//! short-term trajectory predicted by an LSTM encoder-decoder from its inferred commands,
//! propeller speeds and past trajectory ([`model`], trained by [`train`]), fused with GPS by
//! an EKF ([`kf`], [`fusion`]); the baselines the paper's figures compare against and the
//! position-error metric ([`metrics`]). Pure computation on plain types: no graph, file
//! format or viewer dependencies beyond the model's own safetensors + JSON ([`saved`]).

pub mod bound;
pub mod fusion;
pub mod kf;
pub mod metrics;
pub mod model;
pub mod saved;
pub mod series;
pub mod thrust;
pub mod train;

pub use fusion::{
    Estimate, Estimator, FlightInputs, FusionParams, GpsFix, HOLD_GATE, HOLD_POSITION_SIGMA_MPS, ModelUse, StillCommands, TAKEOFF_SIGMA_M,
    TAKEOFF_SIGMA_V, TUNING_ACCELERATION_SCALES, TUNING_SCALES, TUNING_WINDOWS, Takeoff, TunedFusion, calibrate_process_variance, run,
    tune_fusion,
};
pub use kf::{GpsBias, PositionFilter};
pub use metrics::{ErrorSummary, PositionError, cdf, position_errors, summarise};
pub use model::{COMMANDS, Inference, ModelConfig, Normalisation, StepInput, TrajectoryModel};
pub use saved::SavedModel;
pub use series::{Grid, Series, held_at, interpolate, step_means, step_of};
pub use thrust::ThrustModel;
pub use train::{EpochReport, TrainParams, TrainReport, fine_tune, train};

#[derive(Debug, thiserror::Error)]
pub enum LocalizeError {
    #[error("trajectory model: {0}")]
    Model(String),
    #[error("{0}")]
    Data(String),
    #[error("{path}: {message}")]
    File { path: std::path::PathBuf, message: String },
}

#[cfg(test)]
mod tests;
