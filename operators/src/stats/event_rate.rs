//! `stats.event_rate`: events per fixed window of sensor time — the event-rate series of the
//! paper's Fig. 4b. Windows are aligned to multiples of `window_us` in sensor time, so the
//! series does not depend on packet sizes; empty windows between events are emitted as zeros.

use std::sync::Arc;

use eventpro_graph::{
    BuildContext, ColumnData, Message, OpError, OpSpec, Operator, OperatorFactory, Outputs, ParamProblem, Params, PortSpec, PortType,
    PrepareContext, Role, RowsMsg, Table, params_schema, prepare,
};
use serde::{Deserialize, Serialize};

/// Port indices, in the order of `SPEC`'s lists.
const OUT_ROWS: usize = 0;

pub const SPEC: OpSpec = OpSpec {
    name: "stats.event_rate",
    role: Role::Transform,
    doc: "Counts events, ON and OFF events per window of `window_us` sensor time. Rows: t_start_us, t_end_us (µs), events, \
          on_events, off_events (counts), rate_ev_per_s (events/s).",
    inputs: &[PortSpec::new("events", PortType::EventPacket, "events to count")],
    outputs: &[PortSpec::new("rows", PortType::Rows, "one row per window")],
    params_schema: params_schema::<EventRateParams>,
    prepare: prepare::<EventRate>,
};

#[eventpro_params::params]
#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct EventRateParams {
    /// Window length in microseconds.
    #[param(default = 1000, range = 1..=60_000_000)]
    pub window_us: i64,
}

impl Params for EventRateParams {
    type Checked = i64;

    fn check(self, _ctx: &PrepareContext) -> Result<i64, Vec<ParamProblem>> {
        Ok(self.window_us)
    }
}

pub struct EventRate {
    window_us: i64,
    /// Start of the open window and its counts.
    current: Option<(i64, u64, u64)>,
    rows: Rows,
}

#[derive(Default)]
struct Rows {
    t_start: Vec<i64>,
    on: Vec<u64>,
    off: Vec<u64>,
}

impl OperatorFactory for EventRate {
    type Params = EventRateParams;

    fn build(window_us: i64, _ctx: &BuildContext) -> Result<Box<dyn Operator>, OpError> {
        Ok(Box::new(EventRate { window_us, current: None, rows: Rows::default() }))
    }
}

impl EventRate {
    fn close(&mut self, start: i64, on: u64, off: u64) {
        self.rows.t_start.push(start);
        self.rows.on.push(on);
        self.rows.off.push(off);
    }

    fn flush(&mut self, out: &mut Outputs) {
        if self.rows.t_start.is_empty() {
            return;
        }
        let rows = std::mem::take(&mut self.rows);
        let w = self.window_us;
        let events: Vec<u64> = rows.on.iter().zip(&rows.off).map(|(a, b)| a + b).collect();
        let rate = events.iter().map(|&n| n as f64 * 1e6 / w as f64).collect();
        let t_us = rows.t_start.last().map_or(0, |t| t + w);
        let table = Table::new()
            .with("t_start_us", "us", ColumnData::I64(rows.t_start.clone()))
            .with("t_end_us", "us", ColumnData::I64(rows.t_start.iter().map(|t| t + w).collect()))
            .with("events", "events", ColumnData::U64(events))
            .with("on_events", "events", ColumnData::U64(rows.on))
            .with("off_events", "events", ColumnData::U64(rows.off))
            .with("rate_ev_per_s", "events/s", ColumnData::F64(rate));
        out.emit(OUT_ROWS, Message::Rows(Arc::new(RowsMsg { table, t_us })));
    }
}

impl Operator for EventRate {
    fn process(&mut self, _port: usize, msg: &Message, out: &mut Outputs) -> Result<(), OpError> {
        let Some(m) = msg.events() else { return Ok(()) };
        let w = self.window_us;
        for (&t, &p) in m.events.t.iter().zip(&m.events.p) {
            let start = t.div_euclid(w) * w;
            let (cur, on, off) = self.current.get_or_insert((start, 0, 0));
            if start != *cur {
                let (s, a, b) = (*cur, *on, *off);
                self.close(s, a, b);
                let mut gap = s + w;
                while gap < start {
                    self.close(gap, 0, 0);
                    gap += w;
                }
                self.current = Some((start, 0, 0));
            }
            if let Some((_, on, off)) = self.current.as_mut() {
                if p != 0 { *on += 1 } else { *off += 1 }
            }
        }
        self.flush(out);
        Ok(())
    }

    fn finish(&mut self, out: &mut Outputs) -> Result<(), OpError> {
        if let Some((s, on, off)) = self.current.take() {
            self.close(s, on, off);
        }
        self.flush(out);
        Ok(())
    }
}
