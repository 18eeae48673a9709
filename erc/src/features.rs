//! The features of paper section 4.1: per propeller, the squared speed `x = ω²` over a window
//! of `T_h`, low-pass filtered, summarised by five numbers.
//!
//! Choices where the paper is silent (each a field of [`FeatureParams`]):
//! - The window is resampled on a uniform grid at `resample_hz` (linear between speed
//!   samples, held at the ends) because speed estimates arrive irregularly (adaptive batches,
//!   ESC logs); a window needs `min_samples` real samples of every propeller.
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
//!
//! Feature order: signal by signal (propellers in the airframe's fixed order; for
//! `Differential` the collective first), each `mean`, `std`, `dominant_hz`, `energy`, `entropy`.

use biquad::{Biquad, Coefficients, DirectForm2Transposed, Hertz, Q_BUTTERWORTH_F64, Type};
use realfft::RealFftPlanner;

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
}

impl Signals {
    /// How many signals `propellers` rotors give.
    pub fn count(self, propellers: usize) -> usize {
        match self {
            Signals::Rotors => propellers,
            Signals::Differential => propellers + 1,
        }
    }

    /// Mixes per-propeller `ω²` series (equal lengths) into the signals.
    fn mix(self, squared: Vec<Vec<f64>>) -> Vec<Vec<f64>> {
        match self {
            Signals::Rotors => squared,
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
        }
    }
}

impl FeatureParams {
    /// Features per window for `propellers` rotors.
    pub fn feature_count(&self, propellers: usize) -> usize {
        5 * self.signals.count(propellers)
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
/// (`(t_us, rpm)`, time-sorted); `None` when a propeller has fewer than `min_samples`
/// samples in the window.
pub fn window_features(
    series: &[Vec<(i64, f64)>],
    t_end_us: i64,
    p: &FeatureParams,
    planner: &mut RealFftPlanner<f64>,
) -> Option<Vec<f64>> {
    let t0 = t_end_us - p.window_us;
    let n = ((p.window_us as f64 * 1e-6 * p.resample_hz).round() as usize).max(1);
    let mut squared_series = Vec::with_capacity(series.len());
    for s in series {
        let (first, end) = (s.partition_point(|x| x.0 <= t0), s.partition_point(|x| x.0 <= t_end_us));
        if end - first < p.min_samples || s.is_empty() {
            return None;
        }
        // The window's samples and one on each side bound every interpolation in it.
        let around = &s[first.saturating_sub(1)..(end + 1).min(s.len())];
        let squared: Vec<(i64, f64)> = around.iter().map(|&(t, r)| (t, r * r)).collect();
        squared_series.push((0..n).map(|i| interpolate(&squared, t0 as f64 + (i + 1) as f64 * 1e6 / p.resample_hz)).collect());
    }
    let mut out = Vec::with_capacity(p.feature_count(series.len()));
    for mut x in p.signals.mix(squared_series) {
        if let Some(fc) = p.cutoff_hz {
            low_pass(&mut x, p.resample_hz, fc, p.zero_phase);
        }
        out.extend(signal_features(&x, p.resample_hz, planner));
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
}
