//! `cmax.rotation`: geometry-instructed event motion compensation (paper section 3.2), the
//! estimator of crate `eventpro-cer` on each batch. Tracks each propeller's speed and uses
//! it (else the batcher's prior) to search near it; the n-blade aliases
//! `omega +- 2 pi / (n T)` of a batch of span T are checked explicitly and the best kept.
//! With `min_span_turns` (ours) each estimate is made over a window of the propeller's recent
//! batches spanning at least that many turns where the stream allows, instead of one batch
//! (`eventpro_cer::turns`).
//! Voting defaults to bilinear, for its sub-pixel sensitivity (docs/decisions.md).

use std::collections::BTreeMap;
use std::sync::Arc;

use eventpro_cer::centre::OrbitTracker;
use eventpro_cer::turns::{Span, TurnWindow};
use eventpro_cer::{CmaxParams, Coords, Direction, GlobalSearch, Nominee, Objective, Voting, WarpImage};
use eventpro_graph::cpu_time::cpu_timed;
use eventpro_graph::events::Disc;
use eventpro_graph::{
    BuildContext, EventBatch, Message, OpError, OpSpec, Operator, OperatorFactory, Outputs, ParamProblem, Params, PortSpec, PortType,
    PrepareContext, Role, SpeedEstimate, SpeedMsg, WarpedImage, check_range, checked, params_schema, prepare,
};
use serde::{Deserialize, Serialize};

mod axis;
use axis::Frame;

/// Port indices, in the order of `SPEC`'s lists.
const OUT_ESTIMATES: usize = 0;
const OUT_IMAGES: usize = 1;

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

/// The axis the events are warped about.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum CentreName {
    /// The segmentation's disc centre: right for the symmetric propellers of the paper.
    #[default]
    Disc,
    /// Fitted from the orbit of the events' centroid over time slices of this and earlier
    /// batches (`eventpro_cer::centre`): for off-centre objects (a marker on a disc, one
    /// blade), whose events' centroid is not the axis; on a symmetric rotor it returns the hub.
    /// Until the centroids cover `fit_min_arc_deg` of their orbit the axis is unknown and the
    /// propeller's batches are held back (no estimate; the run's warnings say how many and
    /// how long; with `min_span_turns` they join the first window).
    /// An orbiting object is warped in the sensor's frame (the segmentation's ellipse is the
    /// object's smear, not a view of the axis) and without the batcher's prior (a speed
    /// about the object's own centre).
    Fit,
    /// Searched: the hub about which the propeller's first `search_span_us` of batches warp
    /// sharpest (`eventpro_cer::centre::search_axis`, a grid within half the disc radius of
    /// the segmentation's centre), then kept. For a hub the events do not centre on: a wheel
    /// or rotor seen in part (cropped, occluded), a segmentation cut. Those first batches are
    /// held and estimated once the hub is found (their latency shows the wait); the sensor's
    /// frame, no batcher prior, as for `fit`.
    Search,
    /// Refined: as `search`, but only within `refine_px` of the segmentation's centre, on
    /// the first four `search_window_us` windows, at the (alias-checked) speed found about
    /// that centre (each candidate a tracked estimate, not a global scan: a thirtieth of
    /// `search`'s cost on the close-up). For a symmetric rotor whose segmentation
    /// centre wanders because the sensor's edge cuts its disc (a close-up), on a rotor that
    /// stays where it is; ours, not the paper's.
    Refine,
}

