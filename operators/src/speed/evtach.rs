//! `baseline.evtach`: the Ev-Tach baseline (Zhao et al. 2023; paper section 5.2), a drop-in
//! for `cmax.rotation` (same `batches` input, same estimates). Each batch is one slice
//! (feed it fixed-time batches without downsampling: `batch.adaptive` with `mode:
//! fixed_time`, `sample_events: 0`); ICP (`eventpro_cer::evtach`) registers the previous
//! slice's events, about the rotor centre, onto this slice's; speed = angle / interval
//! between the slices' middles, the angle unaliased modulo 2 pi / blades nearest the last
//! speed. With `time_weighted`, an event weighs by how late in its slice it fired (recent
//! events describe the slice's end pose best). Ev-Tach's own AOI step (heatmap, k-means on
//! the hottest cells) is our `filter.heatmap` + `segment.kmeans` upstream.

use std::collections::BTreeMap;
use std::sync::Arc;

use eventpro_cer::evtach::{IcpParams, KdTree, icp, unalias};
use eventpro_graph::cpu_time::cpu_timed;
use eventpro_graph::{
    BuildContext, EventBatch, Message, OpError, OpSpec, Operator, OperatorFactory, Outputs, ParamProblem, Params, PortSpec, PortType,
    PrepareContext, Role, SpeedEstimate, SpeedMsg, params_schema, prepare,
};
use serde::{Deserialize, Serialize};

/// Port indices, in the order of `SPEC`'s lists.
const OUT_ESTIMATES: usize = 0;

pub const SPEC: OpSpec = OpSpec {
    name: "baseline.evtach",
    role: Role::Transform,
    doc: "Baseline (paper 5.2): Ev-Tach, ICP registration of consecutive event slices of each propeller; speed = \
          rotation angle / slice interval.",
    inputs: &[PortSpec::new("batches", PortType::EventBatch, "fixed-time event slices (not downsampled)")],
    outputs: &[PortSpec::new("estimates", PortType::SpeedEstimate, "one estimate per slice after the first")],
    params_schema: params_schema::<EvtachParams>,
    prepare: prepare::<Evtach>,
};

#[eventpro_params::params]
#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct EvtachParams {
    #[param(default = 2, range = 1..=12)]
    pub blades: u32,
    /// Weigh events by their time within the slice.
    #[serde(default)]
    pub time_weighted: bool,
    /// Register with a rigid transform (rotation and translation); false: rotation about
    /// the rotor centre only.
    #[param(default = true)]
    pub translation: bool,
    #[param(default = 30, range = 1..=1000)]
    pub max_iter: u32,
    /// Convergence: rotation change, rad.
    #[param(default = 1e-6, range = 1e-12..=0.1)]
    pub tol_rad: f64,
    /// Convergence: translation change, px.
    #[param(default = 1e-4, range = 1e-12..=10.0)]
    pub tol_px: f64,
    /// Pairs farther apart than this times the median pair distance are outliers.
    #[param(default = 2.5, range = 1.0..=100.0)]
    pub reject_factor: f64,
    /// Most events per slice used (an even stride over the slice; 0: all). ICP costs
    /// n log n per iteration.
    #[param(default = 1500)]
    pub max_points: u32,
}

impl Params for EvtachParams {
    type Checked = EvtachParams;

    fn check(self, _ctx: &PrepareContext) -> Result<Self, Vec<ParamProblem>> {
        Ok(self)
    }
}

struct Slice {
    points: Vec<[f64; 2]>,
    weights: Vec<f64>,
    mid_us: f64,
    t_start_us: i64,
}

pub struct Evtach {
    p: EvtachParams,
    icp: IcpParams,
    previous: BTreeMap<u32, Slice>,
    omega: BTreeMap<u32, f64>,
}

impl OperatorFactory for Evtach {
    type Params = EvtachParams;

    fn build(p: EvtachParams, _ctx: &BuildContext) -> Result<Box<dyn Operator>, OpError> {
        let icp = IcpParams {
            translation: p.translation,
            max_iter: p.max_iter,
            tol_rad: p.tol_rad,
            tol_px: p.tol_px,
            reject_factor: p.reject_factor,
        };
        Ok(Box::new(Evtach { p, icp, previous: BTreeMap::new(), omega: BTreeMap::new() }))
    }
}

impl Evtach {
    fn slice(&self, b: &EventBatch) -> Slice {
        let n = b.events.len();
        let stride = if self.p.max_points == 0 { 1 } else { n.div_ceil(self.p.max_points as usize).max(1) };
        let span = (b.t_end_us - b.t_start_us).max(1) as f64;
        let (mut points, mut weights) = (Vec::new(), Vec::new());
        for i in (0..n).step_by(stride) {
            points.push([b.events.x[i] as f64 - b.disc.cx, b.events.y[i] as f64 - b.disc.cy]);
            weights.push(if self.p.time_weighted { ((b.events.t[i] - b.t_start_us) as f64 / span).clamp(0.0, 1.0) + 1e-3 } else { 1.0 });
        }
        Slice { points, weights, mid_us: (b.t_start_us + b.t_end_us) as f64 / 2.0, t_start_us: b.t_start_us }
    }
}

impl Operator for Evtach {
    fn process(&mut self, _port: usize, msg: &Message, out: &mut Outputs) -> Result<(), OpError> {
        let Message::Batch(b) = msg else { return Ok(()) };
        let (found, compute_us) = cpu_timed(|| {
            let current = self.slice(b);
            let previous = self.previous.insert(b.propeller, current)?;
            let current = self.previous.get(&b.propeller)?;
            let dt = (current.mid_us - previous.mid_us) * 1e-6;
            if dt <= 0.0 || current.points.is_empty() {
                return None;
            }
            let expected = self.omega.get(&b.propeller).map_or(0.0, |w| w * dt);
            let tree = KdTree::new(&current.points);
            icp(&previous.points, &previous.weights, &tree, expected, &self.icp).map(|r| (r, dt, expected, previous.t_start_us))
        });
        let Some((rigid, dt, expected, previous_start_us)) = found else { return Ok(()) };
        let angle = unalias(rigid.angle, self.p.blades, expected);
        let omega = angle / dt;
        self.omega.insert(b.propeller, omega);
        let estimate = SpeedEstimate {
            propeller: b.propeller,
            t_us: b.t_end_us,
            t_start_us: previous_start_us,
            rpm: omega.abs() * 60.0 / std::f64::consts::TAU,
            direction: if omega >= 0.0 { 1 } else { -1 },
            cx: b.disc.cx,
            cy: b.disc.cy,
            method: "evtach".into(),
            batch_events: b.events.len() as u32,
            objective: rigid.pairs as f64,
            latency_us: b.ready_at.elapsed().as_secs_f64() * 1e6,
            compute_us,
        };
        out.emit(OUT_ESTIMATES, Message::Speed(Arc::new(SpeedMsg { estimates: vec![estimate], t_us: b.t_end_us })));
        Ok(())
    }
}
