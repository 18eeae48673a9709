//! `classify.commands`: flight-command inference (paper section 4.1) as a graph node, the
//! kernels of crate `eventpro-erc`. Collects per-propeller speeds (from `sim.flight`,
//! `speed.measured`, Count Every Rotation or `source.ulog`) and labelled motion segments, then
//! at the end of the stream cuts each segment into windows of `window_ms`, computes the five
//! features of every propeller's squared speed and cross-validates the classifier (stratified,
//! shuffled, seeded by the node). Emits one row per window (`command_predictions`) and the
//! pooled confusion matrix (`confusion`). Propeller ids must be stable over the run: their
//! order is the feature order.

use std::collections::BTreeMap;
use std::sync::Arc;

use eventpro_erc::{
    ClassifierParams, CommandReport, CommandSetup, FeatureParams, ModelKind, Segment, Signals, Span, cross_validate_commands,
    predict_commands,
};
use eventpro_erc::{FoldUnit, RotorArm, Statistic};
use eventpro_flight::{AirframeKind, Motion};
use eventpro_graph::{
    BuildContext, ColumnData as C, Message, ModelMsg, OpError, OpSpec, Operator, OperatorFactory, Outputs, ParamProblem, Params, PortSpec,
    PortType, PrepareContext, Role, RowsMsg, Table, check_range, checked, params_schema, prepare,
};
use serde::{Deserialize, Serialize};

/// Port indices, in the order of `SPEC`'s lists.
const OUT_PREDICTIONS: usize = 0;
const OUT_CONFUSION: usize = 1;
const OUT_MODEL: usize = 2;
const IN_SPEEDS: usize = 0;
const IN_MOTIONS: usize = 1;

pub const SPEC: OpSpec = OpSpec {
    name: "classify.commands",
    role: Role::Transform,
    doc: "Paper section 4.1: infers the six basic motions from propeller speeds: windows of squared speeds, low-passed, five \
          features each (mean, std, dominant frequency, energy, entropy), an SVM (or tree, KNN, naive Bayes) cross-validated \
          over stratified folds; rows per window and the confusion matrix at the end of the stream.",
    inputs: &[
        PortSpec::new("speeds", PortType::SpeedEstimate, "per-propeller speeds"),
        PortSpec::new("motions", PortType::Rows, "labelled segments: segment, t_start_us, t_end_us, motion"),
    ],
    outputs: &[
        PortSpec::new(
            "predictions",
            PortType::Rows,
            "command_predictions: segment, t_us, motion, predicted, fold, classify_us, speed_latency_us, latency_us",
        ),
        PortSpec::new("confusion", PortType::Rows, "confusion: motion, predicted, count"),
        PortSpec::new(
            "model",
            PortType::Model,
            "after cross-validation, the classifier trained on every window (for sink.model; a later graph's model_file loads it)",
        ),
    ],
    params_schema: params_schema::<CommandParams>,
    prepare: prepare::<Commands>,
};

