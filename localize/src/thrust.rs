//! Vertical acceleration from the propellers (our extension of paper section 4.2: "the real
//! velocities of a drone's propellers are fundamental in determining its kinematic state").
//!
//! A rotor's thrust is `k_f ω²`, so a level multirotor accelerates upward by
//! `a_z = (k_f / m) Σ ω² − g − drag`. [`ThrustModel`] is that law fitted by least squares on
//! training flights: `a_z = c₀ Σ rpm² + c₁ |v_z| v_z + c₂` (the constant absorbs `g`, the
//! quadratic term the vertical drag). It leaves out tilt (a 10° bank changes `cos` by 1.5 %)
//! and a flight's own mass and `k_f` (the simulator draws them ±5 % / ±3 %), which the fit
//! averages over; both show in its residual, which is the EKF's acceleration noise for it.
//! Steps below `min_height_m` are left out of the fit: on the ground, contact forces, not
//! thrust, decide the acceleration.

use crate::LocalizeError;
use crate::series::Series;

/// `a_z = coef[0] Σ rpm² + coef[1] |v_z| v_z + coef[2]`, m/s².
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct ThrustModel {
    pub coef: [f64; 3],
    /// Standard deviation of the fit's residual, m/s².
    pub residual_sigma_mps2: f64,
    /// Steps the fit used.
    pub steps: usize,
}

/// Height above the take-off point below which a step is on (or at) the ground, m.
pub const GROUND_M: f64 = 1.0;

fn features(rpm: &[f64], vz: f64) -> Option<[f64; 3]> {
    let w: f64 = rpm.iter().map(|r| r * r).sum();
    (w.is_finite() && vz.is_finite() && !rpm.is_empty()).then_some([w, vz.abs() * vz, 1.0])
}

impl ThrustModel {
    /// The vertical acceleration over a step whose mean speeds are `rpm`, at vertical speed
    /// `vz` (NaN when a speed is missing).
    pub fn accel(&self, rpm: &[f64], vz: f64) -> f64 {
        features(rpm, vz).map_or(f64::NAN, |f| f.iter().zip(&self.coef).map(|(a, b)| a * b).sum())
    }

    /// Fits on flights stepping `dt` seconds: each step's mean acceleration (from the true
    /// positions around it) against its speeds and its true vertical speed, airborne steps
    /// only (`z` at least `min_height_m` above the flight's first position).
    pub fn fit(flights: &[Series], dt: f64, min_height_m: f64) -> Result<ThrustModel, LocalizeError> {
        // Normal equations on features scaled to one, so Σ rpm² (~10⁸) does not swamp them.
        let mut rows: Vec<([f64; 3], f64)> = Vec::new();
        for s in flights {
            let z: Vec<f64> = s.position.iter().map(|p| p[2]).collect();
            let Some(&ground) = z.first() else { continue };
            for i in 2..z.len().saturating_sub(1) {
                // Mean acceleration over step i (t_{i-1} .. t_i) from central velocities.
                let (v_end, v_start) = ((z[i + 1] - z[i - 1]) / (2.0 * dt), (z[i] - z[i - 2]) / (2.0 * dt));
                let accel = (v_end - v_start) / dt;
                let vz = (z[i] - z[i - 1]) / dt;
                if z[i - 1].min(z[i]) - ground < min_height_m {
                    continue;
                }
                if let Some(f) = features(&s.rpm[i], vz) {
                    rows.push((f, accel));
                }
            }
        }
        if rows.len() < 10 {
            return Err(LocalizeError::Data(format!("{} airborne steps to fit the thrust model on; at least 10 needed", rows.len())));
        }
        let scale: [f64; 3] = std::array::from_fn(|k| rows.iter().map(|r| r.0[k].abs()).fold(0.0, f64::max).max(1e-12));
        let mut ata = nalgebra::Matrix3::<f64>::zeros();
        let mut atb = nalgebra::Vector3::<f64>::zeros();
        for (f, y) in &rows {
            let x = nalgebra::Vector3::from_fn(|k, _| f[k] / scale[k]);
            ata += x * x.transpose();
            atb += x * *y;
        }
        let solved = ata.lu().solve(&atb).ok_or_else(|| LocalizeError::Data("the thrust fit is singular (speeds never change?)".into()))?;
        let coef: [f64; 3] = std::array::from_fn(|k| solved[k] / scale[k]);
        let model = ThrustModel { coef, residual_sigma_mps2: 0.0, steps: rows.len() };
        let sq: f64 = rows.iter().map(|(f, y)| (f.iter().zip(&coef).map(|(a, b)| a * b).sum::<f64>() - y).powi(2)).sum();
        Ok(ThrustModel { residual_sigma_mps2: (sq / rows.len() as f64).sqrt(), ..model })
    }
}