#[eventpro_params::params]
#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
/// Defaults are the kernel's ([`CmaxParams::default`]) except where said.
pub struct CmaxOpParams {
    #[param(default = CmaxParams::default().objective)]
    pub objective: Objective,
    /// Bilinear, not the kernel's nearest-pixel default (see the module docs). A global
    /// scan's coarse pass, which only nominates peaks, votes nearest whatever this says.
    #[param(default = Voting::Bilinear)]
    pub voting: Voting,
    /// How a search without a prior finds its candidates: `scan` (coarse contrast scans of
    /// the whole range) or `spectral` (the events' angular-temporal spectrum's peaks, the
    /// scans when it shows none; ours). `scan` here: this estimator searches without a prior
    /// mostly about its own axis (`centre: fit` / `search`), where the spectrum misleads, and
    /// otherwise refines what the batcher's search nominated.
    #[param(default = GlobalSearch::Scan)]
    pub global_search: GlobalSearch,
    /// Gaussian blur of the warped image, px (0: none).
    #[serde(default)]
    #[param(range = 0.0..=20.0)]
    pub blur_px: f64,
    /// ε of r_spa.
    #[param(default = CmaxParams::default().epsilon, range = 1e-9..=1e6)]
    pub epsilon: f64,
    /// Search range, RPM: lowest and highest.
    #[param(default = [CmaxParams::default().rpm_min, CmaxParams::default().rpm_max], range = 1.0..=100_000.0)]
    pub rpm_range: [f64; 2],
    /// Spin direction: `auto` (search both), `positive` (clockwise on screen) or `negative`.
    #[serde(default)]
    pub direction: Direction,
    /// Blades per propeller, for the alias check; 1 for a single marker or blade.
    #[param(default = 2, range = 1..=12)]
    pub blades: u32,
    /// `disc` (default), `fit`, `search` or `refine`: see [`CentreName`].
    #[serde(default)]
    pub centre: CentreName,
    /// `centre: fit`: the arc of their orbit the centroids must cover before the axis counts
    /// as known, degrees. A circle through a short arc is poorly placed: on the Prophesee
    /// spinner, 60° puts the axis 3 px off a 105 px orbit (3 % of speed), 120° 0.7 px
    /// (docs/decisions.md). Batches before then are held back (the warnings say how many):
    /// a third of a turn.
    #[param(default = 120.0, range = 10.0..=360.0)]
    pub fit_min_arc_deg: f64,
    /// `centre: fit`: once the centroids cover 270° of their orbit, fit its ellipse (an
    /// oblique view of a circular orbit) and warp where it is a circle again; `false`: a
    /// circle in the sensor's frame always. Ours: in the sensor's frame an oblique orbit's
    /// angle advances unevenly (between `k ω` and `ω / k` for a view of cosine `k`), and
    /// one-blade rotors at 34-39° were 2-14 % off. Fitted ratios above 0.95 are kept circles
    /// (near a frontal view the fitted ratio is mostly noise; docs/decisions.md).
    #[param(default = true)]
    pub fit_ellipse: bool,
    /// `centre: search`: sensor time of batches the hub is searched on, µs, in windows of
    /// `search_window_us` (the centre shows in how much a window turns: a few degrees
    /// leave it loose).
    #[param(default = 200_000, range = 1000..=10_000_000)]
    pub search_span_us: i64,
    #[param(default = 20_000, range = 100..=1_000_000)]
    pub search_window_us: i64,
    /// `centre: refine`: how far from the segmentation's centre the hub is looked for, px.
    #[param(default = 4.0, range = 0.5..=100.0)]
    pub refine_px: f64,
    /// Batches with fewer events are not estimated (0: every batch, as the paper): a scene
    /// at rest still gives a few noise events, and a speed from them is noise.
    #[serde(default)]
    #[param(range = 0..=10_000_000)]
    pub min_events: u32,
    /// Report nothing for batches whose disc shape the segmentation does not know yet
    /// (`shape_settled`: for `segment.kmeans`, at least its first `shape_memory_us / 4`, and
    /// for an oblique disc until its fits agree, `shape_agreement_windows`): on an oblique
    /// view their speed is measured in a circle's frame instead of the ellipse's and comes
    /// out several per cent off, and the tracker then drags that error on
    /// (docs/decisions.md). The cost is that delay before a rotor's first estimate; the
    /// run's warnings state it per propeller.
    #[param(default = true)]
    pub hold_until_shape_known: bool,
    /// Relative half-width of the search around the tracked speed.
    #[param(default = CmaxParams::default().track_window, range = 0.001..=1.0)]
    pub track_window: f64,
    /// The narrower window searched first; `track_window` follows only when the best speed
    /// lies on its edge (at least 0.001, at most `track_window`).
    #[param(default = CmaxParams::default().track_window_min)]
    pub track_window_min: f64,
    /// Brent's tolerance, RPM.
    #[param(default = CmaxParams::default().tol_rpm, range = 1e-6..=100.0)]
    pub tol_rpm: f64,
    /// Around the tracked speed, coarse steps each side of the coarse scan's best refined at
    /// full resolution (a long batch is scanned on bigger cells first, and those can rank the
    /// step next to the true peak's best; the coarse scan has `max_tracked_scan` 8 steps).
    /// `eventpro estimate` with `centre: fit` (its `--blades 1` default) uses 1: on small
    /// oblique one-blade discs, whose fitted axis is a pixel or two off, windows of two turns
    /// then score a side peak above the truth's, which a wider bracket reaches (seed 21 row
    /// 1: 4.16 -> 6.06 %, docs/decisions.md).
    #[param(default = CmaxParams::default().tracked_bracket_steps, range = 1.0..=3.0)]
    pub tracked_bracket_steps: f64,
    /// Emit the warped/unwarped images of every n-th batch per propeller on `images` (0: never).
    #[param(default = 25)]
    pub image_every: u32,
    /// The least sensor time between two estimates of one propeller, µs (0: every
    /// batch, as the paper). A batch ending sooner after the propeller's last estimate is
    /// skipped unmeasured: a tracked estimate costs about 0.5-2.1 ms of CPU on the
    /// 1,500-7,900 sampled events of `eventpro estimate`'s batches (p50 of `just realtime`,
    /// release, the pipeline's threads sharing two cores, 2026-12-23; the close-up's 1.7 ms
    /// became 2.1 with two blades' windows, 2026-12-24; 0.4 ms on 1,500 alone,
    /// `cargo bench --bench cmax`), a rotor's first (with its global scans) 7-34 ms, so a rotor whose
    /// batches last 1.5 ms would ask for most of a core by itself, and this trades estimates
    /// per second for CPU.
    #[serde(default)]
    #[param(range = 0..=1_000_000)]
    pub min_interval_us: i64,
    /// Check each propeller's first estimate before it is emitted (ours, for the cold start;
    /// docs/decisions.md). A first batch estimated about the batcher's prior (its coarse
    /// tracking speed, when earlier batches were held back) is also searched globally (both
    /// directions with `direction: auto`: a prior can have the wrong sign too; the speeds
    /// the batcher's global scan of a held batch nominated, brackets widened to
    /// `track_window_min`, when there was one, else a global scan of its own); the
    /// estimate is then held until the second batch is estimated, its batch searched again
    /// about the second's speed, and whichever speed the first batch's objective prefers is
    /// kept. Both failures were seen on randomized scenes: a global scan settling on a
    /// neighbouring peak (5 blades at 41°: 7.4 % off) and a batcher prior 48 % off that a
    /// ±10 % tracking window never left, or whose sign was wrong (5 blades at 43°, 100 lux:
    /// 64 % off). The cost: the first estimate waits one batch (its
    /// `latency_us` shows it), and one tracked search and at most one global scan, once per
    /// rotor.
    #[param(default = true)]
    pub verify_first: bool,
    /// Estimate each batch together with the propeller's preceding batches, in a window of
    /// at least this many turns at the tracked speed (0: each batch alone, as the paper).
    /// Ours, for objects without rotational symmetry (one blade, a marker): an axis off by
    /// δ px biases a speed measured over part of a turn by about δ / r, with the sign of the
    /// part seen, and over whole turns the bias cancels (`eventpro_cer::turns`). And for two
    /// blades about a disc taken as a circle when it is a slight ellipse, over at least a
    /// blade period (half a turn: `eventpro estimate --blades 2`). A
    /// propeller's first estimate is reported once its window spans that many turns (or
    /// `max_span_us`), or at the stream's end if it never does; the estimate's
    /// `t_start_us` is its window's start. With `centre: fit` a move of the fitted axis by
    /// more than a pixel starts the window again (later estimates are reported as it regrows).
    /// Batches skipped by `min_interval_us` still join the window. `verify_first` checks
    /// the first window against the second, which shares most of its events: the first's
    /// global scan is the check that matters here.
    #[serde(default)]
    #[param(range = 0.0..=100.0)]
    pub min_span_turns: f64,
    /// `min_span_turns`: the longest window, µs (a batch longer than this is estimated
    /// alone); a slower propeller's windows stop short of its turns, and the run's warnings
    /// say so.
    #[param(default = 250_000, range = 1000..=10_000_000)]
    pub max_span_us: i64,
    /// `min_span_turns`: the most events a window is estimated on (an even subset of its
    /// batches' events; 0: all of them).
    #[param(default = 20_000, range = 0..=10_000_000)]
    pub span_events: u32,
    /// `min_span_turns`: thin each window to as many events as its newest batch holds (at
    /// most `span_events`), over the whole window: an estimate costs what a batch alone
    /// would, over a longer span. Ours, for density-sampled batches, whose count already
    /// scales with the disc (`eventpro estimate --blades 2`: docs/decisions.md).
    #[param(default = false)]
    pub span_events_of_newest_batch: bool,
}

