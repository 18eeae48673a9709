//! Spatial distribution-informed propeller segmentation (paper section 3.1.2), one window at
//! a time: the kernel of `segment.kmeans` (whose doc comment states the method and our
//! additions). [`Segmenter::segment`] takes a window's events and returns each propeller's
//! events with its disc; the state carried between windows (centres, smoothed centres,
//! discs, the pixels' firing memory) lives in the segmenter.

use eventpro_events::{Disc, EventPacket, SensorSize};

use crate::compact::compact;
use crate::disc_fit::{EllipseShape, FiringMemory, quantile_distance, quantile_of_squares, quantile_radius};
use crate::kmeans::{self, DenseGrid};

/// Grid cell (`2^DENSE_CELL_SHIFT` px) and density share that gate the first window's
/// farthest-point start and the events Lloyd runs on ([`DenseGrid::mask`]).
pub const DENSE_CELL_SHIFT: u32 = 3;
pub const DENSE_CELL_PX: f64 = (1u32 << DENSE_CELL_SHIFT) as f64;
pub const DENSE_FRACTION: f64 = 0.2;
/// Events farther from their centre than this multiple of the dense members' median
/// distance (plus one grid cell) are noise, not rotor (a filled disc's median is 0.71 R).
const OUTLIER_REACH: f64 = 2.0;
/// Most (dense) events a window's Lloyd iterations run on.
const LLOYD_POINTS: usize = 4096;
/// A cluster with less than this share of an even split of the window's events is lost.
const LOST_CLUSTER_SHARE: f64 = 0.05;
/// The refining disc is this much wider than the quantile radius: cut at the rim, a
/// window's few blade sectors make the mean wander by pixels; a margin keeps the whole disc.
const REFINE_MARGIN: f64 = 1.25;
/// Weight of the past in a disc's smoothed rim change ([`RimSteadiness`]): about ten windows.
const RIM_SMOOTHING: f64 = 0.9;

/// The segmenter's settings (`segment.kmeans` declares their defaults and ranges).
#[derive(Clone, Copy, Debug)]
pub struct SegmenterParams {
    pub window_us: i64,
    pub max_iter: usize,
    pub centre_smoothing: f64,
    pub radius_quantile: f64,
    pub centre_refine_iters: usize,
    pub fit_ellipse: bool,
    pub shape_memory_us: i64,
    pub min_tilt_deg: f64,
    pub shape_noise_px: f64,
    pub max_rim_change: f64,
    pub shape_agreement_windows: u32,
    pub shape_refit_windows: u32,
}

/// One propeller's events of a window.
#[derive(Clone, Debug)]
pub struct Segment {
    pub propeller: u32,
    pub disc: Disc,
    /// Whether the disc's shape is known yet: a circle from its first fit after a quarter
    /// shape memory, an ellipse once its fits agree (or the memory is full).
    pub shape_settled: bool,
    pub events: EventPacket,
}

/// k-means segmentation carried from window to window.
#[derive(Clone, Debug)]
pub struct Segmenter {
    p: SegmenterParams,
    k: usize,
    centres: Vec<[f64; 2]>,
    smoothed: Vec<[f64; 2]>,
    /// Per cluster: the disc last fitted (kept through a partial window).
    discs: Vec<Disc>,
    /// Per cluster: what is known of its disc's shape.
    shapes: Vec<ShapeTrack>,
    memory: FiringMemory,
    first_window: Option<i64>,
    scratch: Scratch,
}

/// Per-event buffers a window fills, kept so that windows allocate nothing but their output.
#[derive(Clone, Debug, Default)]
struct Scratch {
    grid: DenseGrid,
    dense: Vec<bool>,
    labels: Vec<u32>,
    dist2: Vec<f64>,
    /// Per cluster: its dense members' squared distances (as ordered bits).
    dense_dist2: Vec<Vec<u64>>,
    /// Per cluster: its kept events' indices, and their squared distances to its centre
    /// (as ordered bits: the refining radius is their quantile).
    members: Vec<Vec<u32>>,
    member_dist2: Vec<Vec<u64>>,
    /// Squared distances a quantile is selected from.
    keys: Vec<u64>,
}

impl Segmenter {
    pub fn new(p: SegmenterParams, k: usize) -> Segmenter {
        Segmenter {
            p,
            k: k.max(1),
            centres: Vec::new(),
            smoothed: Vec::new(),
            discs: Vec::new(),
            shapes: Vec::new(),
            memory: FiringMemory::default(),
            first_window: None,
            scratch: Scratch::default(),
        }
    }

    /// How long the window starting at `start` comes after the first, µs.
    fn elapsed(&self, start: i64) -> i64 {
        start - self.first_window.unwrap_or(start)
    }

