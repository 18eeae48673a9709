//! Speed profiles and the rotation phase, their integral.
//!
//! The phase is tabulated every [`TABLE_US`] by exact integration of the (piecewise linear
//! between table nodes) angular speed, and inverted by interpolation: events need the time at
//! which the phase reaches an edge, for millions of edges a second.

use crate::config::Profile;

/// Phase table resolution, us.
pub const TABLE_US: i64 = 20;

/// Angular speed (rad/s) over time for one propeller.
#[derive(Clone, Debug)]
pub enum Speed {
    Constant(f64),
    Ramp { from: f64, to: f64, t0_us: f64, t1_us: f64 },
    Steps { initial: f64, steps: Vec<(f64, f64)> },
    Ripple { mean: f64, amplitude: f64, freq_hz: f64 },
    Series(Vec<(i64, f64)>),
}

pub fn rpm_to_rad_s(rpm: f64) -> f64 {
    rpm * std::f64::consts::TAU / 60.0
}

impl Speed {
    pub fn new(profile: &Profile, rpm: f64, series: Option<&Vec<(i64, f64)>>) -> Speed {
        let w = rpm_to_rad_s;
        match profile {
            Profile::Constant => Speed::Constant(w(rpm)),
            Profile::Ramp { from_rpm, to_rpm, t0_s, t1_s } => {
                Speed::Ramp { from: w(*from_rpm), to: w(*to_rpm), t0_us: t0_s * 1e6, t1_us: t1_s * 1e6 }
            }
            Profile::Steps { steps } => Speed::Steps { initial: w(rpm), steps: steps.iter().map(|s| (s[0] * 1e6, w(s[1]))).collect() },
            Profile::Ripple { amplitude_rpm, freq_hz } => Speed::Ripple { mean: w(rpm), amplitude: w(*amplitude_rpm), freq_hz: *freq_hz },
            Profile::File { .. } => Speed::Series(series.cloned().unwrap_or_default().into_iter().map(|(t, r)| (t, w(r))).collect()),
        }
    }

    /// Angular speed at `t_us`, rad/s (never negative).
    pub fn at(&self, t_us: f64) -> f64 {
        let v = match self {
            Speed::Constant(w) => *w,
            Speed::Ramp { from, to, t0_us, t1_us } => {
                if t_us <= *t0_us {
                    *from
                } else if t_us >= *t1_us {
                    *to
                } else {
                    from + (to - from) * (t_us - t0_us) / (t1_us - t0_us)
                }
            }
            Speed::Steps { initial, steps } => steps.iter().take_while(|(t, _)| *t <= t_us).last().map_or(*initial, |(_, w)| *w),
            Speed::Ripple { mean, amplitude, freq_hz } => mean + amplitude * (std::f64::consts::TAU * freq_hz * t_us * 1e-6).sin(),
            Speed::Series(s) => interpolate(s, t_us),
        };
        v.max(0.0)
    }
}

fn interpolate(s: &[(i64, f64)], t: f64) -> f64 {
    let Some(first) = s.first() else { return 0.0 };
    let i = s.partition_point(|(ts, _)| (*ts as f64) <= t);
    if i == 0 {
        return first.1;
    }
    if i == s.len() {
        return s[s.len() - 1].1;
    }
    let (t0, w0) = (s[i - 1].0 as f64, s[i - 1].1);
    let (t1, w1) = (s[i].0 as f64, s[i].1);
    w0 + (w1 - w0) * (t - t0) / (t1 - t0)
}

/// `f64::floor` without a libm call (the baseline x86-64 target has no rounding instruction).
#[inline]
pub fn floor(x: f64) -> f64 {
    let i = x as i64 as f64;
    if i > x { i - 1.0 } else { i }
}

#[inline]
pub fn ceil(x: f64) -> f64 {
    let i = x as i64 as f64;
    if i < x { i + 1.0 } else { i }
}

