//! A global search's candidates from the rotor's angular-temporal spectrum (ours, not the
//! paper's). A pattern of `n` blades turning at `omega` gives its events an angular density
//! `f(theta - omega t)`, whose angular harmonics `m` (the multiples of `n`) turn at `omega`
//! too; so the periodogram of the events' `m`-th harmonic,
//! `S_m(w) = |Σ_k h(t_k) e^{-i m theta_k} e^{i m w t_k}|²` (a Hann taper `h` over the span;
//! a long batch's periodograms are summed over segments),
//! peaks at `w = omega`, sign and all, for every `m` the blades carry. It has no peaks at the
//! n-blade aliases `omega ± 2 pi / (n T)` that a contrast scan meets, and costs one complex
//! multiplication per event, speed and harmonic, where a contrast scan votes every event
//! into an image per speed. Its peaks are only as sharp as `2 pi / (m T)`: they nominate
//! brackets for the contrast scan at full resolution ([`crate::cmax`]); they do not measure.

use eventpro_events::with_avx2;

use crate::cmax::Batch;

/// Angular harmonics tried, 1 up to this: rotors of up to this many blades.
pub const MAX_HARMONIC: usize = 6;

/// Events within this share of the radius of the centre are left out: their angle is a
/// pixel's width of noise.
const HUB_SHARE: f64 = 0.2;

/// Grid points per half main lobe (`pi / (m T)`) of a harmonic's periodogram.
const POINTS_PER_HALF_LOBE: f64 = 2.0;

/// Most events a spectrum is taken of (an even subset of a larger batch): a peak's height
/// over the noise grows with the events, and a few hundred already put the rotor's far above.
const MAX_EVENTS: usize = 1024;

/// Longest span one periodogram covers, s: longer batches are cut into segments.
const MAX_SEGMENT_S: f64 = 0.04;

/// Fewest events off the hub a spectrum is taken of.
const MIN_EVENTS: usize = 8;

/// One peak of a harmonic's periodogram.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpectralPeak {
    /// The speed, rad/s (signed: the direction of the turn).
    pub omega: f64,
    /// The peak over its periodogram's median over its range (or over the median random
    /// phases would give, when that is higher).
    pub prominence: f64,
    /// Half the main lobe's width, rad/s: `pi / (m T)` for a (segment's) span `T`, before
    /// the taper.
    pub half_lobe: f64,
    pub harmonic: usize,
}

/// Per event, structure of arrays: a complex number each.
#[derive(Clone, Default)]
struct Complexes {
    re: Vec<f64>,
    im: Vec<f64>,
}

impl Complexes {
    /// `e^{i w t}` for each time `t`.
    fn rotations(times: &[f64], w: f64) -> Complexes {
        Complexes { re: times.iter().map(|&t| (w * t).cos()).collect(), im: times.iter().map(|&t| (w * t).sin()).collect() }
    }

    /// `n` ones.
    fn ones(n: usize) -> Complexes {
        Complexes { re: vec![1.0; n], im: vec![0.0; n] }
    }

    fn push(&mut self, (re, im): (f64, f64)) {
        self.re.push(re);
        self.im.push(im);
    }

    /// `Σ z_k / total` for entries `z_k = w_k u_k` and `total = Σ w_k`: the `w`-weighted mean
    /// of the `u_k`.
    fn mean_over(&self, total: f64) -> (f64, f64) {
        if total <= 0.0 {
            return (0.0, 0.0);
        }
        (self.re.iter().sum::<f64>() / total, self.im.iter().sum::<f64>() / total)
    }

    /// Each entry multiplied by the other's.
    fn times(&mut self, by: &Complexes) {
        for (((a, b), c), d) in self.re.iter_mut().zip(&mut self.im).zip(&by.re).zip(&by.im) {
            (*a, *b) = (*a * c - *b * d, *a * d + *b * c);
        }
    }
}