    /// Segments the window of events starting at `start`. A `partial` window (the stream's
    /// last) keeps the centres it has: the few events of a cut window cover the discs
    /// unevenly and would pull them.
    pub fn segment(&mut self, e: &EventPacket, sensor: SensorSize, start: i64, partial: bool) -> Vec<Segment> {
        if e.is_empty() {
            return Vec::new();
        }
        let scratch = &mut self.scratch;
        scratch.grid.mask(&e.x, &e.y, DENSE_CELL_SHIFT, DENSE_FRACTION, &mut scratch.dense);
        let keep_centres = partial && self.centres.len() == self.k && self.smoothed.len() == self.k;
        if !keep_centres {
            self.centres = self.lloyd(e);
        }
        let members = self.assign(e);
        if !keep_centres {
            self.forget_lost_clusters(&members, e.len());
            self.refine_and_smooth(&members);
        }
        self.first_window.get_or_insert(start);
        if self.p.fit_ellipse {
            self.memory.record(e, sensor);
        }
        self.discs.resize(self.smoothed.len(), Disc::default());
        self.shapes.resize(self.smoothed.len(), ShapeTrack::default());
        let mut segments = Vec::new();
        for (j, events) in members.into_iter().enumerate() {
            let Some(&c) = self.smoothed.get(j) else { break };
            if events.is_empty() {
                continue;
            }
            if !keep_centres || self.discs[j].radius == 0.0 {
                let Some(disc) = self.fit_disc(j, c, &events, start) else { continue };
                self.discs[j] = disc;
            }
            let shape_settled = self.shapes[j].settled;
            segments.push(Segment { propeller: j as u32, disc: self.discs[j], shape_settled, events });
        }
        segments
    }

    /// Lloyd's centres, warm-started from the last window's, on the events of dense cells
    /// (noise cannot capture a centre), at most [`LLOYD_POINTS`] of them evenly strided:
    /// Lloyd needs the clusters' shapes, not every event.
    fn lloyd(&self, e: &EventPacket) -> Vec<[f64; 2]> {
        let dense = &self.scratch.dense;
        let dense_events = dense.iter().filter(|d| **d).count();
        let only_dense = dense_events >= self.k;
        let fit_on = if only_dense { dense_events } else { e.len() };
        let stride = fit_on.div_ceil(LLOYD_POINTS).max(1);
        let (mut xs, mut ys) = (Vec::with_capacity(fit_on.div_ceil(stride)), Vec::with_capacity(fit_on.div_ceil(stride)));
        // Every `stride`-th event, counted down (a remainder per event was a division).
        let mut until_next = 0usize;
        for ((&x, &y), &is_dense) in e.x.iter().zip(&e.y).zip(dense) {
            if only_dense && !is_dense {
                continue;
            }
            if until_next == 0 {
                xs.push(x);
                ys.push(y);
                until_next = stride;
            }
            until_next -= 1;
        }
        let init = if self.centres.len() == self.k {
            self.centres.clone()
        } else {
            let points: Vec<[f32; 2]> = xs.iter().zip(&ys).map(|(&x, &y)| [x as f32, y as f32]).collect();
            kmeans::farthest_point_init(&points, self.k)
        };
        let mut labels = Vec::new();
        kmeans::lloyd(&xs, &ys, &init, self.p.max_iter, &mut labels)
    }

    /// Each centre's members: every event joins its nearest centre, unless it lies beyond
    /// that cluster's reach ([`OUTLIER_REACH`] times its dense members' median distance,
    /// plus a grid cell).
    fn assign(&mut self, e: &EventPacket) -> Vec<EventPacket> {
        let k = self.centres.len();
        let s = &mut self.scratch;
        kmeans::assign_nearest(&e.x, &e.y, &self.centres, &mut s.labels, &mut s.dist2);
        // Squared distances throughout: the median of the squares is the median's square,
        // and non-negative floats order as their bits do.
        s.dense_dist2.resize_with(k, Vec::new);
        s.dense_dist2.iter_mut().for_each(Vec::clear);
        if k == 1 {
            // One cluster (a single rotor, `eventpro estimate`'s default): no label to look
            // up, and a branch-free compaction in place of a push per event.
            compact(&mut s.dense_dist2[0], s.dist2.len(), |i| (s.dense[i], s.dist2[i].to_bits()));
        } else {
            for ((&l, &d), &is_dense) in s.labels.iter().zip(&s.dist2).zip(&s.dense) {
                if is_dense {
                    s.dense_dist2[l as usize].push(d.to_bits());
                }
            }
        }
        let reach2: Vec<f64> = s.dense_dist2[..k]
            .iter_mut()
            .map(|d| {
                if d.is_empty() {
                    return f64::INFINITY;
                }
                let mid = d.len() / 2;
                let median = f64::from_bits(*d.select_nth_unstable(mid).1).sqrt();
                (OUTLIER_REACH * median + DENSE_CELL_PX).powi(2)
            })
            .collect();
        // Each cluster's kept events by index (and their distances, gathered after), then
        // their columns gathered.
        s.members.resize_with(k, Vec::new);
        s.members.iter_mut().for_each(Vec::clear);
        if k == 1 {
            let reach2 = reach2[0];
            compact(&mut s.members[0], s.dist2.len(), |i| (s.dist2[i] <= reach2, i as u32));
        } else {
            for (i, (&l, &d)) in s.labels.iter().zip(&s.dist2).enumerate() {
                if d <= reach2[l as usize] {
                    s.members[l as usize].push(i as u32);
                }
            }
        }
        s.member_dist2.resize_with(k, Vec::new);
        for (d, idx) in s.member_dist2.iter_mut().zip(&s.members) {
            d.clear();
            d.extend(idx.iter().map(|&i| s.dist2[i as usize].to_bits()));
        }
        s.members[..k].iter().map(|idx| e.gather(idx)).collect()
    }

