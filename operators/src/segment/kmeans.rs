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
use eventpro_graph::events::{Disc, EventPacket, SensorSize};
use eventpro_graph::{
    BuildContext, Message, OpError, OpSpec, Operator, OperatorFactory, Outputs, ParamProblem, Params, PortSpec, PortType, PrepareContext,
    PropellerEvents, Role, Windows, params_schema, prepare,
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
    /// Views closer to fronto-parallel than this are taken as circles (deg).
    #[param(default = 10.0, range = 0.0..=80.0)]
    pub min_tilt_deg: f64,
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
    centres: Vec<[f64; 2]>,
    smoothed: Vec<[f64; 2]>,
    /// Per cluster: the disc last fitted (kept through a partial window).
    discs: Vec<Disc>,
    /// Per pixel (row-major): the time it last fired, µs.
    last_fired: Vec<i64>,
    first_window: Option<i64>,
    /// K: `propellers`, or inferred (`None` until then).
    k: Option<usize>,
    /// With K to infer: the events held back until `infer_window_us` of them have arrived.
    held: EventPacket,
    seed: u64,
}

impl OperatorFactory for Kmeans {
    type Params = KmeansParams;

    fn build(p: KmeansParams, ctx: &BuildContext) -> Result<Box<dyn Operator>, OpError> {
        Ok(Box::new(Kmeans {
            k: p.propellers.fixed().map(|k| k as usize),
            held: EventPacket::default(),
            seed: ctx.seed,
            window: Windows::new(p.window_us),
            p,
            pending: EventPacket::default(),
            sensor: None,
            centres: Vec::new(),
            smoothed: Vec::new(),
            discs: Vec::new(),
            last_fired: Vec::new(),
            first_window: None,
        }))
    }
}

/// Grid cell and density share that gate the first window's farthest-point start
/// (`eventpro_cer::kmeans::dense_points`).
const INIT_CELL_PX: f32 = 8.0;
const INIT_DENSE_FRACTION: f64 = 0.2;
/// Events farther from their centre than this multiple of the dense members' median
/// distance (plus one grid cell) are noise, not rotor (a filled disc's median is 0.71 R).
const OUTLIER_REACH: f64 = 2.0;
/// With K to infer: events held at least (a sparse start, e.g. before a wheel is spun, says
/// nothing about the discs), unless the stream ends first.
const INFER_MIN_EVENTS: usize = 5000;
/// Most (dense) events a window's Lloyd iterations run on.
const LLOYD_POINTS: usize = 4096;
/// A cluster with less than this share of an even split of the window's events is lost.
const LOST_CLUSTER_SHARE: f64 = 0.05;

/// The refining disc is this much wider than the quantile radius: cut at the rim, a
/// window's few blade sectors make the mean wander by pixels; a margin keeps the whole disc.
const REFINE_MARGIN: f64 = 1.25;

/// Mean of (dx^2, dy^2, dx dy) over the pixels within `radius` of `c` that fired at or after
/// `since` (`None` when none did).
fn area_moments(last_fired: &[i64], sensor: SensorSize, c: [f64; 2], radius: f64, since: i64) -> Option<[f64; 3]> {
    let (w, h) = (sensor.width as i64, sensor.height as i64);
    let (x0, x1) = (((c[0] - radius).floor() as i64).max(0), ((c[0] + radius).ceil() as i64).min(w - 1));
    let (y0, y1) = (((c[1] - radius).floor() as i64).max(0), ((c[1] + radius).ceil() as i64).min(h - 1));
    let (mut m, mut n) = ([0.0; 3], 0usize);
    for y in y0..=y1 {
        let dy = y as f64 - c[1];
        for x in x0..=x1 {
            let dx = x as f64 - c[0];
            if dx * dx + dy * dy <= radius * radius && last_fired[(y * w + x) as usize] >= since {
                m[0] += dx * dx;
                m[1] += dy * dy;
                m[2] += dx * dy;
                n += 1;
            }
        }
    }
    (n > 0).then(|| m.map(|v| v / n as f64))
}

/// Axis ratio (minor / major) and major-axis direction of the ellipse with these moments.
fn ellipse_of(m: [f64; 3]) -> (f64, f64) {
    let (a, b, c) = (m[0], m[1], m[2]);
    let mid = (a + b) / 2.0;
    let half = ((a - b) / 2.0).hypot(c);
    let (major, minor) = (mid + half, (mid - half).max(0.0));
    if major <= 0.0 {
        return (1.0, 0.0);
    }
    ((minor / major).sqrt().clamp(0.05, 1.0), 0.5 * (2.0 * c).atan2(a - b))
}

