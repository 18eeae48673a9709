//! `segment.kmeans`: spatial distribution-informed propeller segmentation (paper 3.1.2).
//!
//! Events of each window of `window_us` are clustered into `propellers` groups by k-means on
//! their coordinates, warm-started from the previous window's centroids so ids stay stable
//! (first window: a deterministic farthest-point start). Each cluster's centroid is its
//! rotation centre (blade patterns are n-fold symmetric about it), smoothed over windows by
//! `centre_smoothing` (exponential, 0 = none); its radius is the `radius_quantile` of the
//! members' distances to it; with `centre_refine_iters` the centre is first moved to the
//! mean of the members inside that disc (see the param). Emits one `PropellerEvents` message per cluster and window.
//! Deviation: the issue asks for linfa-clustering; this first version uses our own Lloyd
//! iterations in `eventpro-cer` (same objective), and infers no K.

use std::sync::Arc;

use eventpro_graph::events::EventPacket;
use eventpro_graph::{
    BuildContext, Message, OpError, OpSpec, Operator, OperatorFactory, Outputs, ParamProblem, Params, PortSpec, PortType, PrepareContext,
    PropellerEvents, Role, Windows, check_int_range, check_range, checked, params_schema, prepare,
};
use serde::{Deserialize, Serialize};

pub const SPEC: OpSpec = OpSpec {
    name: "segment.kmeans",
    role: Role::Transform,
    doc: "Paper section 3.1.2: k-means on event coordinates per window (warm-started, stable ids); emits each propeller's \
          events with its rotation centre and disc radius.",
    inputs: &[PortSpec::new("events", PortType::EventPacket, "filtered events")],
    outputs: &[PortSpec::new("propeller_events", PortType::PropellerEvents, "one message per propeller and window")],
    params_schema: params_schema::<KmeansParams>,
    prepare: prepare::<Kmeans>,
};

#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct KmeansParams {
    /// Number of propellers K (1 to 16).
    #[serde(default = "d_k")]
    pub propellers: u32,
    /// Window length, µs.
    #[serde(default = "d_window")]
    pub window_us: i64,
    /// Lloyd iterations at most.
    #[serde(default = "d_iter")]
    pub max_iter: u32,
    /// Weight of the previous centre when smoothing (0 to 0.99).
    #[serde(default = "d_smooth")]
    pub centre_smoothing: f64,
    /// Quantile of member distances taken as the disc radius (0.5 to 1).
    #[serde(default = "d_quantile")]
    pub radius_quantile: f64,
    /// Our addition: iterations refining each centre to the mean of its cluster's events
    /// within 1.25 radii (radius as above) of the centre; events of the body or a
    /// neighbour beyond the disc otherwise pull the centroid off the rotation axis (a
    /// 0.8 px offset cost one simulated drone rotor 2 % error). 0: the paper's centroid.
    #[serde(default = "d_refine")]
    pub centre_refine_iters: u32,
}

fn d_refine() -> u32 {
    3
}

fn d_k() -> u32 {
    1
}
fn d_window() -> i64 {
    2000
}
fn d_iter() -> u32 {
    20
}
fn d_smooth() -> f64 {
    0.8
}
fn d_quantile() -> f64 {
    0.98
}

impl Params for KmeansParams {
    type Checked = KmeansParams;

    fn check(self, _ctx: &PrepareContext) -> Result<Self, Vec<ParamProblem>> {
        let mut problems = Vec::new();
        check_int_range(&mut problems, "propellers", self.propellers as i64, 1, 16);
        check_int_range(&mut problems, "window_us", self.window_us, 100, 1_000_000);
        check_int_range(&mut problems, "max_iter", self.max_iter as i64, 1, 1000);
        check_int_range(&mut problems, "centre_refine_iters", self.centre_refine_iters as i64, 0, 100);
        check_range(&mut problems, "centre_smoothing", self.centre_smoothing, 0.0, 0.99);
        check_range(&mut problems, "radius_quantile", self.radius_quantile, 0.5, 1.0);
        checked(problems, self)
    }
}

pub struct Kmeans {
    p: KmeansParams,
    window: Windows,
    pending: EventPacket,
    sensor: Option<eventpro_graph::events::SensorSize>,
    centres: Vec<[f64; 2]>,
    smoothed: Vec<[f64; 2]>,
}