#[eventpro_params::params]
#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CommandParams {
    /// svm (default), tree, knn or nb.
    #[param(default = ModelKind::Svm)]
    pub model: ModelKind,
    /// Cross-validation folds.
    #[param(default = 5, range = 2..=50)]
    pub folds: u32,
    /// What the folds deal: `window` (each window on its own, stratified by motion) or
    /// `segment` (whole labelled segments, stratified: no episode has windows in both the
    /// training and the test folds, so a neighbouring window of the same episode cannot
    /// vouch for a test window).
    #[serde(default)]
    pub folds_by: FoldUnit,
    /// Window length T_h, ms. The paper's samples last "about 100 microseconds",
    /// which no speed estimator's update rate supports: we read 100 ms.
    #[param(default = 100.0, range = 1.0..=60_000.0)]
    pub window_ms: f64,
    /// Step between windows, ms (default: the window, no overlap).
    #[serde(default)]
    #[param(range = 1.0..=60_000.0)]
    pub hop_ms: Option<f64>,
    /// Uniform resampling of each window, Hz.
    #[param(default = 300.0, range = 1.0..=10_000.0)]
    pub resample_hz: f64,
    /// Causal Butterworth low-pass cutoff, Hz (below resample_hz / 2); null: no filter.
    #[param(default = Some(50.0))]
    pub cutoff_hz: Option<f64>,
    /// Filter forward and backward (offline only; not what latency is measured on).
    #[serde(default)]
    pub zero_phase: bool,
    /// What the features describe: `rotors` (the paper's: each propeller's squared speed),
    /// `differential` (our extension: the collective squared speed and each propeller's
    /// relative deviation from it) or `body` (our extension: the collective and the roll,
    /// pitch and yaw torque shares, mixed by the airframe's rotor layout; needs `airframe` or
    /// `rotor_layout`).
    #[serde(default)]
    pub signals: Signals,
    /// The airframe preset whose rotor layout (positions, spins, in its propeller order)
    /// `signals: body` mixes by.
    #[serde(default)]
    pub airframe: Option<AirframeKind>,
    /// Or the layout itself, one arm per propeller in propeller order: `{x_m, y_m, spin}`
    /// (spin +1 or -1).
    #[serde(default)]
    pub rotor_layout: Option<Vec<RotorArm>>,
    /// Which of mean, std, dominant_hz, energy, entropy describe each signal (default all
    /// five, the paper's; distinct, in that order).
    #[param(default = Statistic::ALL.to_vec())]
    pub statistics: Vec<Statistic>,
    /// Lags, ms (our extension): append, for each, the change of every feature since the
    /// window that ended that long before (causal: latency unchanged). In steady wind a hover
    /// and a slow translation need the same rotor speeds; how the speeds got there separates
    /// them. Windows whose lagged window lacks speed samples are skipped. Default none.
    #[param(default = Vec::new())]
    pub history_ms: Vec<f64>,
    /// `episode` (default): windows over each whole labelled segment; `steady`: only over its
    /// cruise (columns steady_start_us / steady_end_us of the motions rows).
    #[serde(default)]
    pub span: Span,
    /// Speed samples every propeller needs in a window.
    #[param(default = 2, range = 1..=1000)]
    pub min_samples: u32,
    /// SVM penalty C (> 0) and kernel width eps = 1/gamma (> 0; null: the number of features).
    #[param(default = ClassifierParams::default().svm_c)]
    pub svm_c: f64,
    #[serde(default)]
    pub svm_eps: Option<f64>,
    /// Choose C and eps per training fold by an inner 3-fold cross-validation over
    /// C in {10, 100, 1000} and eps in {1/6, 1/2, 1} x features (nested: the test fold is
    /// never seen); replaces svm_c and svm_eps.
    #[serde(default)]
    pub tune_svm: bool,
    /// Decision tree depth (1-100), neighbours of KNN (1-100).
    #[param(default = ClassifierParams::default().tree_max_depth as u32)]
    pub tree_max_depth: u32,
    #[param(default = ClassifierParams::default().knn_k as u32)]
    pub knn_k: u32,
    /// Predict with a model saved by `eventpro classify --save-model` or `sink.model` (relative
    /// to the graph file) instead of cross-validating a new one: the windows of the `motions` segments
    /// are predicted and scored; the model's own window and classifier settings apply.
    #[serde(default)]
    pub model_file: Option<std::path::PathBuf>,
}

/// The rotor layout of an airframe preset, in its propeller order.
pub fn rotor_layout(kind: AirframeKind) -> Vec<RotorArm> {
    kind.airframe().rotors.iter().map(|r| RotorArm { x_m: r.position.x, y_m: r.position.y, spin: r.yaw_sign }).collect()
}

pub struct Checked {
    setup: CommandSetup,
    span: Span,
    saved: Option<eventpro_erc::SavedModel>,
}

impl Params for CommandParams {
    type Checked = Checked;

    fn recorded(&self, ctx: &PrepareContext) -> Self {
        CommandParams { model_file: self.model_file.as_ref().map(|f| ctx.resolve("model_file", f)), ..self.clone() }
    }

    fn check(self, ctx: &PrepareContext) -> Result<Checked, Vec<ParamProblem>> {
        let mut pr = Vec::new();
        let saved = self.model_file.as_ref().and_then(|f| {
            let path = ctx.resolve("model_file", f);
            let loaded = std::fs::read_to_string(&path)
                .map_err(|e| e.to_string())
                .and_then(|t| serde_json::from_str::<eventpro_erc::SavedModel>(&t).map_err(|e| e.to_string()));
            match loaded {
                Ok(m) => Some(m),
                Err(e) => {
                    pr.push(ParamProblem::field("model_file", format!("{}: {e}", path.display())));
                    None
                }
            }
        });
        let setup = self.command_setup(&mut pr);
        checked(pr, Checked { setup, span: self.span, saved })
    }
}

