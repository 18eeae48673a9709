//! Wind: a steady mean wind plus Dryden turbulence in the MIL-F-8785C low-altitude form.
//!
//! With `h` the altitude in feet (clamped to the form's 10-1000 ft) and `W20` the mean wind
//! speed at 20 ft: `L_w = h`, `L_u = L_v = h / (0.177 + 0.000823 h)^1.2`, `σ_w = 0.1 W20`,
//! `σ_u = σ_v = σ_w / (0.177 + 0.000823 h)^0.4`. The shaping filters are `H_u = σ_u
//! √(2L_u/πV) / (1 + T_u s)` and `H_v,w = σ √(L/πV) (1 + √3 T s) / (1 + T s)²` with
//! `T = L/V`. We drive them with white noise scaled so each output's stationary standard
//! deviation is exactly its σ, whatever the step (the u filter is an exactly discretised
//! Gauss-Markov process; the v, w cascades are advanced by Euler-Maruyama, accurate while
//! `dt ≪ T`, which holds at the simulator's rates). Choices: `u` lies along the mean wind,
//! `v` across it horizontally, `w` vertical; `V` is the drone's airspeed with a floor of
//! 1 m/s (the frozen-turbulence assumption needs motion through the field); the mean wind
//! does not change with height.

use nalgebra::Vector3;
use rand::Rng;
use rand_distr::StandardNormal;

const FT: f64 = 0.3048;

/// The turbulence standard deviations (u, v, w) and length scales (u, v, w), m/s and m.
pub fn dryden_low_altitude(w20_mps: f64, altitude_m: f64) -> ([f64; 3], [f64; 3]) {
    let h = (altitude_m / FT).clamp(10.0, 1000.0);
    let base = 0.177 + 0.000823 * h;
    let sigma_w = 0.1 * w20_mps;
    let sigma_uv = sigma_w / base.powf(0.4);
    let l_uv = h / base.powf(1.2) * FT;
    ([sigma_uv, sigma_uv, sigma_w], [l_uv, l_uv, h * FT])
}

/// The wind of one flight.
#[derive(Clone, Debug)]
pub struct Wind {
    mean: Vector3<f64>,
    w20: f64,
    turbulence: bool,
    /// u state; v and w cascade states (a, b) of `(1 + T s)^-1` twice, unit variance scale.
    u: f64,
    v: [f64; 2],
    w: [f64; 2],
    gust: Vector3<f64>,
}

impl Wind {
    /// `speed_mps` is W20; `direction_rad` the direction the wind blows towards (ENU).
    pub fn new(speed_mps: f64, direction_rad: f64, turbulence: bool) -> Wind {
        let mean = Vector3::new(direction_rad.cos(), direction_rad.sin(), 0.0) * speed_mps;
        Wind { mean, w20: speed_mps, turbulence, u: 0.0, v: [0.0; 2], w: [0.0; 2], gust: Vector3::zeros() }
    }

    /// Starts the turbulence in its stationary distribution (no warm-up transient).
    pub fn start(&mut self, altitude_m: f64, rng: &mut impl Rng) {
        if !self.turbulence || self.w20 <= 0.0 {
            return;
        }
        self.u = rng.sample(StandardNormal);
        for c in [&mut self.v, &mut self.w] {
            // Stationary covariance of the unit cascade (see `step`): var a = 1/2,
            // var b = cov(a, b) = 1/4 (in units of 1/T for q = T).
            let a: f64 = rng.sample::<f64, _>(StandardNormal) * 0.5f64.sqrt();
            let e: f64 = rng.sample(StandardNormal);
            c[0] = a;
            c[1] = 0.5 * a + e * (0.25f64 - 0.125).sqrt();
        }
        self.update_gust(altitude_m);
    }

    /// Advances the turbulence by `dt` at `altitude_m` for a drone moving at `airspeed_mps`.
    pub fn step(&mut self, dt: f64, altitude_m: f64, airspeed_mps: f64, rng: &mut impl Rng) {
        if !self.turbulence || self.w20 <= 0.0 {
            return;
        }
        let (_, l) = dryden_low_altitude(self.w20, altitude_m);
        let speed = airspeed_mps.max(1.0);
        let t_u = l[0] / speed;
        let decay = (-dt / t_u).exp();
        self.u = decay * self.u + (1.0 - decay * decay).sqrt() * rng.sample::<f64, _>(StandardNormal);
        for (c, li) in [(&mut self.v, l[1]), (&mut self.w, l[2])] {
            let t = li / speed;
            // a' = (-a + η)/T with noise intensity T, b' = (a - b)/T: then y = (1-√3) b + √3 a
            // has unit variance (Lyapunov equation) and the Dryden v/w spectrum.
            let noise: f64 = rng.sample(StandardNormal);
            let a = c[0] + dt / t * (-c[0]) + (dt / t).sqrt() * noise;
            let b = c[1] + dt / t * (c[0] - c[1]);
            *c = [a, b];
        }
        self.update_gust(altitude_m);
    }

    fn update_gust(&mut self, altitude_m: f64) {
        let (sigma, _) = dryden_low_altitude(self.w20, altitude_m);
        let s3 = 3f64.sqrt();
        let shaped = |c: &[f64; 2]| (1.0 - s3) * c[1] + s3 * c[0];
        let (u, v, w) = (sigma[0] * self.u, sigma[1] * shaped(&self.v), sigma[2] * shaped(&self.w));
        let along = if self.mean.norm() > 0.0 { self.mean.normalize() } else { Vector3::x() };
        let across = Vector3::new(-along.y, along.x, 0.0);
        self.gust = along * u + across * v + Vector3::new(0.0, 0.0, w);
    }

    /// The air's velocity now (world, m/s).
    pub fn velocity(&self) -> Vector3<f64> {
        self.mean + self.gust
    }

    /// The turbulence (u along the mean wind, v across, w up), m/s.
    pub fn gust(&self) -> Vector3<f64> {
        self.gust
    }

    pub fn mean(&self) -> Vector3<f64> {
        self.mean
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn dryden_reference_values_at_50_m() {
        let (sigma, l) = dryden_low_altitude(2.0, 50.0);
        assert!((l[0] - 200.0).abs() < 10.0 && (l[2] - 50.0).abs() < 1e-9, "{l:?}");
        assert!((sigma[2] - 0.2).abs() < 1e-12 && (sigma[0] - 0.32).abs() < 0.01, "{sigma:?}");
    }

    #[test]
    fn turbulence_standard_deviations_match_the_formulas() {
        // Long run at 10 m/s airspeed (T_u = 20 s): ~1000 correlation times per axis.
        let (altitude, w20, dt) = (50.0, 6.0, 0.01);
        let (sigma, _) = dryden_low_altitude(w20, altitude);
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(3);
        let mut wind = Wind::new(w20, 0.0, true);
        wind.start(altitude, &mut rng);
        let n = 2_000_000;
        let mut sum2 = [0.0; 3];
        for _ in 0..n {
            wind.step(dt, altitude, 10.0, &mut rng);
            let g = wind.gust();
            for k in 0..3 {
                sum2[k] += g[k] * g[k];
            }
        }
        for k in 0..3 {
            let measured = (sum2[k] / n as f64).sqrt();
            assert!((measured / sigma[k] - 1.0).abs() < 0.15, "axis {k}: {measured} vs {}", sigma[k]);
        }
        let calm = Wind::new(0.0, 0.0, true);
        assert_eq!(calm.velocity(), Vector3::zeros());
    }
}
