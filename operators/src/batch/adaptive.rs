//! `batch.adaptive`: adaptive event feature representation (paper section 3.3).
//!
//! Modes (for ablations): `fixed_time` closes a batch every `batch_us`; `fixed_count` every
//! `batch_events` events; `adaptive` (the paper's 3.3.1) grows a batch bundle by bundle
//! (`bundle_us`): a candidate bundle joins while its consistency rate
//! `λ = |R(bundle) - R(last bundle)| / R(last bundle)` — both warped to the batch start
//! with the current speed — stays below `delta` (δ) and the batch has fewer than
//! `max_bundles` bundles (`steady_max_bundles` while the tracked speed is steady: ours);
//! otherwise the batch closes and the candidate starts the next one. The current speed is
//! the batcher's own tracked CMax estimate (crate `eventpro-cer`, default objective) on each
//! closed batch; before the first estimate a batch takes `max_bundles` bundles, and with
//! `min_rim_travel_px` those (`warm_up_bundles` of them) only warm the tracked speed up: the
//! first batch grows on until its rim has travelled that far. Then density importance
//! sampling (3.3.2) keeps `sample_events` events (0: all; at least
//! `sample_events_per_radius_px` times the disc radius: ours), density counted within
//! `neighbourhood_px` (sensor pixels, not an oblique disc's rectified frame) and
//! `neighbourhood_us`, on an even subset of `presample_factor` times `sample_events` events
//! of a long batch. The batch carries the speed the batcher had before it, as a prior (none
//! for the first: a warm-up speed is too rough to narrow the search; none either for the
//! batch after an oblique disc's shape became known, when the speed was measured about the
//! circle the segmentation showed until then).

use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::Instant;

use eventpro_cer::batching::{SpeedHistory, consistency_rate, rim_travel_px};
use eventpro_cer::{CmaxParams, Coords, GlobalSearch, Nominee, WarpImage};
use eventpro_graph::events::{Disc, EventPacket};
use eventpro_graph::{
    BuildContext, EventBatch, Message, OpError, OpSpec, Operator, OperatorFactory, Outputs, ParamProblem, Params, PortSpec, PortType,
    PrepareContext, Role, check_range, checked, params_schema, prepare,
};
use serde::{Deserialize, Serialize};

/// Port indices, in the order of `SPEC`'s lists.
const OUT_BATCHES: usize = 0;

pub const SPEC: OpSpec = OpSpec {
    name: "batch.adaptive",
    role: Role::Transform,
    doc: "Paper section 3.3: consistency-driven dynamic batch size (or fixed_time / fixed_count for ablations) and \
          density importance sampling of each batch.",
    inputs: &[PortSpec::new("events", PortType::PropellerEvents, "segmented propeller events")],
    outputs: &[PortSpec::new("batches", PortType::EventBatch, "event batches per propeller")],
    params_schema: params_schema::<BatchParams>,
    prepare: prepare::<AdaptiveBatcher>,
};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum BatchMode {
    FixedTime,
    FixedCount,
    Adaptive,
}