/// The phase over one chunk of time, tabulated every [`TABLE_US`] from `t0_us`. Chunks are
/// chained by [`ChunkPhase::next`], so memory does not grow with the duration.
#[derive(Clone, Debug)]
pub struct ChunkPhase {
    pub t0_us: i64,
    /// Phase (rad, unbounded, non-decreasing) at `t0_us + i * TABLE_US`.
    pub phase: Vec<f64>,
    /// Angular speed (rad/us) when it is constant over the chunk: inversion is then exact
    /// division.
    constant_rate: Option<f64>,
}

impl ChunkPhase {
    /// The chunk `[t0_us, t0_us + len_us]` starting from `phase0`.
    pub fn new(speed: &Speed, t0_us: i64, len_us: i64, phase0: f64) -> ChunkPhase {
        let n = (len_us / TABLE_US + 1) as usize;
        let mut phase = Vec::with_capacity(n);
        let mut acc = phase0;
        phase.push(acc);
        // Simpson's rule per interval: exact for constant, ramp and (at nodes) step speeds,
        // O(dt^5) for a smooth ripple.
        let dt = TABLE_US as f64 * 1e-6;
        for i in 1..n {
            let a = (t0_us + (i as i64 - 1) * TABLE_US) as f64;
            let b = a + TABLE_US as f64;
            acc += dt / 6.0 * (speed.at(a) + 4.0 * speed.at(0.5 * (a + b)) + speed.at(b));
            phase.push(acc);
        }
        let rate = |i: usize| (phase[i + 1] - phase[i]) / TABLE_US as f64;
        let constant_rate = (n > 1 && rate(0) > 0.0 && (0..n - 1).all(|i| (rate(i) - rate(0)).abs() <= 1e-9 * rate(0)))
            .then(|| (phase[n - 1] - phase[0]) / ((n - 1) as f64 * TABLE_US as f64));
        ChunkPhase { t0_us, phase, constant_rate }
    }

    /// The chunk that follows this one.
    pub fn next(&self, speed: &Speed, len_us: i64) -> ChunkPhase {
        let end = self.t0_us + (self.phase.len() as i64 - 1) * TABLE_US;
        ChunkPhase::new(speed, end, len_us, self.phase.last().copied().unwrap_or(0.0))
    }

    pub fn start(&self) -> f64 {
        self.phase[0]
    }

    pub fn end(&self) -> f64 {
        self.phase[self.phase.len() - 1]
    }

    /// Phase at `t_us` (linear between nodes, clamped to the chunk).
    pub fn at(&self, t_us: f64) -> f64 {
        let x = ((t_us - self.t0_us as f64) / TABLE_US as f64).max(0.0);
        let last = self.phase.len() - 1;
        if last == 0 {
            return self.phase[0];
        }
        let i = (x as usize).min(last - 1);
        let f = (x - i as f64).min(1.0);
        self.phase[i] + f * (self.phase[i + 1] - self.phase[i])
    }

    /// First time (us, fractional) at which the phase reaches `target`, or `None` when it is
    /// outside the chunk's phase range.
    #[inline]
    pub fn time_of(&self, target: f64) -> Option<f64> {
        self.time_and_rate(target).map(|(t, _)| t)
    }

    /// Like [`ChunkPhase::time_of`], with the angular speed there (rad/us).
    #[inline]
    pub fn time_and_rate(&self, target: f64) -> Option<(f64, f64)> {
        if target < self.start() || target > self.end() {
            return None;
        }
        if let Some(rate) = self.constant_rate {
            return Some((self.t0_us as f64 + (target - self.start()) / rate, rate));
        }
        // The phase is nearly linear over a chunk: guess the node, then walk.
        let last = self.phase.len() - 1;
        let span = self.end() - self.start();
        let mut j = if span > 0.0 { ceil(((target - self.start()) / span) * last as f64) as usize } else { 0 }.min(last);
        while j > 0 && self.phase[j - 1] >= target {
            j -= 1;
        }
        while j < last && self.phase[j] < target {
            j += 1;
        }
        if j == 0 {
            let rate = if last > 0 { (self.phase[1] - self.phase[0]) / TABLE_US as f64 } else { 0.0 };
            return Some((self.t0_us as f64, rate));
        }
        let (p0, p1) = (self.phase[j - 1], self.phase[j]);
        let f = if p1 > p0 { (target - p0) / (p1 - p0) } else { 0.0 };
        Some((self.t0_us as f64 + (j as f64 - 1.0 + f) * TABLE_US as f64, (p1 - p0) / TABLE_US as f64))
    }
}

