//! `fuse.ekf`: the paper's multi-modal fusion (section 4.2, Fig. 7). An EKF over position and
//! velocity whose prediction step is a trained trajectory model (`eventpro train-lstm`) fed
//! the inferred commands, the propeller speeds and the filter's own past estimates, and whose
//! update step takes every GPS fix (latency compensated). Choices are documented in
//! `eventpro_localize::fusion`; without a `commands` input a model trained with commands sees
//! an all-zero one-hot (train it with `--no-commands` for that case). With `gps_bias: model`
//! and `takeoff_m` (our extension) the filter also tracks the receiver's bias from the pad the
//! drone takes off from, with the settings `train-lstm` tuned for that filter (tuned with
//! `hold_position_sigma_mps` at [`eventpro_localize::HOLD_POSITION_SIGMA_MPS`], our
//! zero-velocity updates from the inferred commands, as the localization graphs run it).

use std::sync::Arc;

use eventpro_graph::{
    BuildContext, Message, OpError, OpSpec, Operator, OperatorFactory, Outputs, ParamProblem, Params, PortSpec, PortType, PrepareContext,
    Role, checked, params_schema, prepare,
};
use eventpro_localize::{Estimator, FusionParams, TrajectoryModel};
use serde::{Deserialize, Serialize};

use super::{Collected, GpsNoise, InputTiming, MODEL_INPUTS, TrackStart, emit_positions, load_model, take};

pub const SPEC: OpSpec = OpSpec {
    name: "fuse.ekf",
    role: Role::Transform,
    doc: "Paper section 4.2: EKF fusing a trained LSTM encoder-decoder's next-step prediction (inferred command one-hot, \
          propeller speeds, the filter's own past track) with GPS fixes; emits the fused track (positions, source ekf_lstm unless `source` is set).",
    inputs: MODEL_INPUTS,
    outputs: &[PortSpec::new("positions", PortType::Rows, "positions: t_us, source, x, y, z, sigma_x, sigma_y, sigma_z")],
    params_schema: params_schema::<EkfParams>,
    prepare: prepare::<Ekf>,
};

#[eventpro_params::params]
#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct EkfParams {
    /// A model saved by `eventpro train-lstm` (its `.json`; relative to the graph file).
    pub model_file: std::path::PathBuf,
    #[serde(flatten)]
    #[param(nested)]
    pub noise: GpsNoise,
    #[serde(flatten)]
    #[param(nested)]
    pub timing: InputTiming,
    #[serde(flatten)]
    #[param(nested)]
    pub start: TrackStart,
    /// Multiplies the model's validated process variance. Unset: the value
    /// `eventpro train-lstm` tuned on the model's validation flights (1 for models without one),
    /// for this filter: with `takeoff_m`, a bias modelled and `thrust`, the tuning of that
    /// filter (the plain one for models without it, e.g. fine-tuned ones).
    #[serde(default)]
    #[param(range = 1e-3..=1e3)]
    pub process_scale: Option<f64>,
    /// `prediction` (the paper: the model's displacement is the EKF's prediction step),
    /// `velocity_measurement` (constant-velocity prediction, the model's displacement a
    /// velocity measurement) or `acceleration` (constant-velocity prediction driven by the
    /// model's predicted acceleration). Unset: the model's tuned choice (else prediction).
    #[serde(default)]
    pub model_use: Option<eventpro_localize::ModelUse>,
    /// Drive the vertical axis with the acceleration the model's thrust fit (`train-lstm`)
    /// gives for the measured speeds (our extension): the learned model then moves the
    /// horizontal axes only.
    #[serde(default)]
    pub thrust: bool,
    /// With `thrust`, estimate the flight's own thrust scale (its mass and rotor constant
    /// against the training flights' mean) as a state of the filter; off: the fit's mean.
    #[param(default = true)]
    pub thrust_scale: bool,
    /// GPS fixes over which the normalised innovation is averaged to inflate the model's
    /// process noise where it errs more than validated (0: the validated noise alone).
    /// Unset: the model's tuned value (else 0).
    #[serde(default)]
    #[param(range = 0.0..=1000.0)]
    pub adaptive_window: Option<f64>,
    /// Zero-velocity updates from the inferred commands (our extension): while the predicted
    /// command is hover, yaw, climb or descent the horizontal velocity is measured as zero
    /// with this standard deviation, m/s (skipped where the filter's velocity makes zero
    /// implausible, beyond `hold_gate`). Unset: no such update.
    #[serde(default)]
    #[param(range = 1e-4..=10.0)]
    pub hold_position_sigma_mps: Option<f64>,
    /// The normalised innovation squared per axis above which a zero-velocity update is
    /// skipped (9: three standard deviations).
    #[param(default = eventpro_localize::HOLD_GATE, range = 0.1..=1e6)]
    pub hold_gate: f64,
}