#[eventpro_params::params]
#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct BatchParams {
    #[param(default = BatchMode::Adaptive)]
    pub mode: BatchMode,
    /// fixed_time: batch length, µs.
    #[param(default = 3000, range = 50..=1_000_000)]
    pub batch_us: i64,
    /// fixed_count: events per batch.
    #[param(default = 3000, range = 10..=10_000_000)]
    pub batch_events: u32,
    /// adaptive: bundle length (Δt), µs.
    #[param(default = 500, range = 10..=100_000)]
    pub bundle_us: i64,
    /// adaptive: the paper's threshold δ on the consistency rate λ (a huge value never closes
    /// for consistency). `lambda`, its name before, is still read.
    #[serde(alias = "lambda")]
    #[param(default = 0.3, range = 0.0..=1e12)]
    pub delta: f64,
    /// adaptive: most bundles per batch (β).
    #[param(default = 8, range = 1..=1000)]
    pub max_bundles: u32,
    /// adaptive: most bundles per batch while the speed is steady (0: always `max_bundles`):
    /// while the batcher's tracked speed has stayed within `steady_tolerance` over the last
    /// `steady_max_bundles` bundles, batches may grow to that many. Our addition: at a
    /// constant speed a batch whose rim travels five times as far is five times as
    /// precise, while a changing speed smears a long batch (docs/decisions.md).
    #[serde(default)]
    #[param(range = 0..=1000)]
    pub steady_max_bundles: u32,
    /// Relative spread of the tracked speed that still counts as steady.
    #[param(default = 0.005, range = 0.0..=1.0)]
    pub steady_tolerance: f64,
    /// adaptive, with `min_rim_travel_px`: bundles of a propeller's first batch, which only
    /// warm the tracked speed up (0: `max_bundles`). Our addition: a distant rotor's few
    /// events in β bundles give a rough first speed, and a longer warm-up costs only its
    /// delay, where long batches later would smear a speed that changes.
    #[serde(default)]
    #[param(range = 0..=1000)]
    pub warm_up_bundles: u32,
    /// Events kept by density importance sampling (0: keep all).
    #[param(default = 1500)]
    pub sample_events: u32,
    /// Events kept per pixel of disc radius, when that is more than `sample_events` (0: off).
    /// Our addition: a fixed count spreads thin over a large disc, and with low light's
    /// timestamp jitter 1,500 events of a 196 px disc left the objective flat and the speed
    /// lost (docs/decisions.md).
    #[serde(default)]
    #[param(range = 0.0..=1e4)]
    pub sample_events_per_radius_px: f64,
    /// Batches holding more than this many times `sample_events` are first thinned evenly to
    /// that many, and densities counted on those (0: off). Our addition for speed: counting
    /// every event of a long batch cost a sixth of the pipeline's CPU; a uniform subset
    /// estimates the same relative densities.
    #[param(default = 8, range = 0..=1000)]
    pub presample_factor: u32,
    #[param(default = 2.0, range = 0.1..=50.0)]
    pub neighbourhood_px: f64,
    #[param(default = 200, range = 1..=100_000)]
    pub neighbourhood_us: i64,
    /// adaptive: before the consistency test may close a batch, its rim must have travelled
    /// this far at the tracked speed, px (angle times disc radius; 0: off). Our addition:
    /// CMax resolves the angle to a fraction of a pixel at the rim, so a batch's relative
    /// error is about that fraction over the rim travel, whatever the disc size; the λ test
    /// alone closes batches on small (distant) discs long before that is small.
    #[serde(default)]
    #[param(range = 0.0..=1e5)]
    pub min_rim_travel_px: f64,
    /// Events (an evenly strided subset of the kept ones) the batcher's own tracking
    /// estimate uses: it only steers the consistency test, so it may be coarser than the
    /// speed estimator downstream (0: all kept events).
    #[param(default = 400)]
    pub tracking_events: u32,
    /// Speed range of the batcher's own tracking, RPM: lowest and highest.
    #[param(default = [CmaxParams::default().rpm_min, CmaxParams::default().rpm_max], range = 1.0..=100_000.0)]
    pub rpm_range: [f64; 2],
    /// How the tracking's searches without a prior (a rotor's warm-up and first batch) find
    /// their candidates: `spectral` (ours: the peaks of the events' angular-temporal
    /// spectrum about the disc's centre, each refined by a contrast scan of its main lobe;
    /// the coarse scans when the spectrum shows no clear peak) or `scan` (coarse contrast
    /// scans of the whole range). What they nominate is what `cmax.rotation` refines for
    /// its first estimate. On randomized scenes the spectrum's first peak held the true
    /// speed where the scans' best missed it, at a fraction of their cost (docs/decisions.md,
    /// session 28).
    #[param(default = GlobalSearch::Spectral)]
    pub global_search: GlobalSearch,
}

impl Params for BatchParams {
    type Checked = BatchParams;

