//! Where `cmax.rotation` warps a batch about: the segmentation's disc, an orbiting object's
//! fitted axis (`centre: fit`) or a searched hub (`centre: search`, or `refine` near the
//! segmentation's centre), the kernels of
//! `eventpro_cer::centre` behind them.

use std::sync::Arc;

use eventpro_cer::Coords;
use eventpro_cer::centre::{AxisSearch, AxisState, OrbitTracker};
use eventpro_graph::cpu_time::cpu_timed;
use eventpro_graph::events::Disc;
use eventpro_graph::{EventBatch, OpError, Outputs};

use super::{CentreName, CmaxRotation, Held};

impl CmaxRotation {
    /// `centre: search`: holds batches until they span `search_span_us`, searches the hub on
    /// them, then estimates them and every later batch about it.
    pub(super) fn process_searching(&mut self, b: &Arc<EventBatch>, out: &mut Outputs) -> Result<(), OpError> {
        let state = self.propellers.entry(b.propeller).or_default();
        let axis = match state.axis {
            Some(axis) => axis,
            None => {
                state.searching.push(Arc::clone(b));
                let first = state.searching[0].t_start_us;
                // A refinement scores only the last REFINE_WINDOWS windows: it need not wait for more.
                let span = if self.c.centre == CentreName::Refine {
                    self.c.search_span_us.min(REFINE_WINDOWS as i64 * self.c.search_window_us)
                } else {
                    self.c.search_span_us
                };
                if b.t_end_us - first < span {
                    return Ok(());
                }
                self.search_and_release(b.propeller, out);
                return Ok(());
            }
        };
        self.estimate_and_emit(b, Some(searched_frame(b, axis)), 0.0, out);
        Ok(())
    }

    /// Searches propeller `k`'s hub on its held batches, then estimates them about it.
    pub(super) fn search_and_release(&mut self, k: u32, out: &mut Outputs) {
        let state = self.propellers.entry(k).or_default();
        let held = std::mem::take(&mut state.searching);
        if held.is_empty() {
            return;
        }
        let (axis, search_us) = cpu_timed(|| self.search_hub(&held));
        self.propellers.entry(k).or_default().axis = Some(axis);
        for (i, h) in held.iter().enumerate() {
            // The search's CPU counts in the first estimate's.
            self.estimate_and_emit(h, Some(searched_frame(h, axis)), if i == 0 { search_us } else { 0.0 }, out);
        }
    }

    /// The hub the held batches warp sharpest about, in windows of `search_window_us`.
    fn search_hub(&mut self, held: &[Arc<EventBatch>]) -> (f64, f64) {
        let last = &held[held.len() - 1];
        let mut windows: Vec<Coords> = Vec::new();
        let mut start = 0;
        for end in 1..=held.len() {
            let span = held[end - 1].t_end_us - held[start].t_start_us;
            if span >= self.c.search_window_us || end == held.len() {
                let t_ref = (held[start].t_start_us + held[end - 1].t_end_us) / 2;
                let mut w = Coords::default();
                for h in &held[start..end] {
                    let c = sensor_frame(h, t_ref);
                    w.x.extend(c.x);
                    w.y.extend(c.y);
                    w.t_s.extend(c.t_s);
                }
                windows.push(w);
                start = end;
            }
        }
        let seed = (last.disc.cx, last.disc.cy);
        let radius = last.disc.radius;
        let search = if self.c.centre == CentreName::Refine {
            // The speed about the segmentation's centre, from the last window: near the hub
            // it is close, and each candidate then searches only about it.
            let mut sample = windows.last().cloned().unwrap_or_default();
            sample.keep_every(sample.x.len().div_ceil(2000).max(1));
            let about_seed = sample.batch(&Disc::circle(seed.0, seed.1, radius));
            let omega =
                eventpro_cer::cmax::estimate_checking_aliases(&about_seed, &self.c.p, None, self.c.blades, &mut self.img).map(|e| e.omega);
            let step = self.c.refine_px.min(2.0);
            AxisSearch { half_width_px: self.c.refine_px, coarse_step_px: step, coarse_events: 1000, fine_events: 2000, prior_omega: omega }
        } else {
            AxisSearch {
                half_width_px: 0.5 * radius,
                coarse_step_px: (radius / 5.0).max(1.0),
                coarse_events: 1000,
                fine_events: 2000,
                prior_omega: None,
            }
        };
        // A refinement needs fewer windows than a search: the last REFINE_WINDOWS.
        let used =
            if self.c.centre == CentreName::Refine { &windows[windows.len().saturating_sub(REFINE_WINDOWS)..] } else { &windows[..] };
        eventpro_cer::centre::search_axis(used, seed, radius, &search, &self.c.p, &mut self.img).unwrap_or(seed)
    }