pub struct Checked {
    p: CmaxParams,
    blades: u32,
    min_interval_us: i64,
    centre: CentreName,
    fit_min_arc_rad: f64,
    fit_ellipse: bool,
    search_span_us: i64,
    search_window_us: i64,
    refine_px: f64,
    min_events: usize,
    hold_until_shape_known: bool,
    image_every: u32,
    verify_first: bool,
    min_span_turns: f64,
    max_span_us: i64,
    span_events: usize,
    span_events_of_newest_batch: bool,
}

impl Params for CmaxOpParams {
    type Checked = Checked;

    fn check(self, _ctx: &PrepareContext) -> Result<Checked, Vec<ParamProblem>> {
        let mut pr = Vec::new();
        check_range(&mut pr, "rpm_range.1", self.rpm_range[1], self.rpm_range[0], 100_000.0);
        check_range(&mut pr, "track_window_min", self.track_window_min, 0.001, self.track_window);
        let p = CmaxParams {
            objective: self.objective,
            voting: self.voting,
            blur_px: self.blur_px,
            epsilon: self.epsilon,
            rpm_min: self.rpm_range[0],
            rpm_max: self.rpm_range[1],
            direction: self.direction,
            track_window: self.track_window,
            track_window_min: self.track_window_min,
            tol_rpm: self.tol_rpm,
            tracked_bracket_steps: self.tracked_bracket_steps,
            global_search: self.global_search,
            ..CmaxParams::default()
        };
        checked(
            pr,
            Checked {
                p,
                blades: self.blades,
                min_interval_us: self.min_interval_us,
                centre: self.centre,
                fit_min_arc_rad: self.fit_min_arc_deg.to_radians(),
                fit_ellipse: self.fit_ellipse,
                search_span_us: self.search_span_us,
                search_window_us: self.search_window_us,
                refine_px: self.refine_px,
                min_events: self.min_events as usize,
                hold_until_shape_known: self.hold_until_shape_known,
                image_every: self.image_every,
                verify_first: self.verify_first,
                min_span_turns: self.min_span_turns,
                max_span_us: self.max_span_us,
                span_events: self.span_events as usize,
                span_events_of_newest_batch: self.span_events_of_newest_batch,
            },
        )
    }
}