    /// A cluster holding almost nothing has lost its rotor (or caught noise): the next
    /// window starts afresh. Ids may then change, which beats a permanently wrong cluster.
    fn forget_lost_clusters(&mut self, members: &[EventPacket], events: usize) {
        if members.iter().any(|m| (m.len() as f64) < LOST_CLUSTER_SHARE * events as f64 / self.k as f64) {
            self.centres.clear();
            self.smoothed.clear();
            self.discs.clear();
            self.shapes.clear();
        }
    }

    /// Each centre moved to the mean of its members within the refining disc, then smoothed
    /// exponentially over windows.
    fn refine_and_smooth(&mut self, members: &[EventPacket]) {
        let q = self.p.radius_quantile;
        // The members' distances to these centres are the ones `assign` measured.
        let refined: Vec<[f64; 2]> = self
            .centres
            .iter()
            .zip(members)
            .zip(&mut self.scratch.member_dist2)
            .map(|((&c, m), dist2)| match quantile_of_squares(dist2, q) {
                Some(r) => kmeans::disc_mean(&m.x, &m.y, c, REFINE_MARGIN * r, self.p.centre_refine_iters),
                None => c,
            })
            .collect();
        if self.smoothed.len() != refined.len() {
            self.smoothed = refined;
            return;
        }
        let a = self.p.centre_smoothing;
        for (s, c) in self.smoothed.iter_mut().zip(&refined) {
            *s = [a * s[0] + (1.0 - a) * c[0], a * s[1] + (1.0 - a) * c[1]];
        }
    }

    /// The disc about centre `c` of cluster `j`'s events: radius the `radius_quantile` of
    /// their distances, and with `fit_ellipse` the ellipse of the recently fired pixels
    /// (a circle until a quarter memory has passed, before which the blades may not have
    /// covered the disc, or when [`SegmenterParams::judge`] does not take the view as
    /// oblique). Also settles the cluster's shape ([`ShapeTrack::settled`]).
    fn fit_disc(&mut self, j: usize, c: [f64; 2], members: &EventPacket, start: i64) -> Option<Disc> {
        let q = self.p.radius_quantile;
        let elapsed = self.elapsed(start);
        let keys = &mut self.scratch.keys;
        let radius = quantile_distance(members, c, q, keys)?;
        let track = &mut self.shapes[j];
        let disc = Disc::circle(c[0], c[1], radius.max(1.0));
        if !self.p.fit_ellipse {
            track.settled = true;
            return Some(disc);
        }
        let rim_steady = track.rim.observe(radius) <= self.p.max_rim_change;
        let since = start + self.p.window_us - self.p.shape_memory_us;
        let widest = track.reach.observe(start, radius, since);
        if elapsed < self.p.shape_memory_us / 4 {
            return Some(disc);
        }
        // The memory holds every pixel the blades fired over `shape_memory_us` from the
        // window in which the first one is `shape_memory_us` old. From then on a settled
        // shape, on a steady rim and whose last fit agreed with the one before, is fitted
        // every `shape_refit_windows` windows.
        let memory_full = elapsed + self.p.window_us >= self.p.shape_memory_us;
        let steady = memory_full && track.settled && rim_steady && track.agreeing > 0;
        if steady
            && track.since_fit + 1 < self.p.shape_refit_windows
            && let Some(shape) = track.last_shape
        {
            track.since_fit += 1;
            return Some(if track.ellipse { ellipse_disc(disc, shape, members, q, keys) } else { disc });
        }
        track.since_fit = 0;
        let reach = if track.ellipse { widest } else { radius };
        let Some(moments) = self.memory.area_moments(c, REFINE_MARGIN * reach, since) else {
            (track.settled, track.ellipse) = (true, false);
            return Some(disc);
        };
        let shape = EllipseShape::of_moments(moments);
        let noise = self.p.noise_tilt(radius);
        let agreeing = track.agree(shape, noise);
        let confirmed = memory_full || agreeing >= self.p.shape_agreement_windows;
        let verdict = self.p.judge(shape, noise, rim_steady, confirmed);
        track.settled |= match verdict {
            Verdict::Circle => true,
            Verdict::Ellipse => confirmed,
            Verdict::Pending => false,
        };
        track.ellipse = verdict == Verdict::Ellipse;
        Some(if verdict == Verdict::Ellipse { ellipse_disc(disc, shape, members, q, keys) } else { disc })
    }
}

