//! `cmax.rotation`: geometry-instructed event motion compensation (paper section 3.2), the
//! estimator of crate `eventpro-cer` on each batch. Tracks each propeller's speed and uses
//! it (else the batcher's prior) to search near it; the n-blade aliases
//! `omega +- 2 pi / (n T)` of a batch of span T are checked explicitly and the best kept.
//! Voting defaults to bilinear: its sub-pixel sensitivity cut the simulated testbed's RMAE
//! from 0.20 % (nearest) to 0.07 % on 1500-event batches.

use std::collections::BTreeMap;
use std::sync::Arc;

use eventpro_cer::{CmaxParams, Coords, Direction, Objective, Voting, WarpImage};
use eventpro_graph::cpu_time::cpu_timed;
use eventpro_graph::{
    BuildContext, EventBatch, Message, OpError, OpSpec, Operator, OperatorFactory, Outputs, ParamProblem, Params, PortSpec, PortType,
    PrepareContext, Role, SpeedEstimate, SpeedMsg, WarpedImage, check_int_range, check_range, checked, params_schema, prepare,
};
use serde::{Deserialize, Serialize};

pub const SPEC: OpSpec = OpSpec {
    name: "cmax.rotation",
    role: Role::Transform,
    doc: "Paper section 3.2: warps each batch about the rotor centre by -omega (t - t_ref), scores the image of warped \
          events (r_acc + r_spa, or an ablation objective) and maximises it with Brent's method within rpm_range.",
    inputs: &[PortSpec::new("batches", PortType::EventBatch, "event batches")],
    outputs: &[
        PortSpec::new("estimates", PortType::SpeedEstimate, "one estimate per batch"),
        PortSpec::new("images", PortType::WarpedImage, "warped and unwarped images of every `image_every`-th batch"),
    ],
    params_schema: params_schema::<CmaxOpParams>,
    prepare: prepare::<CmaxRotation>,
};

#[derive(Clone, Copy, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ObjectiveName {
    AccSpa,
    Acc,
    Spa,
    Variance,
    SumOfSquares,
}

#[derive(Clone, Copy, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum VotingName {
    Nearest,
    Bilinear,
}

#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CmaxOpParams {
    #[serde(default = "d_objective")]
    pub objective: ObjectiveName,
    #[serde(default = "d_voting")]
    pub voting: VotingName,
    /// Gaussian blur of the warped image, px (0: none).
    #[serde(default)]
    pub blur_px: f64,
    /// ε of r_spa.
    #[serde(default = "d_eps")]
    pub epsilon: f64,
    /// Search range, RPM.
    #[serde(default = "d_range")]
    pub rpm_range: [f64; 2],
    /// Spin direction: 0 (find it), 1 or -1.
    #[serde(default)]
    pub direction: i8,
    /// Blades per propeller, for the alias check.
    #[serde(default = "d_blades")]
    pub blades: u32,
    /// Relative half-width of the search around the tracked speed.
    #[serde(default = "d_track")]
    pub track_window: f64,
    /// The narrower window searched first; `track_window` follows only when the best speed
    /// lies on its edge.
    #[serde(default = "d_track_min")]
    pub track_window_min: f64,
    /// Brent's tolerance, RPM.
    #[serde(default = "d_tol")]
    pub tol_rpm: f64,
    /// Emit the warped/unwarped images of every n-th batch per propeller on `images` (0: never).
    #[serde(default = "d_image_every")]
    pub image_every: u32,
}

fn d_image_every() -> u32 {
    25
}

fn d_objective() -> ObjectiveName {
    ObjectiveName::AccSpa
}
fn d_voting() -> VotingName {
    VotingName::Bilinear
}
fn d_eps() -> f64 {
    1.0
}
fn d_range() -> [f64; 2] {
    [500.0, 12_000.0]
}
fn d_blades() -> u32 {
    2
}
fn d_track() -> f64 {
    0.1
}
fn d_track_min() -> f64 {
    0.02
}
fn d_tol() -> f64 {
    0.1
}

pub struct Checked {
    p: CmaxParams,
    blades: u32,
    image_every: u32,
}

impl Params for CmaxOpParams {
    type Checked = Checked;