pub struct CmaxRotation {
    c: Checked,
    img: WarpImage,
    propellers: BTreeMap<u32, PropellerState>,
}

/// What the node remembers of one propeller between its batches.
#[derive(Default)]
struct PropellerState {
    /// `centre: fit`: the orbit of the recent batches' centroids, the batches held back while
    /// it did not determine the axis, and the axis (cx, cy) of the last batch.
    orbit: Option<OrbitTracker>,
    held_for_axis: Option<Held>,
    axis: Option<(f64, f64)>,
    /// The batches held back while the disc's shape was unknown.
    held_for_shape: Option<Held>,
    /// `centre: search`: the batches waiting for the hub (`axis` once found).
    searching: Vec<Arc<EventBatch>>,
    /// The last estimate's ω (the next batch's prior) and the end of its batch
    /// (`min_interval_us`).
    tracked_omega: Option<f64>,
    last_estimate_us: Option<i64>,
    /// Batches estimated (`image_every`).
    estimated: u32,
    /// `verify_first`: the first estimate, until the second batch's checks it.
    unverified: Option<Estimated>,
    /// What the batcher's global scan of the propeller's latest batch to carry any
    /// nominated ([`EventBatch::nominees`]), brackets widened to `track_window_min`.
    nominees: Vec<Nominee>,
    /// `min_span_turns`: the recent batches, and the latest estimate while the window is
    /// still shorter (reported if the stream ends first; its CPU counts every estimate
    /// before it).
    window: TurnWindow,
    /// `centre: fit` with `min_span_turns`: the batches held while the axis was unknown
    /// (start, end, events in the sensor's frame about their middle), for the first window.
    awaiting_axis: Vec<(i64, i64, Coords)>,
    unspanned: Option<Estimated>,
    /// Whether the window's batches are in the sensor's frame (an axis of our own) rather
    /// than the disc's rectified frame: a window holds one kind.
    window_own_axis: bool,
    /// `max_span_us` cut a window short of `min_span_turns` (warned once).
    window_capped: bool,
}