impl OperatorFactory for Kmeans {
    type Params = KmeansParams;

    fn build(p: KmeansParams, _ctx: &BuildContext) -> Result<Box<dyn Operator>, OpError> {
        Ok(Box::new(Kmeans {
            window: Windows::new(p.window_us),
            p,
            pending: EventPacket::default(),
            sensor: None,
            centres: Vec::new(),
            smoothed: Vec::new(),
        }))
    }
}

/// The refining disc is this much wider than the quantile radius: cut at the rim, a
/// window's few blade sectors make the mean wander by pixels; a margin keeps the whole disc.
const REFINE_MARGIN: f64 = 1.25;

/// The `q` quantile of the events' distances to `c` (`None` without events).
fn quantile_distance(e: &EventPacket, c: [f64; 2], q: f64) -> Option<f64> {
    let mut dist: Vec<f64> = e.x.iter().zip(&e.y).map(|(&x, &y)| ((x as f64 - c[0]).powi(2) + (y as f64 - c[1]).powi(2)).sqrt()).collect();
    let rank = ((dist.len().checked_sub(1)?) as f64 * q).round() as usize;
    Some(*dist.select_nth_unstable_by(rank, f64::total_cmp).1)
}

impl Kmeans {
    fn close(&mut self, start: i64, out: &mut Outputs) {
        let (Some(sensor), false) = (self.sensor, self.pending.is_empty()) else { return };
        let e = std::mem::take(&mut self.pending);
        let points: Vec<[f32; 2]> = e.x.iter().zip(&e.y).map(|(&x, &y)| [x as f32, y as f32]).collect();
        let k = self.p.propellers as usize;
        let init = if self.centres.len() == k { self.centres.clone() } else { eventpro_cer::kmeans::farthest_point_init(&points, k) };
        let mut labels = Vec::new();
        self.centres = eventpro_cer::kmeans::lloyd(&points, &init, self.p.max_iter as usize, &mut labels);
        let mut members = vec![EventPacket::default(); self.centres.len()];
        for (i, &label) in labels.iter().enumerate() {
            members[label as usize].push(e.t[i], e.x[i], e.y[i], e.p[i]);
        }
        let q = self.p.radius_quantile;
        let centres: Vec<[f64; 2]> = self
            .centres
            .iter()
            .zip(&members)
            .map(|(&c, m)| match quantile_distance(m, c, q) {
                Some(r) => eventpro_cer::kmeans::disc_mean(&m.x, &m.y, c, REFINE_MARGIN * r, self.p.centre_refine_iters as usize),
                None => c,
            })
            .collect();
        if self.smoothed.len() != centres.len() {
            self.smoothed = centres;
        } else {
            let a = self.p.centre_smoothing;
            for (s, c) in self.smoothed.iter_mut().zip(&centres) {
                *s = [a * s[0] + (1.0 - a) * c[0], a * s[1] + (1.0 - a) * c[1]];
            }
        }
        for (j, (c, members)) in self.smoothed.iter().zip(members).enumerate() {
            let Some(radius) = quantile_distance(&members, *c, q) else { continue };
            let radius = radius.max(1.0);
            let t_end_us = start + self.p.window_us - 1;
            out.emit(
                0,
                Message::Propeller(Arc::new(PropellerEvents {
                    propeller: j as u32,
                    cx: c[0],
                    cy: c[1],
                    radius,
                    sensor,
                    events: members,
                    t_end_us,
                })),
            );
        }
    }
}

impl Operator for Kmeans {
    fn process(&mut self, _port: usize, msg: &Message, out: &mut Outputs) -> Result<(), OpError> {
        let Some(m) = msg.events() else { return Ok(()) };
        self.sensor = Some(m.sensor);
        for (closed, run) in self.window.segments(&m.events.t) {
            if let Some(closed) = closed {
                self.close(closed, out);
            }
            self.pending.extend_from_range(&m.events, run);
        }
        Ok(())
    }

    fn finish(&mut self, out: &mut Outputs) -> Result<(), OpError> {
        if let Some(s) = self.window.finish() {
            self.close(s, out);
        }
        Ok(())
    }
}
