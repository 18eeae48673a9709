//! `segment.kmeans`: spatial distribution-informed propeller segmentation (paper 3.1.2).
//!
//! Events of each window of `window_us` are clustered into `propellers` groups by k-means on
//! their coordinates, warm-started from the previous window's centroids so ids stay stable
//! (first window: a deterministic farthest-point start; a cluster left nearly empty restarts
//! the next window). Our addition against noise that the filter leaves (distant drones): Lloyd
//! runs on the events of dense 8 px grid cells only, and events farther than twice the dense
//! members' median distance from every centre are dropped. Each cluster's centroid is its
//! rotation centre (blade patterns are n-fold symmetric about it), smoothed over windows by
//! `centre_smoothing` (exponential, 0 = none); its radius is the `radius_quantile` of the
//! members' distances to it; with `centre_refine_iters` the centre is first moved to the
//! mean of the members inside that disc (see the param). Emits one `PropellerEvents` message per cluster and window.
//! With `propellers: auto` K is inferred once, from the dense events of the first
//! `infer_window_us` (held back, then clustered like the rest): k-means by linfa-clustering
//! for each K up to `max_propellers`, the best mean silhouette above `min_silhouette`
//! (`eventpro_cer::kmeans::infer_k`; our option: the paper takes K as known). It assumes
//! what propellers give: discs the blades fill within the window. A lone rotating dot (the
//! spinner recording) traces an arc that k-means cuts into pieces, so K comes out 2 or more
//! there: give K for such scenes.
//! Deviation: the per-window clustering is our own Lloyd iterations in `eventpro-cer` (the
//! same objective as linfa's k-means, warm-started from the last window, on at most 4096
//! events): it runs 500 times a second and must not re-seed or allocate per window.

use std::sync::Arc;

use super::count::PropellerCount;
use eventpro_cer::segmenter::{DENSE_CELL_SHIFT, DENSE_FRACTION, Segmenter, SegmenterParams};
use eventpro_graph::events::EventPacket;
use eventpro_graph::{
    BuildContext, Message, OpError, OpSpec, Operator, OperatorFactory, Outputs, ParamProblem, Params, PortSpec, PortType, PrepareContext,
    PropellerEvents, Role, Windows, params_schema, prepare,
};
use serde::{Deserialize, Serialize};

/// Port indices, in the order of `SPEC`'s lists.
const OUT_PROPELLER_EVENTS: usize = 0;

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

