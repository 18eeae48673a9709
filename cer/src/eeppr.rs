//! The EEPPR baseline (Kolář, Špetlík and Matas 2024, "Event-based Estimation of Periodic
//! Phenomena Rate using Correlation in 3D"; paper section 5.2), reproduced from the public
//! reference implementation's method and defaults:
//!
//! 1. the events of a region of interest over `read_t` are quantised into a ternary voxel
//!    grid of `aggreg_t` bins: a voxel holds the polarity (+1 / -1) of the last event in it;
//! 2. the ROI is tiled into non-overlapping `window_px` squares (leftover pixels dropped);
//! 3. a window with fewer than `template_events` events is skipped; the template depth D is
//!    the smallest number of bins whose events reach that count; D >= T / 8 skips the window;
//! 4. the template (the window's first D bins) is correlated with the whole window along
//!    time (valid mode: one value per lag, lag 0 the self-match);
//! 5. a window whose second-highest correlation is <= 0 is skipped; a jump between
//!    consecutive lags above `max_derivative` restarts everything with `aggreg_t` doubled;
//! 6. peaks (local maxima, never at lag 0) at least h = floor((second largest + max(min, 0)) /
//!    2) high; when their spacings' standard deviation is >= 5 bins, a bounded Brent search
//!    over the minimum peak distance in [2, 160] bins, then over the height in [h/2, 1.2 h],
//!    minimises that deviation;
//! 7. the window's frequency is median(1e6 / spacing in µs), and the result the median over
//!    windows with a positive frequency.
//!
//! The correlation is computed sparsely: it is a sum over pixels of 1-D correlations of
//! ternary sequences, so only pairs of non-zero voxels of one pixel contribute, and the
//! integer result is identical to the dense 3-D correlation (a test checks both).
//!
//! Choices where the reference is implicit, each documented: bins start at the first
//! `aggreg_t` interval (aligned to multiples of `aggreg_t`) that holds an event; "events"
//! counted for the template are the events (not voxels) before a bin boundary; a peak set
//! with fewer than two spacings scores +inf in the Brent searches (numpy gives NaN); peak
//! distance ties keep the earlier peak (scipy's order among equal heights is unspecified).
//! What it measures is the period of the appearance: for symmetric blades the blade-pass
//! frequency, `blades` times the rotation rate.

use eventpro_events::EventPacket;

use crate::brent;

#[derive(Clone, Debug, PartialEq)]
pub struct EepprParams {
    /// Bin length, µs.
    pub aggreg_t_us: i64,
    /// Side of the square windows the ROI is tiled into, px.
    pub window_px: usize,
    /// Events a window needs, and the template collects.
    pub template_events: usize,
    /// A larger jump between consecutive correlation values doubles `aggreg_t` and restarts.
    pub max_derivative: f64,
    /// How often `aggreg_t` may double before giving up.
    pub max_doublings: u32,
    /// Peak spacings with a standard deviation below this (bins) are accepted as found.
    pub spacing_std_limit: f64,
    /// Bounds of the minimum peak distance search, bins.
    pub distance_bounds: (f64, f64),
    /// Brent's tolerance in both searches.
    pub xtol: f64,
}

impl Default for EepprParams {
    fn default() -> Self {
        EepprParams {
            aggreg_t_us: 100,
            window_px: 45,
            template_events: 1800,
            max_derivative: 3900.0,
            max_doublings: 6,
            spacing_std_limit: 5.0,
            distance_bounds: (2.0, 160.0),
            xtol: 0.1,
        }
    }
}

/// The region of interest, inclusive pixel bounds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Roi {
    pub x0: u16,
    pub y0: u16,
    pub x1: u16,
    pub y1: u16,
}

/// Why a window gave no frequency.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Skip {
    TooFewEvents,
    TemplateTooSparse,
    NoPositiveResponse,
    NoPeriods,
}

