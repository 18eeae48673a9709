//! `sim.propeller`: the event-camera simulator of rotating propellers (crate `eventpro-sim`)
//! as a graph source. Streams time-ordered event packets and, on `truth`, the propellers'
//! ground truth (speed, phase, centre, radius) every `truth_interval_us`. Deterministic for a
//! seed (the node's, derived from the graph's seed and the node id), independent of
//! `packet_events` and of threads.

use std::sync::Arc;

use eventpro_graph::events::{EventPacket, SensorSize};
use eventpro_graph::{
    BuildContext, EventMsg, Message, OpError, OpSpec, Operator, OperatorFactory, Outputs, ParamProblem, Params, PortSpec, PortType,
    PrepareContext, PropellerTruth, Role, TruthMsg, params_schema, prepare,
};
use eventpro_sim::{Resolved, SimParams, Simulator};
use serde::{Deserialize, Serialize};

/// Port indices, in the order of `SPEC`'s lists.
const OUT_EVENTS: usize = 0;
const OUT_TRUTH: usize = 1;

pub const SPEC: OpSpec = OpSpec {
    name: "sim.propeller",
    role: Role::Source,
    doc: "Simulates an event camera (default Prophesee EVK4 HD, IMX636 1280x720, 8 mm lens) watching rotating propellers: \
          the indoor testbed or a 4/6-rotor drone at 10-60 m and 0-60 degrees (paper section 5.2), with per-pixel threshold \
          mismatch, refractory period, illumination-dependent latency, jitter and background activity (L1-L5), hot pixels, \
          flicker and rain (section 5.4). Events are computed analytically where edges pass pixels.",
    inputs: &[],
    outputs: &[
        PortSpec::new("events", PortType::EventPacket, "simulated events"),
        PortSpec::new("truth", PortType::PropellerTruth, "ground truth per propeller every truth_interval_us"),
    ],
    params_schema: params_schema::<SimSourceParams>,
    prepare: prepare::<SimSource>,
};

/// The simulator's parameters (see `eventpro ops sim.propeller`).
#[eventpro_params::params]
#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(transparent)]
pub struct SimSourceParams(pub SimParams);

impl Params for SimSourceParams {
    type Checked = Resolved;

    fn check(self, ctx: &PrepareContext) -> Result<Resolved, Vec<ParamProblem>> {
        self.0
            .resolved(|p| ctx.resolve("profile.path", p))
            .map_err(|problems| problems.into_iter().map(|p| ParamProblem::field(&p.field, p.message)).collect())
    }
}

pub struct SimSource {
    sim: Simulator,
    packet_events: usize,
    buffer: EventPacket,
    truth: Vec<PropellerTruth>,
}

impl OperatorFactory for SimSource {
    type Params = SimSourceParams;

    fn build(r: Resolved, ctx: &BuildContext) -> Result<Box<dyn Operator>, OpError> {
        let packet_events = r.p.packet_events as usize;
        let sim = Simulator::new(r, ctx.seed).map_err(OpError::msg)?;
        Ok(Box::new(SimSource { sim, packet_events, buffer: EventPacket::default(), truth: Vec::new() }))
    }
}

impl SimSource {
    fn emit_packets(&mut self, sensor: SensorSize, all: bool, out: &mut Outputs) {
        while self.buffer.len() >= self.packet_events || (all && !self.buffer.is_empty()) {
            let rest = self.buffer.split_off(self.packet_events.min(self.buffer.len()));
            let events = std::mem::replace(&mut self.buffer, rest);
            // Events with the last timestamp may continue in the next packet.
            let t_end_us = events.last_t().unwrap_or(0);
            out.emit(OUT_EVENTS, Message::Events(Arc::new(EventMsg { sensor, events, t_end_us })));
        }
    }
}

impl Operator for SimSource {
    fn produce(&mut self, out: &mut Outputs) -> Result<bool, OpError> {
        let sensor = self.sim.sensor();
        let more = self.sim.step(&mut self.buffer, &mut self.truth);
        if !self.truth.is_empty() {
            let samples: Vec<PropellerTruth> = std::mem::take(&mut self.truth);
            let t_us = samples.last().map_or(0, |s| s.t_us);
            out.emit(OUT_TRUTH, Message::Truth(Arc::new(TruthMsg { samples, t_us })));
        }
        self.emit_packets(sensor, !more, out);
        Ok(more)
    }

    fn finish(&mut self, out: &mut Outputs) -> Result<(), OpError> {
        for w in self.sim.flight_warnings() {
            out.warn(format!("flight: {w}"));
        }
        Ok(())
    }
}