#[eventpro_params::params]
#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct KmeansParams {
    /// Number of propellers K (1 to 16), or `auto` to infer it from the first `infer_window_us`.
    #[param(default = PropellerCount::Fixed(1))]
    pub propellers: PropellerCount,
    /// With `propellers: auto`: the largest K considered.
    #[param(default = 8, range = 2..=16)]
    pub max_propellers: u32,
    /// With `propellers: auto`: events held back to infer K from, µs of sensor time (then
    /// clustered like the rest: none are lost).
    #[param(default = 20_000, range = 1000..=10_000_000)]
    pub infer_window_us: i64,
    /// With `propellers: auto`: the mean silhouette the best K > 1 must reach, else K = 1.
    #[param(default = 0.55, range = -1.0..=1.0)]
    pub min_silhouette: f64,
    /// Window length, µs.
    #[param(default = 2000, range = 100..=1_000_000)]
    pub window_us: i64,
    /// Lloyd iterations at most.
    #[param(default = 20, range = 1..=1000)]
    pub max_iter: u32,
    /// Weight of the previous centre when smoothing.
    #[param(default = 0.8, range = 0.0..=0.99)]
    pub centre_smoothing: f64,
    /// Quantile of member distances taken as the disc radius.
    #[param(default = 0.98, range = 0.5..=1.0)]
    pub radius_quantile: f64,
    /// Our addition: iterations refining each centre to the mean of its cluster's events
    /// within 1.25 radii (radius as above) of the centre; events of the body or a
    /// neighbour beyond the disc otherwise pull the centroid off the rotation axis, and a
    /// sub-pixel offset costs per cents of speed (docs/decisions.md). 0: the paper's centroid.
    #[param(default = 3, range = 0..=100)]
    pub centre_refine_iters: u32,
    /// Our addition for oblique views: fit each disc's ellipse (axis ratio and direction)
    /// from the area moments of the pixels that fired within `shape_memory_us` near the
    /// centre: once the blades have swept every angle those pixels fill the projected disc,
    /// whatever the event density. (Moments of the events themselves carry the anisotropy
    /// of the few sectors the blades swept lately.) Speed estimators then rotate events in
    /// the rectified frame, where the disc is a circle.
    #[param(default = true)]
    pub fit_ellipse: bool,
    /// How long a pixel that fired counts as part of the disc, µs; the fit starts after a
    /// quarter of it, so it must span a few rotations.
    #[param(default = 100_000, range = 1..=100_000_000)]
    pub shape_memory_us: i64,
    /// Views closer to fronto-parallel than this are taken as circles (deg), unless the
    /// disc is large enough for `shape_noise_px` to tell a smaller tilt.
    #[param(default = 10.0, range = 0.0..=80.0)]
    pub min_tilt_deg: f64,
    /// Our addition: how well the fired area's rim is drawn, px. A frontal disc of radius R
    /// fits an axis ratio short of 1 by up to about (2.6 px / R)^1.5 (the heatmap filter's
    /// 5 px cells draw its rim; docs/decisions.md). A view nearer fronto-parallel than
    /// `min_tilt_deg` is taken as oblique when 1 - ratio exceeds (`shape_noise_px` / R)^1.5,
    /// while its rim is steady (`max_rim_change`), once confirmed by agreeing fits
    /// (`shape_agreement_windows`) or a full memory: until then the fired area may still be
    /// filling, its shape following the blades, and the disc is a circle whose shape is not
    /// known yet. With 4, a 150 px disc tells a 5.4° view, a 40 px one only `min_tilt_deg`.
    /// The same bound is the tolerance of `shape_agreement_windows`. 0: `min_tilt_deg` alone
    /// (and oblique discs wait for the full memory unless `shape_agreement_windows` is 0).
    #[param(default = 4.0, range = 0.0..=1000.0)]
    pub shape_noise_px: f64,
    /// Our addition: a tilt below `min_tilt_deg` is taken only while the disc's radius moves
    /// by at most this share from window to window (smoothed over about ten windows). A
    /// rotor's rim is where its blade tips pass (0.1-0.5 % on simulated scenes); a rotor
    /// larger than the view, whose outer disc the filter cuts, moves it by several per
    /// cent, and the fired area's shape then says little about the view.
    #[param(default = 0.015, range = 0.0..=1.0)]
    pub max_rim_change: f64,
    /// Our addition: an oblique disc's shape is known (`shape_settled`, which `cmax.rotation`
    /// waits for) once this many fits in a row each agree with the one before, their tilts
    /// (1 - ratio, with its direction) within (`shape_noise_px` / R)^1.5, or once the memory
    /// holds `shape_memory_us`; a frontal disc's from its first fit, after a quarter memory.
    /// A tilt below `min_tilt_deg` is taken only from then on.
    /// Before its fits agree, the fired area is still filling and its shape follows the
    /// blades: a 2-blade rotor at 3,562 RPM, 178 px and 21°, fits a ratio 2 % off at the
    /// quarter memory, and an estimate warped by it came out 0.9 % off. 0: an oblique
    /// disc's shape is known from its first fit, and a slight tilt is taken at once.
    #[param(default = 3, range = 0..=1000)]
    pub shape_agreement_windows: u32,
    /// Our addition for speed: once the shape memory is full, a settled disc whose rim is
    /// steady (`max_rim_change`) and whose last fit agreed with the one before has its shape
    /// fitted every this many windows, its last fit kept in between (1: every window). The
    /// fired area is then the last `shape_memory_us`, of which a window changes a fiftieth by
    /// default; the fit was a sixth of the segmentation's CPU. A disc cut by the view (the
    /// AEDAT4 wheels) is fitted every window: held fits made their estimates rougher
    /// (docs/decisions.md, session 29).
    #[param(default = 4, range = 1..=1000)]
    pub shape_refit_windows: u32,
}

impl KmeansParams {
    fn segmenter(&self) -> SegmenterParams {
        SegmenterParams {
            window_us: self.window_us,
            max_iter: self.max_iter as usize,
            centre_smoothing: self.centre_smoothing,
            radius_quantile: self.radius_quantile,
            centre_refine_iters: self.centre_refine_iters as usize,
            fit_ellipse: self.fit_ellipse,
            shape_memory_us: self.shape_memory_us,
            min_tilt_deg: self.min_tilt_deg,
            shape_noise_px: self.shape_noise_px,
            max_rim_change: self.max_rim_change,
            shape_agreement_windows: self.shape_agreement_windows,
            shape_refit_windows: self.shape_refit_windows,
        }
    }
}