/// `disc` (a circle) given `shape`'s axis ratio and direction, its radius the `q` quantile of
/// the members' distances in the ellipse's rectified frame (the circle's without members).
fn ellipse_disc(disc: Disc, shape: EllipseShape, members: &EventPacket, q: f64, keys: &mut Vec<u64>) -> Disc {
    let ellipse = Disc { axis_ratio: shape.axis_ratio, major_angle_rad: shape.major_angle_rad, ..disc };
    Disc { radius: quantile_radius(members, &ellipse, q, keys).unwrap_or(disc.radius).max(1.0), ..ellipse }
}

/// What a window's fit says of a disc's shape.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Verdict {
    Circle,
    Ellipse,
    /// A slight tilt (below `min_tilt_deg`) not yet confirmed: a circle until then, and not
    /// yet known.
    Pending,
}

impl SegmenterParams {
    /// How far short of 1 a frontal disc of `radius` px may fit its axis ratio, as a tilt
    /// `1 - ratio`: about `(s / radius)^1.5`, s ≈ 2.6 px (the heatmap filter's 5 px cells
    /// draw the fired area's rim; docs/decisions.md), with `shape_noise_px` in place of s.
    fn noise_tilt(&self, radius: f64) -> f64 {
        (self.shape_noise_px / radius.max(1.0)).powf(1.5)
    }

    /// Whether a disc is seen obliquely, from its fitted `shape`. A view nearer
    /// fronto-parallel than `min_tilt_deg` is taken as oblique only where the fit tells it
    /// from `noise` (the disc's [`SegmenterParams::noise_tilt`]), the disc's rim is steady
    /// ([`RimSteadiness`]) and the fit is `confirmed` (the fits agree, or the memory is
    /// full): a slight tilt is a fine measurement, and while the fired area is still filling
    /// its shape follows the blades (a 165 px frontal rotor at 2,959 RPM fits 0.980, then
    /// 0.988-0.997 with its direction turning, and 0.999 only after about 60 ms). So large
    /// discs tell smaller tilts, and no disc ignores more tilt than `min_tilt_deg`.
    fn judge(&self, shape: EllipseShape, noise: f64, rim_steady: bool, confirmed: bool) -> Verdict {
        if shape.axis_ratio < self.min_tilt_deg.to_radians().cos() {
            return Verdict::Ellipse;
        }
        let slight = self.shape_noise_px > 0.0 && rim_steady && 1.0 - shape.axis_ratio > noise;
        match (slight, confirmed) {
            (false, _) => Verdict::Circle,
            (true, true) => Verdict::Ellipse,
            (true, false) => Verdict::Pending,
        }
    }
}

/// What is known of one cluster's disc shape, window after window.
#[derive(Clone, Debug, Default)]
struct ShapeTrack {
    rim: RimSteadiness,
    /// The largest radius of the windows the shape memory holds. While the disc is fitted as
    /// an ellipse its fired area is cut beyond 1.25 times this, not the window's radius: one
    /// window's radius is where its blades are, along an oblique disc's minor axis the minor
    /// semi-axis, and a cut there loses the major axis's ends (2 blades at 44°, 139 px:
    /// ratio 0.785 for 0.719, speeds 1.7-2.9 % off). A circle's cut stays its window's (a
    /// close-up's segmented disc, cut by the filter, moves by a few per cent a window: its
    /// largest radius made it an ellipse).
    reach: WindowedMax,
    /// Whether the last fit was taken as an ellipse.
    ellipse: bool,
    /// The last fitted shape, and the windows since.
    last_shape: Option<EllipseShape>,
    since_fit: u32,
    /// Consecutive fits that each agreed with the one before.
    agreeing: u32,
    /// Whether the disc's shape is known, for good: a circle from the first fit that says
    /// so (as on frontal views); an ellipse once `shape_agreement_windows` fits in a row
    /// each agree with the one before, within the fit's noise, or once the shape memory is
    /// full. A 178 px rotor seen at 21°, 2 blades at 3,562 RPM, fits 0.947 at the quarter
    /// memory, 2 % off its 0.934, and its first estimate, warped by that ellipse, came out
    /// 0.93 % off.
    settled: bool,
}

