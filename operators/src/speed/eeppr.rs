//! `baseline.eeppr`: the EEPPR baseline (Kolář et al. 2024; paper section 5.2) on each
//! propeller, a drop-in for `cmax.rotation` (same `batches` input, same estimates). The
//! method is `eventpro_cer::eeppr`: it needs every event, so feed it batches without
//! downsampling (`batch.adaptive` with `sample_events: 0`). Batches accumulate per propeller
//! until `read_us` of events are in hand; then one estimate, and the next read starts.
//! The ROI is the bounding square of the propeller's disc. EEPPR measures the period of the
//! appearance: `rpm = 60 f / blades`, with `f` (Hz, the blade-pass frequency for symmetric
//! blades) in the estimate's `objective`. It cannot tell the spin direction: `direction` 0.

use std::collections::BTreeMap;
use std::sync::Arc;

use eventpro_cer::eeppr::{EepprParams, Roi};
use eventpro_graph::cpu_time::cpu_timed;
use eventpro_graph::events::{Disc, EventPacket};
use eventpro_graph::{
    BuildContext, Message, OpError, OpSpec, Operator, OperatorFactory, Outputs, ParamProblem, Params, PortSpec, PortType, PrepareContext,
    Role, SpeedEstimate, SpeedMsg, check_int_range, checked, params_schema, prepare,
};
use serde::{Deserialize, Serialize};

/// Port indices, in the order of `SPEC`'s lists.
const OUT_ESTIMATES: usize = 0;

pub const SPEC: OpSpec = OpSpec {
    name: "baseline.eeppr",
    role: Role::Transform,
    doc: "Baseline (paper 5.2): EEPPR, the period of each propeller's appearance by 3-D correlation of a ternary voxel \
          grid with its own first events; rpm = 60 f / blades.",
    inputs: &[PortSpec::new("batches", PortType::EventBatch, "event batches (not downsampled)")],
    outputs: &[PortSpec::new("estimates", PortType::SpeedEstimate, "one estimate per read window and propeller")],
    params_schema: params_schema::<EepprOpParams>,
    prepare: prepare::<Eeppr>,
};

#[eventpro_params::params]
#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct EepprOpParams {
    /// Events read per estimate, µs (the reference: 0.5 s with a ROI). What is left at the end
    /// of the stream (all of a shorter recording) is one more, shorter read.
    #[param(default = 500_000, range = 1000..=10_000_000)]
    pub read_us: i64,
    /// Voxel bin, µs.
    #[param(default = 100)]
    pub aggreg_t_us: i64,
    /// Window side, px (a smaller ROI is one window of its size).
    #[param(default = 45, range = 2..=1024)]
    pub window_px: u32,
    /// Events a window and its template need.
    #[param(default = 1800, range = 1..=100_000_000)]
    pub template_events: u32,
    /// Blades per propeller: the appearance repeats `blades` times per turn.
    #[param(default = 2, range = 1..=12)]
    pub blades: u32,
}

impl Params for EepprOpParams {
    type Checked = EepprOpParams;

    fn check(self, _ctx: &PrepareContext) -> Result<Self, Vec<ParamProblem>> {
        let mut pr = Vec::new();
        check_int_range(&mut pr, "aggreg_t_us", self.aggreg_t_us, 1, self.read_us.max(1) / 8);
        checked(pr, self)
    }
}

#[derive(Default)]
struct Reading {
    events: EventPacket,
    start: Option<i64>,
    disc: Disc,
    /// The last batch's end and arrival, for a partial window flushed at the end.
    t_end_us: i64,
    ready_at: Option<std::time::Instant>,
    /// Full read windows estimated so far.
    reads: u32,
}

pub struct Eeppr {
    p: EepprOpParams,
    method: EepprParams,
    reading: BTreeMap<u32, Reading>,
}

impl OperatorFactory for Eeppr {
    type Params = EepprOpParams;

    fn build(p: EepprOpParams, _ctx: &BuildContext) -> Result<Box<dyn Operator>, OpError> {
        let method = EepprParams {
            aggreg_t_us: p.aggreg_t_us,
            window_px: p.window_px as usize,
            template_events: p.template_events as usize,
            ..EepprParams::default()
        };
        Ok(Box::new(Eeppr { p, method, reading: BTreeMap::new() }))
    }
}

/// The disc's bounding square, clipped to non-negative pixels.
fn roi_of(d: &Disc) -> Roi {
    let clip = |v: f64| v.clamp(0.0, u16::MAX as f64) as u16;
    Roi { x0: clip(d.cx - d.radius), y0: clip(d.cy - d.radius), x1: clip(d.cx + d.radius), y1: clip(d.cy + d.radius) }
}

/// Estimates one read window of `r` spanning `read_us` (with `method`, for `blades`) and emits it.
fn read(method: &EepprParams, blades: u32, propeller: u32, r: &mut Reading, read_us: i64, out: &mut Outputs) {
    let events = std::mem::take(&mut r.events);
    // The grid bins `read_us` from the read's first batch.
    let t_start_us = r.start.take().unwrap_or(r.t_end_us - read_us);
    let disc = r.disc;
    let (result, compute_us) = cpu_timed(|| eventpro_cer::eeppr::estimate(&events, roi_of(&disc), read_us, method));
    let Some(f) = result.frequency_hz else { return };
    let estimate = SpeedEstimate {
        propeller,
        t_us: r.t_end_us,
        t_start_us,
        rpm: 60.0 * f / blades as f64,
        direction: 0,
        cx: disc.cx,
        cy: disc.cy,
        method: "eeppr".into(),
        batch_events: events.len() as u32,
        objective: f,
        latency_us: r.ready_at.map_or(0.0, |t| t.elapsed().as_secs_f64() * 1e6),
        compute_us,
    };
    out.emit(OUT_ESTIMATES, Message::Speed(Arc::new(SpeedMsg { estimates: vec![estimate], t_us: r.t_end_us })));
}

impl Operator for Eeppr {
    fn process(&mut self, _port: usize, msg: &Message, out: &mut Outputs) -> Result<(), OpError> {
        let Message::Batch(b) = msg else { return Ok(()) };
        let r = self.reading.entry(b.propeller).or_default();
        let start = *r.start.get_or_insert(b.t_start_us);
        r.events.extend_from(&b.events);
        r.disc = b.disc;
        (r.t_end_us, r.ready_at) = (b.t_end_us, Some(b.ready_at));
        if b.t_end_us - start >= self.p.read_us {
            read(&self.method, self.p.blades, b.propeller, r, self.p.read_us, out);
            r.reads += 1;
        }
        Ok(())
    }

    /// What is left of each propeller's last read window is estimated over the time it
    /// spans, as the reference implementation processes whatever remains of its file: all of
    /// a recording shorter than `read_us`, and after full reads a remainder of at least half
    /// a read (our choice: a few milliseconds left over after full reads would add a
    /// needlessly poor estimate). Spans under two aggregation bins hold no period.
    fn finish(&mut self, out: &mut Outputs) -> Result<(), OpError> {
        for (propeller, mut r) in std::mem::take(&mut self.reading) {
            let Some(start) = r.start else { continue };
            let span = r.t_end_us - start;
            let worth = if r.reads == 0 { 2 * self.p.aggreg_t_us } else { self.p.read_us / 2 };
            if r.events.is_empty() || span < worth {
                continue;
            }
            read(&self.method, self.p.blades, propeller, &mut r, span, out);
        }
        Ok(())
    }
}