    fn check(self, _ctx: &PrepareContext) -> Result<Checked, Vec<ParamProblem>> {
        let mut pr = Vec::new();
        check_range(&mut pr, "blur_px", self.blur_px, 0.0, 20.0);
        check_range(&mut pr, "epsilon", self.epsilon, 1e-9, 1e6);
        check_range(&mut pr, "rpm_range.0", self.rpm_range[0], 1.0, 100_000.0);
        check_range(&mut pr, "rpm_range.1", self.rpm_range[1], self.rpm_range[0], 100_000.0);
        check_range(&mut pr, "track_window", self.track_window, 0.001, 1.0);
        check_range(&mut pr, "track_window_min", self.track_window_min, 0.001, self.track_window);
        check_range(&mut pr, "tol_rpm", self.tol_rpm, 1e-6, 100.0);
        if !matches!(self.direction, -1..=1) {
            pr.push(ParamProblem::field("direction", format!("{}: expected 0 (auto), 1 or -1", self.direction)));
        }
        check_int_range(&mut pr, "blades", self.blades as i64, 2, 12);
        let p = CmaxParams {
            objective: match self.objective {
                ObjectiveName::AccSpa => Objective::AccSpa,
                ObjectiveName::Acc => Objective::Acc,
                ObjectiveName::Spa => Objective::Spa,
                ObjectiveName::Variance => Objective::Variance,
                ObjectiveName::SumOfSquares => Objective::SumOfSquares,
            },
            voting: match self.voting {
                VotingName::Nearest => Voting::Nearest,
                VotingName::Bilinear => Voting::Bilinear,
            },
            blur_px: self.blur_px,
            epsilon: self.epsilon,
            rpm_min: self.rpm_range[0],
            rpm_max: self.rpm_range[1],
            direction: match self.direction {
                1 => Direction::Positive,
                -1 => Direction::Negative,
                _ => Direction::Auto,
            },
            track_window: self.track_window,
            track_window_min: self.track_window_min,
            tol_rpm: self.tol_rpm,
            ..CmaxParams::default()
        };
        checked(pr, Checked { p, blades: self.blades, image_every: self.image_every })
    }
}

pub struct CmaxRotation {
    c: Checked,
    tracked: BTreeMap<u32, f64>,
    img: WarpImage,
    batches_seen: BTreeMap<u32, u32>,
}

impl OperatorFactory for CmaxRotation {
    type Params = CmaxOpParams;

    fn build(c: Checked, _ctx: &BuildContext) -> Result<Box<dyn Operator>, OpError> {
        Ok(Box::new(CmaxRotation { c, tracked: BTreeMap::new(), img: WarpImage::default(), batches_seen: BTreeMap::new() }))
    }
}

impl CmaxRotation {
    /// The batch's estimate (with the n-blade aliases of its span checked) and its events.
    fn estimate(&mut self, b: &EventBatch) -> Option<(eventpro_cer::Estimate, Coords)> {
        // Only the rotor disc: events the segmentation assigned but that lie beyond its
        // radius (a neighbour's or the body's edges) would vote as noise.
        let coords = Coords::from_packet(&b.events, 0..b.events.len(), (b.t_start_us + b.t_end_us) / 2, &b.disc, true);
        let batch = coords.batch(&b.disc);
        let prior = self.tracked.get(&b.propeller).copied().or(b.prior_omega);
        let mut e = eventpro_cer::estimate(&batch, &self.c.p, prior, &mut self.img)?;
        // One evaluation per alias, refined only when one scores above the estimate.
        let span = 2.0 * batch.half_span();
        if span > 0.0 {
            for k in [-1.0, 1.0] {
                let alias = e.omega + k * std::f64::consts::TAU / (self.c.blades as f64 * span);
                let rpm = alias.abs() * 60.0 / std::f64::consts::TAU;
                let in_range = rpm >= self.c.p.rpm_min && rpm <= self.c.p.rpm_max && alias.signum() == e.omega.signum();
                if in_range
                    && eventpro_cer::objective(&batch, alias, &self.c.p, &mut self.img) > e.objective
                    && let Some(a) = eventpro_cer::estimate(&batch, &self.c.p, Some(alias), &mut self.img)
                    && a.objective > e.objective
                {
                    e = a;
                }
            }
        }
        Some((e, coords))
    }
}

impl Operator for CmaxRotation {
    fn process(&mut self, _port: usize, msg: &Message, out: &mut Outputs) -> Result<(), OpError> {
        let Message::Batch(b) = msg else { return Ok(()) };
        let (found, compute_us) = cpu_timed(|| self.estimate(b));
        let Some((e, coords)) = found else { return Ok(()) };
        let batch = coords.batch(&b.disc);
        self.tracked.insert(b.propeller, e.omega);
        let estimate = SpeedEstimate {
            propeller: b.propeller,
            t_us: b.t_end_us,
            rpm: e.rpm,
            direction: e.direction,
            cx: b.disc.cx,
            cy: b.disc.cy,
            method: "cmax".into(),
            batch_events: coords.x.len() as u32,
            objective: e.objective,
            latency_us: b.ready_at.elapsed().as_secs_f64() * 1e6,
            compute_us,
        };
        out.emit(0, Message::Speed(Arc::new(SpeedMsg { estimates: vec![estimate], t_us: b.t_end_us })));
        let seen = self.batches_seen.entry(b.propeller).or_insert(0);
        *seen += 1;
        if self.c.image_every > 0 && (*seen - 1).is_multiple_of(self.c.image_every) {
            eventpro_cer::objective(&batch, e.omega, &self.c.p, &mut self.img);
            let (warped, side) = self.img.values();
            let warped = warped.to_vec();
            eventpro_cer::objective(&batch, 0.0, &self.c.p, &mut self.img);
            let unwarped = self.img.values().0.to_vec();
            let image =
                WarpedImage { propeller: b.propeller, t_us: b.t_end_us, rpm: e.rpm, cx: b.disc.cx, cy: b.disc.cy, side, warped, unwarped };
            out.emit(1, Message::Image(Arc::new(image)));
        }
        Ok(())
    }
}
