//! `filter.roi`: keeps the events inside a rectangle of interest and, optionally, a window of
//! sensor time. Coordinates keep the sensor frame (no re-origin), so downstream centres stay in
//! sensor pixels.

use std::sync::Arc;

use eventpro_graph::events::EventPacket;
use eventpro_graph::{
    BuildContext, EventMsg, Message, OpError, OpSpec, Operator, OperatorFactory, Outputs, ParamProblem, Params, PortSpec, PortType,
    PrepareContext, Role, checked, params_schema, prepare,
};
use serde::{Deserialize, Serialize};

/// Port indices, in the order of `SPEC`'s lists.
const OUT_EVENTS: usize = 0;

pub const SPEC: OpSpec = OpSpec {
    name: "filter.roi",
    role: Role::Transform,
    doc: "Keeps events with x0 <= x < x0 + width, y0 <= y < y0 + height and, when given, t_start_us <= t < t_end_us.",
    inputs: &[PortSpec::new("events", PortType::EventPacket, "events to filter")],
    outputs: &[PortSpec::new("events", PortType::EventPacket, "events inside the region")],
    params_schema: params_schema::<RoiParams>,
    prepare: prepare::<Roi>,
};

#[eventpro_params::params]
#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RoiParams {
    /// Rectangle `[x0, y0, width, height]` in sensor pixels.
    pub rect: [u32; 4],
    /// First kept timestamp, µs (inclusive).
    #[serde(default)]
    pub t_start_us: Option<i64>,
    /// End of kept time, µs (exclusive).
    #[serde(default)]
    pub t_end_us: Option<i64>,
}

impl Params for RoiParams {
    type Checked = RoiParams;

    fn check(self, _ctx: &PrepareContext) -> Result<Self, Vec<ParamProblem>> {
        let mut problems = Vec::new();
        let [x0, y0, w, h] = self.rect;
        if w == 0 || h == 0 || x0 + w > 65_536 || y0 + h > 65_536 {
            problems
                .push(ParamProblem::field("rect", format!("[{x0}, {y0}, {w}, {h}]: expected a non-empty rectangle within 65536x65536")));
        }
        if let (Some(a), Some(b)) = (self.t_start_us, self.t_end_us)
            && b <= a
        {
            problems.push(ParamProblem::field("t_end_us", format!("{b} must be after t_start_us {a}")));
        }
        checked(problems, self)
    }
}

pub struct Roi(RoiParams);

impl OperatorFactory for Roi {
    type Params = RoiParams;

    fn build(p: RoiParams, _ctx: &BuildContext) -> Result<Box<dyn Operator>, OpError> {
        Ok(Box::new(Roi(p)))
    }
}

impl Operator for Roi {
    fn process(&mut self, _port: usize, msg: &Message, out: &mut Outputs) -> Result<(), OpError> {
        let Some(m) = msg.events() else { return Ok(()) };
        let [x0, y0, w, h] = self.0.rect;
        let (t0, t1) = (self.0.t_start_us.unwrap_or(i64::MIN), self.0.t_end_us.unwrap_or(i64::MAX));
        let e = &m.events;
        let mut kept = EventPacket::with_capacity(e.len());
        for i in 0..e.len() {
            let (x, y, t) = (e.x[i] as u32, e.y[i] as u32, e.t[i]);
            if x >= x0 && x < x0 + w && y >= y0 && y < y0 + h && t >= t0 && t < t1 {
                kept.push(t, e.x[i], e.y[i], e.p[i]);
            }
        }
        out.emit(OUT_EVENTS, Message::Events(Arc::new(EventMsg { sensor: m.sensor, events: kept, t_end_us: m.t_end_us })));
        Ok(())
    }
}