/// The periodograms' local maxima over `ranges` (rad/s, signed), the most prominent first,
/// at most `keep`; empty when the batch has no time extent or too few events off the hub.
/// A batch longer than [`MAX_SEGMENT_S`] is cut into equal segments whose periodograms are
/// summed (Welch's method): the grid a periodogram needs grows with its span, and a distant
/// rotor's first batch can last 0.2 s.
pub fn peaks(batch: &Batch, ranges: &[(f64, f64)], keep: usize) -> Vec<SpectralPeak> {
    let (cx, cy, radius) = (batch.cx, batch.cy, batch.radius);
    let (lo_t, hi_t) = batch.t_s.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &t| (a.min(t), b.max(t)));
    let span = hi_t as f64 - lo_t as f64;
    if !(span > 0.0 && radius > 0.0) {
        return Vec::new();
    }
    let segments = (span / MAX_SEGMENT_S).ceil().max(1.0) as usize;
    let seg_span = span / segments as f64;
    // Per segment, per event off the hub: e^{i theta}, and its time from the segment's middle.
    let hub2 = (HUB_SHARE * radius).powi(2);
    let mut parts: Vec<(Complexes, Vec<f64>)> = (0..segments).map(|_| (Complexes::default(), Vec::new())).collect();
    let stride = batch.len().div_ceil(MAX_EVENTS).max(1);
    let mut kept = 0;
    for ((&x, &y), &t) in batch.x.iter().zip(batch.y).zip(batch.t_s).step_by(stride) {
        let (dx, dy) = (x as f64 - cx, y as f64 - cy);
        let r2 = dx * dx + dy * dy;
        if r2 >= hub2 && r2.is_finite() {
            let from_start = t as f64 - lo_t as f64;
            let k = ((from_start / seg_span) as usize).min(segments - 1);
            let r = r2.sqrt();
            parts[k].0.push((dx / r, dy / r));
            parts[k].1.push(from_start - (k as f64 + 0.5) * seg_span);
            kept += 1;
        }
    }
    if kept < MIN_EVENTS {
        return Vec::new();
    }
    // The grids of all harmonics share one step of m w: D = m dw, so each event's phase
    // advances by the same e^{i D t} per grid point whatever the harmonic.
    let big_step = std::f64::consts::PI / seg_span / POINTS_PER_HALF_LOBE;
    let grid_len = |(a, b): (f64, f64), m: usize| ((b - a) / (big_step / m as f64)).floor() as usize + 1;
    // Per range and harmonic, the summed periodogram; and what events of random angles would
    // give, `Σ h_k²` over every segment.
    let mut power: Vec<Vec<Vec<f64>>> = ranges.iter().map(|&r| (1..=MAX_HARMONIC).map(|m| vec![0.0; grid_len(r, m)]).collect()).collect();
    let mut white = 0.0;
    for (unit, times) in &parts {
        if times.is_empty() {
            continue;
        }
        let step = Complexes::rotations(times, big_step);
        // The taper h(t), which `h` below turns into h(t) e^{i m theta} for each m in turn.
        let taper: Vec<f64> = times.iter().map(|&t| (std::f64::consts::PI * t / seg_span).cos().powi(2)).collect();
        let taper_sum: f64 = taper.iter().sum();
        white += taper.iter().map(|w| w * w).sum::<f64>();
        // Per range from `a`: e^{i a t} per event, and e^{i m a t} for the current m.
        let mut starts: Vec<(Complexes, Complexes)> =
            ranges.iter().map(|&(a, _)| (Complexes::rotations(times, a), Complexes::ones(times.len()))).collect();
        let mut h = Complexes { re: taper.clone(), im: vec![0.0; times.len()] };
        for m in 0..MAX_HARMONIC {
            h.times(unit);
            // The harmonic's taper-weighted mean is what does not turn (the disc's uneven
            // cover, a cut rim, the hub's structure): taken out, its spectrum (the mean
            // times that of the events' times, a peak at 0 whose lobe reaches into the
            // range's low end) goes with it.
            let (mean_re, mean_im) = h.mean_over(taper_sum);
            let centred = Complexes {
                re: h.re.iter().zip(&taper).map(|(&v, &w)| v - w * mean_re).collect(),
                im: h.im.iter().zip(&taper).map(|(&v, &w)| v - w * mean_im).collect(),
            };
            for ((start, start_m), power) in starts.iter_mut().zip(&mut power) {
                start_m.times(start);
                let mut phase = start_m.clone();
                for g in power[m].iter_mut() {
                    *g += power_and_advance(&centred.re, &centred.im, &mut phase.re, &mut phase.im, &step.re, &step.im);
                }
            }
        }
    }
    let mut found = Vec::new();
    for (&(a, _), power) in ranges.iter().zip(&power) {
        for (m, grid) in (1..=MAX_HARMONIC).zip(power) {
            // Prominence is over the periodogram's median, or over what events of random
            // angles would give (a median of ln 2 times `Σ h_k²`) when the spectrum is
            // flatter still: a pattern that does not turn leaves only rounding, whose
            // peaks mean nothing.
            let mut sorted = grid.clone();
            let median = *sorted.select_nth_unstable_by(grid.len() / 2, f64::total_cmp).1;
            let median = median.max(std::f64::consts::LN_2 * white).max(f64::MIN_POSITIVE);
            let (dw, half_lobe) = (big_step / m as f64, std::f64::consts::PI / (m as f64 * seg_span));
            let at = |g: usize| grid.get(g).copied().unwrap_or(f64::NEG_INFINITY);
            for g in 0..grid.len() {
                let (l, c, r) = (at(g.wrapping_sub(1)), at(g), at(g + 1));
                if c >= l && c > r {
                    // A parabola through the peak and its neighbours places it between points.
                    let curve = l - 2.0 * c + r;
                    let shift = if l.is_finite() && r.is_finite() && curve < 0.0 { 0.5 * (l - r) / curve } else { 0.0 };
                    found.push(SpectralPeak { omega: a + (g as f64 + shift) * dw, prominence: c / median, half_lobe, harmonic: m });
                }
            }
        }
    }
    found.sort_by(|x, y| y.prominence.total_cmp(&x.prominence));
    found.truncate(keep);
    found
}