    /// The batch's events (in the disc's rectified frame) and the disc about whose centre
    /// they turn; `None` while `centre: fit` has not determined the axis.
    pub(super) fn coords(&mut self, b: &EventBatch) -> Option<Frame> {
        // Only the rotor disc: events the segmentation assigned but that lie beyond its
        // radius (a neighbour's or the body's edges) would vote as noise. An off-centre
        // object's disc follows the object, so its events are the object's, not the axis's.
        let rectified = |b: &EventBatch| Coords::from_packet(&b.events, 0..b.events.len(), (b.t_start_us + b.t_end_us) / 2, &b.disc, true);
        if self.c.centre == CentreName::Disc {
            return Some(Frame { coords: rectified(b), disc: b.disc, own_axis: false, stretch: None });
        }
        // The orbit is fitted in the sensor's frame: an orbiting object's "disc" is its own
        // smear along the orbit, whose ellipse says nothing about the view of the axis.
        let raw = sensor_frame(b, (b.t_start_us + b.t_end_us) / 2);
        let state = self.propellers.entry(b.propeller).or_default();
        let orbit = state.orbit.get_or_insert_with(|| {
            let tracker = OrbitTracker::new(FIT_SLICES, FIT_TRACK, self.c.fit_min_arc_rad);
            if self.c.fit_ellipse { tracker } else { tracker.circles_only() }
        });
        let min_orbit = (FIT_MIN_ORBIT * b.disc.radius).max(0.5);
        let f = match orbit.update(&raw.x, &raw.y, &raw.t_s, min_orbit) {
            // Too few centroids to tell a hub from an orbit (a sparse first batch): about
            // the disc's centre an orbiting object's speed would be wrong (3045 RPM for the
            // spinner's 1164), so it waits like an undetermined axis.
            AxisState::NoData | AxisState::Undetermined(_) => {
                Held::note(&mut state.held_for_axis, b);
                // Windows of whole turns take these batches in once the axis is known.
                if self.c.min_span_turns > 0.0 {
                    state.awaiting_axis.push((b.t_start_us, b.t_end_us, raw));
                    // Only the last `max_span_us` can join a window.
                    let keep_from = b.t_end_us.saturating_sub(self.c.max_span_us);
                    state.awaiting_axis.retain(|&(start, _, _)| start >= keep_from);
                }
                return None;
            }
            AxisState::Known(f) => f,
        };
        // A speed tracked about another axis is no prior for this one.
        if state.axis.replace((f.cx, f.cy)).is_some_and(|(x, y)| (x - f.cx).hypot(y - f.cy) > FIT_AXIS_MOVE_PX) {
            state.tracked_omega = None;
            // So are the batches gathered while the axis was that far off: kept, with the
            // new axis applied to them, a randomized one-blade row's first estimate was
            // 2.9 % off (docs/decisions.md).
            state.window.clear();
        }
        if f.orbit_px > 0.0 {
            // An oblique orbit is warped where it is a circle: its ellipse stretched round.
            let shape = Disc { cx: f.cx, cy: f.cy, radius: f.reach_px, axis_ratio: f.axis_ratio, major_angle_rad: f.major_angle_rad };
            // A window keeps its batches (the held ones too) in the sensor's frame: the
            // latest fit of the orbit's shape stretches all of them.
            let stretch = (f.axis_ratio < 1.0).then_some(shape);
            return Some(Frame { coords: raw, disc: Disc::circle(f.cx, f.cy, 1.0), own_axis: true, stretch });
        }
        // Still centroids: a symmetric rotor's hub, seen as the segmentation sees its disc
        // (the held batches, in the sensor's frame, are not in this one).
        state.awaiting_axis.clear();
        let coords = rectified(b);
        let (cx, cy) = b.disc.rectifier().apply(f.cx, f.cy);
        let reach = eventpro_cer::centre::reach(&coords.x, &coords.y, cx, cy);
        Some(Frame { coords, disc: Disc { cx, cy, radius: reach, ..b.disc }, own_axis: false, stretch: None })
    }
}

