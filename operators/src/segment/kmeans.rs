//! `segment.kmeans`: spatial distribution-informed propeller segmentation (paper 3.1.2).
//!
//! Events of each window of `window_us` are clustered into `propellers` groups by k-means on
//! their coordinates, warm-started from the previous window's centroids so ids stay stable
//! (first window: a deterministic farthest-point start). Each cluster's centroid is its
//! rotation centre (blade patterns are n-fold symmetric about it), smoothed over windows by
//! `centre_smoothing` (exponential, 0 = none); its radius is the `radius_quantile` of the
//! members' distances to it. Emits one `PropellerEvents` message per cluster and window.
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

impl Kmeans {
    fn close(&mut self, start: i64, out: &mut Outputs) {
        let (Some(sensor), false) = (self.sensor, self.pending.is_empty()) else { return };
        let e = std::mem::take(&mut self.pending);
        let points: Vec<[f32; 2]> = e.x.iter().zip(&e.y).map(|(&x, &y)| [x as f32, y as f32]).collect();
        let k = self.p.propellers as usize;
        let init = if self.centres.len() == k { self.centres.clone() } else { eventpro_cer::kmeans::farthest_point_init(&points, k) };
        let mut labels = Vec::new();
        self.centres = eventpro_cer::kmeans::lloyd(&points, &init, self.p.max_iter as usize, &mut labels);
        if self.smoothed.len() != self.centres.len() {
            self.smoothed = self.centres.clone();
        } else {
            let a = self.p.centre_smoothing;
            for (s, c) in self.smoothed.iter_mut().zip(&self.centres) {
                *s = [a * s[0] + (1.0 - a) * c[0], a * s[1] + (1.0 - a) * c[1]];
            }
        }
        for (j, c) in self.smoothed.iter().enumerate() {
            let mut members = EventPacket::default();
            let mut dist = Vec::new();
            for (i, &label) in labels.iter().enumerate() {
                if label as usize == j {
                    members.push(e.t[i], e.x[i], e.y[i], e.p[i]);
                    dist.push((e.x[i] as f64 - c[0]).hypot(e.y[i] as f64 - c[1]));
                }
            }
            if members.is_empty() {
                continue;
            }
            dist.sort_by(f64::total_cmp);
            let radius = dist[((dist.len() - 1) as f64 * self.p.radius_quantile).round() as usize].max(1.0);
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
        for i in 0..m.events.len() {
            if let Some(closed) = self.window.advance(m.events.t[i]) {
                self.close(closed, out);
            }
            self.pending.push(m.events.t[i], m.events.x[i], m.events.y[i], m.events.p[i]);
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
