//! Every Rotation Counts (paper section 4): what propeller speeds say about a flight.
//! Command inference (section 4.1): window [`features`], linfa [`classify`]ers and
//! [`cv`] (stratified k-fold cross-validation). Pure computation: no graph or file deps.

pub mod classify;
pub mod cv;
pub mod features;
pub mod labels;
pub mod model;
pub mod pipeline;
pub mod tree;
pub mod windows;

pub use classify::{ClassifierParams, ClassifyError, ModelKind, Trained, fit};
pub use cv::{Confusion, CvResult, FoldUnit, cross_validate, stratified_folds, stratified_group_folds};
pub use features::{FEATURE_NAMES, FeatureParams, RotorArm, Signals, Statistic, window_features};
pub use labels::{MotionThresholds, TrackSample};
pub use model::{MODEL_FORMAT, SavedModel};
pub use pipeline::{CommandReport, CommandSetup, Predicted, cross_validate_commands, predict_commands, predict_windows};
pub use windows::{LabelledWindow, Segment, Span, labelled_windows};

#[cfg(test)]
mod tests;