impl Params for KmeansParams {
    type Checked = KmeansParams;

    fn check(self, _ctx: &PrepareContext) -> Result<Self, Vec<ParamProblem>> {
        Ok(self)
    }
}

pub struct Kmeans {
    p: KmeansParams,
    window: Windows,
    pending: EventPacket,
    sensor: Option<eventpro_graph::events::SensorSize>,
    /// The kernel, once K is known (`propellers`, or inferred).
    segmenter: Option<Segmenter>,
    /// With K to infer: the events held back until `infer_window_us` of them have arrived.
    held: EventPacket,
    seed: u64,
}

impl OperatorFactory for Kmeans {
    type Params = KmeansParams;

    fn build(p: KmeansParams, ctx: &BuildContext) -> Result<Box<dyn Operator>, OpError> {
        Ok(Box::new(Kmeans {
            segmenter: p.propellers.fixed().map(|k| Segmenter::new(p.segmenter(), k as usize)),
            held: EventPacket::default(),
            seed: ctx.seed,
            window: Windows::new(p.window_us),
            p,
            pending: EventPacket::default(),
            sensor: None,
        }))
    }
}

/// With K to infer: events held at least (a sparse start, e.g. before a wheel is spun, says
/// nothing about the discs), unless the stream ends first.
const INFER_MIN_EVENTS: usize = 5000;

impl Kmeans {
    /// Segments the pending window and emits each propeller's events.
    fn close(&mut self, start: i64, partial: bool, out: &mut Outputs) {
        let (Some(sensor), false) = (self.sensor, self.pending.is_empty()) else { return };
        let Some(segmenter) = self.segmenter.as_mut() else { return };
        let t_end_us = start + self.p.window_us - 1;
        for s in segmenter.segment(&self.pending, sensor, start, partial) {
            let events = PropellerEvents {
                propeller: s.propeller,
                disc: s.disc,
                shape_settled: s.shape_settled,
                sensor,
                events: s.events,
                t_end_us,
            };
            out.emit(OUT_PROPELLER_EVENTS, Message::Propeller(Arc::new(events)));
        }
        // The next window fills the same buffers (growing them afresh cost reallocations).
        self.pending.clear();
    }
}

impl Kmeans {
    /// Windows the events and clusters each window that closes.
    fn ingest(&mut self, events: &EventPacket, out: &mut Outputs) {
        for (closed, run) in self.window.segments(&events.t) {
            if let Some(closed) = closed {
                self.close(closed, false, out);
            }
            self.pending.extend_from_range(events, run);
        }
    }

    /// Infers K from the held events (their dense cells, as Lloyd sees them), then clusters
    /// them like any others.
    fn infer_k(&mut self, out: &mut Outputs) {
        let held = std::mem::take(&mut self.held);
        let dense = eventpro_cer::kmeans::dense_points(&held.x, &held.y, DENSE_CELL_SHIFT, DENSE_FRACTION);
        let choice = eventpro_cer::kmeans::infer_k(&dense, self.p.max_propellers as usize, self.p.min_silhouette, self.seed);
        tracing::info!(k = choice.k, silhouettes = ?choice.silhouettes, "segment.kmeans inferred the number of propellers");
        self.segmenter = Some(Segmenter::new(self.p.segmenter(), choice.k));
        self.ingest(&held, out);
    }
}

impl Operator for Kmeans {
    fn process(&mut self, _port: usize, msg: &Message, out: &mut Outputs) -> Result<(), OpError> {
        let Some(m) = msg.events() else { return Ok(()) };
        self.sensor = Some(m.sensor);
        if self.segmenter.is_none() {
            self.held.extend_from_range(&m.events, 0..m.events.len());
            let span = self.held.last_t().zip(self.held.t.first()).map_or(0, |(b, a)| b - a);
            if span >= self.p.infer_window_us && self.held.len() >= INFER_MIN_EVENTS {
                self.infer_k(out);
            }
            return Ok(());
        }
        self.ingest(&m.events, out);
        Ok(())
    }

    fn finish(&mut self, out: &mut Outputs) -> Result<(), OpError> {
        if self.segmenter.is_none() && !self.held.is_empty() {
            self.infer_k(out);
        }
        if let Some(s) = self.window.finish() {
            self.close(s, true, out);
        }
        Ok(())
    }
}
