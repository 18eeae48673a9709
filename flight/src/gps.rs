//! GPS receiver: fixes at a fixed rate, delivered after a latency, each the true position
//! plus a slowly varying bias and white noise.
//!
//! The bias is a first-order Gauss-Markov process per axis discretised exactly,
//! `b ← e^{−Δ/τ} b + σ_b √(1 − e^{−2Δ/τ}) n`, started in its stationary distribution (PX4's
//! SITL plugin leaves Δ out of the decay term; we do not). Presets: `consumer` ≈ 1-2 m
//! horizontal, 2-4 m vertical (consumer GNSS CEP); `rtk` ≈ 2 cm (NEO-M8P / ZED-F9P datasheets).

use nalgebra::Vector3;
use rand::Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

/// A receiver's error model.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct GpsModel {
    /// Fixes per second.
    pub rate_hz: f64,
    /// From measurement to delivery, s.
    pub latency_s: f64,
    /// Bias standard deviation, horizontal (per axis) and vertical, m.
    pub bias_sigma_h_m: f64,
    pub bias_sigma_v_m: f64,
    /// Bias correlation time, s.
    pub bias_tau_s: f64,
    /// White noise standard deviation, horizontal (per axis) and vertical, m.
    pub white_sigma_h_m: f64,
    pub white_sigma_v_m: f64,
}

impl GpsModel {
    /// A consumer receiver: 5 Hz, 120 ms latency (PX4 SITL), bias 1 m / 2 m with τ 30 s,
    /// white 0.5 m / 1 m.
    pub fn consumer() -> GpsModel {
        GpsModel {
            rate_hz: 5.0,
            latency_s: 0.12,
            bias_sigma_h_m: 1.0,
            bias_sigma_v_m: 2.0,
            bias_tau_s: 30.0,
            white_sigma_h_m: 0.5,
            white_sigma_v_m: 1.0,
        }
    }

    /// Per-axis total error variance (bias and white), m²: what a filter should assume for one
    /// fix when it does not model the bias.
    pub fn variance(&self) -> [f64; 3] {
        let h = self.bias_sigma_h_m.powi(2) + self.white_sigma_h_m.powi(2);
        [h, h, self.bias_sigma_v_m.powi(2) + self.white_sigma_v_m.powi(2)]
    }

    /// Per-axis variance of the white part alone, m².
    pub fn white_variance(&self) -> [f64; 3] {
        [self.white_sigma_h_m, self.white_sigma_h_m, self.white_sigma_v_m].map(|s| s * s)
    }

    /// Per-axis bias standard deviation, m.
    pub fn bias_sigma(&self) -> [f64; 3] {
        [self.bias_sigma_h_m, self.bias_sigma_h_m, self.bias_sigma_v_m]
    }

    /// The same total error per axis ([`Self::variance`]) as white noise alone, no bias.
    pub fn white_only(&self) -> GpsModel {
        let [h, _, v] = self.variance();
        GpsModel { bias_sigma_h_m: 0.0, bias_sigma_v_m: 0.0, white_sigma_h_m: h.sqrt(), white_sigma_v_m: v.sqrt(), ..*self }
    }

    /// An RTK receiver: 10 Hz, 50 ms, bias 1 cm / 2 cm (τ 30 s), white 1 cm / 2 cm.
    pub fn rtk() -> GpsModel {
        GpsModel {
            rate_hz: 10.0,
            latency_s: 0.05,
            bias_sigma_h_m: 0.01,
            bias_sigma_v_m: 0.02,
            bias_tau_s: 30.0,
            white_sigma_h_m: 0.01,
            white_sigma_v_m: 0.02,
        }
    }
}

/// One fix: when it was measured, when it arrives, where it says the drone is, and its error
/// split into bias and white parts (for checks; a receiver does not report them).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fix {
    pub t_measured_s: f64,
    pub t_delivered_s: f64,
    pub position: Vector3<f64>,
    pub bias: Vector3<f64>,
    pub white: Vector3<f64>,
}

/// A running receiver.
#[derive(Clone, Debug)]
pub struct Gps {
    model: GpsModel,
    bias: Vector3<f64>,
    next_fix: u64,
}

