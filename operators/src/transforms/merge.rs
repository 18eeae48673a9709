//! `events.merge`: merges two event streams of one sensor into a single time-ordered stream
//! (e.g. two regions, or two recordings overlaid). Events are released once both inputs have
//! passed their time (watermarks), equal timestamps ordered input `a` before `b`, so the
//! output is identical whatever the thread timing.

use std::sync::Arc;

use eventpro_graph::events::{EventPacket, SensorSize};
use eventpro_graph::{
    BuildContext, EventMsg, Message, NoParams, OpError, OpSpec, Operator, OperatorFactory, Outputs, PortSpec, PortType, Role,
    params_schema, prepare,
};

/// Port indices, in the order of `SPEC`'s lists.
const OUT_EVENTS: usize = 0;

pub const SPEC: OpSpec = OpSpec {
    name: "events.merge",
    role: Role::Transform,
    doc: "Merges inputs `a` and `b` into one time-ordered event stream (ties: `a` first).",
    inputs: &[PortSpec::new("a", PortType::EventPacket, "first stream"), PortSpec::new("b", PortType::EventPacket, "second stream")],
    outputs: &[PortSpec::new("events", PortType::EventPacket, "merged stream")],
    params_schema: params_schema::<NoParams>,
    prepare: prepare::<Merge>,
};

pub struct Merge {
    pending: [EventPacket; 2],
    watermark: [i64; 2],
    sensor: Option<SensorSize>,
}

impl OperatorFactory for Merge {
    type Params = NoParams;

    fn build(_: (), _ctx: &BuildContext) -> Result<Box<dyn Operator>, OpError> {
        Ok(Box::new(Merge { pending: Default::default(), watermark: [i64::MIN; 2], sensor: None }))
    }
}

impl Merge {
    /// Emits every pending event before `until` in (t, input) order.
    fn release(&mut self, until: i64, out: &mut Outputs) {
        let Some(sensor) = self.sensor else { return };
        let cut = [self.pending[0].t.partition_point(|&t| t < until), self.pending[1].t.partition_point(|&t| t < until)];
        if cut == [0, 0] {
            return;
        }
        let rest = [self.pending[0].split_off(cut[0]), self.pending[1].split_off(cut[1])];
        let [a, b] = std::mem::replace(&mut self.pending, rest);
        let mut merged = EventPacket::with_capacity(a.len() + b.len());
        let (mut i, mut j) = (0, 0);
        while i < a.len() || j < b.len() {
            if j == b.len() || (i < a.len() && a.t[i] <= b.t[j]) {
                merged.push(a.t[i], a.x[i], a.y[i], a.p[i]);
                i += 1;
            } else {
                merged.push(b.t[j], b.x[j], b.y[j], b.p[j]);
                j += 1;
            }
        }
        let t_end_us = if until == i64::MAX { merged.last_t().unwrap_or(0) } else { until };
        out.emit(OUT_EVENTS, Message::Events(Arc::new(EventMsg { sensor, events: merged, t_end_us })));
    }
}

impl Operator for Merge {
    fn process(&mut self, port: usize, msg: &Message, out: &mut Outputs) -> Result<(), OpError> {
        let Some(m) = msg.events() else { return Ok(()) };
        match self.sensor {
            None => self.sensor = Some(m.sensor),
            Some(s) if s != m.sensor => {
                return Err(OpError::msg(format!("inputs come from different sensors ({s} and {}): merge needs one sensor", m.sensor)));
            }
            Some(_) => {}
        }
        let i = port.min(1);
        self.pending[i].extend_from(&m.events);
        self.watermark[i] = m.t_end_us;
        self.release(self.watermark[0].min(self.watermark[1]), out);
        Ok(())
    }

    fn finish(&mut self, out: &mut Outputs) -> Result<(), OpError> {
        self.release(i64::MAX, out);
        Ok(())
    }
}
