//! Vertical acceleration from the propellers (our extension of paper section 4.2: "the real
//! velocities of a drone's propellers are fundamental in determining its kinematic state").
//!
//! A rotor's thrust is `k_f ω²`, so a level multirotor accelerates upward by
//! `a_z = (k_f / m) Σ ω² − g − drag`. [`ThrustModel`] is that law fitted by least squares on
//! training flights: `a_z = c₀ Σ rpm² + c₁ |v_z| v_z + c₂`, the quadratic term the vertical
//! drag and `c₂ = −g` (known, not fitted). Each flight's mass and rotor constant differ (the
//! simulator draws them ±5 % / ±3 %), so each training flight gets its own `c₀` and the model
//! keeps their mean and relative spread (`scale_sigma`, the prior of the EKF's thrust-scale
//! state, [`crate::kf::ThrustScale`]): pooling flights into one `c₀` would leave each flight a
//! constant acceleration error of a few tenths of m/s², which integrates without bound, and a
//! free `c₂` would absorb it as a wrong gravity. The residual about each flight's own fit is
//! the EKF's acceleration noise; tilt (a 10° bank changes `cos` by 1.5 %) is left in it.
//! Steps within `min_height_m` of a flight's lowest point are left out of the fit: on the
//! ground, contact forces, not thrust, decide the acceleration.

use crate::LocalizeError;
use crate::series::Series;

/// `a_z = coef[0] Σ rpm² + coef[1] |v_z| v_z + coef[2]`, m/s².
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct ThrustModel {
    pub coef: [f64; 3],
    /// Standard deviation of the fit's residual, m/s² (about each flight's own `coef[0]`).
    pub residual_sigma_mps2: f64,
    /// Steps the fit used.
    pub steps: usize,
    /// Relative standard deviation of the flights' own `coef[0]` about `coef[0]`, at least
    /// [`MIN_SCALE_SIGMA`] (0 in models fitted before it was: then the EKF does not model the
    /// scale).
    #[serde(default)]
    pub scale_sigma: f64,
    /// Standard deviation of the residual with every flight at `coef[0]`, m/s²: the noise of a
    /// filter that does not estimate its flight's scale (0 in models fitted before it was).
    #[serde(default)]
    pub common_scale_residual_mps2: f64,
}

/// Height above a flight's lowest point below which a step is on (or at) the ground, m.
pub const GROUND_M: f64 = 1.0;

/// Standard gravity, m/s².
pub const GRAVITY: f64 = 9.806_65;

/// The smallest prior spread of a flight's thrust scale the model records: a fit on one or two
/// flights cannot measure the spread, and a zero prior would switch the scale state off.
pub const MIN_SCALE_SIGMA: f64 = 0.01;

/// Flights with fewer airborne steps do not get a scale of their own in the fit.
const MIN_FLIGHT_STEPS: usize = 10;

/// `Σ rpm²` of a step's speeds, when there are some and all are known.
fn sum_rpm_squared(rpm: &[f64]) -> Option<f64> {
    let w: f64 = rpm.iter().map(|r| r * r).sum();
    (!rpm.is_empty() && w.is_finite()).then_some(w)
}

/// `Σ x·w / Σ w²` over a flight's rows: the part of column `k` that `Σ rpm²` explains.
fn projection(rows: &[[f64; 3]], k: usize) -> f64 {
    rows.iter().map(|r| r[0] * r[k]).sum::<f64>() / rows.iter().map(|r| r[0] * r[0]).sum::<f64>()
}

impl ThrustModel {
    /// The vertical acceleration over a step whose mean speeds are `rpm`, at vertical speed
    /// `vz` (NaN when a speed is missing).
    pub fn accel(&self, rpm: &[f64], vz: f64) -> f64 {
        self.thrust(rpm) + self.coef[1] * vz.abs() * vz + self.coef[2]
    }

    /// The thrust term `coef[0] Σ rpm²`, m/s²: the part a flight's thrust scale multiplies
    /// (NaN when a speed is missing or there is none).
    pub fn thrust(&self, rpm: &[f64]) -> f64 {
        sum_rpm_squared(rpm).map_or(f64::NAN, |w| self.coef[0] * w)
    }