impl ShapeTrack {
    /// Takes a window's fitted `shape` (the track's last shape from then on); returns how many
    /// fits in a row have each agreed with the one before, their tilts within `tolerance`.
    fn agree(&mut self, shape: EllipseShape, tolerance: f64) -> u32 {
        let tilt = shape.tilt();
        let agrees = self.last_shape.map(|s| s.tilt()).is_some_and(|t| (tilt[0] - t[0]).hypot(tilt[1] - t[1]) <= tolerance);
        self.agreeing = if agrees { self.agreeing + 1 } else { 0 };
        self.last_shape = Some(shape);
        self.agreeing
    }
}

/// The largest value over the windows since a time (a monotone queue: amortised O(1)).
#[derive(Clone, Debug, Default)]
struct WindowedMax {
    /// (window start, value), values decreasing from the front.
    queue: std::collections::VecDeque<(i64, f64)>,
}

impl WindowedMax {
    /// Takes the window starting at `start`; the largest value of the windows starting at
    /// or after `since`, this one included.
    fn observe(&mut self, start: i64, value: f64, since: i64) -> f64 {
        while self.queue.back().is_some_and(|&(_, v)| v <= value) {
            self.queue.pop_back();
        }
        self.queue.push_back((start, value));
        while self.queue.front().is_some_and(|&(t, _)| t < since) {
            self.queue.pop_front();
        }
        self.queue.front().map_or(value, |&(_, v)| v)
    }
}

/// How much a disc's radius moves from window to window: the relative change, smoothed over
/// about ten windows ([`RIM_SMOOTHING`]). A rotor's rim is where its blade tips pass, the
/// same every window (0.1-0.5 % on the simulated scenes; a view within `min_tilt_deg` of
/// frontal moves it by less than 1 - cos `min_tilt_deg` as the blades turn). On a rotor
/// larger than the view (the 0.2 m close-up), whose outer disc the filter cuts, it moves
/// by several per cent, and the fired area's shape there looks as tilted as a 5-10° view.
#[derive(Clone, Copy, Debug, Default)]
struct RimSteadiness {
    last_radius: f64,
    /// The changes' exponentially weighted sum, and the sum of their weights (the mean is
    /// their quotient, so a new track is not taken as steady for want of history).
    change: f64,
    weight: f64,
}