    fn check(self, _ctx: &PrepareContext) -> Result<Self, Vec<ParamProblem>> {
        let mut pr = Vec::new();
        if self.tracking_events != 0 && self.tracking_events < 50 {
            pr.push(ParamProblem::field("tracking_events", format!("{}: expected 0 (all) or at least 50", self.tracking_events)));
        }
        if self.sample_events != 0 && self.sample_events < 50 {
            pr.push(ParamProblem::field("sample_events", format!("{}: expected 0 (off) or at least 50", self.sample_events)));
        }
        check_range(&mut pr, "rpm_range.1", self.rpm_range[1], self.rpm_range[0], 100_000.0);
        checked(pr, self)
    }
}

/// One propeller's open batch.
#[derive(Default)]
struct Track {
    disc: Disc,
    shape_settled: bool,
    events: EventPacket,
    /// Start of the open batch.
    start: Option<i64>,
    /// Adaptive: bundles accepted into the open batch; the next one is filling.
    complete: u32,
    omega: Option<f64>,
    /// `omega` comes from the warm-up bundles only: too short a span to trust as a prior.
    warm_up_only: bool,
    /// The disc's shape became known as an ellipse ([`far_from_circle`]) after `omega` was
    /// measured about the circle shown until then: a speed warped in that frame is no prior,
    /// once (a 5-blade rotor at 43° tracked -671 RPM for +3,973 from its circle's first batch
    /// on). Not at every change between circle and ellipse, nor for slight tilts, whose
    /// tracking finds the speed (docs/decisions.md, session 18).
    reframed: bool,
    /// Whether the disc has been seen as a known ellipse that far from a circle, or the speed
    /// measured about one.
    ellipse_known: bool,
    /// The last candidate's score: the reference bundle of the next consistency test.
    scored: Option<BundleScore>,
    /// Tracked speeds at the ends of recent batches (`steady_max_bundles`) and whether
    /// they are steady.
    speeds: SpeedHistory,
}

/// R of one bundle, and what it was computed for.
#[derive(Clone, Copy)]
struct BundleScore {
    batch_start_us: i64,
    bundle_start_us: i64,
    omega: f64,
    r: f64,
}

pub struct AdaptiveBatcher {
    p: BatchParams,
    seed: u64,
    tracks: BTreeMap<u32, Track>,
    img: WarpImage,
    /// Scratch for the bundles' consistency scores.
    coords: Coords,
    cmax: CmaxParams,
}

impl OperatorFactory for AdaptiveBatcher {
    type Params = BatchParams;

    fn build(p: BatchParams, ctx: &BuildContext) -> Result<Box<dyn Operator>, OpError> {
        let cmax = CmaxParams {
            rpm_min: p.rpm_range[0],
            rpm_max: p.rpm_range[1],
            tol_rpm: 0.5,
            global_search: p.global_search,
            ..CmaxParams::default()
        };
        Ok(Box::new(AdaptiveBatcher {
            p,
            seed: ctx.seed,
            tracks: BTreeMap::new(),
            img: WarpImage::default(),
            coords: Coords::default(),
            cmax,
        }))
    }
}

/// `R` of the track's events `range` warped to `t_ref` at `omega`.
fn score(
    range: std::ops::Range<usize>,
    t_ref: i64,
    tr: &Track,
    omega: f64,
    p: &CmaxParams,
    img: &mut WarpImage,
    coords: &mut Coords,
) -> f64 {
    coords.fill(&tr.events, range, t_ref, &tr.disc, false);
    eventpro_cer::objective(&coords.batch(&tr.disc), omega, p, img)
}

/// Whether `disc` is oblique enough that its speed measured about a circle lies beyond the
/// tracking window: about the circle, a disc of axis ratio k turns at between k and 1/k
/// times its speed as seen.
fn far_from_circle(disc: &Disc, cmax: &CmaxParams) -> bool {
    disc.axis_ratio * (1.0 + cmax.track_window) < 1.0
}

