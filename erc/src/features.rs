//! The features of paper section 4.1: per propeller, the squared speed `x = ω²` over a window
//! of `T_h`, low-pass filtered, summarised by five numbers.
//!
//! Choices where the paper is silent (each a field of [`FeatureParams`]):
//! - The window is resampled on a uniform grid at `resample_hz` (linear between speed
//!   samples, held after the last one: no sample after the window's end is used, so a
//!   prediction needs nothing measured after it) because speed estimates arrive irregularly
//!   (adaptive batches, ESC logs); a window needs `min_samples` real samples of every
//!   propeller.
//! - The low-pass is a causal second-order Butterworth (biquad) at `cutoff_hz`, started at
//!   the window's first value (no start-up transient); `zero_phase` runs it forward and back
//!   instead (offline only: the latency figures use the causal path).
//! - Spectra use a periodic Hann window on the mean-removed signal; bins `1..=N/2` (DC
//!   excluded). Energy is `Σ |X_k|² / N²`; entropy is that spectrum's Shannon entropy over
//!   `ln(N/2)` (0 for a pure tone in one bin, 1 for flat).
//!
//! - `signals`: which signals the five features describe. [`Signals::Rotors`] is the paper's
//!   reading, each propeller's `ω²`. [`Signals::Differential`] (our extension) mixes them
//!   first into the collective `c = mean_i ω_i²` and each propeller's relative deviation
//!   `ω_i² / c − 1`. A motion's signature is mostly in the rotors' differences (torques) and
//!   those are a few per cent of `ω²`: standardised per rotor they drown in the collective's
//!   swings, while as their own signals they get their own scale; the deviations are also
//!   dimensionless, so a heavier flight or another airframe shifts only the collective.
//!   [`Signals::Body`] (our extension) mixes them by the airframe's geometry instead, into
//!   what the flight controller commanded: the collective and the roll, pitch and yaw torque
//!   shares (each `Σ a_i ω_i² / Σ ω_i²` with `a_i` the rotor's lateral and longitudinal unit
//!   arm and its spin). The rotors' differences that are not torques (on a hexacopter, the
//!   front-back gradient that wind puts on the rotors cancels in the alternating yaw sum)
//!   then no longer hide the yaw signature. Needs the [`RotorArm`] layout of the airframe.
//! - `statistics`: which of the five numbers describe each signal (default all five, the
//!   paper's). On noisy, sparse speed estimates the spectral three of a torque share are
//!   mostly noise, which an RBF kernel weighs like the rest.
//!
//! - `history_us` (our extension): for each lag `L`, the change of every feature since the
//!   window that ended `L` earlier (`f(t) − f(t − L)`), appended after the window's own
//!   features. Causal (only speeds already measured), so the latency is unchanged. Why: in
//!   steady wind a hover and a slow translation ask the rotors for the same thing (they feel
//!   airspeed, not ground speed); what separates them is how the speeds got there, which the
//!   window alone does not see. A window whose lagged window lacks samples is skipped.
//!
//! Feature order: signal by signal (propellers in the airframe's fixed order; for
//! `Differential` the collective first; for `Body` collective, roll, pitch, yaw), each with
//! the chosen statistics in the order `mean`, `std`, `dominant_hz`, `energy`, `entropy`; then
//! the same block of changes for each lag in `history_us`'s order.

use biquad::{Biquad, Coefficients, DirectForm2Transposed, Hertz, Q_BUTTERWORTH_F64, Type};
use realfft::RealFftPlanner;

/// The longest history lag, µs (10 min, as long as a window may be).
pub const MAX_HISTORY_US: i64 = 600_000_000;

/// History lags given in ms (`history_ms`, `--history-ms`), as `history_us`.
pub fn lags_from_ms(ms: &[f64]) -> Vec<i64> {
    ms.iter().map(|ms| (ms * 1e3).round() as i64).collect()
}

/// Names of the five features of one signal, in order.
pub const FEATURE_NAMES: [&str; 5] = ["mean", "std", "dominant_hz", "energy", "entropy"];