impl RimSteadiness {
    /// Takes this window's radius and returns the smoothed change (infinite on a track's
    /// first window: a rim seen once is not known to be steady).
    fn observe(&mut self, radius: f64) -> f64 {
        if self.last_radius > 0.0 {
            let change = (radius - self.last_radius).abs() / self.last_radius;
            self.change = RIM_SMOOTHING * self.change + (1.0 - RIM_SMOOTHING) * change;
            self.weight = RIM_SMOOTHING * self.weight + (1.0 - RIM_SMOOTHING);
        }
        self.last_radius = radius;
        if self.weight > 0.0 { self.change / self.weight } else { f64::INFINITY }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::disc_fit::tests::{filled_ellipse, packet};

    const SENSOR: SensorSize = SensorSize { width: 320, height: 240 };

    fn params() -> SegmenterParams {
        SegmenterParams {
            window_us: 2000,
            max_iter: 20,
            centre_smoothing: 0.0,
            radius_quantile: 1.0,
            centre_refine_iters: 3,
            fit_ellipse: false,
            shape_memory_us: 100_000,
            min_tilt_deg: 10.0,
            shape_noise_px: 0.0,
            max_rim_change: 1.0,
            shape_agreement_windows: 0,
            shape_refit_windows: 1,
        }
    }

    /// Every pixel of the filled discs, once, at `t`.
    fn discs(centres: &[[f64; 2]], radius: f64, t: i64) -> EventPacket {
        let mut e = EventPacket::default();
        for y in 0..SENSOR.height as u16 {
            for x in 0..SENSOR.width as u16 {
                if centres.iter().any(|c| (x as f64 - c[0]).hypot(y as f64 - c[1]) <= radius) {
                    e.push(t, x, y, 1);
                }
            }
        }
        e
    }

    #[test]
    fn two_filled_discs_give_two_propellers_at_their_centres() {
        let centres = [[80.0, 120.0], [240.0, 120.0]];
        let mut s = Segmenter::new(params(), 2);
        let segments = s.segment(&discs(&centres, 30.0, 0), SENSOR, 0, false);
        assert_eq!(segments.len(), 2);
        for seg in &segments {
            let truth = centres
                .iter()
                .min_by(|a, b| (a[0] - seg.disc.cx).hypot(a[1] - seg.disc.cy).total_cmp(&(b[0] - seg.disc.cx).hypot(b[1] - seg.disc.cy)));
            let truth = truth.expect("centres");
            assert!((seg.disc.cx - truth[0]).abs() < 0.01 && (seg.disc.cy - truth[1]).abs() < 0.01, "{:?}", seg.disc);
            assert!((seg.disc.radius - 30.0).abs() < 0.01, "{:?}", seg.disc);
            assert!(seg.shape_settled, "a circle is all there is to know without the ellipse fit");
            assert_eq!(seg.events.len(), discs(&[*truth], 30.0, 0).len(), "every event of its disc, no other");
        }
        // Ids stay with their rotors from window to window.
        let again = s.segment(&discs(&centres, 30.0, 2000), SENSOR, 2000, false);
        for (a, b) in segments.iter().zip(&again) {
            assert_eq!(a.propeller, b.propeller);
            assert!((a.disc.cx - b.disc.cx).abs() < 1e-9);
        }
    }

    #[test]
    fn far_noise_does_not_join_a_propeller() {
        let mut e = discs(&[[100.0, 100.0]], 20.0, 0);
        let rotor = e.len();
        e.push(0, 300, 230, 1);
        e.push(0, 5, 5, 0);
        let segments = Segmenter::new(params(), 1).segment(&e, SENSOR, 0, false);
        assert_eq!(segments[0].events.len(), rotor);
    }

    #[test]
    fn a_partial_window_keeps_the_centres() {
        let mut s = Segmenter::new(params(), 1);
        let first = s.segment(&discs(&[[100.0, 100.0]], 20.0, 0), SENSOR, 0, false);
        // A cut window holding only the disc's left half would pull a fresh centre left.
        let mut half = EventPacket::default();
        let full = discs(&[[100.0, 100.0]], 20.0, 2000);
        for i in 0..full.len() {
            if full.x[i] < 100 {
                half.push(full.t[i], full.x[i], full.y[i], full.p[i]);
            }
        }
        let kept = s.segment(&half, SENSOR, 2000, true);
        assert_eq!(kept[0].disc, first[0].disc);
        let moved = s.segment(&half, SENSOR, 4000, false);
        assert!(moved[0].disc.cx < 95.0, "{:?}", moved[0].disc);
    }

    /// Every pixel of the ellipse with semi-axes `a` (along x) and `b` about the sensor's
    /// centre, at `t`.
    fn ellipse_events(a: f64, b: f64, t: i64) -> EventPacket {
        packet(&filled_ellipse([160.0, 120.0], a, b, 0.0, SENSOR), t)
    }

    /// What the segmenter makes of `windows` windows, the k-th at `2000 k` µs holding
    /// [`ellipse_events`] of semi-axes `axes(k)`.
    fn segments_over(p: SegmenterParams, windows: usize, axes: impl Fn(usize) -> (f64, f64)) -> Vec<Segment> {
        let mut s = Segmenter::new(p, 1);
        (0..windows)
            .map(|k| {
                let ((a, b), t) = (axes(k), 2000 * k as i64);
                s.segment(&ellipse_events(a, b, t), SENSOR, t, false).remove(0)
            })
            .collect()
    }

    #[test]
    fn a_settled_shape_is_refitted_every_few_windows_once_the_memory_is_full() {
        // Semi-axes (40, 20) until window 6, then (40, 30); a memory of two windows.
        let axes = |k: usize| if k < 6 { (40.0, 20.0) } else { (40.0, 30.0) };
        let ratios = |refit: u32| -> Vec<f64> {
            let p = SegmenterParams { fit_ellipse: true, shape_memory_us: 4000, shape_refit_windows: refit, ..params() };
            segments_over(p, 12, axes).iter().map(|s| (s.disc.axis_ratio * 100.0).round() / 100.0).collect()
        };
        let every = ratios(1);
        assert_eq!(every[5..8], [0.5, 0.75, 0.75], "{every:?}");
        // The memory is full from window 1; the fit of window 2 is the first to agree with
        // the one before (on a rim seen twice), then fits come every third window (5, 8,
        // 11): the change at window 6 is seen at 8, and between fits the last shape stays.
        let third = ratios(3);
        assert_eq!(third[1..], [0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.75, 0.75, 0.75, 0.75], "{third:?}");
    }

    #[test]
    fn an_oblique_disc_is_fitted_as_an_ellipse_once_its_shape_is_settled() {
        let p = SegmenterParams { fit_ellipse: true, shape_memory_us: 8000, ..params() };
        // A circle of radius 40 seen at 60°: semi-axes 40 and 20.
        let segments = segments_over(p, 2, |_| (40.0, 20.0));
        let (first, settled) = (&segments[0], &segments[1]);
        assert!(!first.shape_settled);
        assert_eq!(first.disc.axis_ratio, 1.0, "a circle until a quarter memory has passed");
        assert!(settled.shape_settled);
        assert!((settled.disc.axis_ratio - 0.5).abs() < 0.02, "{:?}", settled.disc);
        assert!(settled.disc.major_angle_rad.abs() < 0.02, "{:?}", settled.disc);
        assert!((settled.disc.radius - 40.0).abs() < 1.0, "{:?}", settled.disc);
    }

    #[test]
    fn an_oblique_disc_seen_with_its_blades_along_the_minor_axis_keeps_its_shape() {
        // A circle of radius 40 seen at 60° (semi-axes 40 and 20): windows of the whole
        // disc alternate with windows whose events lie along the minor axis only (two blades
        // there), as a two-blade rotor's do in turn. The fired area is the whole ellipse
        // throughout; the second kind of window alone reaches 20 px from the centre.
        let p = SegmenterParams { fit_ellipse: true, shape_memory_us: 8000, ..params() };
        let mut s = Segmenter::new(p, 1);
        for k in 0..12 {
            let t = 2000 * k as i64;
            let e =
                if k % 2 == 0 { ellipse_events(40.0, 20.0, t) } else { packet(&filled_ellipse([160.0, 120.0], 1.5, 20.0, 0.0, SENSOR), t) };
            let seg = s.segment(&e, SENSOR, t, false).remove(0);
            if k >= 2 {
                assert!((seg.disc.axis_ratio - 0.5).abs() < 0.02, "window {k}: {:?}", seg.disc);
                assert!((seg.disc.radius - 40.0).abs() < 1.5, "window {k}: {:?}", seg.disc);
            }
        }
    }

    #[test]
    fn an_oblique_shape_is_known_once_consecutive_fits_agree() {
        let p = SegmenterParams { fit_ellipse: true, shape_memory_us: 40_000, shape_noise_px: 4.0, shape_agreement_windows: 3, ..params() };
        let settled: Vec<bool> = segments_over(p, 10, |_| (40.0, 20.0)).iter().map(|s| s.shape_settled).collect();
        // First fit at the quarter memory (window 5), then three that agree with it.
        assert_eq!(settled, [false, false, false, false, false, false, false, false, true, true]);
        // A slight tilt, confirmed by its agreeing fits long before the memory is full.
        let nine_deg = 9f64.to_radians().cos();
        let fits: Vec<(f64, bool)> =
            segments_over(p, 10, |_| (100.0, 100.0 * nine_deg)).iter().map(|s| (s.disc.axis_ratio, s.shape_settled)).collect();
        assert!(fits[..8].iter().all(|&(r, settled)| r == 1.0 && !settled), "{fits:?}");
        assert!(fits[8..].iter().all(|&(r, settled)| (r - nine_deg).abs() < 0.002 && settled), "{fits:?}");

        let ellipse = |ratio: f64| EllipseShape { axis_ratio: ratio, major_angle_rad: 0.3 };
        let mut track = ShapeTrack::default();
        let agreeing: Vec<u32> = (0..4).map(|_| track.agree(ellipse(0.5), 0.01)).collect();
        assert_eq!(agreeing, [0, 1, 2, 3]);
        // Fits that keep changing never agree; a turned direction is a change.
        let mut track = ShapeTrack::default();
        let agreeing: Vec<u32> = (0..6).map(|k| track.agree(ellipse(if k % 2 == 0 { 0.5 } else { 0.52 }), 0.01)).collect();
        assert_eq!(agreeing, [0; 6]);
        let mut track = ShapeTrack::default();
        track.agree(ellipse(0.9), 0.01);
        assert_eq!(track.agree(EllipseShape { axis_ratio: 0.9, major_angle_rad: 0.3 + std::f64::consts::FRAC_PI_2 }, 0.01), 0);
        // A circle's direction does not matter.
        assert_eq!(track.agree(EllipseShape { axis_ratio: 1.0, major_angle_rad: 0.0 }, 0.2), 1);
        assert_eq!(track.agree(EllipseShape { axis_ratio: 1.0, major_angle_rad: 1.0 }, 0.0), 2);
    }

    #[test]
    fn a_rim_is_steady_only_once_seen_to_stay() {
        let mut rim = RimSteadiness::default();
        assert_eq!(rim.observe(100.0), f64::INFINITY, "seen once");
        assert_eq!(rim.observe(100.0), 0.0);
        // The mean over the windows seen, not an average that starts from 0.
        let mut rim = RimSteadiness::default();
        rim.observe(100.0);
        assert!((rim.observe(110.0) - 0.1).abs() < 1e-12);
        assert!((rim.observe(110.0) - 0.1 * 0.9 / 1.9).abs() < 1e-12);
    }

    #[test]
    fn a_tilt_below_min_tilt_counts_where_the_disc_is_large_enough_to_tell_it() {
        let p = SegmenterParams { min_tilt_deg: 10.0, shape_noise_px: 4.0, ..params() };
        let (nine_deg, eleven_deg) = (9f64.to_radians().cos(), 11f64.to_radians().cos());
        let shape = |axis_ratio: f64| EllipseShape { axis_ratio, major_angle_rad: 0.0 };
        // (4 / 150)^1.5 = 0.0044 (a 5.4° view) is below 1 - cos 10° = 0.0152.
        assert_eq!(p.judge(shape(nine_deg), p.noise_tilt(150.0), true, true), Verdict::Ellipse);
        assert_eq!(p.judge(shape(nine_deg), p.noise_tilt(150.0), true, false), Verdict::Pending);
        assert_eq!(p.judge(shape(0.996), p.noise_tilt(150.0), true, true), Verdict::Circle);
        // Not on a rim that moves; min_tilt_deg holds whatever the rim and memory.
        assert_eq!(p.judge(shape(nine_deg), p.noise_tilt(150.0), false, true), Verdict::Circle);
        assert_eq!(p.judge(shape(eleven_deg), p.noise_tilt(150.0), false, false), Verdict::Ellipse);
        // (4 / 30)^1.5 = 0.049: min_tilt_deg decides.
        assert_eq!(p.judge(shape(nine_deg), p.noise_tilt(30.0), true, true), Verdict::Circle);
        assert_eq!(p.judge(shape(eleven_deg), p.noise_tilt(30.0), true, false), Verdict::Ellipse);
        let alone = SegmenterParams { shape_noise_px: 0.0, ..p };
        assert_eq!(alone.judge(shape(nine_deg), alone.noise_tilt(150.0), true, true), Verdict::Circle);
        assert_eq!(alone.judge(shape(eleven_deg), alone.noise_tilt(150.0), true, true), Verdict::Ellipse);

        // The whole segmenter: a 100 px disc seen at 9°, a window every 2 ms, with an 8 ms
        // shape memory. Its first fit comes at the quarter memory (2 ms); the slight tilt
        // waits to be confirmed, here by the full memory (the window at 6 ms holds 8 ms of
        // pixels) one window before three agreeing fits would, and the shape is not known
        // before.
        let fitted = |shape_noise_px: f64| {
            let p = SegmenterParams { fit_ellipse: true, shape_memory_us: 8000, shape_noise_px, shape_agreement_windows: 3, ..params() };
            let segments = segments_over(p, 6, |_| (100.0, 100.0 * nine_deg));
            let settled: Vec<bool> = segments.iter().map(|s| s.shape_settled).collect();
            (segments.iter().map(|s| s.disc).collect::<Vec<Disc>>(), settled)
        };
        let (discs, settled) = fitted(4.0);
        assert!(discs[..3].iter().all(|d| d.axis_ratio == 1.0), "{discs:?}");
        assert!(discs[3..].iter().all(|d| (d.axis_ratio - nine_deg).abs() < 0.002), "{discs:?}");
        assert_eq!(settled, [false, false, false, true, true, true]);
        let (discs, settled) = fitted(0.0);
        assert!(discs.iter().all(|d| d.axis_ratio == 1.0), "{discs:?}");
        assert_eq!(settled, [false, true, true, true, true, true], "a circle is known from its first fit");
    }

    #[test]
    fn a_slight_tilt_is_not_taken_from_a_rim_that_moves_from_window_to_window() {
        // A 2 ms shape memory: full from the first fit on (the second window).
        let p = SegmenterParams { fit_ellipse: true, shape_memory_us: 2000, shape_noise_px: 4.0, max_rim_change: 0.015, ..params() };
        let nine_deg = 9f64.to_radians().cos();
        let fit = |scales: &[f64]| -> Vec<f64> {
            segments_over(p, scales.len(), |k| (100.0 * scales[k], 100.0 * nine_deg * scales[k]))
                .iter()
                .map(|s| s.disc.axis_ratio)
                .collect()
        };
        // Its radius moving by 10 % every window: the smoothed change is about 10 % from
        // the second window on (weighted by the windows seen, so a new track does not look
        // steady for want of history).
        let moving = fit(&[1.0, 1.1, 1.0, 1.1, 1.0, 1.1]);
        assert!(moving[1..].iter().all(|&r| r == 1.0), "{moving:?}");
        let steady = fit(&[1.0; 6]);
        assert!(steady[1..].iter().all(|&r| (r - nine_deg).abs() < 0.002), "{steady:?}");
    }
}