    /// Fits on flights stepping `dt` seconds: each step's mean acceleration (from the true
    /// positions around it) plus `g` against its speeds' `Σ rpm²`, a slope per flight, and
    /// its true vertical speed's `|v_z| v_z`, one coefficient for all; airborne steps only (`z`
    /// at least `min_height_m` above the flight's lowest position: its pad, or for a stretch of
    /// a real log that starts in the air, the lowest it went).
    pub fn fit(flights: &[Series], dt: f64, min_height_m: f64) -> Result<ThrustModel, LocalizeError> {
        // Per flight, rows (Σ rpm², |v_z| v_z, a_z + g).
        let mut per_flight: Vec<Vec<[f64; 3]>> = Vec::new();
        let mut airborne = 0usize;
        for s in flights {
            let z: Vec<f64> = s.position.iter().map(|p| p[2]).collect();
            let ground = z.iter().copied().fold(f64::INFINITY, f64::min);
            if !ground.is_finite() {
                continue;
            }
            let mut rows = Vec::new();
            for i in 2..z.len().saturating_sub(1) {
                // Mean acceleration over step i (t_{i-1} .. t_i) from central velocities.
                let (v_end, v_start) = ((z[i + 1] - z[i - 1]) / (2.0 * dt), (z[i] - z[i - 2]) / (2.0 * dt));
                let accel = (v_end - v_start) / dt;
                let vz = (z[i] - z[i - 1]) / dt;
                if let Some(w) = sum_rpm_squared(&s.rpm[i])
                    && z[i - 1].min(z[i]) - ground >= min_height_m
                    && vz.is_finite()
                {
                    rows.push([w, vz.abs() * vz, accel + GRAVITY]);
                }
            }
            airborne += rows.len();
            // A flight whose rotors never turn has no slope to fit.
            if rows.len() >= MIN_FLIGHT_STEPS && rows.iter().any(|r| r[0] > 0.0) {
                per_flight.push(rows);
            }
        }
        if per_flight.is_empty() {
            return Err(LocalizeError::Data(format!(
                "no flight with {MIN_FLIGHT_STEPS} airborne steps and turning rotors to fit the thrust model on ({airborne} airborne steps in all)"
            )));
        }
        // With a slope per flight, the drag coefficient comes from what Σ rpm² leaves of the
        // drag feature and of the target in each flight (the Frisch-Waugh projection).
        let projected: Vec<(f64, f64)> = per_flight.iter().map(|rows| (projection(rows, 1), projection(rows, 2))).collect();
        let (mut uy, mut uu) = (0.0, 0.0);
        for (rows, &(pu, py)) in per_flight.iter().zip(&projected) {
            for r in rows {
                let (u, y) = (r[1] - pu * r[0], r[2] - py * r[0]);
                uy += u * y;
                uu += u * u;
            }
        }
        // Drag opposes the motion: a fit that says otherwise (a real log's inflow effects did)
        // would make the filter's vertical speed feed itself; it gets none instead.
        let drag = if uu > 0.0 { (uy / uu).min(0.0) } else { 0.0 };
        // A flight whose speeds say more thrust means less lift is left out, not the fit.
        // A flight's slope given the drag: the projection of `a_z + g − drag·u`.
        let (per_flight, slopes): (Vec<Vec<[f64; 3]>>, Vec<f64>) = per_flight
            .into_iter()
            .zip(projected)
            .filter_map(|(rows, (pu, py))| {
                let k = py - drag * pu;
                (k.is_finite() && k > 0.0).then_some((rows, k))
            })
            .unzip();
        if slopes.is_empty() {
            return Err(LocalizeError::Data("the thrust fit gave no flight a positive slope (speeds never change?)".into()));
        }
        let steps: usize = per_flight.iter().map(Vec::len).sum();
        let mean = slopes.iter().sum::<f64>() / slopes.len() as f64;
        let spread = (slopes.iter().map(|k| (k / mean - 1.0).powi(2)).sum::<f64>() / slopes.len() as f64).sqrt();
        let rms = |slope_of: &dyn Fn(usize) -> f64| {
            let sq: f64 = per_flight
                .iter()
                .enumerate()
                .flat_map(|(f, rows)| rows.iter().map(move |r| (f, r)))
                .map(|(f, r)| (r[2] - slope_of(f) * r[0] - drag * r[1]).powi(2))
                .sum();
            (sq / steps as f64).sqrt()
        };
        Ok(ThrustModel {
            coef: [mean, drag, -GRAVITY],
            residual_sigma_mps2: rms(&|f| slopes[f]),
            steps,
            scale_sigma: spread.max(MIN_SCALE_SIGMA),
            common_scale_residual_mps2: rms(&|_| mean),
        })
    }
}