/// The batcher's own speed estimate on `c` (an evenly strided subset of `tracking_events`
/// of it), searched near `prior` when there is one; what a global scan nominated is left
/// in `nominees`.
fn track_speed(
    mut c: Coords,
    disc: &Disc,
    prior: Option<f64>,
    tracking_events: u32,
    cmax: &CmaxParams,
    img: &mut WarpImage,
    nominees: &mut Vec<Nominee>,
) -> Option<f64> {
    c.keep_every(c.x.len().div_ceil(tracking_events.max(1) as usize));
    eventpro_cer::cmax::estimate_nominating(&c.batch(disc), cmax, prior, img, nominees).map(|e| e.omega)
}

impl AdaptiveBatcher {
    /// Closes the open batch of `id` over `events[..end]` (ending at `t_end`); the rest of the
    /// events stay for a batch starting at `next_start`.
    fn close(&mut self, id: u32, end: usize, t_end: i64, next_start: Option<i64>, out: &mut Outputs) {
        let Some(tr) = self.tracks.get_mut(&id) else { return };
        let Some(start) = tr.start else { return };
        let end = end.min(tr.events.len());
        let bundles = tr.complete.max(1);
        tr.start = next_start;
        tr.complete = 0;
        if end == 0 {
            return;
        }
        // The batch leaves as a sample or a copy; the track's buffer keeps its capacity for
        // the next batch (growing a fresh one cost reallocations and page faults).
        let events = &tr.events;
        let kept = if self.p.sample_events > 0 {
            let per_radius = (self.p.sample_events_per_radius_px * tr.disc.radius) as usize;
            let (sample, factor) = ((self.p.sample_events as usize).max(per_radius), self.p.presample_factor as usize);
            let stride = if factor > 0 { end.div_ceil(factor * sample).max(1) } else { 1 };
            let thinned = (stride > 1).then(|| EventPacket {
                t: events.t[..end].iter().step_by(stride).copied().collect(),
                x: events.x[..end].iter().step_by(stride).copied().collect(),
                y: events.y[..end].iter().step_by(stride).copied().collect(),
                p: events.p[..end].iter().step_by(stride).copied().collect(),
            });
            let (from, n) = match &thinned {
                Some(t) => (t, t.len()),
                None => (events, end),
            };
            // Densities in sensor pixels, where the events were counted (not the rectified frame).
            let idx = eventpro_cer::sample::density_sample(
                &from.x[..n],
                &from.y[..n],
                &from.t[..n],
                self.p.neighbourhood_px as f32,
                self.p.neighbourhood_us,
                sample,
                self.seed ^ (start as u64).wrapping_mul(0x9e37_79b9) ^ id as u64,
            );
            let mut k = EventPacket::with_capacity(idx.len());
            for i in idx {
                k.push(from.t[i], from.x[i], from.y[i], from.p[i]);
            }
            k
        } else {
            let mut all = EventPacket::with_capacity(end);
            all.extend_from_range(events, 0..end);
            all
        };
        tr.events.remove_front(end);
        // A warm-up speed from one short span can sit on a false peak (1 in 6 rotors at 30 m);
        // the first full batch is searched over the whole range instead.
        if std::mem::take(&mut tr.reframed) {
            // No prior, and should the search fail no speed from about the circle stays.
            tr.omega = None;
        }
        let prior = tr.omega.filter(|_| !tr.warm_up_only);
        tr.warm_up_only = false;
        let mut nominees = Vec::new();
        if self.p.mode == BatchMode::Adaptive {
            // Update the speed the next consistency checks warp with.
            let c = Coords::from_packet(&kept, 0..kept.len(), (start + t_end) / 2, &tr.disc, false);
            if let Some(w) = track_speed(c, &tr.disc, prior, self.p.tracking_events, &self.cmax, &mut self.img, &mut nominees) {
                tr.omega = Some(w);
                // Measured about an ellipse already: the shape's settling says nothing new.
                tr.ellipse_known |= far_from_circle(&tr.disc, &self.cmax);
                if self.p.steady_max_bundles > 0 {
                    tr.speeds.note(t_end, w, self.p.steady_max_bundles as i64 * self.p.bundle_us, self.p.steady_tolerance);
                }
            }
        }
        let batch = EventBatch {
            propeller: id,
            disc: tr.disc,
            shape_settled: tr.shape_settled,
            events: kept,
            t_start_us: start,
            t_end_us: t_end,
            events_total: end as u32,
            bundles,
            prior_omega: prior,
            nominees,
            ready_at: Instant::now(),
        };
        out.emit(OUT_BATCHES, Message::Batch(Arc::new(batch)));
    }

