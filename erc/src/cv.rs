//! Shuffled, stratified k-fold cross-validation with per-fold and pooled confusion matrices.
//! Each fold trains a fresh classifier (and scaler) on the other folds only.

use ndarray::Array2;
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_pcg::Pcg64Mcg;

use crate::classify::{ClassifierParams, ClassifyError, fit};

/// Rows: true class; columns: predicted.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Confusion {
    pub counts: Vec<Vec<u64>>,
}

impl Confusion {
    pub fn new(classes: usize) -> Confusion {
        Confusion { counts: vec![vec![0; classes]; classes] }
    }

    pub fn add(&mut self, truth: usize, predicted: usize) {
        self.counts[truth][predicted] += 1;
    }

    pub fn total(&self) -> u64 {
        self.counts.iter().flatten().sum()
    }

    pub fn accuracy(&self) -> f64 {
        let right: u64 = (0..self.counts.len()).map(|i| self.counts[i][i]).sum();
        right as f64 / self.total().max(1) as f64
    }

    /// Of the windows predicted `c`, the fraction that were `c` (NaN when none were).
    pub fn precision(&self, c: usize) -> f64 {
        let predicted: u64 = self.counts.iter().map(|row| row[c]).sum();
        self.counts[c][c] as f64 / predicted as f64
    }

    /// Of the windows that were `c`, the fraction predicted `c`.
    pub fn recall(&self, c: usize) -> f64 {
        let actual: u64 = self.counts[c].iter().sum();
        self.counts[c][c] as f64 / actual as f64
    }

    pub fn merge(&mut self, other: &Confusion) {
        for (a, b) in self.counts.iter_mut().zip(&other.counts) {
            for (x, y) in a.iter_mut().zip(b) {
                *x += y;
            }
        }
    }
}

/// What cross-validation deals into folds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Deserialize, serde::Serialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum FoldUnit {
    /// Each window on its own (stratified by class).
    #[default]
    Window,
    /// Whole labelled segments: no episode has windows in both the training and the test
    /// folds ([`stratified_group_folds`]).
    Segment,
}

impl FoldUnit {
    pub fn name(self) -> &'static str {
        match self {
            FoldUnit::Window => "window",
            FoldUnit::Segment => "segment",
        }
    }

    pub fn parse(name: &str) -> Option<FoldUnit> {
        [FoldUnit::Window, FoldUnit::Segment].into_iter().find(|u| u.name() == name)
    }
}

/// Fold of every record: each class's records shuffled (seeded) and dealt round-robin, so
/// every fold holds each class in proportion (±1).
pub fn stratified_folds(y: &[usize], k: usize, seed: u64) -> Vec<usize> {
    let mut rng = Pcg64Mcg::seed_from_u64(seed);
    let mut fold = vec![0; y.len()];
    let mut classes: Vec<usize> = y.to_vec();
    classes.sort_unstable();
    classes.dedup();
    let mut next = 0;
    for c in classes {
        let mut members: Vec<usize> = (0..y.len()).filter(|&i| y[i] == c).collect();
        members.shuffle(&mut rng);
        for i in members {
            fold[i] = next % k;
            next += 1;
        }
    }
    fold
}

/// Fold of every record when records come in groups (a group's records share a class): each
/// class's groups shuffled (seeded), each to the fold with the fewest of that class, so a group's records never
/// straddle the training and test folds and every fold still holds each class in proportion
/// (± one group). Windows of one flight episode are alike (same wind, speed and heading):
/// split across folds, a neighbour in the training folds can vouch for a test window.
/// `groups` must hold one group per record and `k` be at least 1 ([`cross_validate`] checks).
pub fn stratified_group_folds(y: &[usize], groups: &[u32], k: usize, seed: u64) -> Vec<usize> {
    let k = k.max(1);
    let mut rng = Pcg64Mcg::seed_from_u64(seed);
    // Groups in first-seen order, with their class and records.
    let mut order: Vec<u32> = Vec::new();
    let mut members: std::collections::HashMap<u32, (usize, Vec<usize>)> = std::collections::HashMap::new();
    for (i, (&c, &g)) in y.iter().zip(groups).enumerate() {
        members
            .entry(g)
            .or_insert_with(|| {
                order.push(g);
                (c, Vec::new())
            })
            .1
            .push(i);
    }
    let mut classes: Vec<usize> = y.to_vec();
    classes.sort_unstable();
    classes.dedup();
    let mut fold = vec![0; y.len()];
    let mut load = vec![0usize; k];
    for c in classes {
        let mut of_class: Vec<u32> = order.iter().copied().filter(|g| members[g].0 == c).collect();
        of_class.shuffle(&mut rng);
        let mut class_load = vec![0usize; k];
        for g in of_class {
            // The fold with the fewest of this class's records, then the fewest records.
            let f = (0..k).min_by_key(|&f| (class_load[f], load[f])).unwrap_or(0);
            let records = &members[&g].1;
            for &i in records {
                fold[i] = f;
            }
            class_load[f] += records.len();
            load[f] += records.len();
        }
    }
    fold
}

