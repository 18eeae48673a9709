//! Command inference end to end on speed series and labelled segments: windows, features,
//! cross-validation and the per-window latency (features + prediction of one window by a
//! model trained on every window, timed on the calling thread).

use ndarray::Array2;
use realfft::RealFftPlanner;

use crate::{
    ClassifierParams, ClassifyError, CvResult, FeatureParams, LabelledWindow, Segment, cross_validate, fit, labelled_windows,
    window_features,
};

/// What a cross-validated run found.
pub struct CommandReport {
    /// Windows with enough speed samples, in segment order.
    pub windows: Vec<LabelledWindow>,
    /// Windows left out for want of samples.
    pub skipped: usize,
    pub cv: CvResult,
    pub latency_us: Vec<f64>,
    /// The windows' features (rows) and classes.
    pub x: Array2<f64>,
    pub y: Vec<usize>,
    /// What the final model (trained on every window) used: the setup's, or with
    /// `tune_svm` the SVM's C and eps chosen on every window.
    pub final_params: ClassifierParams,
}

/// How to cut, describe and judge windows.
#[derive(Clone, Debug, PartialEq)]
pub struct CommandSetup {
    pub features: FeatureParams,
    /// Step between windows, µs.
    pub hop_us: i64,
    pub classifier: ClassifierParams,
    /// Classes are `0..classes`.
    pub classes: usize,
    pub folds: usize,
    pub seed: u64,
}

/// Cross-validates `s.classifier` on per-propeller `(t_us, rpm)` series and `segments`.
pub fn cross_validate_commands(series: &[Vec<(i64, f64)>], segments: &[Segment], s: &CommandSetup) -> Result<CommandReport, ClassifyError> {
    let (features, params) = (&s.features, &s.classifier);
    let all = labelled_windows(segments, features.window_us, s.hop_us);
    let mut planner = RealFftPlanner::new();
    let mut windows = Vec::new();
    let mut rows = Vec::new();
    for w in &all {
        if let Some(f) = window_features(series, w.t_end_us, features, &mut planner) {
            rows.extend(f);
            windows.push(*w);
        }
    }
    if windows.is_empty() {
        return Err(ClassifyError::Data(format!("no window of the {} in the segments has enough speed samples", all.len())));
    }
    let x = Array2::from_shape_vec((windows.len(), rows.len() / windows.len()), rows).map_err(|e| ClassifyError::Data(e.to_string()))?;
    let y: Vec<usize> = windows.iter().map(|w| w.class).collect();
    let cv = cross_validate(params, &x, &y, s.classes, s.folds, s.seed)?;
    let final_params = if params.tune_svm && params.model == crate::ModelKind::Svm {
        crate::cv::tune_svm(params, &x, &y, s.classes, s.seed)?
    } else {
        params.clone()
    };
    let model = fit(&final_params, &x, &y)?;
    let latency_us = windows
        .iter()
        .map(|w| {
            let start = std::time::Instant::now();
            let f = window_features(series, w.t_end_us, features, &mut planner).unwrap_or_default();
            if let Ok(row) = Array2::from_shape_vec((1, f.len()), f) {
                std::hint::black_box(model.predict(&row));
            }
            start.elapsed().as_secs_f64() * 1e6
        })
        .collect();
    Ok(CommandReport { skipped: all.len() - windows.len(), windows, cv, latency_us, x, y, final_params })
}

/// Predicts with a saved model over the labelled windows of `segments` and scores them (the
/// report's `cv` holds one pooled "fold" 0; `final_params` are the model's).
pub fn predict_commands(
    series: &[Vec<(i64, f64)>],
    segments: &[Segment],
    saved: &crate::SavedModel,
) -> Result<CommandReport, ClassifyError> {
    let features = saved.feature_params();
    if series.len() != saved.propellers {
        return Err(ClassifyError::Data(format!("{} propellers, but the model was trained on {}", series.len(), saved.propellers)));
    }
    let model = saved.train()?;
    let all = labelled_windows(segments, features.window_us, features.window_us);
    let mut planner = RealFftPlanner::new();
    let (mut windows, mut rows, mut predicted, mut latency_us) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for w in &all {
        let start = std::time::Instant::now();
        let Some(f) = window_features(series, w.t_end_us, &features, &mut planner) else { continue };
        let row = Array2::from_shape_vec((1, f.len()), f.clone()).map_err(|e| ClassifyError::Data(e.to_string()))?;
        predicted.push(model.predict(&row)[0]);
        latency_us.push(start.elapsed().as_secs_f64() * 1e6);
        rows.extend(f);
        windows.push(*w);
    }
    if windows.is_empty() {
        return Err(ClassifyError::Data(format!("no window of the {} in the segments has enough speed samples", all.len())));
    }
    let classes = saved.classes.len();
    let mut pooled = crate::Confusion::new(classes);
    for (w, &p) in windows.iter().zip(&predicted) {
        pooled.add(w.class.min(classes - 1), p);
    }
    let x = Array2::from_shape_vec((windows.len(), rows.len() / windows.len()), rows).map_err(|e| ClassifyError::Data(e.to_string()))?;
    let y: Vec<usize> = windows.iter().map(|w| w.class).collect();
    let cv = CvResult {
        per_fold: vec![pooled.clone()],
        pooled,
        predictions: predicted.iter().map(|&p| (0, p)).collect(),
        svm_params: Vec::new(),
    };
    let final_params = ClassifierParams {
        model: crate::ModelKind::parse(&saved.model).unwrap_or(crate::ModelKind::Svm),
        svm_c: saved.svm_c,
        svm_eps: saved.svm_eps,
        tree_max_depth: saved.tree_max_depth,
        knn_k: saved.knn_k,
        tune_svm: false,
    };
    Ok(CommandReport { skipped: all.len() - windows.len(), windows, cv, latency_us, x, y, final_params })
}