    /// Adaptive mode: the bundle filling in track `id` completed before `t`; accept it or close.
    fn bundle_complete(&mut self, id: u32, out: &mut Outputs) {
        let (d, delta) = (self.p.bundle_us, self.p.delta);
        let Some(tr) = self.tracks.get(&id) else { return };
        let beta = if tr.speeds.is_steady() { self.p.steady_max_bundles.max(self.p.max_bundles) } else { self.p.max_bundles };
        let Some(start) = tr.start else { return };
        let cand_start = start + tr.complete as i64 * d;
        let cand_end = cand_start + d;
        let k0 = tr.events.t.partition_point(|&x| x < cand_start - d);
        let k1 = tr.events.t.partition_point(|&x| x < cand_start);
        let k2 = tr.events.t.partition_point(|&x| x < cand_end);
        let travel = |t: i64| rim_travel_px(tr.omega, t - start, tr.disc.radius);
        let too_short = travel(cand_start) < self.p.min_rim_travel_px;
        // The cap β yields to the rim-travel minimum once a speed is known (the tracked speed
        // stays above rpm_range.0, so the wait is bounded).
        let may_cap = tr.omega.is_none() || travel(cand_end) >= self.p.min_rim_travel_px;
        let consistent = match (tr.complete, tr.omega) {
            (0, _) | (_, None) => true,
            _ if too_short => true,
            _ if k1 == k2 || k0 == k1 => true,
            (_, Some(w)) => {
                let rk = match tr.scored {
                    Some(s) if s.batch_start_us == start && s.bundle_start_us == cand_start - d && s.omega.to_bits() == w.to_bits() => s.r,
                    _ => score(k0..k1, start, tr, w, &self.cmax, &mut self.img, &mut self.coords),
                };
                let rm = score(k1..k2, start, tr, w, &self.cmax, &mut self.img, &mut self.coords);
                self.tracks.entry(id).or_default().scored =
                    Some(BundleScore { batch_start_us: start, bundle_start_us: cand_start, omega: w, r: rm });
                consistency_rate(rk, rm).is_some_and(|lambda| lambda < delta)
            }
        };
        if consistent {
            let tr = self.tracks.entry(id).or_default();
            tr.complete += 1;
            let warm_up = if self.p.warm_up_bundles > 0 { self.p.warm_up_bundles } else { self.p.max_bundles };
            if tr.omega.is_none() && self.p.min_rim_travel_px > 0.0 {
                if tr.complete < warm_up {
                    return;
                }
                // Warm-up: the first `warm_up` bundles only give the tracked speed; the batch
                // grows on until its rim travel is reached, so the first estimate is as fine as
                // the rest.
                let c = Coords::from_packet(&tr.events, 0..k2, (start + cand_end) / 2, &tr.disc, false);
                let w = track_speed(c, &tr.disc, None, self.p.tracking_events, &self.cmax, &mut self.img, &mut Vec::new());
                tr.omega = w;
                tr.warm_up_only = w.is_some();
                if w.is_none() || rim_travel_px(w, cand_end - start, tr.disc.radius) >= self.p.min_rim_travel_px {
                    self.close(id, k2, cand_end, Some(cand_end), out);
                }
            } else if tr.complete >= beta && may_cap {
                self.close(id, k2, cand_end, Some(cand_end), out);
            }
        } else {
            // The candidate starts the next batch, as its first (accepted) bundle.
            self.close(id, k1, cand_start, Some(cand_start), out);
            if let Some(tr) = self.tracks.get_mut(&id) {
                tr.complete = 1;
            }
        }
    }
}

