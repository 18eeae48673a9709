//! Command inference end to end on speed series and labelled segments: windows, features,
//! cross-validation and the per-window latency (features + prediction of one window by a
//! model trained on every window, timed on the calling thread).

use ndarray::Array2;
use realfft::RealFftPlanner;

use crate::{
    ClassifierParams, ClassifyError, CvResult, FeatureParams, LabelledWindow, Segment, Trained, cross_validate, fit, labelled_windows,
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
    /// With segment folds: classes with fewer segments than folds, and their segment count
    /// (some training folds then lack the class, so its recall is low by construction).
    pub thin_classes: Vec<(usize, usize)>,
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
    /// Whether folds deal windows or whole segments.
    pub fold_unit: crate::FoldUnit,
    pub seed: u64,
}

/// The windows with enough speed samples, their features (one row each) and the time each
/// window's features took (µs).
struct Featurized {
    windows: Vec<LabelledWindow>,
    x: Array2<f64>,
    feature_us: Vec<f64>,
}

fn featurize(series: &[Vec<(i64, f64)>], windows: &[LabelledWindow], features: &FeatureParams) -> Result<Featurized, ClassifyError> {
    features.check_for(series.len())?;
    let mut planner = RealFftPlanner::new();
    let (mut kept, mut rows, mut took_us) = (Vec::new(), Vec::new(), Vec::new());
    for w in windows {
        let start = std::time::Instant::now();
        if let Some(f) = window_features(series, w.t_end_us, features, &mut planner) {
            took_us.push(start.elapsed().as_secs_f64() * 1e6);
            rows.extend(f);
            kept.push(*w);
        }
    }
    let x =
        Array2::from_shape_vec((kept.len(), features.feature_count(series.len())), rows).map_err(|e| ClassifyError::Data(e.to_string()))?;
    Ok(Featurized { windows: kept, x, feature_us: took_us })
}

fn none_usable(windows: usize) -> ClassifyError {
    ClassifyError::Data(format!("no window of the {windows} in the segments has enough speed samples"))
}

/// Each row's class by `model`, and its latency: the row's feature time plus its prediction,
/// one window at a time as in operation.
fn timed_predictions(model: &Trained, x: &Array2<f64>, feature_us: &[f64]) -> (Vec<usize>, Vec<f64>) {
    x.rows()
        .into_iter()
        .zip(feature_us)
        .map(|(row, f_us)| {
            let start = std::time::Instant::now();
            let class = model.predict(&row.insert_axis(ndarray::Axis(0)).to_owned())[0];
            (class, f_us + start.elapsed().as_secs_f64() * 1e6)
        })
        .unzip()
}

/// Cross-validates `s.classifier` on per-propeller `(t_us, rpm)` series and `segments`.
pub fn cross_validate_commands(series: &[Vec<(i64, f64)>], segments: &[Segment], s: &CommandSetup) -> Result<CommandReport, ClassifyError> {
    let all = labelled_windows(segments, s.features.window_us, s.hop_us);
    let Featurized { windows, x, feature_us } = featurize(series, &all, &s.features)?;
    if windows.is_empty() {
        return Err(none_usable(all.len()));
    }
    let y: Vec<usize> = windows.iter().map(|w| w.class).collect();
    let params = &s.classifier;
    let segments_of: Vec<u32> = windows.iter().map(|w| w.segment).collect();
    let groups = (s.fold_unit == crate::FoldUnit::Segment).then_some(segments_of.as_slice());
    let thin_classes: Vec<(usize, usize)> = match groups {
        Some(g) => (0..s.classes)
            .filter_map(|c| {
                let of_class: Vec<u32> = y.iter().zip(g).filter(|(k, _)| **k == c).map(|(_, &seg)| seg).collect();
                let n = crate::cv::distinct_groups(&of_class);
                (n > 0 && n < s.folds).then_some((c, n))
            })
            .collect(),
        None => Vec::new(),
    };
    let cv = cross_validate(params, &x, &y, groups, s.classes, s.folds, s.seed)?;
    let final_params = if params.tune_svm && params.model == crate::ModelKind::Svm {
        crate::cv::tune_svm(params, &x, &y, groups, s.classes, s.seed)?
    } else {
        params.clone()
    };
    let model = fit(&final_params, &x, &y)?;
    let (_, latency_us) = timed_predictions(&model, &x, &feature_us);
    Ok(CommandReport { skipped: all.len() - windows.len(), windows, cv, latency_us, x, y, final_params, thin_classes })
}

impl CommandReport {
    /// The model trained on every window, to save: `features` and `hop_us` as the windows
    /// were cut, `classes` the class names.
    pub fn saved_model(&self, features: &FeatureParams, hop_us: i64, propellers: usize, classes: &[&str]) -> crate::SavedModel {
        crate::SavedModel::new(&self.final_params, features, hop_us, propellers, classes, &self.x, &self.y)
    }
}

/// Windows predicted by a saved model.
pub struct Predicted {
    /// The windows with enough speed samples.
    pub windows: Vec<LabelledWindow>,
    /// Their features (rows), classes and latencies (features + prediction, µs).
    pub x: Array2<f64>,
    pub classes: Vec<usize>,
    pub latency_us: Vec<f64>,
}

/// Predicts with a saved model over `windows` (their classes are not used); none of them may
/// have enough speed samples.
pub fn predict_windows(
    series: &[Vec<(i64, f64)>],
    windows: &[LabelledWindow],
    saved: &crate::SavedModel,
) -> Result<Predicted, ClassifyError> {
    if series.len() != saved.propellers {
        return Err(ClassifyError::Data(format!("{} propellers, but the model was trained on {}", series.len(), saved.propellers)));
    }
    let model = saved.train()?;
    let Featurized { windows: kept, x, feature_us } = featurize(series, windows, &saved.feature_params())?;
    let (classes, latency_us) = timed_predictions(&model, &x, &feature_us);
    Ok(Predicted { windows: kept, x, classes, latency_us })
}

/// Predicts with a saved model over the labelled windows of `segments` and scores them (the
/// report's `cv` holds one pooled "fold" 0; `final_params` are the model's).
pub fn predict_commands(
    series: &[Vec<(i64, f64)>],
    segments: &[Segment],
    saved: &crate::SavedModel,
) -> Result<CommandReport, ClassifyError> {
    let window_us = saved.window_us;
    let all = labelled_windows(segments, window_us, saved.hop_us.unwrap_or(window_us));
    let Predicted { windows, x, classes: predicted, latency_us } = predict_windows(series, &all, saved)?;
    if windows.is_empty() {
        return Err(none_usable(all.len()));
    }
    let classes = saved.classes.len();
    let mut pooled = crate::Confusion::new(classes);
    for (w, &p) in windows.iter().zip(&predicted) {
        pooled.add(w.class.min(classes - 1), p);
    }
    let y: Vec<usize> = windows.iter().map(|w| w.class).collect();
    let cv = CvResult {
        per_fold: vec![pooled.clone()],
        pooled,
        predictions: predicted.iter().map(|&p| (0, p)).collect(),
        svm_params: Vec::new(),
    };
    Ok(CommandReport {
        skipped: all.len() - windows.len(),
        windows,
        cv,
        latency_us,
        x,
        y,
        final_params: saved.classifier_params()?,
        thin_classes: Vec::new(),
    })
}
