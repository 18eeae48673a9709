//! Estimation windows of whole turns (ours, not the paper's): consecutive batches of one
//! propeller gathered into one window that spans at least a given sensor time.
//!
//! Why: an object without rotational symmetry (one blade, a marker on a disc) warped about
//! an axis that is off by δ px gains a common translation that a rotation about the wrong
//! axis partly absorbs, so over part of a turn its speed is biased by about δ / r, with a
//! sign that follows the part of the turn the batch saw. Over whole turns the translation
//! traces a closed circle and the bias cancels. Measured on a randomized one-blade rotor
//! (85 px, 16° view, 6,500 RPM): 5 ms batches (half a turn) 2.3 % RMAE, windows of two
//! turns 0.04 % (docs/decisions.md). A rotor with n-fold symmetry has its centroid on the
//! axis and needs no such window for that; but a two-blade disc taken as a circle when it is
//! a slight ellipse is biased over part of a blade period (both blades see the same part of
//! the ellipse's second harmonic), and a window of half a turn averages that out.

use std::collections::VecDeque;

use crate::Coords;

/// One batch's events in a window: its coordinates, with times relative to `t_ref_us`.
#[derive(Clone, Debug)]
struct Part {
    t_start_us: i64,
    t_end_us: i64,
    t_ref_us: i64,
    coords: Coords,
}

/// The most recent batches of one propeller, oldest first.
#[derive(Clone, Debug, Default)]
pub struct TurnWindow {
    parts: VecDeque<Part>,
}

/// A gathered window: its time span and the reference its events' times are relative to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Span {
    pub t_start_us: i64,
    pub t_end_us: i64,
    pub t_ref_us: i64,
}

impl Span {
    pub fn duration_us(&self) -> i64 {
        self.t_end_us - self.t_start_us
    }
}

impl TurnWindow {
    /// Appends a batch spanning `t_start_us..t_end_us`, its events' times relative to
    /// `t_ref_us`. A batch that does not follow the newest (a stream gone back in time)
    /// starts the window afresh.
    pub fn push(&mut self, t_start_us: i64, t_end_us: i64, t_ref_us: i64, coords: Coords) {
        if self.parts.back().is_some_and(|p| t_start_us < p.t_end_us) {
            self.parts.clear();
        }
        self.parts.push_back(Part { t_start_us, t_end_us, t_ref_us, coords });
    }

    /// Forgets every batch.
    pub fn clear(&mut self) {
        self.parts.clear();
    }

    /// Drops the oldest batches that a window ending at the newest batch's end does not need
    /// to span `min_span_us`, and any that would make it longer than `max_span_us` (the
    /// newest batch always stays).
    pub fn trim(&mut self, min_span_us: i64, max_span_us: i64) {
        let Some(end) = self.parts.back().map(|p| p.t_end_us) else { return };
        while self.parts.len() > 1 {
            let second_start = self.parts[1].t_start_us;
            let too_long = end - self.parts[0].t_start_us > max_span_us;
            let not_needed = end - second_start >= min_span_us;
            if !(too_long || not_needed) {
                break;
            }
            self.parts.pop_front();
        }
    }

    /// The window's span (`None` when empty), the reference at its middle.
    pub fn span(&self) -> Option<Span> {
        let (first, last) = (self.parts.front()?, self.parts.back()?);
        let (t_start_us, t_end_us) = (first.t_start_us, last.t_end_us);
        Some(Span { t_start_us, t_end_us, t_ref_us: t_start_us + (t_end_us - t_start_us) / 2 })
    }