/// An estimate not emitted yet, with what its emission and a second search need.
struct Estimated {
    meta: BatchMeta,
    estimate: eventpro_cer::Estimate,
    coords: Coords,
    disc: Disc,
    compute_us: f64,
}

/// What an estimate's row takes from its batch.
#[derive(Clone, Copy)]
struct BatchMeta {
    propeller: u32,
    t_start_us: i64,
    t_end_us: i64,
    ready_at: std::time::Instant,
}

impl BatchMeta {
    fn of(b: &EventBatch) -> BatchMeta {
        BatchMeta { propeller: b.propeller, t_start_us: b.t_start_us, t_end_us: b.t_end_us, ready_at: b.ready_at }
    }
}

/// Batches held back: how many, and the first and last batch end.
#[derive(Clone, Copy)]
struct Held {
    count: u32,
    first_us: i64,
    last_us: i64,
}

impl Held {
    /// Counts `b` into `held`.
    fn note(held: &mut Option<Held>, b: &EventBatch) {
        let h = held.get_or_insert(Held { count: 0, first_us: b.t_end_us, last_us: b.t_end_us });
        (h.count, h.last_us) = (h.count + 1, b.t_end_us);
    }
}

impl OperatorFactory for CmaxRotation {
    type Params = CmaxOpParams;

    fn build(c: Checked, _ctx: &BuildContext) -> Result<Box<dyn Operator>, OpError> {
        Ok(Box::new(CmaxRotation { c, img: WarpImage::default(), propellers: BTreeMap::new() }))
    }
}