impl BatchParams {
    fn bundle_start(&self, t: i64) -> i64 {
        let len = if self.mode == BatchMode::FixedTime { self.batch_us } else { self.bundle_us };
        t.div_euclid(len) * len
    }
}

impl Operator for AdaptiveBatcher {
    fn process(&mut self, _port: usize, msg: &Message, out: &mut Outputs) -> Result<(), OpError> {
        let Message::Propeller(m) = msg else { return Ok(()) };
        let id = m.propeller;
        {
            let tr = self.tracks.entry(id).or_default();
            if m.shape_settled && far_from_circle(&m.disc, &self.cmax) && !tr.ellipse_known {
                tr.ellipse_known = true;
                tr.reframed = tr.omega.is_some();
            }
            (tr.disc, tr.shape_settled) = (m.disc, m.shape_settled);
        }
        let mut i = 0;
        while i < m.events.len() {
            let t = m.events.t[i];
            loop {
                let tr = self.tracks.entry(id).or_default();
                let start = *tr.start.get_or_insert_with(|| self.p.bundle_start(t));
                let n = tr.events.len();
                match self.p.mode {
                    BatchMode::FixedTime if t >= start + self.p.batch_us => {
                        let end = start + self.p.batch_us;
                        self.close(id, n, end, Some(self.p.bundle_start(t)), out);
                    }
                    BatchMode::FixedCount if n >= self.p.batch_events as usize => {
                        let t_end = tr.events.last_t().unwrap_or(t);
                        self.close(id, n, t_end, Some(t), out);
                    }
                    BatchMode::Adaptive if t >= start + (tr.complete as i64 + 1) * self.p.bundle_us => self.bundle_complete(id, out),
                    _ => break,
                }
            }
            // Every event before the open batch's next boundary joins it without a check.
            let tr = self.tracks.entry(id).or_default();
            let start = tr.start.unwrap_or(t);
            let rest = &m.events.t[i..];
            let run = match self.p.mode {
                BatchMode::FixedTime => rest.partition_point(|&x| x < start + self.p.batch_us),
                BatchMode::Adaptive => rest.partition_point(|&x| x < start + (tr.complete as i64 + 1) * self.p.bundle_us),
                BatchMode::FixedCount => (self.p.batch_events as usize - tr.events.len()).min(rest.len()),
            };
            let end = i + run.max(1);
            tr.events.extend_from_range(&m.events, i..end);
            i = end;
        }
        Ok(())
    }

    /// The stream's last, partial batch is emitted only when it is at least half a nominal
    /// batch (fixed_time: half of `batch_us`; fixed_count: half of `batch_events`; adaptive:
    /// one complete bundle and `min_rim_travel_px`): a sliver at the end would only add a poor estimate.
    fn finish(&mut self, out: &mut Outputs) -> Result<(), OpError> {
        let ids: Vec<u32> = self.tracks.keys().copied().collect();
        for id in ids {
            let Some(tr) = self.tracks.get(&id) else { continue };
            let (n, t_end) = (tr.events.len(), tr.events.last_t().unwrap_or(0));
            let span = tr.start.map_or(0, |s| t_end - s);
            let enough = match self.p.mode {
                BatchMode::FixedTime => 2 * span >= self.p.batch_us,
                BatchMode::FixedCount => 2 * n >= self.p.batch_events as usize,
                BatchMode::Adaptive => {
                    tr.complete >= 1
                        && span >= self.p.bundle_us
                        && rim_travel_px(tr.omega, span, tr.disc.radius) >= self.p.min_rim_travel_px
                }
            };
            if enough {
                self.close(id, n, t_end, None, out);
            }
        }
        Ok(())
    }
}
