//! `source.truth`: replays a ground-truth table (`eventpro sim` writes one beside each
//! recording as `<stem>.truth.parquet` / `.csv`) as the `truth` stream `sim.propeller` emits,
//! so that a recording read back by `source.file` is scored (`metrics.speed_error`) and
//! overlaid (`sink.rerun`) as it was when simulated.

use std::path::PathBuf;
use std::sync::Arc;

use eventpro_graph::events::PropellerTruth;
use eventpro_graph::{
    BuildContext, Message, OpError, OpSpec, Operator, OperatorFactory, Outputs, ParamProblem, Params, PortSpec, PortType, PrepareContext,
    Role, TruthMsg, checked, params_schema, prepare,
};
use serde::{Deserialize, Serialize};

/// Port indices, in the order of `SPEC`'s lists.
const OUT_TRUTH: usize = 0;

pub const SPEC: OpSpec = OpSpec {
    name: "source.truth",
    role: Role::Source,
    doc: "Replays a ground-truth table (propeller, t_us, rpm, phase_rad, cx, cy, radius_px, radius_minor_px, blades, direction; \
          as `eventpro sim` writes beside a recording) as a truth stream, in time order.",
    inputs: &[],
    outputs: &[PortSpec::new("truth", PortType::PropellerTruth, "the table's truth samples")],
    params_schema: params_schema::<TruthSourceParams>,
    prepare: prepare::<TruthSource>,
};

/// The columns read, in [`PropellerTruth`]'s order.
const COLUMNS: [&str; 10] = ["propeller", "t_us", "rpm", "phase_rad", "cx", "cy", "radius_px", "radius_minor_px", "blades", "direction"];

/// Samples per message.
const CHUNK: usize = 4096;

#[eventpro_params::params]
#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TruthSourceParams {
    /// Truth table (`.parquet` or `.csv`); relative paths are resolved against the graph file's
    /// folder. Absent: no truth (the stream ends at once), for graphs such as
    /// `experiments/examples/estimate.yaml` that score a recording only when a table exists.
    #[serde(default)]
    pub path: Option<PathBuf>,
}

impl Params for TruthSourceParams {
    type Checked = Option<PathBuf>;

    fn recorded(&self, ctx: &PrepareContext) -> Self {
        TruthSourceParams { path: self.path.as_ref().map(|p| ctx.resolve("path", p)) }
    }

    fn check(self, ctx: &PrepareContext) -> Result<Option<PathBuf>, Vec<ParamProblem>> {
        let Some(given) = self.path else { return Ok(None) };
        let path = ctx.resolve("path", &given);
        let mut problems = Vec::new();
        if !path.is_file() {
            problems.push(ParamProblem::field(
                "path",
                format!("`{}` is not a readable file (resolved to {})", given.display(), path.display()),
            ));
        }
        checked(problems, Some(path))
    }
}

pub struct TruthSource {
    samples: std::vec::IntoIter<PropellerTruth>,
}

impl OperatorFactory for TruthSource {
    type Params = TruthSourceParams;

    fn build(path: Option<PathBuf>, _ctx: &BuildContext) -> Result<Box<dyn Operator>, OpError> {
        let Some(path) = path else { return Ok(Box::new(TruthSource { samples: Vec::new().into_iter() })) };
        let c = eventpro_graph::table::read_f64_columns(&path, &COLUMNS).map_err(|e| OpError::msg(e.to_string()))?;
        let mut samples: Vec<PropellerTruth> = (0..c[0].len())
            .map(|i| PropellerTruth {
                propeller: c[0][i] as u32,
                t_us: c[1][i] as i64,
                rpm: c[2][i],
                phase_rad: c[3][i],
                cx: c[4][i],
                cy: c[5][i],
                radius_px: c[6][i],
                radius_minor_px: c[7][i],
                blades: c[8][i] as u32,
                direction: c[9][i] as i8,
            })
            .collect();
        samples.sort_by_key(|s| (s.t_us, s.propeller));
        Ok(Box::new(TruthSource { samples: samples.into_iter() }))
    }
}

impl Operator for TruthSource {
    fn produce(&mut self, out: &mut Outputs) -> Result<bool, OpError> {
        let samples: Vec<PropellerTruth> = self.samples.by_ref().take(CHUNK).collect();
        let Some(last) = samples.last() else { return Ok(false) };
        let t_us = last.t_us;
        out.emit(OUT_TRUTH, Message::Truth(Arc::new(TruthMsg { samples, t_us })));
        Ok(true)
    }
}