impl Gps {
    pub fn new(model: GpsModel, rng: &mut impl Rng) -> Gps {
        let bias = Vector3::new(
            model.bias_sigma_h_m * rng.sample::<f64, _>(StandardNormal),
            model.bias_sigma_h_m * rng.sample::<f64, _>(StandardNormal),
            model.bias_sigma_v_m * rng.sample::<f64, _>(StandardNormal),
        );
        Gps { model, bias, next_fix: 0 }
    }

    /// When the next fix is measured, s.
    pub fn next_time_s(&self) -> f64 {
        self.next_fix as f64 / self.model.rate_hz
    }

    /// Measures the fix due now from the true position.
    pub fn measure(&mut self, truth: &Vector3<f64>, rng: &mut impl Rng) -> Fix {
        let m = self.model;
        let t = self.next_time_s();
        if self.next_fix > 0 {
            let decay = (-1.0 / (m.rate_hz * m.bias_tau_s)).exp();
            let keep = (1.0 - decay * decay).sqrt();
            let sig = [m.bias_sigma_h_m, m.bias_sigma_h_m, m.bias_sigma_v_m];
            for (b, s) in self.bias.iter_mut().zip(sig) {
                *b = decay * *b + s * keep * rng.sample::<f64, _>(StandardNormal);
            }
        }
        let white = Vector3::new(
            m.white_sigma_h_m * rng.sample::<f64, _>(StandardNormal),
            m.white_sigma_h_m * rng.sample::<f64, _>(StandardNormal),
            m.white_sigma_v_m * rng.sample::<f64, _>(StandardNormal),
        );
        self.next_fix += 1;
        Fix { t_measured_s: t, t_delivered_s: t + m.latency_s, position: truth + self.bias + white, bias: self.bias, white }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn white_only_keeps_the_total_variance_without_bias() {
        let (m, w) = (GpsModel::consumer(), GpsModel::consumer().white_only());
        assert_eq!((w.bias_sigma_h_m, w.bias_sigma_v_m), (0.0, 0.0));
        for (a, b) in m.variance().iter().zip(w.variance()) {
            assert!((a - b).abs() < 1e-12, "{a} vs {b}");
        }
        assert_eq!((w.rate_hz, w.latency_s), (m.rate_hz, m.latency_s));
    }

    #[test]
    fn error_statistics_match_the_parameters() {
        let model = GpsModel::consumer();
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(9);
        // Many independent receivers of 600 s each: σ and lag-correlation of the bias are
        // unbiased in the ensemble.
        let (receivers, fixes) = (200, 3000);
        let lag = (model.bias_tau_s * model.rate_hz) as usize; // one correlation time
        let (mut bias2, mut white2, mut cross, mut lagged) = (0.0, 0.0, 0.0, 0usize);
        for _ in 0..receivers {
            let mut gps = Gps::new(model, &mut rng);
            let f: Vec<Fix> = (0..fixes).map(|_| gps.measure(&Vector3::zeros(), &mut rng)).collect();
            for (i, x) in f.iter().enumerate() {
                assert!((x.position - x.bias - x.white).norm() < 1e-12);
                bias2 += x.bias.x * x.bias.x;
                white2 += x.white.z * x.white.z;
                if i + lag < f.len() {
                    cross += x.bias.x * f[i + lag].bias.x;
                    lagged += 1;
                }
            }
        }
        let n = (receivers * fixes) as f64;
        let bias_sigma = (bias2 / n).sqrt();
        let white_sigma = (white2 / n).sqrt();
        let correlation = cross / lagged as f64 / (bias2 / n);
        assert!((bias_sigma / model.bias_sigma_h_m - 1.0).abs() < 0.05, "bias σ {bias_sigma}");
        assert!((white_sigma / model.white_sigma_v_m - 1.0).abs() < 0.02, "white σ {white_sigma}");
        // e^{-1} at one correlation time.
        assert!((correlation - (-1f64).exp()).abs() < 0.05, "correlation at τ: {correlation}");
        let gps = Gps::new(model, &mut rng);
        assert_eq!(gps.next_time_s(), 0.0);
    }
}