impl CmaxRotation {
    /// The batch's estimate (with the n-blade aliases of its span checked), its events and axis.
    fn estimate(&mut self, b: &EventBatch, frame: Frame) -> Option<(eventpro_cer::Estimate, Coords, Disc)> {
        let Frame { coords, disc, own_axis, .. } = frame;
        let batch = coords.batch(&disc);
        // The batcher's prior is a speed about the segmentation's disc centre: about an
        // orbiting object's axis it is no prior, and what its global scans nominated nothing.
        let state = self.propellers.get(&b.propeller);
        let tracked = state.and_then(|s| s.tracked_omega);
        let prior = tracked.or(b.prior_omega.filter(|_| !own_axis));
        let (this_batch, held) = match state {
            _ if own_axis => (&[][..], &[][..]),
            Some(s) => (&b.nominees[..], &s.nominees[..]),
            None => (&b.nominees[..], &[][..]),
        };
        // Without a prior, what the batcher's global scan of this batch nominated is refined
        // on the estimator's events, instead of a second global scan (most of a first
        // estimate's CPU).
        let e = eventpro_cer::cmax::estimate_checking_aliases_from(&batch, &self.c.p, prior, this_batch, self.c.blades, &mut self.img)?;
        // A first estimate about the batcher's prior (its coarse tracking, when the batches
        // before it were held back) is checked against a global scan of both directions
        // (`verify_first`, with `direction: auto`): the prior can be off in speed and in sign.
        // Kept to the estimate's direction (the prior's), a held-out randomized row (5 blades
        // at 43°, 100 lux, +3,973 RPM; the batcher's prior -671 RPM) measured -1,421 RPM.
        // The check refines what the batcher's global scan of an earlier batch (one held back)
        // nominated, when it scanned one, instead of scanning the whole range again.
        let e = if tracked.is_none() && prior.is_some() && self.c.verify_first {
            eventpro_cer::cmax::rechecked_among(&batch, e, held, &self.c.p, self.c.blades, &mut self.img)
        } else {
            e
        };
        Some((e, coords, disc))
    }

    /// Estimates batch `b` (in `frame` when the axis is already placed, else its own) and
    /// emits the estimate, and every `image_every`-th time its images; `fit_us` is the CPU
    /// the frame took.
    fn estimate_and_emit(&mut self, b: &EventBatch, frame: Option<Frame>, fit_us: f64, out: &mut Outputs) {
        let own_axis = frame.as_ref().is_some_and(|f| f.own_axis);
        let state = self.propellers.entry(b.propeller).or_default();
        if !b.nominees.is_empty() {
            // Kept for a later batch's check: the speed may have moved since.
            let widest = self.c.p.track_window_min;
            state.nominees = b.nominees.iter().map(|n| Nominee { bracket: n.bracket.max(widest * n.omega.abs()), ..*n }).collect();
        }
        if self.c.hold_until_shape_known && !b.shape_settled && !own_axis {
            Held::note(&mut state.held_for_shape, b);
            return;
        }
        // Too soon after the last estimate: not estimated (but part of a window of turns).
        let too_soon = state.last_estimate_us.is_some_and(|t| b.t_end_us - t < self.c.min_interval_us);
        if too_soon && self.c.min_span_turns <= 0.0 {
            return;
        }
        let (found, compute_us) = cpu_timed(|| {
            let frame = frame.or_else(|| self.coords(b))?;
            let (frame, span) = self.spanned(b, frame);
            if too_soon {
                return None;
            }
            Some((self.estimate(b, frame.ready())?, span))
        });
        let compute_us = compute_us + fit_us;
        let Some(((estimate, coords, disc), span)) = found else { return };
        let turns_us = self.turns_us(estimate.omega);
        let state = self.propellers.entry(b.propeller).or_default();
        state.tracked_omega = Some(estimate.omega);
        state.last_estimate_us = Some(b.t_end_us);
        let mut meta = BatchMeta::of(b);
        if let Some(s) = span {
            meta.t_start_us = s.t_start_us;
        }
        let mut current = Estimated { meta, estimate, coords, disc, compute_us };
        let can_grow = span.is_some_and(|s| s.duration_us() + (b.t_end_us - b.t_start_us) <= self.c.max_span_us);
        if let Some(s) = span
            && s.duration_us() < turns_us
            && !can_grow
            && !std::mem::replace(&mut state.window_capped, true)
        {
            out.warn(format!(
                "propeller {}: its windows stop at max_span_us ({} ms), {:.2} turns at {:.0} RPM, short of min_span_turns ({})",
                b.propeller,
                self.c.max_span_us as f64 / 1e3,
                s.duration_us() as f64 / turns_us as f64 * self.c.min_span_turns,
                estimate.rpm,
                self.c.min_span_turns
            ));
        }
        if let Some(s) = span
            && state.estimated == 0
            && state.unverified.is_none()
        {
            // A window that can still grow and is short of whole turns only tracks the speed.
            current.compute_us += state.unspanned.take().map_or(0.0, |u| u.compute_us);
            if s.duration_us() < turns_us && can_grow {
                state.unspanned = Some(current);
                return;
            }
        }
        if !self.c.verify_first {
            self.emit(current, out);
            return;
        }
        let state = self.propellers.entry(b.propeller).or_default();
        match state.unverified.take() {
            None if state.estimated == 0 => state.unverified = Some(current),
            None => self.emit(current, out),
            Some(first) => {
                let first = self.verified(first, current.estimate.omega);
                self.emit(first, out);
                self.emit(current, out);
            }
        }
    }