    /// Every batch's events into `out`, times relative to the window's middle; with more than
    /// `max_events` (0: no limit) an even stride over the whole window keeps at most that
    /// many.
    pub fn gather(&self, max_events: usize, out: &mut Coords) -> Option<Span> {
        let span = self.span()?;
        let total: usize = self.parts.iter().map(|p| p.coords.x.len()).sum();
        let stride = if max_events > 0 { total.div_ceil(max_events).max(1) } else { 1 };
        out.x.clear();
        out.y.clear();
        out.t_s.clear();
        // Index of the first event kept in the next part: the stride runs on across parts.
        let mut skip = 0;
        for p in &self.parts {
            let shift = ((p.t_ref_us - span.t_ref_us) as f64 * 1e-6) as f32;
            let n = p.coords.x.len();
            let kept = (skip..n).step_by(stride);
            out.x.extend(kept.clone().map(|k| p.coords.x[k]));
            out.y.extend(kept.clone().map(|k| p.coords.y[k]));
            out.t_s.extend(kept.map(|k| p.coords.t_s[k] + shift));
            skip = (skip + stride - n % stride) % stride;
        }
        Some(span)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A batch of `n` events at x = 0..n, times evenly over `start..end` (relative to the
    /// batch's middle).
    fn part(start: i64, end: i64, n: usize, first_x: f32) -> (i64, i64, i64, Coords) {
        let mid = start + (end - start) / 2;
        let mut c = Coords::default();
        for k in 0..n {
            let t = start + (end - start) * k as i64 / n as i64;
            c.x.push(first_x + k as f32);
            c.y.push(0.0);
            c.t_s.push(((t - mid) as f64 * 1e-6) as f32);
        }
        (start, end, mid, c)
    }

    fn window(parts: &[(i64, i64, usize)]) -> TurnWindow {
        let mut w = TurnWindow::default();
        let mut x = 0.0;
        for &(s, e, n) in parts {
            let (s, e, m, c) = part(s, e, n, x);
            x += n as f32;
            w.push(s, e, m, c);
        }
        w
    }

    #[test]
    fn trim_keeps_the_fewest_batches_that_span_the_minimum() {
        let mut w = window(&[(0, 5000, 3), (5000, 10_000, 3), (10_000, 15_000, 3), (15_000, 20_000, 3)]);
        w.trim(11_000, 1_000_000);
        assert_eq!(w.span().map(|s| (s.t_start_us, s.t_end_us)), Some((5000, 20_000)));
        w.trim(10_000, 1_000_000);
        assert_eq!(w.span().map(|s| s.t_start_us), Some(10_000));
        // Too long: cut even below the minimum, but never the newest batch.
        w.trim(1_000_000, 4000);
        assert_eq!(w.span().map(|s| (s.t_start_us, s.t_end_us)), Some((15_000, 20_000)));
    }

    #[test]
    fn gather_re_references_times_to_the_window_middle() {
        let w = window(&[(0, 4000, 4), (4000, 8000, 4)]);
        let mut c = Coords::default();
        let span = w.gather(0, &mut c).unwrap();
        assert_eq!(span, Span { t_start_us: 0, t_end_us: 8000, t_ref_us: 4000 });
        let us: Vec<i64> = c.t_s.iter().map(|t| (*t as f64 * 1e6).round() as i64).collect();
        assert_eq!(us, vec![-4000, -3000, -2000, -1000, 0, 1000, 2000, 3000]);
        assert_eq!(c.x, (0..8).map(|k| k as f32).collect::<Vec<_>>());
    }

    #[test]
    fn gather_strides_evenly_across_batches() {
        // 5 + 7 + 4 events, at most 6 kept: stride 3 over the whole window.
        let w = window(&[(0, 1000, 5), (1000, 2000, 7), (2000, 3000, 4)]);
        let mut c = Coords::default();
        w.gather(6, &mut c).unwrap();
        assert_eq!(c.x, vec![0.0, 3.0, 6.0, 9.0, 12.0, 15.0]);
        // A stride longer than a batch skips it whole.
        let w = window(&[(0, 1000, 2), (1000, 2000, 1), (2000, 3000, 5)]);
        w.gather(2, &mut c).unwrap();
        assert_eq!(c.x, vec![0.0, 4.0]);
    }

    /// A one-blade bar (radius 10-60 px about (100, 100), 3000 RPM: a turn in 20 ms) from
    /// `start_us` to `end_us`, an event every 10 µs at each pixel of its length, times about
    /// the middle.
    fn one_blade(start_us: i64, end_us: i64) -> Coords {
        let omega = 3000.0 * std::f64::consts::TAU / 60.0;
        let mid = start_us + (end_us - start_us) / 2;
        let mut c = Coords::default();
        for t in (start_us..end_us).step_by(10) {
            let a = omega * t as f64 * 1e-6;
            for r in 10..=60 {
                c.x.push((100.0 + r as f64 * a.cos()) as f32);
                c.y.push((100.0 + r as f64 * a.sin()) as f32);
                c.t_s.push(((t - mid) as f64 * 1e-6) as f32);
            }
        }
        c
    }

    #[test]
    fn whole_turns_cancel_the_bias_of_an_axis_off_by_a_pixel_and_a_half() {
        let omega = 3000.0 * std::f64::consts::TAU / 60.0;
        let p = crate::CmaxParams { rpm_min: 500.0, rpm_max: 6000.0, ..crate::CmaxParams::default() };
        let error = |c: &Coords| {
            let batch = crate::Batch { x: &c.x, y: &c.y, t_s: &c.t_s, cx: 101.5, cy: 100.0, radius: 65.0 };
            let e = crate::estimate(&batch, &p, Some(omega * 1.01), &mut crate::WarpImage::default()).expect("estimate");
            (e.omega - omega).abs() / omega
        };
        // A quarter turn alone.
        let quarter = error(&one_blade(0, 5000));
        assert!(quarter > 0.01, "a quarter turn about the wrong axis: {:.4} %", 100.0 * quarter);
        // Eight such batches gathered into a window of two turns.
        let mut w = TurnWindow::default();
        for k in 0..8 {
            let (start, end) = (k * 5000, (k + 1) * 5000);
            w.push(start, end, start + 2500, one_blade(start, end));
        }
        w.trim(40_000, 1_000_000);
        let mut c = Coords::default();
        assert_eq!(w.gather(0, &mut c).map(|s| s.duration_us()), Some(40_000));
        let two_turns = error(&c);
        assert!(two_turns < 0.001, "two turns: {:.4} %", 100.0 * two_turns);
    }

    #[test]
    fn a_batch_going_back_in_time_restarts_the_window() {
        let mut w = window(&[(0, 5000, 3), (5000, 10_000, 3)]);
        let (s, e, m, c) = part(2000, 7000, 3, 0.0);
        w.push(s, e, m, c);
        assert_eq!(w.span().map(|s| (s.t_start_us, s.t_end_us)), Some((2000, 7000)));
        w.clear();
        assert_eq!(w.span(), None);
    }
}
