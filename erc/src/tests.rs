//! Classifier and cross-validation checks: stratification, no leakage from the test fold,
//! a separable problem solved perfectly and a label-shuffled one at chance.

use ndarray::Array2;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

use crate::{ClassifierParams, ModelKind, cross_validate, fit, stratified_folds, stratified_group_folds};

/// `per_class` records of each of `classes` Gaussian blobs in 6-D, `spread` apart.
fn blobs(classes: usize, per_class: usize, spread: f64, seed: u64) -> (Array2<f64>, Vec<usize>) {
    let mut rng = Pcg64Mcg::seed_from_u64(seed);
    let mut x = Array2::zeros((classes * per_class, 6));
    let mut y = Vec::new();
    for c in 0..classes {
        for i in 0..per_class {
            let row = c * per_class + i;
            for j in 0..6 {
                let centre = if j == c % 6 { spread } else { 0.0 };
                x[[row, j]] = 1000.0 * j as f64 + centre + rng.gen_range(-1.0..1.0);
            }
            y.push(c);
        }
    }
    (x, y)
}

#[test]
fn folds_keep_class_proportions() {
    let y: Vec<usize> = (0..600)
        .map(|i| {
            if i < 100 {
                0
            } else if i < 300 {
                1
            } else {
                2
            }
        })
        .collect();
    let folds = stratified_folds(&y, 5, 1);
    for f in 0..5 {
        let count = |c| (0..y.len()).filter(|&i| folds[i] == f && y[i] == c).count();
        assert_eq!((count(0), count(1), count(2)), (20, 40, 60), "fold {f}");
    }
    assert_ne!(stratified_folds(&y, 5, 1), stratified_folds(&y, 5, 2), "seeded shuffle");
}

#[test]
fn group_folds_keep_segments_whole_and_classes_in_proportion() {
    // 60 segments of 3-7 windows, classes 0..3 by segment.
    let (mut y, mut groups) = (Vec::new(), Vec::new());
    for g in 0..60u32 {
        for _ in 0..(3 + g % 5) {
            y.push((g % 3) as usize);
            groups.push(g);
        }
    }
    let folds = stratified_group_folds(&y, &groups, 5, 1);
    for g in 0..60u32 {
        let of: Vec<usize> = (0..y.len()).filter(|&i| groups[i] == g).map(|i| folds[i]).collect();
        assert!(of.windows(2).all(|w| w[0] == w[1]), "segment {g} split over folds {of:?}");
    }
    for c in 0..3 {
        let per_fold: Vec<usize> = (0..5).map(|f| (0..y.len()).filter(|&i| folds[i] == f && y[i] == c).count()).collect();
        let (lo, hi) = (per_fold.iter().min().copied().unwrap_or(0), per_fold.iter().max().copied().unwrap_or(0));
        assert!(hi - lo <= 7, "class {c}: {per_fold:?} differ by more than one segment");
    }
    assert!((0..5).all(|f| folds.contains(&f)), "every fold holds windows");
    assert_ne!(folds, stratified_group_folds(&y, &groups, 5, 2), "seeded shuffle");
    // Three segments cannot fill five folds; groups must match the records.
    let (y3, g3) = ([0, 0, 0, 1, 1, 1, 0, 0, 0, 1], [0, 0, 0, 1, 1, 1, 2, 2, 2, 2]);
    let x = Array2::from_shape_fn((10, 1), |(i, _)| y3[i] as f64);
    let e = cross_validate(&ClassifierParams::default(), &x, &y3, Some(&g3), 2, 5, 1).expect_err("3 segments").to_string();
    assert!(e.contains("3 groups (segments) in 5 folds"), "{e}");
    let e = cross_validate(&ClassifierParams::default(), &x, &y3, Some(&g3[..9]), 2, 2, 1).expect_err("9 groups").to_string();
    assert!(e.contains("9 groups for 10 records"), "{e}");
}

#[test]
fn the_scaler_is_fitted_on_training_records_only() {
    let (x, y) = blobs(2, 50, 10.0, 3);
    let train: Vec<usize> = (0..100).filter(|i| i % 5 != 0).collect();
    let xt = x.select(ndarray::Axis(0), &train);
    let model = fit(&ClassifierParams::default(), &xt, &train.iter().map(|&i| y[i]).collect::<Vec<_>>()).expect("fits");
    let mean = xt.mean_axis(ndarray::Axis(0)).expect("rows");
    for (a, b) in model.scaler.offsets().iter().zip(mean.iter()) {
        assert!((a - b).abs() < 1e-9, "offsets are the training mean: {a} vs {b}");
    }
}

#[test]
fn every_classifier_separates_separable_classes() {
    let (x, y) = blobs(6, 40, 12.0, 5);
    for model in ModelKind::ALL {
        let p = ClassifierParams { model, ..ClassifierParams::default() };
        let cv = cross_validate(&p, &x, &y, None, 6, 5, 7).expect("cv");
        assert_eq!(cv.pooled.total(), 240);
        // A tree may split on a noise feature that ties with the separating one on its
        // training records; the others must be perfect.
        let floor = if model == ModelKind::Tree { 0.98 } else { 1.0 };
        assert!(cv.pooled.accuracy() >= floor, "{}: accuracy {}", model.name(), cv.pooled.accuracy());
    }
}

#[test]
fn shuffled_labels_score_at_chance() {
    let (x, mut y) = blobs(6, 50, 12.0, 9);
    y.shuffle(&mut Pcg64Mcg::seed_from_u64(4));
    for model in ModelKind::ALL {
        let p = ClassifierParams { model, ..ClassifierParams::default() };
        let acc = cross_validate(&p, &x, &y, None, 6, 5, 7).expect("cv").pooled.accuracy();
        // Chance is 1/6; 300 records give a standard error of about 0.02.
        assert!(acc < 0.28, "{}: {acc} on shuffled labels (leakage?)", model.name());
    }
}

#[test]
fn bad_hyper_parameters_and_data_are_refused() {
    assert!(ClassifierParams { svm_c: -1.0, ..ClassifierParams::default() }.check().is_err());
    assert!(ClassifierParams { knn_k: 0, ..ClassifierParams::default() }.check().is_err());
    let x = Array2::from_elem((3, 2), f64::NAN);
    assert!(fit(&ClassifierParams::default(), &x, &[0, 1, 0]).is_err());
    let (x, y) = blobs(2, 3, 5.0, 1);
    assert!(cross_validate(&ClassifierParams::default(), &x, &y, None, 2, 10, 1).is_err(), "more folds than records");
}

#[test]
fn nested_tuning_picks_grid_values_from_training_folds() {
    let (x, y) = blobs(3, 30, 6.0, 2);
    let p = ClassifierParams { tune_svm: true, ..ClassifierParams::default() };
    let cv = cross_validate(&p, &x, &y, None, 3, 3, 1).expect("cv");
    assert_eq!(cv.svm_params.len(), 3);
    for (c, e) in &cv.svm_params {
        assert!(crate::cv::SVM_C_GRID.contains(c), "{c}");
        assert!(crate::cv::SVM_EPS_GRID.iter().any(|g| (g * 6.0 - e).abs() < 1e-9), "{e}");
    }
    assert!(cv.pooled.accuracy() > 0.95);
}