    /// `min_span_turns` turns at speed `omega`, µs.
    fn turns_us(&self, omega: f64) -> i64 {
        let us = self.c.min_span_turns * std::f64::consts::TAU / omega.abs() * 1e6;
        if us.is_finite() { us.min(i64::MAX as f64) as i64 } else { i64::MAX }
    }

    /// `min_span_turns`: batch `b`'s frame gathered with the propeller's preceding batches,
    /// into a window of whole turns at the tracked speed (while none is tracked, as long as
    /// `max_span_us` allows), with its span; else the frame as it is.
    fn spanned(&mut self, b: &EventBatch, frame: Frame) -> (Frame, Option<Span>) {
        if self.c.min_span_turns <= 0.0 {
            return (frame, None);
        }
        let min_span_us = self.propellers.get(&b.propeller).and_then(|s| s.tracked_omega).map_or(i64::MAX, |w| self.turns_us(w));
        let state = self.propellers.entry(b.propeller).or_default();
        let Frame { coords, disc, own_axis, stretch } = frame;
        // `centre: fit`'s batches held until this frame's axis was known start the window.
        let held = std::mem::take(&mut state.awaiting_axis);
        if std::mem::replace(&mut state.window_own_axis, own_axis) != own_axis || !held.is_empty() {
            state.window.clear();
        }
        for (start, end, coords) in held {
            state.window.push(start, end, (start + end) / 2, coords);
        }
        let newest = coords.x.len();
        state.window.push(b.t_start_us, b.t_end_us, (b.t_start_us + b.t_end_us) / 2, coords);
        state.window.trim(min_span_us, self.c.max_span_us);
        let mut gathered = Coords::default();
        // At most `span_events` either way (0 is no limit, so an empty newest batch keeps one).
        let cap = match (self.c.span_events_of_newest_batch, self.c.span_events) {
            (true, 0) => newest.max(1),
            (true, most) => newest.clamp(1, most),
            (false, most) => most,
        };
        let span = state.window.gather(cap, &mut gathered);
        (Frame { coords: gathered, disc, own_axis, stretch }, span)
    }

    /// The first estimate checked against the second batch's speed `omega`.
    fn verified(&mut self, mut first: Estimated, omega: f64) -> Estimated {
        let batch = first.coords.batch(&first.disc);
        let (e, us) =
            cpu_timed(|| eventpro_cer::cmax::rechecked(&batch, first.estimate, Some(omega), &self.c.p, self.c.blades, &mut self.img));
        (first.estimate, first.compute_us) = (e, first.compute_us + us);
        first
    }