/// The `q` quantile of the events' distances to the centre in the disc's rectified frame.
fn quantile_rectified(e: &EventPacket, disc: &Disc, q: f64) -> Option<f64> {
    let rectify = disc.rectifier();
    // Squared distances: the quantile of the squares is the square of the quantile.
    let mut dist2: Vec<f64> =
        e.x.iter()
            .zip(&e.y)
            .map(|(&x, &y)| {
                let (u, v) = rectify.apply(x as f64, y as f64);
                (u - disc.cx).powi(2) + (v - disc.cy).powi(2)
            })
            .collect();
    let rank = ((dist2.len().checked_sub(1)?) as f64 * q).round() as usize;
    Some(dist2.select_nth_unstable_by(rank, f64::total_cmp).1.sqrt())
}

/// The `q` quantile of the events' distances to `c` (`None` without events).
fn quantile_distance(e: &EventPacket, c: [f64; 2], q: f64) -> Option<f64> {
    quantile_rectified(e, &Disc::circle(c[0], c[1], 0.0), q)
}

impl Kmeans {
    /// Whether the window starting at `start` knows the discs' shapes: without `fit_ellipse`
    /// a circle is all there is to know; with it, a quarter memory must have passed, before
    /// which the blades may not have covered the disc.
    fn shape_settled(&self, start: i64) -> bool {
        !self.p.fit_ellipse || start - self.first_window.unwrap_or(start) >= self.p.shape_memory_us / 4
    }

    /// The disc about centre `c` of a cluster's events: radius the `radius_quantile` of
    /// their distances, and with `fit_ellipse` the ellipse of the recently fired pixels.
    fn fit_disc(&self, c: [f64; 2], members: &EventPacket, sensor: SensorSize, start: i64) -> Option<Disc> {
        let q = self.p.radius_quantile;
        let radius = quantile_distance(members, c, q)?;
        let disc = Disc::circle(c[0], c[1], radius.max(1.0));
        if !self.p.fit_ellipse {
            return Some(disc);
        }
        let since = start + self.p.window_us - self.p.shape_memory_us;
        let Some(avg) = area_moments(&self.last_fired, sensor, c, REFINE_MARGIN * radius, since) else { return Some(disc) };
        let (ratio, angle) = ellipse_of(avg);
        if !self.shape_settled(start) || ratio >= self.p.min_tilt_deg.to_radians().cos() {
            return Some(disc);
        }
        let ellipse = Disc { axis_ratio: ratio, major_angle_rad: angle, ..disc };
        Some(Disc { radius: quantile_rectified(members, &ellipse, q).unwrap_or(radius).max(1.0), ..ellipse })
    }