/// How many distinct groups `groups` holds.
pub fn distinct_groups(groups: &[u32]) -> usize {
    groups.iter().collect::<std::collections::HashSet<_>>().len()
}

/// What cross-validation found.
#[derive(Clone, Debug, PartialEq)]
pub struct CvResult {
    pub per_fold: Vec<Confusion>,
    pub pooled: Confusion,
    /// Per record: its fold and the class predicted for it.
    pub predictions: Vec<(usize, usize)>,
    /// Per fold: the SVM's (C, eps) used (chosen by [`tune_svm`] when tuning).
    pub svm_params: Vec<(f64, f64)>,
}

/// k-fold cross-validation of `p` on `x` (rows) and classes `y` in `0..classes`; with
/// `groups` (one per record), folds by [`stratified_group_folds`].
pub fn cross_validate(
    p: &ClassifierParams,
    x: &Array2<f64>,
    y: &[usize],
    groups: Option<&[u32]>,
    classes: usize,
    k: usize,
    seed: u64,
) -> Result<CvResult, ClassifyError> {
    if k < 2 || k > y.len() {
        return Err(ClassifyError::Data(format!("{} records in {k} folds", y.len())));
    }
    let folds = match groups {
        Some(g) if g.len() != y.len() => return Err(ClassifyError::Data(format!("{} groups for {} records", g.len(), y.len()))),
        Some(g) => {
            let distinct = distinct_groups(g);
            if distinct < k {
                return Err(ClassifyError::Data(format!("{distinct} groups (segments) in {k} folds")));
            }
            stratified_group_folds(y, g, k, seed)
        }
        None => stratified_folds(y, k, seed),
    };
    let mut predictions = vec![(0, 0); y.len()];
    let mut per_fold = Vec::with_capacity(k);
    let mut pooled = Confusion::new(classes);
    let mut tuned = Vec::with_capacity(k);
    for f in 0..k {
        let train: Vec<usize> = (0..y.len()).filter(|&i| folds[i] != f).collect();
        let test: Vec<usize> = (0..y.len()).filter(|&i| folds[i] == f).collect();
        let (xt, yt) = (x.select(ndarray::Axis(0), &train), train.iter().map(|&i| y[i]).collect::<Vec<_>>());
        let gt: Option<Vec<u32>> = groups.map(|g| train.iter().map(|&i| g[i]).collect());
        let chosen =
            if p.tune_svm && p.model == crate::ModelKind::Svm { tune_svm(p, &xt, &yt, gt.as_deref(), classes, seed)? } else { p.clone() };
        let model = fit(&chosen, &xt, &yt)?;
        tuned.push((chosen.svm_c, chosen.svm_eps.unwrap_or(x.ncols() as f64)));
        let predicted = model.predict(&x.select(ndarray::Axis(0), &test));
        let mut c = Confusion::new(classes);
        for (&i, &p) in test.iter().zip(&predicted) {
            c.add(y[i], p);
            predictions[i] = (f, p);
        }
        pooled.merge(&c);
        per_fold.push(c);
    }
    Ok(CvResult { per_fold, pooled, predictions, svm_params: tuned })
}

/// SVM penalties and kernel widths (times the feature count) tried by [`tune_svm`].
pub const SVM_C_GRID: [f64; 3] = [10.0, 100.0, 1000.0];
pub const SVM_EPS_GRID: [f64; 3] = [1.0 / 6.0, 0.5, 1.0];

/// Nested selection: the (C, eps) of the grids with the best accuracy over an inner 3-fold
/// cross-validation of the training records only, grouped as the outer one is (ties: the
/// first, i.e. smaller C and eps).
pub fn tune_svm(
    p: &ClassifierParams,
    x: &Array2<f64>,
    y: &[usize],
    groups: Option<&[u32]>,
    classes: usize,
    seed: u64,
) -> Result<ClassifierParams, ClassifyError> {
    let mut best: Option<(f64, ClassifierParams)> = None;
    let units = groups.map_or(y.len(), distinct_groups);
    for c in SVM_C_GRID {
        for e in SVM_EPS_GRID {
            let candidate = ClassifierParams { svm_c: c, svm_eps: Some(e * x.ncols() as f64), tune_svm: false, ..p.clone() };
            let acc = cross_validate(&candidate, x, y, groups, classes, 3.min(units), seed ^ 0x5eed)
                .map_err(|e| ClassifyError::Data(format!("tuning the SVM inside a training fold: {e}")))?
                .pooled
                .accuracy();
            if best.as_ref().is_none_or(|b| acc > b.0) {
                best = Some((acc, candidate));
            }
        }
    }
    best.map(|b| b.1).ok_or_else(|| ClassifyError::Data("empty SVM grid".into()))
}
