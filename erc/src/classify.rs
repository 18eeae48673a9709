//! The command classifiers of paper section 4.1 / Fig. 16d: an RBF-kernel SVM (linfa-svm,
//! one-vs-all over the classes; its kernel is `exp(-‖x − y‖² / eps)`, so `eps = 1/γ`), a
//! Gini decision tree (ours, [`crate::tree`]: linfa-trees' fits change from process to
//! process), k nearest neighbours (a linfa-nn k-d tree
//! with a majority vote, ties to the nearest neighbour's class) and Gaussian naive Bayes
//! (linfa-bayes). Features are standardised (linfa-preprocessing) by a scaler fitted on the
//! training records only.

use linfa::composing::MultiClassModel;
use linfa::prelude::*;
use linfa_bayes::GaussianNb;
use linfa_nn::NearestNeighbour;
use linfa_nn::distance::L2Dist;
use linfa_preprocessing::linear_scaling::LinearScaler;
use linfa_svm::Svm;
use ndarray::{Array1, Array2};

use crate::tree::DecisionTree;

/// Which classifier.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ModelKind {
    /// Support vector machine, RBF kernel, one-vs-all (linfa-svm).
    Svm,
    /// Decision tree.
    Tree,
    /// k nearest neighbours, majority vote.
    Knn,
    /// Gaussian naive Bayes (linfa-bayes).
    #[serde(rename = "nb")]
    NaiveBayes,
}

impl ModelKind {
    pub const ALL: [ModelKind; 4] = [ModelKind::Svm, ModelKind::Tree, ModelKind::Knn, ModelKind::NaiveBayes];

    pub fn name(self) -> &'static str {
        match self {
            ModelKind::Svm => "svm",
            ModelKind::Tree => "tree",
            ModelKind::Knn => "knn",
            ModelKind::NaiveBayes => "nb",
        }
    }

    pub fn parse(s: &str) -> Option<ModelKind> {
        Self::ALL.into_iter().find(|m| m.name() == s)
    }
}

/// Hyper-parameters, checked by [`ClassifierParams::check`].
#[derive(Clone, Debug, PartialEq)]
pub struct ClassifierParams {
    pub model: ModelKind,
    /// SVM penalty C.
    pub svm_c: f64,
    /// SVM kernel width `eps = 1/γ`; `None`: the number of features (γ = 1/features on
    /// standardised features, the usual default).
    pub svm_eps: Option<f64>,
    pub tree_max_depth: usize,
    pub knn_k: usize,
    /// Choose the SVM's C and eps per training fold by an inner cross-validation
    /// ([`crate::cv::tune_svm`]) instead of `svm_c` / `svm_eps`.
    pub tune_svm: bool,
}