    /// Clusters the pending window. A `partial` window (the stream's last) keeps the centres
    /// it has: the few events of a cut window cover the discs unevenly and would pull them.
    fn close(&mut self, start: i64, partial: bool, out: &mut Outputs) {
        let (Some(sensor), false) = (self.sensor, self.pending.is_empty()) else { return };
        let mut e = std::mem::take(&mut self.pending);
        let points: Vec<[f32; 2]> = e.x.iter().zip(&e.y).map(|(&x, &y)| [x as f32, y as f32]).collect();
        let k = self.k.unwrap_or(1);
        // Lloyd runs on the events of dense cells (noise cannot capture a centre); every
        // event then joins its nearest centre, unless far beyond that cluster's dense core.
        let mask = eventpro_cer::kmeans::dense_mask(&points, INIT_CELL_PX, INIT_DENSE_FRACTION);
        let dense: Vec<[f32; 2]> = points.iter().zip(&mask).filter(|(_, d)| **d).map(|(p, _)| *p).collect();
        let fit_on = if dense.len() >= k { &dense } else { &points };
        // Lloyd needs the cluster shapes, not every event: an even subset of at most
        // LLOYD_POINTS (the centres are then refined on all members by the disc mean).
        let stride = fit_on.len().div_ceil(LLOYD_POINTS).max(1);
        let strided: Vec<[f32; 2]>;
        let fit_on = if stride > 1 {
            strided = fit_on.iter().step_by(stride).copied().collect();
            &strided
        } else {
            fit_on
        };
        let init = if self.centres.len() == k { self.centres.clone() } else { eventpro_cer::kmeans::farthest_point_init(fit_on, k) };
        let keep_centres = partial && self.centres.len() == k && self.smoothed.len() == k;
        if !keep_centres {
            let mut dense_labels = Vec::new();
            self.centres = eventpro_cer::kmeans::lloyd(fit_on, &init, self.p.max_iter as usize, &mut dense_labels);
        }
        // Squared distances throughout: the median of the squares is the median's square.
        let (labels, dist2) = eventpro_cer::kmeans::assign_nearest(&points, &self.centres);
        let mut dense_dist2 = vec![Vec::new(); self.centres.len()];
        for ((&l, &d), &m) in labels.iter().zip(&dist2).zip(&mask) {
            if m {
                dense_dist2[l as usize].push(d);
            }
        }
        let reach2: Vec<f64> = dense_dist2
            .iter_mut()
            .map(|d| {
                if d.is_empty() {
                    return f64::INFINITY;
                }
                let mid = d.len() / 2;
                (OUTLIER_REACH * d.select_nth_unstable_by(mid, f64::total_cmp).1.sqrt() + INIT_CELL_PX as f64).powi(2)
            })
            .collect();
        let mut sizes = vec![0usize; self.centres.len()];
        for &l in &labels {
            sizes[l as usize] += 1;
        }
        let mut members: Vec<EventPacket> = sizes.iter().map(|&n| EventPacket::with_capacity(n)).collect();
        for (i, (&l, &d)) in labels.iter().zip(&dist2).enumerate() {
            if d <= reach2[l as usize] {
                members[l as usize].push(e.t[i], e.x[i], e.y[i], e.p[i]);
            }
        }
        // A cluster holding almost nothing has lost its rotor (or caught noise): start the
        // next window afresh. Ids may then change, which beats a permanently wrong cluster.
        if !keep_centres && members.iter().any(|m| (m.len() as f64) < LOST_CLUSTER_SHARE * e.len() as f64 / k as f64) {
            self.centres.clear();
            self.smoothed.clear();
            self.discs.clear();
        }
        let q = self.p.radius_quantile;
        if !keep_centres {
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
        }
        self.first_window.get_or_insert(start);
        let w = sensor.width as usize;
        if self.p.fit_ellipse {
            self.last_fired.resize(w * sensor.height as usize, i64::MIN);
            for i in 0..e.len() {
                if let Some(p) = self.last_fired.get_mut(e.y[i] as usize * w + e.x[i] as usize) {
                    *p = e.t[i];
                }
            }
        }
        self.discs.resize(self.smoothed.len(), Disc::default());
        for (j, (c, members)) in self.smoothed.iter().zip(members).enumerate() {
            if members.is_empty() {
                continue;
            }
            if !keep_centres || self.discs[j].radius == 0.0 {
                let Some(disc) = self.fit_disc(*c, &members, sensor, start) else { continue };
                self.discs[j] = disc;
            }
            let disc = self.discs[j];
            let t_end_us = start + self.p.window_us - 1;
            let shape_settled = self.shape_settled(start);
            out.emit(
                0,
                Message::Propeller(Arc::new(PropellerEvents {
                    propeller: j as u32,
                    disc,
                    shape_settled,
                    sensor,
                    events: members,
                    t_end_us,
                })),
            );
        }
        // The next window fills the same buffers (growing them afresh cost reallocations).
        e.clear();
        self.pending = e;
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
        let points: Vec<[f32; 2]> = held.x.iter().zip(&held.y).map(|(&x, &y)| [x as f32, y as f32]).collect();
        let dense = eventpro_cer::kmeans::dense_points(&points, INIT_CELL_PX, INIT_DENSE_FRACTION);
        let choice = eventpro_cer::kmeans::infer_k(&dense, self.p.max_propellers as usize, self.p.min_silhouette, self.seed);
        tracing::info!(k = choice.k, silhouettes = ?choice.silhouettes, "segment.kmeans inferred the number of propellers");
        self.k = Some(choice.k);
        self.ingest(&held, out);
    }
}

impl Operator for Kmeans {
    fn process(&mut self, _port: usize, msg: &Message, out: &mut Outputs) -> Result<(), OpError> {
        let Some(m) = msg.events() else { return Ok(()) };
        self.sensor = Some(m.sensor);
        if self.k.is_none() {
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
        if self.k.is_none() && !self.held.is_empty() {
            self.infer_k(out);
        }
        if let Some(s) = self.window.finish() {
            self.close(s, true, out);
        }
        Ok(())
    }
}