#[derive(Clone, Debug, PartialEq)]
pub struct WindowResult {
    /// Window column and row in the tiling.
    pub col: usize,
    pub row: usize,
    pub frequency_hz: Result<f64, Skip>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct EepprResult {
    /// The median over windows with a positive frequency (`None`: no window gave one).
    pub frequency_hz: Option<f64>,
    /// The bin length that was finally used, µs.
    pub aggreg_t_us: i64,
    pub windows: Vec<WindowResult>,
}

/// Per pixel of the ROI (row-major): its non-zero voxels as (bin, polarity +-1), by bin.
pub struct VoxelGrid {
    pub width: usize,
    pub height: usize,
    /// Bins: `read_t / aggreg_t`.
    pub bins: usize,
    pub pixels: Vec<Vec<(u32, i8)>>,
    /// Events of each pixel by bin, for the template depth: (bin, events in it).
    pub counts: Vec<Vec<(u32, u32)>>,
}

impl VoxelGrid {
    /// Quantises the ROI's events of `read_t_us` (from the first non-empty bin).
    pub fn new(events: &EventPacket, roi: Roi, read_t_us: i64, aggreg_t_us: i64) -> VoxelGrid {
        let (width, height) = ((roi.x1 - roi.x0) as usize + 1, (roi.y1 - roi.y0) as usize + 1);
        let bins = (read_t_us / aggreg_t_us).max(0) as usize;
        let mut pixels = vec![Vec::new(); width * height];
        let mut counts: Vec<Vec<(u32, u32)>> = vec![Vec::new(); width * height];
        let inside = |i: usize| (roi.x0..=roi.x1).contains(&events.x[i]) && (roi.y0..=roi.y1).contains(&events.y[i]);
        let Some(first) = (0..events.len()).find(|&i| inside(i)) else {
            return VoxelGrid { width, height, bins, pixels, counts };
        };
        let t0 = events.t[first].div_euclid(aggreg_t_us) * aggreg_t_us;
        for i in first..events.len() {
            if !inside(i) {
                continue;
            }
            let bin = (events.t[i] - t0).div_euclid(aggreg_t_us);
            if bin < 0 || bin as usize >= bins {
                continue;
            }
            let (bin, v) = (bin as u32, if events.p[i] != 0 { 1i8 } else { -1 });
            let px = (events.y[i] - roi.y0) as usize * width + (events.x[i] - roi.x0) as usize;
            match pixels[px].last_mut() {
                Some(last) if last.0 == bin => last.1 = v,
                _ => pixels[px].push((bin, v)),
            }
            match counts[px].last_mut() {
                Some(last) if last.0 == bin => last.1 += 1,
                _ => counts[px].push((bin, 1)),
            }
        }
        VoxelGrid { width, height, bins, pixels, counts }
    }

    fn window_pixels(&self, col: usize, row: usize, side: usize) -> impl Iterator<Item = usize> + '_ {
        (row * side..(row + 1) * side).flat_map(move |y| (col * side..(col + 1) * side).map(move |x| y * self.width + x))
    }
}

/// Valid-mode correlation of the window's first `depth` bins with all of it: one value per
/// lag `0..=bins - depth`, from the non-zero voxels only.
pub fn correlate(grid: &VoxelGrid, pixels: &[usize], depth: usize) -> Vec<i64> {
    let lags = grid.bins.saturating_sub(depth) + 1;
    let mut out = vec![0i64; lags];
    for &px in pixels {
        let voxels = &grid.pixels[px];
        let template_end = voxels.partition_point(|v| (v.0 as usize) < depth);
        for &(d, a) in &voxels[..template_end] {
            for &(b, w) in &voxels[voxels.partition_point(|v| v.0 < d)..] {
                let lag = (b - d) as usize;
                if lag >= lags {
                    break;
                }
                out[lag] += (a * w) as i64;
            }
        }
    }
    out
}

