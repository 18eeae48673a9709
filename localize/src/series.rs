//! Flights on the model's step grid: irregular speed samples, commands and positions brought
//! to one row per step of `1 / rate_hz`.

use crate::model::StepInput;

/// A flight sampled once per step.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Series {
    /// Step times, µs (the end of each step).
    pub t_us: Vec<i64>,
    /// Per step, per propeller, RPM.
    pub rpm: Vec<Vec<f64>>,
    /// Per step, the commanded basic motion (index into the six), if known.
    pub command: Vec<Option<usize>>,
    /// Per step, the true position, m: the targets when training.
    pub position: Vec<[f64; 3]>,
    /// Per step, the position the model's history is built from when it differs from
    /// `position` (empty: `position`): at inference the filter's own estimates, so training
    /// can show the model estimated histories (e.g. a GPS filter's) instead of the truth.
    pub history: Vec<[f64; 3]>,
}

impl Series {
    pub fn len(&self) -> usize {
        self.t_us.len()
    }

    pub fn is_empty(&self) -> bool {
        self.t_us.is_empty()
    }

    /// A flight on `grid`: per rotor its RPM already on the grid (`step_means`), per step the
    /// command in force at the step's end, and the track interpolated there (its history is
    /// the track).
    pub fn on_grid(grid: &Grid, per_rotor: &[Vec<f64>], command_at: impl Fn(i64) -> Option<usize>, track: &[(i64, [f64; 3])]) -> Series {
        let mut s = Series::default();
        for (i, t) in grid.times().into_iter().enumerate() {
            s.t_us.push(t);
            s.rpm.push(per_rotor.iter().map(|r| r[i]).collect());
            s.command.push(command_at(t));
            s.position.push(interpolate(track, t).unwrap_or([0.0; 3]));
        }
        s
    }

    /// The positions the history is built from.
    pub fn history_positions(&self) -> &[[f64; 3]] {
        if self.history.is_empty() { &self.position } else { &self.history }
    }

    /// Step `k` as a model input (`k ≥ 1`: the displacement needs the step before).
    pub fn step_input(&self, k: usize) -> StepInput {
        let h = self.history_positions();
        let (p, q) = (h[k], h[k - 1]);
        StepInput { command: self.command[k], rpm: self.rpm[k].clone(), displacement: [p[0] - q[0], p[1] - q[1], p[2] - q[2]] }
    }
}

/// Step grid: `n` steps of `dt_us` ending at `t0_us + (i + 1)·dt_us`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grid {
    pub t0_us: i64,
    pub dt_us: i64,
    pub n: usize,
}

impl Grid {
    /// Steps of `1 / rate_hz` covering `[t_start_us, t_end_us]`.
    pub fn covering(t_start_us: i64, t_end_us: i64, rate_hz: f64) -> Grid {
        let dt_us = ((1e6 / rate_hz).round() as i64).max(1);
        let n = ((t_end_us - t_start_us).max(0) / dt_us) as usize;
        Grid { t0_us: t_start_us, dt_us, n }
    }

    pub fn end_us(&self, i: usize) -> i64 {
        self.t0_us + (i as i64 + 1) * self.dt_us
    }

    pub fn times(&self) -> Vec<i64> {
        (0..self.n).map(|i| self.end_us(i)).collect()
    }
}

/// Mean of the samples `(t_us, value)` (sorted by time) falling in each step; a step without
/// samples holds the previous step's value (the first ones take the first sample's), so a
/// slow estimator is sampled and held, as a real-time consumer would see it.
pub fn step_means(samples: &[(i64, f64)], grid: &Grid) -> Vec<f64> {
    let mut out = Vec::with_capacity(grid.n);
    let mut j = samples.partition_point(|s| s.0 <= grid.t0_us);
    let mut held = samples.first().map_or(f64::NAN, |s| s.1);
    if j > 0 {
        held = samples[j - 1].1;
    }
    for i in 0..grid.n {
        let end = grid.end_us(i);
        let (mut sum, mut count) = (0.0, 0usize);
        while j < samples.len() && samples[j].0 <= end {
            sum += samples[j].1;
            count += 1;
            j += 1;
        }
        if count > 0 {
            held = sum / count as f64;
        }
        out.push(held);
    }
    out
}

/// The value of the latest of `known` (sorted `(t_us it is known from, value)`) at `t_us`,
/// `None` before the first: how a step sees the commands predicted so far.
pub fn held_at<T: Copy>(known: &[(i64, T)], t_us: i64) -> Option<T> {
    known[..known.partition_point(|k| k.0 <= t_us)].last().map(|k| k.1)
}

/// Linear interpolation of `(t_us, value)` (sorted) at `t_us`, clamped at the ends.
pub fn interpolate(samples: &[(i64, [f64; 3])], t_us: i64) -> Option<[f64; 3]> {
    let first = samples.first()?;
    let j = samples.partition_point(|s| s.0 <= t_us);
    if j == 0 {
        return Some(first.1);
    }
    if j == samples.len() {
        return samples.last().map(|s| s.1);
    }
    let (a, b) = (samples[j - 1], samples[j]);
    let w = (t_us - a.0) as f64 / (b.0 - a.0).max(1) as f64;
    Some([a.1[0] + w * (b.1[0] - a.1[0]), a.1[1] + w * (b.1[1] - a.1[1]), a.1[2] + w * (b.1[2] - a.1[2])])
}

/// Step index whose interval `(end − dt, end]` holds `t_us`, if inside the grid.
pub fn step_of(grid: &Grid, t_us: i64) -> Option<usize> {
    if t_us <= grid.t0_us {
        return None;
    }
    let i = ((t_us - grid.t0_us - 1) / grid.dt_us) as usize;
    (i < grid.n).then_some(i)
}