/// A drone displacement (px) tabulated every [`TABLE_US`] over a chunk, for cheap per-event
/// lookups.
#[derive(Clone, Debug)]
pub struct ChunkMotion {
    pub t0_us: i64,
    pub disp: Vec<[f64; 2]>,
}

impl ChunkMotion {
    pub fn new(f: impl Fn(f64) -> [f64; 2], t0_us: i64, len_us: i64) -> ChunkMotion {
        let n = (len_us / TABLE_US + 1) as usize;
        ChunkMotion { t0_us, disp: (0..n).map(|i| f((t0_us + i as i64 * TABLE_US) as f64)).collect() }
    }

    /// Displacement at `t_us` (linear between nodes, clamped to the chunk).
    #[inline]
    pub fn at(&self, t_us: f64) -> [f64; 2] {
        let last = self.disp.len() - 1;
        let x = ((t_us - self.t0_us as f64) / TABLE_US as f64).clamp(0.0, last as f64);
        let i = (x as usize).min(last.saturating_sub(1));
        let f = x - i as f64;
        let (a, b) = (self.disp[i], self.disp[(i + 1).min(last)]);
        [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])]
    }
}

/// Reads `t_us,propeller,rpm` lines (header optional) into per-propeller series.
pub fn read_series(path: &std::path::Path, propellers: u32) -> Result<Vec<Vec<(i64, f64)>>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read speed series `{}`: {e}", path.display()))?;
    let mut out = vec![Vec::new(); propellers as usize];
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') || line.chars().next().is_some_and(|c| c.is_ascii_alphabetic()) {
            continue;
        }
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        let bad = || format!("{}: line {}: expected `t_us,propeller,rpm`, got `{line}`", path.display(), n + 1);
        if f.len() < 3 {
            return Err(bad());
        }
        let t: i64 = f[0].parse().map_err(|_| bad())?;
        let k: usize = f[1].parse().map_err(|_| bad())?;
        let rpm: f64 = f[2].parse().map_err(|_| bad())?;
        if k >= out.len() || !(0.0..=60_000.0).contains(&rpm) {
            return Err(format!("{}: line {}: propeller {k} / rpm {rpm} out of range", path.display(), n + 1));
        }
        if out[k].last().is_some_and(|(last, _)| *last > t) {
            return Err(format!("{}: line {}: time goes back for propeller {k}", path.display(), n + 1));
        }
        out[k].push((t, rpm));
    }
    if let Some(k) = out.iter().position(Vec::is_empty) {
        return Err(format!("{}: no samples for propeller {k}", path.display()));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_phase_is_linear_and_invertible_across_chunks() {
        let w = rpm_to_rad_s(3000.0);
        let s = Speed::Constant(w);
        let c0 = ChunkPhase::new(&s, 0, 1000, 0.0);
        let c1 = c0.next(&s, 1000);
        assert_eq!(c1.t0_us, 1000);
        assert!((c1.at(1500.0) - w * 1.5e-3).abs() < 1e-12);
        let t = c1.time_of(w * 1.25e-3).unwrap();
        assert!((t - 1250.0).abs() < 1e-6, "{t}");
        assert_eq!(c0.time_of(w * 1.25e-3), None);
    }

    #[test]
    fn ramp_phase_matches_closed_form() {
        let s = Speed::Ramp { from: 100.0, to: 300.0, t0_us: 0.0, t1_us: 1e6 };
        let mut c = ChunkPhase::new(&s, 0, 1000, 0.0);
        for _ in 1..1000 {
            c = c.next(&s, 1000);
        }
        // The integral of 100 + 200 t over [0, 1] s is 200 rad.
        assert!((c.end() - 200.0).abs() < 1e-9, "{}", c.end());
    }
}