/// The dense 3-D correlation the reference computes (a `conv3d` over every voxel), for
/// checking and timing [`correlate`] against: same values, far more work.
pub fn dense_correlation(grid: &VoxelGrid, pixels: &[usize], depth: usize) -> Vec<i64> {
    let rows: Vec<Vec<i8>> = pixels
        .iter()
        .map(|&px| {
            let mut v = vec![0i8; grid.bins];
            for &(b, p) in &grid.pixels[px] {
                v[b as usize] = p;
            }
            v
        })
        .collect();
    (0..=grid.bins.saturating_sub(depth))
        .map(|lag| rows.iter().map(|v| (0..depth).map(|d| (v[d] * v[lag + d]) as i64).sum::<i64>()).sum())
        .collect()
}

/// Local maxima of `x` (plateaus: their middle, left-biased), never the first or last sample.
pub fn local_maxima(x: &[f64]) -> Vec<usize> {
    let mut peaks = Vec::new();
    let mut i = 1;
    while i + 1 < x.len() {
        if x[i - 1] < x[i] {
            let mut ahead = i + 1;
            while ahead + 1 < x.len() && x[ahead] == x[i] {
                ahead += 1;
            }
            if x[ahead] < x[i] {
                peaks.push((i + ahead - 1) / 2);
                i = ahead;
                continue;
            }
        }
        i += 1;
    }
    peaks
}

/// Peaks at least `height` high and, with `distance`, at least `ceil(distance)` samples
/// apart (higher peaks first; ties: the earlier one).
pub fn find_peaks(x: &[f64], height: f64, distance: Option<f64>) -> Vec<usize> {
    let peaks: Vec<usize> = local_maxima(x).into_iter().filter(|&i| x[i] >= height).collect();
    let Some(distance) = distance else { return peaks };
    let min_gap = distance.ceil().max(1.0) as usize;
    let mut order: Vec<usize> = (0..peaks.len()).collect();
    order.sort_by(|&a, &b| x[peaks[b]].total_cmp(&x[peaks[a]]).then(a.cmp(&b)));
    let mut keep = vec![true; peaks.len()];
    for j in order {
        if !keep[j] {
            continue;
        }
        let mut k = j;
        while k > 0 && peaks[j] - peaks[k - 1] < min_gap {
            keep[k - 1] = false;
            k -= 1;
        }
        let mut k = j + 1;
        while k < peaks.len() && peaks[k] - peaks[j] < min_gap {
            keep[k] = false;
            k += 1;
        }
    }
    peaks.into_iter().zip(keep).filter(|(_, k)| *k).map(|(p, _)| p).collect()
}

/// Population standard deviation of the peak spacings; +inf with fewer than two peaks
/// (numpy's std of no spacings is NaN).
fn spacing_std(peaks: &[usize]) -> f64 {
    if peaks.len() < 2 {
        return f64::INFINITY;
    }
    let d: Vec<f64> = peaks.windows(2).map(|w| (w[1] - w[0]) as f64).collect();
    let mean = d.iter().sum::<f64>() / d.len() as f64;
    (d.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / d.len() as f64).sqrt()
}

/// Bounded Brent minimisation from the golden-section point, as scipy's `fminbound`.
fn fminbound(mut f: impl FnMut(f64) -> f64, a: f64, b: f64, xtol: f64) -> f64 {
    let start = a + 0.381_966_011_250_105_1 * (b - a);
    brent::maximise(|x| -f(x), a, b, start, xtol / 3.0, 500).0
}

/// Step 6: the periodic peaks of a correlation response.
pub fn periodic_peaks(corr: &[f64], p: &EepprParams) -> Vec<usize> {
    let Some(min) = corr.iter().copied().reduce(f64::min) else { return Vec::new() };
    let mut sorted = corr.to_vec();
    sorted.sort_by(|a, b| b.total_cmp(a));
    let second = sorted.get(1).copied().unwrap_or(sorted[0]);
    let height = ((second + min.max(0.0)) / 2.0).floor();
    let peaks = find_peaks(corr, height, None);
    if spacing_std(&peaks) < p.spacing_std_limit {
        return peaks;
    }
    let (lo, hi) = p.distance_bounds;
    let distance = fminbound(|d| spacing_std(&find_peaks(corr, height, Some(d))), lo, hi, p.xtol);
    let height = fminbound(|h| spacing_std(&find_peaks(corr, h, Some(distance))), height / 2.0, height * 1.2, p.xtol);
    find_peaks(corr, height, Some(distance))
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 { v[n / 2] } else { (v[n / 2 - 1] + v[n / 2]) / 2.0 })
}