impl CommandParams {
    /// The windows, features and classifier these params describe (seed 0: the node sets
    /// its trial's at build), their problems added to `pr`.
    fn command_setup(&self, pr: &mut Vec<ParamProblem>) -> CommandSetup {
        if let Some(c) = self.cutoff_hz {
            check_range(pr, "cutoff_hz", c, 1e-3, self.resample_hz / 2.0 * 0.999);
        }
        let model = self.model;
        let classifier = ClassifierParams {
            model,
            svm_c: self.svm_c,
            svm_eps: self.svm_eps,
            tree_max_depth: self.tree_max_depth as usize,
            knn_k: self.knn_k as usize,
            tune_svm: self.tune_svm,
        }
        .check();
        let classifier = match classifier {
            Ok(c) => c,
            Err(e) => {
                let field = match &e {
                    eventpro_erc::ClassifyError::Param { field, .. } => field,
                    _ => "model",
                };
                pr.push(ParamProblem::field(field, e.to_string()));
                ClassifierParams::default()
            }
        };
        let layout = match (self.signals, self.airframe, &self.rotor_layout) {
            (_, Some(_), Some(_)) => {
                pr.push(ParamProblem::field("rotor_layout", "give airframe or rotor_layout, not both"));
                Vec::new()
            }
            (Signals::Body, None, None) => {
                pr.push(ParamProblem::field("signals", "body needs the rotor layout: set airframe (a preset) or rotor_layout"));
                Vec::new()
            }
            (_, Some(kind), None) => rotor_layout(kind),
            (_, None, Some(arms)) => arms.clone(),
            (_, None, None) => Vec::new(),
        };
        let window_us = (self.window_ms * 1e3).round() as i64;
        let features = FeatureParams {
            window_us,
            resample_hz: self.resample_hz,
            cutoff_hz: self.cutoff_hz,
            zero_phase: self.zero_phase,
            min_samples: self.min_samples as usize,
            signals: self.signals,
            layout,
            statistics: self.statistics.clone(),
            history_us: eventpro_erc::features::lags_from_ms(&self.history_ms),
        };
        // The layout against the propeller count waits for the data.
        if let Err(e) = features.check_statistics() {
            pr.push(ParamProblem::field("statistics", e.to_string()));
        }
        if let Err(e) = features.check_history() {
            pr.push(ParamProblem::field("history_ms", e.to_string()));
        }
        if let Err(e) = features.check_layout(None) {
            pr.push(ParamProblem::field("rotor_layout", e.to_string()));
        }
        let hop_us = self.hop_ms.map_or(window_us, |h| (h * 1e3).round() as i64);
        CommandSetup { features, hop_us, classifier, classes: 6, folds: self.folds as usize, fold_unit: self.folds_by, seed: 0 }
    }

    /// [`Self::command_setup`] outside a graph (no `model_file`): what `train-lstm` infers its
    /// flights' commands with.
    pub fn setup(&self) -> Result<CommandSetup, Vec<ParamProblem>> {
        let mut pr = Vec::new();
        let setup = self.command_setup(&mut pr);
        if pr.is_empty() { Ok(setup) } else { Err(pr) }
    }
}

pub struct Commands {
    p: Checked,
    /// Per propeller: (t_us, rpm, the estimator's own latency µs) of every speed sample.
    speeds: BTreeMap<u32, Vec<(i64, f64, f64)>>,
    segments: Vec<Segment>,
}

impl OperatorFactory for Commands {
    type Params = CommandParams;

    fn build(mut p: Checked, ctx: &BuildContext) -> Result<Box<dyn Operator>, OpError> {
        p.setup.seed = ctx.seed;
        Ok(Box::new(Commands { p, speeds: BTreeMap::new(), segments: Vec::new() }))
    }
}

/// Motion names in class order.
pub fn motion_names() -> Vec<&'static str> {
    Motion::NAMES.to_vec()
}

fn column<'a>(t: &'a Table, name: &str) -> Result<&'a C, OpError> {
    t.column(name).ok_or_else(|| OpError::msg(format!("motions rows have no column `{name}`")))
}

impl Commands {
    fn take_segments(&mut self, t: &Table) -> Result<(), OpError> {
        let [start, end] = self.p.span.columns();
        let (C::I64(t0), C::I64(t1), C::Str(m)) = (column(t, start)?, column(t, end)?, column(t, "motion")?) else {
            return Err(OpError::msg(format!("motions rows: expected i64 {start}, {end} and string motion")));
        };
        let ids = match t.column("segment") {
            Some(C::U32(v)) => Some(v),
            _ => None,
        };
        let names = motion_names();
        for i in 0..t.rows() {
            if m[i].is_empty() {
                continue; // unlabelled stretches (e.g. a real log's track)
            }
            let class = names
                .iter()
                .position(|n| *n == m[i])
                .ok_or_else(|| OpError::msg(format!("motions row {i}: `{}`: expected one of {}", m[i], names.join(", "))))?;
            let id = ids.map_or((self.segments.len()) as u32, |v| v[i]);
            self.segments.push(Segment { id, t_start_us: t0[i], t_end_us: t1[i], class });
        }
        Ok(())
    }
}

impl Operator for Commands {
    fn process(&mut self, port: usize, msg: &Message, _out: &mut Outputs) -> Result<(), OpError> {
        match msg {
            Message::Speed(m) if port == IN_SPEEDS => {
                for e in &m.estimates {
                    if e.rpm.is_finite() {
                        let latency = if e.latency_us.is_finite() { e.latency_us } else { 0.0 };
                        self.speeds.entry(e.propeller).or_default().push((e.t_us, e.rpm, latency));
                    }
                }
                Ok(())
            }
            Message::Rows(r) if port == IN_MOTIONS => self.take_segments(&r.table),
            _ => Ok(()),
        }
    }

