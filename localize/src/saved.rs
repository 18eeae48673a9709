//! A trained model on disk: `<stem>.safetensors` (weights) beside `<stem>.json` (shape,
//! normalisation, process variance, how it was trained). Loading checks that both agree.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::LocalizeError;
use crate::model::{ModelConfig, Normalisation, TrajectoryModel};
use crate::train::{TrainParams, TrainReport};

/// The JSON half of a saved model.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SavedModel {
    pub format: String,
    pub config: ModelConfig,
    pub normalisation: Normalisation,
    pub process_variance: [f64; 3],
    /// The EKF settings tuned on the validation flights (absent in older files).
    #[serde(default)]
    pub fusion: Option<crate::fusion::TunedFusion>,
    /// The same for a filter that models the GPS bias, starts at the take-off point and takes
    /// the thrust model (`fuse.ekf` with `gps_bias: model`, `takeoff_m`, `thrust: true`;
    /// absent in older files).
    #[serde(default)]
    pub fusion_takeoff: Option<crate::fusion::TunedFusion>,
    /// The thrust model fitted on the training flights (absent in older files).
    #[serde(default)]
    pub thrust: Option<crate::thrust::ThrustModel>,
    pub train: TrainParams,
    pub report: TrainReport,
    /// Where the training flights came from (free text, e.g. simulator settings and seeds).
    pub data: serde_json::Value,
    /// The weights file, relative to the JSON file.
    pub weights: String,
}

pub const FORMAT: &str = "eventpro-lstm-1";

fn file_err(path: &Path, message: impl ToString) -> LocalizeError {
    LocalizeError::File { path: path.to_path_buf(), message: message.to_string() }
}

impl SavedModel {
    /// Writes `json_path` and the weights beside it (same stem, `.safetensors`).
    pub fn save(
        model: &TrajectoryModel,
        train: &TrainParams,
        report: &TrainReport,
        data: serde_json::Value,
        json_path: &Path,
    ) -> Result<PathBuf, LocalizeError> {
        let weights = json_path.with_extension("safetensors");
        let name = weights.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        model.save_weights(&weights)?;
        let saved = SavedModel {
            format: FORMAT.into(),
            config: model.config.clone(),
            normalisation: model.normalisation.clone(),
            process_variance: model.process_variance,
            fusion: model.fusion,
            fusion_takeoff: model.fusion_takeoff,
            thrust: model.thrust,
            train: train.clone(),
            report: report.clone(),
            data,
            weights: name,
        };
        let text = serde_json::to_string_pretty(&saved).map_err(|e| file_err(json_path, e))?;
        std::fs::write(json_path, text).map_err(|e| file_err(json_path, e))?;
        Ok(weights)
    }

    /// Reads `json_path` and the weights it names.
    pub fn load(json_path: &Path) -> Result<(SavedModel, TrajectoryModel), LocalizeError> {
        let text = std::fs::read_to_string(json_path).map_err(|e| file_err(json_path, e))?;
        let saved: SavedModel =
            serde_json::from_str(&text).map_err(|e| file_err(json_path, format!("not a saved trajectory model: {e}")))?;
        if saved.format != FORMAT {
            return Err(file_err(json_path, format!("format {:?}, expected {FORMAT:?}", saved.format)));
        }
        let weights = json_path.parent().unwrap_or(Path::new(".")).join(&saved.weights);
        let mut model = TrajectoryModel::load(saved.config.clone(), saved.normalisation.clone(), &weights)?;
        model.process_variance = saved.process_variance;
        model.fusion = saved.fusion;
        model.fusion_takeoff = saved.fusion_takeoff;
        model.thrust = saved.thrust;
        Ok((saved, model))
    }
}