/// One pass at a given bin length; `None` when a correlation jump asks for longer bins.
fn pass(events: &EventPacket, roi: Roi, read_t_us: i64, aggreg_t_us: i64, p: &EepprParams) -> Option<EepprResult> {
    let grid = VoxelGrid::new(events, roi, read_t_us, aggreg_t_us);
    // A ROI smaller than one window is one window of its own size (ours: the reference would
    // find no window at all on a distant rotor).
    let side = p.window_px.min(grid.width).min(grid.height).max(1);
    let (cols, rows) = (grid.width / side, grid.height / side);
    let mut windows = Vec::new();
    for row in 0..rows {
        for col in 0..cols {
            let pixels: Vec<usize> = grid.window_pixels(col, row, side).collect();
            let frequency_hz = window_frequency(&grid, &pixels, aggreg_t_us, p)?;
            windows.push(WindowResult { col, row, frequency_hz });
        }
    }
    let positive: Vec<f64> = windows.iter().filter_map(|w| w.frequency_hz.ok()).filter(|&f| f > 0.0).collect();
    Some(EepprResult { frequency_hz: median(positive), aggreg_t_us, windows })
}

/// Steps 3-7 for one window; `None` asks for longer bins.
fn window_frequency(grid: &VoxelGrid, pixels: &[usize], aggreg_t_us: i64, p: &EepprParams) -> Option<Result<f64, Skip>> {
    let mut per_bin = vec![0usize; grid.bins + 1];
    for &px in pixels {
        for &(bin, n) in &grid.counts[px] {
            per_bin[bin as usize] += n as usize;
        }
    }
    if per_bin.iter().sum::<usize>() < p.template_events {
        return Some(Err(Skip::TooFewEvents));
    }
    // Smallest D whose first D bins hold `template_events`.
    let mut depth = 0;
    let mut seen = 0;
    while seen < p.template_events && depth < grid.bins {
        seen += per_bin[depth];
        depth += 1;
    }
    if depth as f64 >= grid.bins as f64 / 8.0 {
        return Some(Err(Skip::TemplateTooSparse));
    }
    let corr: Vec<f64> = correlate(grid, pixels, depth).into_iter().map(|v| v as f64).collect();
    let mut top = corr.clone();
    top.sort_by(|a, b| b.total_cmp(a));
    if top.get(1).is_none_or(|&v| v <= 0.0) {
        return Some(Err(Skip::NoPositiveResponse));
    }
    let max_derivative = corr.windows(2).map(|w| (w[1] - w[0]).abs()).fold(0.0, f64::max);
    if max_derivative > p.max_derivative {
        return None;
    }
    let peaks = periodic_peaks(&corr, p);
    let periods: Vec<f64> = peaks.windows(2).map(|w| ((w[1] - w[0]) as i64 * aggreg_t_us) as f64).collect();
    Some(match median(periods.iter().map(|&d| 1e6 / d).collect()) {
        Some(f) => Ok(f),
        None => Err(Skip::NoPeriods),
    })
}