pub struct Checked {
    pub model: Option<Arc<TrajectoryModel>>,
    pub params: FusionParams,
    pub input_delay_us: Option<i64>,
    /// The track's `source` name (else the estimator's).
    pub source: Option<String>,
    /// Why the model's tuning may not fit this filter (warned when it runs).
    pub tuning_warning: Option<String>,
}

impl Params for EkfParams {
    type Checked = Checked;

    fn recorded(&self, ctx: &PrepareContext) -> Self {
        EkfParams { model_file: ctx.resolve("model_file", &self.model_file), ..self.clone() }
    }

    fn check(self, ctx: &PrepareContext) -> Result<Checked, Vec<ParamProblem>> {
        let mut pr = Vec::new();
        let mut c = load_model(&self.model_file, &self.noise, &self.timing, &self.start, ctx, &mut pr);
        // The model's tuned settings for this filter, then what the graph sets explicitly.
        if self.thrust {
            match c.model.as_ref().map(|m| m.thrust) {
                Some(Some(t)) => c.params.thrust = Some(t),
                Some(None) => pr.push(ParamProblem::field("thrust", "its model_file has no thrust fit: retrain it with this eventpro")),
                None => {} // the model file's problem is reported
            }
        }
        c.params.thrust_scale = self.thrust_scale;
        let anchored = c.params.takeoff.is_some() && c.params.gps_bias.is_some() && c.params.thrust.is_some();
        let tuning = |m: &TrajectoryModel| if anchored { m.fusion_takeoff.or(m.fusion) } else { m.fusion };
        let chosen = c.model.as_deref().and_then(tuning);
        let holds = self.hold_position_sigma_mps.is_some();
        let defaulted = self.process_scale.is_none() || self.model_use.is_none() || self.adaptive_window.is_none();
        if let Some(tuned_with) = chosen.and_then(|t| t.holds).filter(|&h| anchored && defaulted && h != holds) {
            c.tuning_warning = Some(format!(
                "the model's tuning for an anchored filter was made {} the commands' holds and this node runs {} them: set \
                 process_scale, model_use and adaptive_window, or {} hold_position_sigma_mps",
                if tuned_with { "with" } else { "without" },
                if holds { "with" } else { "without" },
                if holds { "retrain the model, or drop" } else { "set" }
            ));
        }
        let tuned = chosen.map_or(c.params.clone(), |f| f.apply(&c.params));
        c.params = FusionParams {
            process_scale: self.process_scale.unwrap_or(tuned.process_scale),
            model_use: self.model_use.unwrap_or(tuned.model_use),
            adaptive_window: self.adaptive_window.unwrap_or(tuned.adaptive_window),
            still: self.hold_position_sigma_mps.map(|sigma| super::hold_position(sigma, self.hold_gate)),
            ..tuned
        };
        checked(pr, c)
    }
}

pub struct Ekf;

impl OperatorFactory for Ekf {
    type Params = EkfParams;

    fn build(p: Checked, _ctx: &BuildContext) -> Result<Box<dyn Operator>, OpError> {
        Ok(Box::new(ModelEstimator::new(p, false)))
    }
}

/// `fuse.ekf` and, open loop, `predict.lstm`: collect the stream, run at its end.
pub struct ModelEstimator {
    p: Checked,
    open_loop: bool,
    collected: Collected,
}

impl ModelEstimator {
    pub fn new(p: Checked, open_loop: bool) -> ModelEstimator {
        let collected = Collected { input_delay_us: p.input_delay_us, ..Collected::default() };
        ModelEstimator { p, open_loop, collected }
    }
}

impl Operator for ModelEstimator {
    fn process(&mut self, port: usize, msg: &Message, _out: &mut Outputs) -> Result<(), OpError> {
        take(&mut self.collected, port, msg)
    }

    fn finish(&mut self, out: &mut Outputs) -> Result<(), OpError> {
        let model = self.p.model.as_ref().ok_or_else(|| OpError::msg("no trajectory model loaded"))?;
        let estimator = if self.open_loop { Estimator::ModelOnly(model) } else { Estimator::Fused(model) };
        let estimates = self.collected.run(estimator, model.config.rate_hz, Some(model.config.rotors), &self.p.params)?;
        emit_positions(out, 0, super::source_or(&self.p.source, estimator.name()), &estimates);
        if let Some(w) = &self.p.tuning_warning {
            out.warn(w.clone());
        }
        if let Some(t) = self.p.params.thrust.filter(|t| t.scale_sigma == 0.0) {
            out.warn(format!(
                "the model file's thrust fit records no spread over its flights (an eventpro before the per-flight fit pooled \
                 them with a free constant, here {:.2} m/s² against gravity's -{:.2}): the flight's thrust scale is not modelled, \
                 and the model's tuning was chosen when the thrust did not drive every model use; retrain it with `eventpro train-lstm`",
                t.coef[2],
                eventpro_localize::thrust::GRAVITY
            ));
        }
        Ok(())
    }
}
