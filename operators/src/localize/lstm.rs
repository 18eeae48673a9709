//! `predict.lstm`: the paper's trajectory predictor (section 4.2) alone, the LSTM-only
//! baseline of Fig. 17: initialised from GPS like the filters, it takes fixes only until the
//! model has a full history of its own estimates, then integrates the model's next-step
//! predictions open-loop (no GPS). Training is `eventpro train-lstm`.

use eventpro_graph::{
    BuildContext, OpError, OpSpec, Operator, OperatorFactory, ParamProblem, Params, PortSpec, PortType, PrepareContext, Role, checked,
    params_schema, prepare,
};
use serde::{Deserialize, Serialize};

use super::ekf::{self, ModelEstimator};
use super::{GpsNoise, MODEL_INPUTS, load_model};

pub const SPEC: OpSpec = OpSpec {
    name: "predict.lstm",
    role: Role::Transform,
    doc: "Paper section 4.2: a trained LSTM encoder-decoder's next-step predictions integrated open-loop after a GPS \
          warm-up of one history (the LSTM-only baseline); emits positions, source lstm_only unless `source` is set.",
    inputs: MODEL_INPUTS,
    outputs: &[PortSpec::new("positions", PortType::Rows, "positions: t_us, source, x, y, z, sigma_x, sigma_y, sigma_z")],
    params_schema: params_schema::<LstmParams>,
    prepare: prepare::<Lstm>,
};

#[eventpro_params::params]
#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct LstmParams {
    /// A model saved by `eventpro train-lstm` (its `.json`; relative to the graph file).
    pub model_file: std::path::PathBuf,
    #[serde(flatten)]
    #[param(nested)]
    pub noise: GpsNoise,
    #[serde(flatten)]
    #[param(nested)]
    pub timing: super::InputTiming,
    #[serde(flatten)]
    #[param(nested)]
    pub start: super::TrackStart,
}

impl Params for LstmParams {
    type Checked = ekf::Checked;

    fn recorded(&self, ctx: &PrepareContext) -> Self {
        LstmParams { model_file: ctx.resolve("model_file", &self.model_file), ..self.clone() }
    }

    fn check(self, ctx: &PrepareContext) -> Result<ekf::Checked, Vec<ParamProblem>> {
        let mut pr = Vec::new();
        let c = load_model(&self.model_file, &self.noise, &self.timing, &self.start, ctx, &mut pr);
        checked(pr, c)
    }
}

pub struct Lstm;

impl OperatorFactory for Lstm {
    type Params = LstmParams;

    fn build(p: ekf::Checked, _ctx: &BuildContext) -> Result<Box<dyn Operator>, OpError> {
        Ok(Box::new(ModelEstimator::new(p, true)))
    }
}