impl Default for ClassifierParams {
    fn default() -> Self {
        ClassifierParams { model: ModelKind::Svm, svm_c: 10.0, svm_eps: None, tree_max_depth: 12, knn_k: 5, tune_svm: false }
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ClassifyError {
    #[error("{field}: {value} is out of range: expected {expected}")]
    Param { field: &'static str, value: String, expected: &'static str },
    #[error("cannot train on {0}")]
    Data(String),
    /// Feature settings that cannot describe the data.
    #[error("{0}")]
    Features(String),
    #[error("{0}")]
    Linfa(String),
}

impl ClassifierParams {
    pub fn check(self) -> Result<ClassifierParams, ClassifyError> {
        let bad = |field, value: String, expected| Err(ClassifyError::Param { field, value, expected });
        if !(self.svm_c > 0.0 && self.svm_c.is_finite()) {
            return bad("svm_c", self.svm_c.to_string(), "a positive number");
        }
        if let Some(e) = self.svm_eps
            && !(e > 0.0 && e.is_finite())
        {
            return bad("svm_eps", e.to_string(), "a positive number");
        }
        if !(1..=100).contains(&self.tree_max_depth) {
            return bad("tree_max_depth", self.tree_max_depth.to_string(), "1 to 100");
        }
        if !(1..=100).contains(&self.knn_k) {
            return bad("knn_k", self.knn_k.to_string(), "1 to 100");
        }
        Ok(self)
    }
}

enum Inner {
    Svm(MultiClassModel<Array2<f64>, usize>),
    Tree(DecisionTree),
    Knn { x: Array2<f64>, y: Vec<usize>, k: usize },
    NaiveBayes(GaussianNb<f64, usize>),
}

/// A trained classifier with its scaler.
pub struct Trained {
    pub scaler: LinearScaler<f64>,
    inner: Inner,
    /// The class trained on when there was only one.
    single: Option<usize>,
}

fn linfa_err(e: impl std::fmt::Display) -> ClassifyError {
    ClassifyError::Linfa(e.to_string())
}

/// Trains `p.model` on records `x` (rows) with classes `y`.
pub fn fit(p: &ClassifierParams, x: &Array2<f64>, y: &[usize]) -> Result<Trained, ClassifyError> {
    if x.nrows() == 0 || x.nrows() != y.len() {
        return Err(ClassifyError::Data(format!("{} records and {} labels", x.nrows(), y.len())));
    }
    if x.iter().any(|v| !v.is_finite()) {
        return Err(ClassifyError::Data("records with NaN or infinite features".into()));
    }
    let raw = Dataset::new(x.clone(), Array1::from(y.to_vec()));
    let scaler = LinearScaler::standard().fit(&raw).map_err(linfa_err)?;
    let scaled = scaler.transform(x.clone());
    let mut classes: Vec<usize> = y.to_vec();
    classes.sort_unstable();
    classes.dedup();
    let single = (classes.len() == 1).then(|| classes[0]);
    let data = Dataset::new(scaled.clone(), Array1::from(y.to_vec()));
    let inner = match p.model {
        _ if single.is_some() => Inner::Knn { x: scaled, y: y.to_vec(), k: 1 },
        ModelKind::Svm => {
            let eps = p.svm_eps.unwrap_or(x.ncols() as f64);
            let params = Svm::<f64, Pr>::params().gaussian_kernel(eps).pos_neg_weights(p.svm_c, p.svm_c);
            let mut models = Vec::new();
            for (label, binary) in data.one_vs_all().map_err(linfa_err)? {
                models.push((label, params.fit(&binary).map_err(linfa_err)?));
            }
            Inner::Svm(models.into_iter().collect())
        }
        ModelKind::Tree => Inner::Tree(DecisionTree::fit(&scaled, y, p.tree_max_depth)),
        ModelKind::Knn => Inner::Knn { x: scaled, y: y.to_vec(), k: p.knn_k },
        ModelKind::NaiveBayes => Inner::NaiveBayes(GaussianNb::params().fit(&data).map_err(linfa_err)?),
    };
    Ok(Trained { scaler, inner, single })
}

impl Trained {
    /// Classes of the records `x` (rows, unscaled).
    pub fn predict(&self, x: &Array2<f64>) -> Vec<usize> {
        if let Some(c) = self.single {
            return vec![c; x.nrows()];
        }
        let scaled = self.scaler.transform(x.clone());
        match &self.inner {
            Inner::Svm(m) => m.predict(&scaled).to_vec(),
            Inner::Tree(m) => m.predict(&scaled),
            Inner::NaiveBayes(m) => m.predict(&scaled).to_vec(),
            Inner::Knn { x: train, y, k } => {
                let Ok(index) = linfa_nn::CommonNearestNeighbour::KdTree.from_batch(train, L2Dist) else {
                    return vec![y[0]; scaled.nrows()];
                };
                scaled
                    .rows()
                    .into_iter()
                    .map(|row| {
                        let near = index.k_nearest(row, *k).unwrap_or_default();
                        vote(near.iter().map(|(_, i)| y[*i]))
                    })
                    .collect()
            }
        }
    }
}

/// The most frequent class, nearest first on ties.
fn vote(classes: impl Iterator<Item = usize>) -> usize {
    let ordered: Vec<usize> = classes.collect();
    let mut best = (0usize, 0usize);
    for &c in &ordered {
        let n = ordered.iter().filter(|&&d| d == c).count();
        if n > best.1 {
            best = (c, n);
        }
    }
    best.0
}
