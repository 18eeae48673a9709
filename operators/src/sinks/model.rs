//! `sink.model`: writes the trained model it receives (e.g. `classify.commands`' `model`
//! output) as `models/<name>.json` in the run directory, atomically (temporary file + rename),
//! where a later graph's `model_file` (or `eventpro classify --model-file`) loads it. The last
//! model received wins; a run that received none writes nothing and says so.

use eventpro_graph::{
    BuildContext, Message, ModelMsg, OpError, OpSpec, Operator, OperatorFactory, Outputs, ParamProblem, Params, PortSpec, PortType,
    PrepareContext, Role, checked, params_schema, prepare,
};
use serde::{Deserialize, Serialize};

pub const SPEC: OpSpec = OpSpec {
    name: "sink.model",
    role: Role::Sink,
    doc: "Writes the trained model it receives as models/<name>.json in the run directory (atomically), for a later graph's \
          model_file.",
    inputs: &[PortSpec::new("model", PortType::Model, "a trained model")],
    outputs: &[],
    params_schema: params_schema::<ModelSinkParams>,
    prepare: prepare::<ModelSink>,
};

#[eventpro_params::params]
#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ModelSinkParams {
    /// File stem: lowercase letters, digits and `_`.
    pub name: String,
}

impl Params for ModelSinkParams {
    type Checked = ModelSinkParams;

    fn check(self, _ctx: &PrepareContext) -> Result<Self, Vec<ParamProblem>> {
        checked(super::file_stem_problem(&self.name).into_iter().collect(), self)
    }
}

pub struct ModelSink {
    path: std::path::PathBuf,
    model: Option<std::sync::Arc<ModelMsg>>,
}

impl OperatorFactory for ModelSink {
    type Params = ModelSinkParams;

    fn build(p: ModelSinkParams, ctx: &BuildContext) -> Result<Box<dyn Operator>, OpError> {
        Ok(Box::new(ModelSink { path: ctx.run_dir.join("models").join(format!("{}.json", p.name)), model: None }))
    }
}

impl Operator for ModelSink {
    fn process(&mut self, _port: usize, msg: &Message, _out: &mut Outputs) -> Result<(), OpError> {
        if let Message::Model(m) = msg {
            self.model = Some(m.clone());
        }
        Ok(())
    }

    fn finish(&mut self, out: &mut Outputs) -> Result<(), OpError> {
        let Some(model) = &self.model else {
            out.warn(format!("no model arrived: {} not written", self.path.display()));
            return Ok(());
        };
        let io = |e: std::io::Error| OpError::msg(format!("{}: {e}", self.path.display()));
        if let Some(dir) = self.path.parent() {
            std::fs::create_dir_all(dir).map_err(io)?;
        }
        let tmp = self.path.with_extension("json.tmp");
        std::fs::write(&tmp, &model.json).map_err(io)?;
        std::fs::rename(&tmp, &self.path).map_err(io)?;
        Ok(())
    }
}