/// A batch in the sensor's frame about a searched hub: its events within the segmentation's
/// disc, imaged out to the farthest of them.
pub(super) fn searched_frame(b: &EventBatch, axis: (f64, f64)) -> Frame {
    let coords = sensor_frame(b, (b.t_start_us + b.t_end_us) / 2);
    Frame { coords, disc: Disc::circle(axis.0, axis.1, 1.0), own_axis: true, stretch: None }
}

/// A batch's events in the sensor's frame (an oblique disc not rectified), those within the
/// segmentation's radius of its centre, times about `t_ref_us`.
fn sensor_frame(b: &EventBatch, t_ref_us: i64) -> Coords {
    Coords::from_packet(&b.events, 0..b.events.len(), t_ref_us, &Disc::circle(b.disc.cx, b.disc.cy, b.disc.radius), true)
}

/// What a batch is warped in: its events, the disc about whose centre they turn, and
/// whether that centre is an axis of our own (an orbiting object's fitted axis, a searched
/// hub) rather than the segmentation's: then the events are in the sensor's frame, the
/// disc's shape does not matter and the batcher's prior (a speed about the segmentation's
/// centre) is none.
///
/// With an axis of our own the events stay in the sensor's frame until [`Frame::ready`]
/// (a window gathers batches before that), and `disc`'s radius is measured then.
pub(super) struct Frame {
    pub(super) coords: Coords,
    pub(super) disc: Disc,
    pub(super) own_axis: bool,
    /// An oblique orbit's ellipse (`centre: fit`): the events are stretched round by it.
    pub(super) stretch: Option<Disc>,
}

impl Frame {
    /// The frame as it is warped: an oblique orbit stretched round, and with an axis of our
    /// own, imaged out to the farthest event.
    pub(super) fn ready(mut self) -> Frame {
        if let Some(shape) = self.stretch.take() {
            let rectify = shape.rectifier();
            for (x, y) in self.coords.x.iter_mut().zip(self.coords.y.iter_mut()) {
                let (u, v) = rectify.apply(*x as f64, *y as f64);
                (*x, *y) = (u as f32, v as f32);
            }
        }
        if self.own_axis {
            let reach = eventpro_cer::centre::reach(&self.coords.x, &self.coords.y, self.disc.cx, self.disc.cy);
            self.disc.radius = reach.max(1.0);
        }
        self
    }
}

/// `centre: refine`: search windows the candidates are scored on.
const REFINE_WINDOWS: usize = 4;

/// `centre: fit`: time slices per batch, the smallest centroid orbit that is not a hub (a
/// fraction of the disc radius) and the centroids kept per propeller.
const FIT_SLICES: usize = 24;
const FIT_MIN_ORBIT: f64 = 0.05;
const FIT_TRACK: usize = 2400;
/// How far the fitted axis may move between batches before the tracked speed is dropped, px.
const FIT_AXIS_MOVE_PX: f64 = 1.0;