    /// Emits an estimate, and every `image_every`-th time its images.
    fn emit(&mut self, done: Estimated, out: &mut Outputs) {
        let Estimated { meta: b, estimate: e, coords, disc, compute_us } = done;
        let batch = coords.batch(&disc);
        let state = self.propellers.entry(b.propeller).or_default();
        state.estimated += 1;
        let seen = state.estimated;
        let estimate = SpeedEstimate {
            propeller: b.propeller,
            t_us: b.t_end_us,
            t_start_us: b.t_start_us,
            rpm: e.rpm,
            direction: e.direction,
            cx: disc.cx,
            cy: disc.cy,
            method: "cmax".into(),
            batch_events: coords.x.len() as u32,
            objective: e.objective,
            latency_us: b.ready_at.elapsed().as_secs_f64() * 1e6,
            compute_us,
        };
        out.emit(OUT_ESTIMATES, Message::Speed(Arc::new(SpeedMsg { estimates: vec![estimate], t_us: b.t_end_us })));
        if self.c.image_every > 0 && (seen - 1).is_multiple_of(self.c.image_every) {
            eventpro_cer::objective(&batch, e.omega, &self.c.p, &mut self.img);
            let (warped, side) = self.img.values();
            let warped = warped.to_vec();
            eventpro_cer::objective(&batch, 0.0, &self.c.p, &mut self.img);
            let unwarped = self.img.values().0.to_vec();
            let image =
                WarpedImage { propeller: b.propeller, t_us: b.t_end_us, rpm: e.rpm, cx: disc.cx, cy: disc.cy, side, warped, unwarped };
            out.emit(OUT_IMAGES, Message::Image(Arc::new(image)));
        }
    }
}

impl Operator for CmaxRotation {
    fn process(&mut self, _port: usize, msg: &Message, out: &mut Outputs) -> Result<(), OpError> {
        let Message::Batch(b) = msg else { return Ok(()) };
        if b.events.len() < self.c.min_events {
            return Ok(());
        }
        // `centre: fit` follows the centroids of every batch, estimated or not: the axis
        // needs them. The disc's frame costs nothing to skip.
        let (fitted, fit_us) = match self.c.centre {
            CentreName::Fit => {
                let (frame, us) = cpu_timed(|| self.coords(b));
                let Some(frame) = frame else { return Ok(()) };
                (Some(frame), us)
            }
            CentreName::Search | CentreName::Refine => return self.process_searching(b, out),
            CentreName::Disc => (None, 0.0),
        };
        self.estimate_and_emit(b, fitted, fit_us, out);
        Ok(())
    }

    fn finish(&mut self, out: &mut Outputs) -> Result<(), OpError> {
        // A stream shorter than `search_span_us`: the hub from what there is.
        let waiting: Vec<u32> =
            self.propellers.iter().filter(|(_, s)| s.axis.is_none() && !s.searching.is_empty()).map(|(k, _)| *k).collect();
        for k in waiting {
            self.search_and_release(k, out);
        }
        // A stream that ended before a propeller's window spanned `min_span_turns`: its
        // longest window's estimate.
        for (propeller, state) in &mut self.propellers {
            if let Some(last) = state.unspanned.take() {
                let turns = last.estimate.omega.abs() * (last.meta.t_end_us - last.meta.t_start_us) as f64 * 1e-6 / std::f64::consts::TAU;
                out.warn(format!(
                    "propeller {propeller}: the stream ended before a window spanned min_span_turns ({}): its one estimate spans {turns:.2} turns",
                    self.c.min_span_turns
                ));
                state.unverified = Some(last);
            }
        }
        // A propeller with a single estimate: nothing to check it against.
        let unverified: Vec<Estimated> = self.propellers.values_mut().filter_map(|s| s.unverified.take()).collect();
        for first in unverified {
            self.emit(first, out);
        }
        let axis_why = if self.c.min_span_turns > 0.0 {
            "the centroids covered fit_min_arc_deg of their orbit (centre: fit); those within max_span_us joined the first window of min_span_turns"
        } else {
            "the centroids covered fit_min_arc_deg of their orbit (centre: fit)"
        };
        for (propeller, state) in &self.propellers {
            for (held, why) in
                [(state.held_for_shape, "the segmentation knew the disc's shape (hold_until_shape_known)"), (state.held_for_axis, axis_why)]
            {
                if let Some(h) = held {
                    out.warn(format!(
                        "propeller {propeller}: {} batches ending {:.1}-{:.1} ms held back until {why}",
                        h.count,
                        h.first_us as f64 / 1e3,
                        h.last_us as f64 / 1e3
                    ));
                }
            }
        }
        Ok(())
    }
}