/// The appearance frequency (Hz) of the events in `roi` over `read_t_us`.
pub fn estimate(events: &EventPacket, roi: Roi, read_t_us: i64, p: &EepprParams) -> EepprResult {
    let mut aggreg = p.aggreg_t_us;
    for _ in 0..=p.max_doublings {
        if let Some(r) = pass(events, roi, read_t_us, aggreg, p) {
            return r;
        }
        aggreg *= 2;
    }
    EepprResult { frequency_hz: None, aggreg_t_us: aggreg, windows: Vec::new() }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn packet(events: &[(i64, u16, u16, u8)]) -> EventPacket {
        let mut p = EventPacket::default();
        for &(t, x, y, pol) in events {
            p.push(t, x, y, pol);
        }
        p
    }

    #[test]
    fn voxels_keep_the_last_polarity_and_bins_start_at_the_first_event() {
        let e = packet(&[(250, 1, 1, 1), (260, 1, 1, 0), (340, 2, 1, 1), (420, 1, 1, 1), (9999, 9, 9, 1)]);
        let g = VoxelGrid::new(&e, Roi { x0: 0, y0: 0, x1: 3, y1: 2 }, 1000, 100);
        assert_eq!((g.width, g.height, g.bins), (4, 3, 10));
        // t0 = 200: events at 250 and 260 share bin 0 (the later OFF wins), 420 is bin 2.
        assert_eq!(g.pixels[4 + 1], vec![(0, -1), (2, 1)]);
        assert_eq!(g.pixels[4 + 2], vec![(1, 1)]);
        assert_eq!(g.counts[4 + 1], vec![(0, 2), (2, 1)]);
    }

    #[test]
    fn hand_built_window_gives_its_period_exactly() {
        // Steps 2-9 by hand on a 2x2 window: every pixel fires ON in bins 0, 10, 20, ... and
        // OFF five bins later, 100 bins of 100 us: a 1 ms period, 1000 Hz.
        let mut ev = Vec::new();
        for k in 0..10i64 {
            for (x, y) in [(0u16, 0u16), (1, 0), (0, 1), (1, 1)] {
                ev.push((k * 1000 + 10, x, y, 1));
                ev.push((k * 1000 + 510, x, y, 0));
            }
        }
        ev.sort();
        let e = packet(&ev);
        let p = EepprParams { window_px: 2, template_events: 8, ..EepprParams::default() };
        let roi = Roi { x0: 0, y0: 0, x1: 1, y1: 1 };
        let g = VoxelGrid::new(&e, roi, 10_000, 100);
        let pixels: Vec<usize> = (0..4).collect();
        // Template depth: 8 events are reached within bins 0..=5 (ON at 0, OFF at 5).
        let corr = correlate(&g, &pixels, 6);
        assert!(corr == dense_correlation(&g, &pixels, 6), "sparse and dense agree");
        // Lag 0 self-match 8; lags 10, 20, ... repeat it; lags 5, 15, ... anti-correlate.
        assert_eq!((corr[0], corr[10], corr[5], corr[3]), (8, 8, -8, 0));
        let r = estimate(&e, roi, 10_000, &p);
        assert_eq!(r.frequency_hz, Some(1000.0));
        assert_eq!(r.windows.len(), 1);
    }

    #[test]
    fn sparse_correlation_equals_dense_on_random_voxels() {
        let mut state = 7u64;
        let mut next = || {
            state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            (state >> 33) as u32
        };
        let mut ev = Vec::new();
        for _ in 0..3000 {
            ev.push(((next() % 40_000) as i64, (next() % 6) as u16, (next() % 5) as u16, (next() % 2) as u8));
        }
        ev.sort();
        let g = VoxelGrid::new(&packet(&ev), Roi { x0: 0, y0: 0, x1: 5, y1: 4 }, 40_000, 100);
        let pixels: Vec<usize> = (0..30).collect();
        for depth in [1, 7, 40] {
            assert!(correlate(&g, &pixels, depth) == dense_correlation(&g, &pixels, depth), "depth {depth}");
        }
    }

    #[test]
    fn find_peaks_follows_scipy_semantics() {
        let x = [0.0, 2.0, 2.0, 2.0, 1.0, 5.0, 0.0, 3.0, 4.0, 4.0, 0.0, 1.0];
        // Plateaus report their (left-biased) middle; the last sample is never a peak.
        assert_eq!(local_maxima(&x), vec![2, 5, 8]);
        assert_eq!(find_peaks(&x, 3.0, None), vec![5, 8]);
        // Distance 4: 5 (highest) suppresses 2 and 8 (3 apart).
        assert_eq!(find_peaks(&x, 0.0, Some(4.0)), vec![5]);
        assert_eq!(find_peaks(&x, 0.0, Some(2.5)), vec![2, 5, 8]);
    }
}