    fn finish(&mut self, out: &mut Outputs) -> Result<(), OpError> {
        if self.speeds.is_empty() || self.segments.is_empty() {
            out.warn(format!("no {} to classify", if self.speeds.is_empty() { "speeds" } else { "motion segments" }));
            return Ok(());
        }
        let mut samples: Vec<Vec<(i64, f64, f64)>> = std::mem::take(&mut self.speeds).into_values().collect();
        for s in &mut samples {
            s.sort_by_key(|x| x.0);
        }
        let series: Vec<Vec<(i64, f64)>> = samples.iter().map(|s| s.iter().map(|x| (x.0, x.1)).collect()).collect();
        let report = match &self.p.saved {
            Some(saved) => predict_commands(&series, &self.segments, saved),
            None => cross_validate_commands(&series, &self.segments, &self.p.setup),
        }
        .map_err(|e| OpError::msg(e.to_string()))?;
        if report.skipped > 0 {
            out.warn(format!(
                "{} windows left out: a propeller had fewer than {} speed samples in the window or a lagged one",
                report.skipped, self.p.setup.features.min_samples
            ));
        }
        for &(c, n) in &report.thin_classes {
            out.warn(format!(
                "{}: {n} segments for {} folds: some training folds lack it (folds_by: segment)",
                motion_names().get(c).copied().unwrap_or("?"),
                self.p.setup.folds
            ));
        }
        // End to end: a window's prediction waits for its last speed estimate, which itself
        // came `latency_us` after its batch's last event.
        let speed_latency: Vec<f64> = report
            .windows
            .iter()
            .map(|w| samples.iter().filter_map(|s| s[..s.partition_point(|x| x.0 <= w.t_end_us)].last().map(|x| x.2)).fold(0.0, f64::max))
            .collect();
        let (predictions, confusion) = command_tables(&report, Some(&speed_latency));
        let t_us = report.windows.last().map_or(0, |w| w.t_end_us);
        out.emit(OUT_PREDICTIONS, Message::Rows(Arc::new(RowsMsg { table: predictions, t_us })));
        out.emit(OUT_CONFUSION, Message::Rows(Arc::new(RowsMsg { table: confusion, t_us })));
        if self.p.saved.is_none() {
            let saved = report.saved_model(&self.p.setup.features, self.p.setup.hop_us, series.len(), &motion_names());
            let json = serde_json::to_string(&saved).map_err(|e| OpError::msg(format!("model: {e}")))?;
            out.emit(OUT_MODEL, Message::Model(Arc::new(ModelMsg { format: saved.format.clone(), json, t_us })));
        }
        Ok(())
    }
}

/// The `command_predictions` (per window) and `confusion` (pooled, long form) tables.
/// `latency_us` is `speed_latency_us` (the speed estimator's latency of the window's last
/// estimate, when known) plus `classify_us` (features + prediction of the window).
pub fn command_tables(r: &CommandReport, speed_latency: Option<&[f64]>) -> (Table, Table) {
    let waits: Vec<f64> = speed_latency.map_or_else(|| vec![0.0; r.windows.len()], <[f64]>::to_vec);
    let names = motion_names();
    let name = |c: usize| names[c].to_string();
    let predictions = Table::new()
        .with("segment", "", C::U32(r.windows.iter().map(|w| w.segment).collect()))
        .with("t_us", "us", C::I64(r.windows.iter().map(|w| w.t_end_us).collect()))
        .with("motion", "", C::Str(r.windows.iter().map(|w| name(w.class)).collect()))
        .with("predicted", "", C::Str(r.cv.predictions.iter().map(|p| name(p.1)).collect()))
        .with("fold", "", C::U32(r.cv.predictions.iter().map(|p| p.0 as u32).collect()))
        .with("classify_us", "us", C::F64(r.latency_us.clone()))
        .with("speed_latency_us", "us", C::F64(waits.clone()))
        .with("latency_us", "us", C::F64(r.latency_us.iter().zip(&waits).map(|(a, b)| a + b).collect()));
    let (mut truth, mut predicted, mut count) = (Vec::new(), Vec::new(), Vec::new());
    for (i, row) in r.cv.pooled.counts.iter().enumerate() {
        for (j, &n) in row.iter().enumerate() {
            truth.push(name(i));
            predicted.push(name(j));
            count.push(n);
        }
    }
    let confusion =
        Table::new().with("motion", "", C::Str(truth)).with("predicted", "", C::Str(predicted)).with("count", "", C::U64(count));
    (predictions, confusion)
}
