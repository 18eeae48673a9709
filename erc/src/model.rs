//! Trained command models saved to a file and loaded for prediction on new flights.
//!
//! A saved model holds its hyper-parameters, its feature settings and the features and
//! classes of the windows it was trained on; loading refits the classifier on them. Fitting
//! is deterministic, so a loaded model predicts exactly as the saved one did, and the file
//! does not depend on linfa's internal layouts (our choice over serialising linfa's models).

use ndarray::Array2;
use serde::{Deserialize, Serialize};

use crate::{ClassifierParams, ClassifyError, FeatureParams, ModelKind, Trained, fit};

pub const MODEL_FORMAT: &str = "eventpro-commands-model/1";

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SavedModel {
    pub format: String,
    pub model: String,
    pub svm_c: f64,
    pub svm_eps: Option<f64>,
    pub tree_max_depth: usize,
    pub knn_k: usize,
    pub window_us: i64,
    pub resample_hz: f64,
    pub cutoff_hz: Option<f64>,
    pub zero_phase: bool,
    pub min_samples: usize,
    /// Absent in models saved before the option existed: those used `rotors`.
    #[serde(default)]
    pub signals: crate::Signals,
    /// The rotor layout body signals mix by (empty otherwise, and in older files).
    #[serde(default)]
    pub layout: Vec<crate::RotorArm>,
    /// Absent in models saved before the option existed: those used all five.
    #[serde(default = "all_statistics")]
    pub statistics: Vec<crate::Statistic>,
    /// Step between windows, µs; absent in models saved before it was kept (those stepped by
    /// the window).
    #[serde(default)]
    pub hop_us: Option<i64>,
    /// Lags of the feature changes (µs); absent in models saved before the option existed.
    #[serde(default)]
    pub history_us: Vec<i64>,
    /// Propellers the features describe, in order.
    pub propellers: usize,
    /// Class names, in class-index order.
    pub classes: Vec<String>,
    /// Training windows: one feature row each, and its class.
    pub features: Vec<Vec<f64>>,
    pub labels: Vec<usize>,
}

fn all_statistics() -> Vec<crate::Statistic> {
    crate::Statistic::ALL.to_vec()
}

impl SavedModel {
    pub fn new(
        p: &ClassifierParams,
        f: &FeatureParams,
        hop_us: i64,
        propellers: usize,
        classes: &[&str],
        x: &Array2<f64>,
        y: &[usize],
    ) -> SavedModel {
        SavedModel {
            format: MODEL_FORMAT.into(),
            model: p.model.name().into(),
            svm_c: p.svm_c,
            svm_eps: p.svm_eps,
            tree_max_depth: p.tree_max_depth,
            knn_k: p.knn_k,
            window_us: f.window_us,
            resample_hz: f.resample_hz,
            cutoff_hz: f.cutoff_hz,
            zero_phase: f.zero_phase,
            min_samples: f.min_samples,
            signals: f.signals,
            layout: f.layout.clone(),
            statistics: f.statistics.clone(),
            hop_us: Some(hop_us),
            history_us: f.history_us.clone(),
            propellers,
            classes: classes.iter().map(|c| c.to_string()).collect(),
            features: x.rows().into_iter().map(|r| r.to_vec()).collect(),
            labels: y.to_vec(),
        }
    }

    /// The feature settings, checked.
    pub fn feature_params(&self) -> FeatureParams {
        FeatureParams {
            window_us: self.window_us,
            resample_hz: self.resample_hz,
            cutoff_hz: self.cutoff_hz,
            zero_phase: self.zero_phase,
            min_samples: self.min_samples,
            signals: self.signals,
            layout: self.layout.clone(),
            statistics: self.statistics.clone(),
            history_us: self.history_us.clone(),
        }
    }

    /// The classifier's hyper-parameters, checked.
    pub fn classifier_params(&self) -> Result<ClassifierParams, ClassifyError> {
        let model = ModelKind::parse(&self.model)
            .ok_or_else(|| ClassifyError::Data(format!("model `{}`: expected svm, tree, knn or nb", self.model)))?;
        ClassifierParams {
            model,
            svm_c: self.svm_c,
            svm_eps: self.svm_eps,
            tree_max_depth: self.tree_max_depth,
            knn_k: self.knn_k,
            tune_svm: false,
        }
        .check()
    }

    /// Refits the classifier; errors name what in the file is wrong.
    pub fn train(&self) -> Result<Trained, ClassifyError> {
        if self.format != MODEL_FORMAT {
            return Err(ClassifyError::Data(format!("model format `{}`: expected `{MODEL_FORMAT}`", self.format)));
        }
        let p = self.classifier_params()?;
        let features = self.feature_params();
        features.check_for(self.propellers)?;
        let width = features.feature_count(self.propellers);
        if self.features.iter().any(|r| r.len() != width) || self.features.len() != self.labels.len() {
            return Err(ClassifyError::Data(format!(
                "training windows: expected {} labels and rows of {width} features",
                self.features.len()
            )));
        }
        if self.labels.iter().any(|&c| c >= self.classes.len()) {
            return Err(ClassifyError::Data(format!("labels beyond the {} classes", self.classes.len())));
        }
        let x =
            Array2::from_shape_vec((self.features.len(), width), self.features.concat()).map_err(|e| ClassifyError::Data(e.to_string()))?;
        fit(&p, &x, &self.labels)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_loaded_model_predicts_as_the_saved_one() {
        let x =
            Array2::from_shape_fn(
                (60, 10),
                |(i, j)| if j == i % 3 { 10.0 + (i as f64 * 0.37).sin() } else { (i as f64 * 0.11 + j as f64).cos() },
            );
        let y: Vec<usize> = (0..60).map(|i| i % 3).collect();
        let p = ClassifierParams::default();
        // One rotor, five features and their changes over 2 s: ten columns.
        let features = FeatureParams { history_us: vec![2_000_000], window_us: 1_000_000, ..FeatureParams::default() };
        let saved = SavedModel::new(&p, &features, 500_000, 1, &["a", "b", "c"], &x, &y);
        let original = fit(&p, &x, &y).expect("fits").predict(&x);
        let text = serde_json::to_string(&saved).expect("serialises");
        let loaded: SavedModel = serde_json::from_str(&text).expect("parses");
        assert_eq!(loaded.train().expect("refits").predict(&x), original);
        assert_eq!((loaded.feature_params(), loaded.hop_us), (features, Some(500_000)), "feature settings and hop round-trip");
        // A file from before history and hop were kept still loads, with neither.
        let mut old: serde_json::Value = serde_json::from_str(&text).expect("json");
        for field in ["history_us", "hop_us"] {
            old.as_object_mut().expect("object").remove(field);
        }
        let old: SavedModel = serde_json::from_value(old).expect("an older model loads");
        assert!(old.history_us.is_empty() && old.hop_us.is_none());
        let broken = SavedModel { propellers: 2, ..loaded };
        assert!(broken.train().is_err(), "rows of the wrong width are refused");
    }
}