/// The signals the features describe: see the module doc.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Signals {
    /// Each propeller's squared speed (the paper's).
    #[default]
    Rotors,
    /// The collective squared speed and each propeller's relative deviation from it.
    Differential,
    /// The collective squared speed and the roll, pitch and yaw torque shares (needs the
    /// rotor layout).
    Body,
}

/// Where a rotor sits in the body frame (x forward, y as the airframe defines it) and which
/// way it spins (+1 or -1): what [`Signals::Body`] mixes by. Only directions and signs
/// matter, so any consistent frame serves.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RotorArm {
    pub x_m: f64,
    pub y_m: f64,
    /// +1 or -1: rotors that spin the same way share a sign.
    pub spin: f64,
}

/// One of the five numbers that describe a signal.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Statistic {
    Mean,
    Std,
    DominantHz,
    Energy,
    Entropy,
}

impl Statistic {
    /// All five, in feature order (the paper's set).
    pub const ALL: [Statistic; 5] = [Statistic::Mean, Statistic::Std, Statistic::DominantHz, Statistic::Energy, Statistic::Entropy];

    pub fn name(self) -> &'static str {
        FEATURE_NAMES[self as usize]
    }

    pub fn parse(name: &str) -> Option<Statistic> {
        Self::ALL.into_iter().find(|s| s.name() == name)
    }
}

impl Signals {
    /// How many signals `propellers` rotors give.
    pub fn count(self, propellers: usize) -> usize {
        match self {
            Signals::Rotors => propellers,
            Signals::Differential => propellers + 1,
            Signals::Body => 4,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Signals::Rotors => "rotors",
            Signals::Differential => "differential",
            Signals::Body => "body",
        }
    }

    pub fn parse(name: &str) -> Option<Signals> {
        [Signals::Rotors, Signals::Differential, Signals::Body].into_iter().find(|s| s.name() == name)
    }