with_avx2! {
    /// `|Σ_k conj(h_k) phase_k|²`, then each phase advanced by its step (AVX2 where the CPU
    /// has it: the same operations in the same order, so the same value).
    fn power_and_advance(h_re: &[f64], h_im: &[f64], re: &mut [f64], im: &mut [f64], s_re: &[f64], s_im: &[f64]) -> f64 = power_and_advance_portable;
}

/// Lanes of [`power_and_advance_portable`]'s sums.
const LANES: usize = 4;

#[inline(always)]
fn power_and_advance_portable(h_re: &[f64], h_im: &[f64], re: &mut [f64], im: &mut [f64], s_re: &[f64], s_im: &[f64]) -> f64 {
    let n = re.len();
    let (h_re, h_im, im, s_re, s_im) = (&h_re[..n], &h_im[..n], &mut im[..n], &s_re[..n], &s_im[..n]);
    let (mut sum_re, mut sum_im) = ([0.0f64; LANES], [0.0f64; LANES]);
    let whole = n - n % LANES;
    for k0 in (0..whole).step_by(LANES) {
        for l in 0..LANES {
            let k = k0 + l;
            let (pr, pi) = (re[k], im[k]);
            sum_re[l] += h_re[k] * pr + h_im[k] * pi;
            sum_im[l] += h_re[k] * pi - h_im[k] * pr;
            re[k] = pr * s_re[k] - pi * s_im[k];
            im[k] = pr * s_im[k] + pi * s_re[k];
        }
    }
    for k in whole..n {
        let (pr, pi) = (re[k], im[k]);
        sum_re[0] += h_re[k] * pr + h_im[k] * pi;
        sum_im[0] += h_re[k] * pi - h_im[k] * pr;
        re[k] = pr * s_re[k] - pi * s_im[k];
        im[k] = pr * s_im[k] + pi * s_re[k];
    }
    let total_re = (sum_re[0] + sum_re[1]) + (sum_re[2] + sum_re[3]);
    let total_im = (sum_im[0] + sum_im[1]) + (sum_im[2] + sum_im[3]);
    total_re * total_re + total_im * total_im
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The simulator's SplitMix64 of `k` as a fraction in [0, 1): a bare multiplicative hash
    /// puts its values on a lattice, a pattern that turns.
    fn uniform(k: u64) -> f64 {
        eventpro_sim::simulator::mix(0, k.wrapping_add(1)) as f64 / 2f64.powi(64)
    }

    /// Events of `blades` thin blades turning at `omega` about (100, 80) over `span` s (four
    /// radial samples per blade at each of 10 instants a millisecond, at least 200, scattered
    /// over the span), and `noise`
    /// events scattered over the disc; no randomness but fixed hashes.
    fn blades(omega: f64, blades: usize, span: f64, noise: usize) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
        let (mut x, mut y, mut t) = (Vec::new(), Vec::new(), Vec::new());
        for s in 0..((10_000.0 * span) as u64).max(200) {
            let ts = span * (uniform(s) - 0.5);
            for b in 0..blades {
                let angle = omega * ts + std::f64::consts::TAU * b as f64 / blades as f64;
                for r in [12.0, 20.0, 28.0, 36.0] {
                    x.push((100.0 + r * angle.cos()) as f32);
                    y.push((80.0 + r * angle.sin()) as f32);
                    t.push(ts as f32);
                }
            }
        }
        for k in 0..noise as u64 {
            let (a, r) = (uniform(3 * k + 1000) * std::f64::consts::TAU, 10.0 + 30.0 * uniform(3 * k + 1001));
            x.push((100.0 + r * a.cos()) as f32);
            y.push((80.0 + r * a.sin()) as f32);
            t.push((span * (uniform(3 * k + 1002) - 0.5)) as f32);
        }
        (x, y, t)
    }

    fn batch<'a>(e: &'a (Vec<f32>, Vec<f32>, Vec<f32>)) -> Batch<'a> {
        Batch { x: &e.0, y: &e.1, t_s: &e.2, cx: 100.0, cy: 80.0, radius: 40.0 }
    }

    const RANGES: [(f64, f64); 2] = [(52.0, 1257.0), (-1257.0, -52.0)];

    #[test]
    fn the_first_peak_is_the_speed_with_its_sign_at_a_harmonic_the_blades_carry() {
        // 0.2 s: a long batch, its periodograms summed over segments.
        for (omega, n, span) in
            [(300.0, 2, 0.02), (-300.0, 2, 0.02), (1000.0, 3, 0.02), (-640.0, 5, 0.02), (120.0, 1, 0.02), (-300.0, 2, 0.2)]
        {
            let e = blades(omega, n, span, 400);
            let found = peaks(&batch(&e), &RANGES, 4);
            let first = found.first().expect("a peak");
            assert!((first.omega - omega).abs() <= 0.25 * first.half_lobe, "{omega} rad/s, {n} blades: {found:?}");
            assert_eq!(first.harmonic % n, 0, "{found:?}");
            assert!(first.prominence > 50.0, "{found:?}");
        }
    }

    #[test]
    fn what_does_not_turn_shows_no_clear_peak() {
        // Blades standing still (a hub, a static edge) and scattered noise: the mean is
        // taken out, so nothing in the range stands out.
        let e = blades(0.0, 2, 0.02, 400);
        let found = peaks(&batch(&e), &RANGES, 4);
        assert!(found.iter().all(|k| k.prominence < 15.0), "{found:?}");
        let noise = blades(300.0, 0, 0.02, 2000);
        assert!(peaks(&batch(&noise), &RANGES, 4).iter().all(|k| k.prominence < 15.0));
    }

    #[test]
    fn a_batch_without_time_extent_or_events_has_no_peaks() {
        let e = blades(300.0, 2, 0.0, 0);
        assert!(peaks(&batch(&e), &RANGES, 4).is_empty());
        let none = (Vec::new(), Vec::new(), Vec::new());
        assert!(peaks(&batch(&none), &RANGES, 4).is_empty());
    }

    #[test]
    fn avx2_and_portable_sums_agree() {
        let n = 37;
        let v = |k: usize, s: f64| ((k as f64 * s).sin(), (k as f64 * s).cos());
        let (h_re, h_im): (Vec<f64>, Vec<f64>) = (0..n).map(|k| v(k, 0.3)).unzip();
        let (s_re, s_im): (Vec<f64>, Vec<f64>) = (0..n).map(|k| v(k, 0.01)).unzip();
        let (mut a_re, mut a_im): (Vec<f64>, Vec<f64>) = (0..n).map(|k| v(k, 0.7)).unzip();
        let (mut b_re, mut b_im) = (a_re.clone(), a_im.clone());
        for _ in 0..3 {
            let a = power_and_advance(&h_re, &h_im, &mut a_re, &mut a_im, &s_re, &s_im);
            let b = power_and_advance_portable(&h_re, &h_im, &mut b_re, &mut b_im, &s_re, &s_im);
            assert_eq!(a, b);
        }
        assert_eq!(a_re, b_re);
    }
}