    /// Mixes per-propeller `ω²` series (equal lengths) into the signals; `layout` has one arm
    /// per series (checked by [`FeatureParams::check_for`]).
    fn mix(self, squared: Vec<Vec<f64>>, layout: &[RotorArm]) -> Vec<Vec<f64>> {
        match self {
            Signals::Rotors => squared,
            Signals::Body => {
                let n = squared.first().map_or(0, Vec::len);
                let k = squared.len() as f64;
                let unit: Vec<[f64; 3]> = layout
                    .iter()
                    .map(|a| {
                        let r = a.x_m.hypot(a.y_m);
                        [a.y_m / r, a.x_m / r, a.spin.signum()]
                    })
                    .collect();
                let mut signals = vec![vec![0.0; n]; 4];
                for i in 0..n {
                    let total: f64 = squared.iter().map(|s| s[i]).sum();
                    signals[0][i] = total / k;
                    if total > 0.0 {
                        for (axis, signal) in signals[1..].iter_mut().enumerate() {
                            signal[i] = squared.iter().zip(&unit).map(|(s, u)| s[i] * u[axis]).sum::<f64>() / total;
                        }
                    }
                }
                signals
            }
            Signals::Differential => {
                let n = squared.first().map_or(0, Vec::len);
                let k = squared.len() as f64;
                let collective: Vec<f64> = (0..n).map(|i| squared.iter().map(|s| s[i]).sum::<f64>() / k).collect();
                let deviations: Vec<Vec<f64>> = squared
                    .iter()
                    .map(|s| s.iter().zip(&collective).map(|(v, c)| if *c > 0.0 { v / c - 1.0 } else { 0.0 }).collect())
                    .collect();
                std::iter::once(collective).chain(deviations).collect()
            }
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct FeatureParams {
    /// Window length `T_h`, µs.
    pub window_us: i64,
    pub resample_hz: f64,
    /// Low-pass cutoff, Hz (below `resample_hz / 2`); `None` leaves the signal unfiltered.
    pub cutoff_hz: Option<f64>,
    pub zero_phase: bool,
    pub min_samples: usize,
    pub signals: Signals,
    /// One arm per propeller, in propeller order; used by [`Signals::Body`] only.
    pub layout: Vec<RotorArm>,
    /// Which statistics describe each signal: distinct, in [`Statistic::ALL`]'s order.
    pub statistics: Vec<Statistic>,
    /// Lags (µs, > 0) of the feature changes appended to each window: see the module doc.
    pub history_us: Vec<i64>,
}

impl Default for FeatureParams {
    fn default() -> Self {
        FeatureParams {
            window_us: 100_000,
            resample_hz: 300.0,
            cutoff_hz: Some(50.0),
            zero_phase: false,
            min_samples: 2,
            signals: Signals::Rotors,
            layout: Vec::new(),
            statistics: Statistic::ALL.to_vec(),
            history_us: Vec::new(),
        }
    }
}

impl FeatureParams {
    /// Features per window for `propellers` rotors.
    pub fn feature_count(&self, propellers: usize) -> usize {
        self.statistics.len() * self.signals.count(propellers) * (1 + self.history_us.len())
    }

    /// The features' names, in order (`rotor0_mean`, ..., or `yaw_std` for body signals).
    pub fn feature_names(&self, propellers: usize) -> Vec<String> {
        let signals: Vec<String> = match self.signals {
            Signals::Rotors => (0..propellers).map(|i| format!("rotor{i}")).collect(),
            Signals::Differential => {
                std::iter::once("collective".to_string()).chain((0..propellers).map(|i| format!("deviation{i}"))).collect()
            }
            Signals::Body => ["collective", "roll", "pitch", "yaw"].map(String::from).to_vec(),
        };
        let own: Vec<String> = signals.iter().flat_map(|s| self.statistics.iter().map(move |st| format!("{s}_{}", st.name()))).collect();
        let changes = self.history_us.iter().flat_map(|lag| own.iter().map(move |f| format!("{f}_change_{}ms", *lag as f64 / 1e3)));
        own.iter().cloned().chain(changes).collect()
    }

    /// What these settings need of `propellers` speed series: [`Self::check_statistics`]
    /// and, for body signals, [`Self::check_layout`].
    pub fn check_for(&self, propellers: usize) -> Result<(), crate::ClassifyError> {
        self.check_statistics()?;
        self.check_history()?;
        if self.signals == Signals::Body { self.check_layout(Some(propellers)) } else { Ok(()) }
    }

    /// Statistics to compute: distinct, in [`Statistic::ALL`]'s order.
    pub fn check_statistics(&self) -> Result<(), crate::ClassifyError> {
        if self.statistics.is_empty() || self.statistics.windows(2).any(|w| w[0] >= w[1]) {
            return Err(crate::ClassifyError::Features(format!(
                "statistics {:?}: expected distinct ones of mean, std, dominant_hz, energy, entropy in that order",
                self.statistics.iter().map(|s| s.name()).collect::<Vec<_>>()
            )));
        }
        Ok(())
    }

    /// History lags: above 0 and at most [`MAX_HISTORY_US`], distinct.
    pub fn check_history(&self) -> Result<(), crate::ClassifyError> {
        let mut sorted = self.history_us.clone();
        sorted.sort_unstable();
        sorted.dedup();
        if self.history_us.iter().any(|&l| l <= 0 || l > MAX_HISTORY_US) || sorted.len() != self.history_us.len() {
            return Err(crate::ClassifyError::Features(format!(
                "history lags {:?} ms: expected distinct lags above 0 and at most {} ms",
                self.history_us.iter().map(|l| *l as f64 / 1e3).collect::<Vec<_>>(),
                MAX_HISTORY_US / 1000
            )));
        }
        Ok(())
    }

    /// Every arm points somewhere and spins ±1, and there is one per propeller when their
    /// count is known.
    pub fn check_layout(&self, propellers: Option<usize>) -> Result<(), crate::ClassifyError> {
        let bad = |m: String| Err(crate::ClassifyError::Features(m));
        if let Some(n) = propellers
            && self.layout.len() != n
        {
            return bad(format!("body signals: the rotor layout has {} arms for {n} propellers", self.layout.len()));
        }
        let usable = |a: &RotorArm| a.x_m.is_finite() && a.y_m.is_finite() && a.x_m.hypot(a.y_m) > 0.0 && a.spin.abs() == 1.0;
        if let Some((i, a)) = self.layout.iter().enumerate().find(|(_, a)| !usable(a)) {
            return bad(format!("rotor layout arm {i}: {a:?}: expected a finite position off the centre and spin +1 or -1"));
        }
        Ok(())
    }
}

/// The five features of one uniformly sampled signal (`fs` Hz): see the module doc.
pub fn signal_features(x: &[f64], fs: f64, planner: &mut RealFftPlanner<f64>) -> [f64; 5] {
    let n = x.len();
    let mean = x.iter().sum::<f64>() / n as f64;
    let std = (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64).sqrt();
    if n < 4 {
        return [mean, std, 0.0, 0.0, 0.0];
    }
    let fft = planner.plan_fft_forward(n);
    let mut input: Vec<f64> =
        x.iter().enumerate().map(|(i, v)| (v - mean) * (0.5 - 0.5 * (std::f64::consts::TAU * i as f64 / n as f64).cos())).collect();
    let mut spectrum = fft.make_output_vec();
    if fft.process(&mut input, &mut spectrum).is_err() {
        return [mean, std, 0.0, 0.0, 0.0];
    }
    let power: Vec<f64> = spectrum[1..=n / 2].iter().map(|c| c.norm_sqr()).collect();
    let total: f64 = power.iter().sum();
    let (peak, _) = power.iter().enumerate().fold((0, -1.0), |best, (i, &p)| if p > best.1 { (i, p) } else { best });
    let dominant_hz = (peak + 1) as f64 * fs / n as f64;
    let entropy = if total > 0.0 && power.len() > 1 {
        -power.iter().filter(|&&p| p > 0.0).map(|&p| p / total * (p / total).ln()).sum::<f64>() / (power.len() as f64).ln()
    } else {
        0.0
    };
    [mean, std, dominant_hz, total / (n * n) as f64, entropy]
}

/// Linear interpolation of time-sorted `(t_us, v)` at `t` (held at the ends).
fn interpolate(s: &[(i64, f64)], t: f64) -> f64 {
    let i = s.partition_point(|p| (p.0 as f64) <= t);
    if i == 0 {
        return s[0].1;
    }
    if i == s.len() {
        return s[s.len() - 1].1;
    }
    let ((t0, v0), (t1, v1)) = (s[i - 1], s[i]);
    v0 + (v1 - v0) * (t - t0 as f64) / (t1 - t0) as f64
}

/// The low-pass of the module doc, in place.
pub fn low_pass(x: &mut [f64], fs: f64, cutoff_hz: f64, zero_phase: bool) {
    let (Ok(fs), Ok(f0)) = (Hertz::<f64>::from_hz(fs), Hertz::<f64>::from_hz(cutoff_hz)) else { return };
    let Ok(c) = Coefficients::<f64>::from_params(Type::LowPass, fs, f0, Q_BUTTERWORTH_F64) else { return };
    let pass = |x: &mut [f64], reverse: bool| {
        let mut f = DirectForm2Transposed::<f64>::new(c);
        let idx: Vec<usize> = if reverse { (0..x.len()).rev().collect() } else { (0..x.len()).collect() };
        let start = x[idx[0]];
        for i in idx {
            x[i] = f.run(x[i] - start) + start;
        }
    };
    if x.is_empty() {
        return;
    }
    pass(x, false);
    if zero_phase {
        pass(x, true);
    }
}

/// Features of the window ending at `t_end_us` over every propeller's speed series
/// (`(t_us, rpm)`, time-sorted), with the changes since each `history_us` lag; `None` when a
/// propeller has fewer than `min_samples` samples in the window or in a lagged one.
pub fn window_features(
    series: &[Vec<(i64, f64)>],
    t_end_us: i64,
    p: &FeatureParams,
    planner: &mut RealFftPlanner<f64>,
) -> Option<Vec<f64>> {
    let mut out = own_features(series, t_end_us, p, planner)?;
    let own = out.len();
    out.reserve(own * p.history_us.len());
    for &lag in &p.history_us {
        let past = own_features(series, t_end_us - lag, p, planner)?;
        for i in 0..own {
            out.push(out[i] - past[i]);
        }
    }
    Some(out)
}

/// The window's own features (no history).
fn own_features(series: &[Vec<(i64, f64)>], t_end_us: i64, p: &FeatureParams, planner: &mut RealFftPlanner<f64>) -> Option<Vec<f64>> {
    let t0 = t_end_us - p.window_us;
    let n = ((p.window_us as f64 * 1e-6 * p.resample_hz).round() as usize).max(1);
    let mut squared_series = Vec::with_capacity(series.len());
    for s in series {
        let (first, end) = (s.partition_point(|x| x.0 <= t0), s.partition_point(|x| x.0 <= t_end_us));
        if end - first < p.min_samples || s.is_empty() {
            return None;
        }
        // The window's samples and the one before it: every interpolation in the window is
        // bounded, and after the last sample the value is held (the next sample is the
        // future when the window closes).
        let around = &s[first.saturating_sub(1)..end];
        let squared: Vec<(i64, f64)> = around.iter().map(|&(t, r)| (t, r * r)).collect();
        squared_series.push((0..n).map(|i| interpolate(&squared, t0 as f64 + (i + 1) as f64 * 1e6 / p.resample_hz)).collect());
    }
    let mut out = Vec::with_capacity(p.statistics.len() * p.signals.count(series.len()));
    for mut x in p.signals.mix(squared_series, &p.layout) {
        if let Some(fc) = p.cutoff_hz {
            low_pass(&mut x, p.resample_hz, fc, p.zero_phase);
        }
        let all = signal_features(&x, p.resample_hz, planner);
        out.extend(p.statistics.iter().map(|&s| all[s as usize]));
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pure_tone_has_the_features_computed_by_hand() {
        // 64 samples at 320 Hz of 3 + 2 sin(2π 25 t): 25 Hz is bin 5 exactly.
        let (n, fs, f, a, c) = (64usize, 320.0, 25.0, 2.0, 3.0);
        let x: Vec<f64> = (0..n).map(|i| c + a * (std::f64::consts::TAU * f * i as f64 / fs).sin()).collect();
        let [mean, std, dom, energy, entropy] = signal_features(&x, fs, &mut RealFftPlanner::new());
        assert!((mean - c).abs() < 1e-12, "{mean}");
        assert!((std - a / 2f64.sqrt()).abs() < 1e-12, "{std}");
        assert_eq!(dom, f);
        // A Hann-windowed tone on a bin puts A N / 4 in its bin and A N / 8 in each neighbour.
        let peak = a * n as f64 / 4.0;
        let expected_energy = (peak * peak * 1.5) / (n * n) as f64;
        assert!((energy - expected_energy).abs() < 1e-9, "{energy} vs {expected_energy}");
        let p = [1.0 / 6.0, 4.0 / 6.0, 1.0 / 6.0];
        let expected_entropy = -p.iter().map(|q: &f64| q * q.ln()).sum::<f64>() / ((n / 2) as f64).ln();
        assert!((entropy - expected_entropy).abs() < 1e-9, "{entropy} vs {expected_entropy}");
    }

    #[test]
    fn low_pass_keeps_steady_signals_and_cuts_fast_ones() {
        let fs = 300.0;
        let mut steady = vec![5.0; 100];
        low_pass(&mut steady, fs, 30.0, false);
        assert!(steady.iter().all(|v| (v - 5.0).abs() < 1e-12), "no start-up transient");
        let tone = |f: f64| (0..300).map(|i| (std::f64::consts::TAU * f * i as f64 / fs).sin()).collect::<Vec<f64>>();
        let (mut slow, mut fast) = (tone(5.0), tone(120.0));
        low_pass(&mut slow, fs, 30.0, false);
        low_pass(&mut fast, fs, 30.0, false);
        let amp = |x: &[f64]| x[150..].iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(amp(&slow) > 0.95 && amp(&fast) < 0.1, "{} {}", amp(&slow), amp(&fast));
    }

    #[test]
    fn windows_need_samples_of_every_propeller() {
        let p = FeatureParams { window_us: 100_000, ..FeatureParams::default() };
        let a: Vec<(i64, f64)> = (0..100).map(|i| (i * 5000, 6000.0)).collect();
        let sparse = vec![(0, 6000.0), (400_000, 6000.0)];
        let mut planner = RealFftPlanner::new();
        let f = window_features(&[a.clone(), a.clone()], 300_000, &p, &mut planner).expect("dense");
        assert_eq!(f.len(), 10);
        assert!((f[0] - 6000.0f64.powi(2)).abs() < 1e-3 && f[1].abs() < 1e-3);
        assert!(window_features(&[a, sparse], 300_000, &p, &mut planner).is_none());
    }

    #[test]
    fn differential_signals_are_the_collective_and_relative_deviations() {
        // Two rotors held at 3000 and 4000 RPM: c = (9e6 + 16e6) / 2, deviations ∓0.28.
        let p = FeatureParams { signals: Signals::Differential, cutoff_hz: None, ..FeatureParams::default() };
        let held = |rpm: f64| (0..100).map(|i| (i * 5000, rpm)).collect::<Vec<(i64, f64)>>();
        let f = window_features(&[held(3000.0), held(4000.0)], 300_000, &p, &mut RealFftPlanner::new()).expect("dense");
        assert_eq!(f.len(), p.feature_count(2));
        assert_eq!(f.len(), 15);
        assert!((f[0] - 12.5e6).abs() < 1e-6, "collective {}", f[0]);
        assert!((f[5] + 0.28).abs() < 1e-12 && (f[10] - 0.28).abs() < 1e-12, "{} {}", f[5], f[10]);
        assert!(f[1].abs() < 1e-9 && f[6].abs() < 1e-12, "held signals have no spread");
    }

    fn hex_layout() -> Vec<RotorArm> {
        // Bearings 30..330 deg every 60 deg, spins alternating (a hexacopter X).
        (0..6)
            .map(|i: usize| {
                let b = (30.0 + 60.0 * i as f64).to_radians();
                RotorArm { x_m: 0.25 * b.cos(), y_m: 0.25 * b.sin(), spin: if i.is_multiple_of(2) { 1.0 } else { -1.0 } }
            })
            .collect()
    }

    #[test]
    fn body_signals_are_the_collective_and_the_torque_shares() {
        let layout = hex_layout();
        let p = FeatureParams {
            signals: Signals::Body,
            layout: layout.clone(),
            statistics: vec![Statistic::Mean],
            cutoff_hz: None,
            ..FeatureParams::default()
        };
        let held = |rpm: f64| (0..100).map(|i| (i * 5000, rpm)).collect::<Vec<(i64, f64)>>();
        let mut planner = RealFftPlanner::new();
        let level = window_features(&vec![held(3000.0); 6], 300_000, &p, &mut planner).expect("dense");
        assert_eq!(level.len(), 4);
        assert!((level[0] - 9e6).abs() < 1e-6 && level[1..].iter().all(|v| v.abs() < 1e-12), "{level:?}");
        // The +1 rotors at 2 x the squared speed of the others: yaw share (2 - 1) 3 / (3 (2 + 1)) = 1/3.
        let rpm = |i: usize| if i.is_multiple_of(2) { 3000.0 * 2f64.sqrt() } else { 3000.0 };
        let yawing: Vec<_> = (0..6).map(|i| held(rpm(i))).collect();
        let f = window_features(&yawing, 300_000, &p, &mut planner).expect("dense");
        assert!((f[0] - 13.5e6).abs() < 1e-3, "collective {}", f[0]);
        assert!((f[3] - 1.0 / 3.0).abs() < 1e-9, "yaw share {}", f[3]);
        assert!(f[1].abs() < 1e-9 && f[2].abs() < 1e-9, "alternating spins put no roll or pitch: {f:?}");
        // The front pair (bearings 30 and 330: x > 0) faster tilts pitch, not yaw (one of each spin).
        let pitching: Vec<_> = (0..6).map(|i| held(if i == 0 || i == 5 { 3000.0 * 2f64.sqrt() } else { 3000.0 })).collect();
        let f = window_features(&pitching, 300_000, &p, &mut planner).expect("dense");
        assert!(f[2] > 0.1 && f[1].abs() < 1e-9 && f[3].abs() < 1e-9, "{f:?}");
        assert_eq!(p.feature_names(6), ["collective_mean", "roll_mean", "pitch_mean", "yaw_mean"]);
    }

    #[test]
    fn a_window_uses_no_sample_after_its_end() {
        // 3000 RPM up to 200 ms, 9000 at 300 ms: the window ending at 290 ms holds 3000.
        let s = vec![(0, 3000.0), (100_000, 3000.0), (200_000, 3000.0), (300_000, 9000.0)];
        let p = FeatureParams { cutoff_hz: None, min_samples: 1, statistics: vec![Statistic::Mean], ..FeatureParams::default() };
        let f = window_features(&[s], 290_000, &p, &mut RealFftPlanner::new()).expect("one sample");
        assert_eq!(f, vec![9e6], "the sample at 300 ms leaked into the window ending at 290 ms");
    }

    #[test]
    fn history_appends_each_feature_change_since_the_lagged_window() {
        // One rotor at 3000 RPM until 1 s, then 4000: a 0.5 s window ending at 1.8 s against
        // the one 1 s earlier (ending at 0.8 s) changed its mean by 16e6 - 9e6.
        let step: Vec<(i64, f64)> = (0..400).map(|i| (i * 5000, if i * 5000 < 1_000_000 { 3000.0 } else { 4000.0 })).collect();
        let p = FeatureParams {
            window_us: 500_000,
            cutoff_hz: None,
            statistics: vec![Statistic::Mean, Statistic::Std],
            history_us: vec![1_000_000],
            ..FeatureParams::default()
        };
        let mut planner = RealFftPlanner::new();
        let f = window_features(std::slice::from_ref(&step), 1_800_000, &p, &mut planner).expect("dense");
        assert_eq!(f.len(), p.feature_count(1));
        assert_eq!(f.len(), 4);
        assert!((f[0] - 16e6).abs() < 1e-6 && f[1].abs() < 1e-6, "own window: {f:?}");
        assert!((f[2] - 7e6).abs() < 1e-6 && f[3].abs() < 1e-6, "changes: {f:?}");
        assert_eq!(p.feature_names(1), ["rotor0_mean", "rotor0_std", "rotor0_mean_change_1000ms", "rotor0_std_change_1000ms"]);
        // The lagged window would end before the first sample: no features.
        assert!(window_features(std::slice::from_ref(&step), 900_000, &p, &mut planner).is_none());
        for bad in [vec![0], vec![-5], vec![1000, 1000], vec![i64::MAX]] {
            assert!(FeatureParams { history_us: bad.clone(), ..FeatureParams::default() }.check_for(1).is_err(), "{bad:?}");
        }
    }

    #[test]
    fn statistics_pick_features_and_bad_settings_are_named() {
        let held = |rpm: f64| (0..100).map(|i| (i * 5000, rpm + (i as f64).sin())).collect::<Vec<(i64, f64)>>();
        let mut planner = RealFftPlanner::new();
        let all = window_features(&[held(3000.0)], 300_000, &FeatureParams::default(), &mut planner).expect("dense");
        let some = FeatureParams { statistics: vec![Statistic::Std, Statistic::Entropy], ..FeatureParams::default() };
        let picked = window_features(&[held(3000.0)], 300_000, &some, &mut planner).expect("dense");
        assert_eq!(picked, vec![all[1], all[4]]);
        let unordered = FeatureParams { statistics: vec![Statistic::Std, Statistic::Mean], ..FeatureParams::default() };
        assert!(unordered.check_for(1).is_err());
        let body = FeatureParams { signals: Signals::Body, layout: hex_layout(), ..FeatureParams::default() };
        assert!(body.check_for(6).is_ok());
        let e = body.check_for(4).expect_err("4 propellers, 6 arms").to_string();
        assert!(e.contains("6 arms for 4 propellers"), "{e}");
        let mut spun = hex_layout();
        spun[2].spin = 0.5;
        let e =
            FeatureParams { signals: Signals::Body, layout: spun, ..FeatureParams::default() }.check_for(6).expect_err("spin").to_string();
        assert!(e.contains("arm 2"), "{e}");
    }
}
