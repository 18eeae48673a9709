//! The position filter of the paper's multi-modal fusion (section 4.2, after Thrun et al.,
//! *Probabilistic Robotics*): a Gaussian belief over position and velocity, `x = [p, v]` in
//! world metres, with three prediction models and two measurement models; optionally also
//! over the GPS receiver's slowly varying bias `b` (our extension, [`GpsBias`]).
//!
//! - [`PositionFilter::predict_displacement`]: the learned model's next-step displacement `d`
//!   is the process model, `p ← p + d`, `v ← d / Δt`. The network sees only relative inputs
//!   (displacements, speeds, commands), so its output does not depend on the absolute
//!   position: the Jacobian of the transition with respect to `p` is the identity and with
//!   respect to `v` zero, `F = [[I, 0], [0, 0]]` (and the bias block's decay, below). This is
//!   the EKF linearisation of that model.
//! - [`PositionFilter::predict_constant_velocity`]: the classical baseline, `p ← p + v Δt`,
//!   white-noise acceleration of standard deviation `σ_a` (`Q` of the discretised
//!   continuous white-noise acceleration model); [`PositionFilter::predict_accelerating`]
//!   adds a known mean acceleration as its control input.
//! - [`PositionFilter::update_velocity`]: a velocity pseudo-measurement, `H = [0 I]`.
//! - [`PositionFilter::update_position`]: a GPS fix, `H = [I 0]`, diagonal `R`; with the bias
//!   modelled, `H = [I 0 I]` and `R` the receiver's white part only.
//!
//! The bias is the receiver's first-order Gauss-Markov error (the simulator's GPS model,
//! `eventpro_flight::GpsModel`): `b ← e^{−Δt/τ} b` with process variance
//! `σ_b² (1 − e^{−2Δt/τ})` per axis. Without [`GpsBias`] its states stay at zero with zero
//! variance, and the filter is exactly the `[p, v]` one.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

pub type Vector9 = SVector<f64, 9>;
pub type Matrix9 = SMatrix<f64, 9, 9>;

/// Where the blocks of the state sit: position, velocity, GPS bias.
const P: usize = 0;
const V: usize = 3;
const B: usize = 6;

/// The receiver's bias as the filter models it: per-axis stationary standard deviation and
/// correlation time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GpsBias {
    pub sigma_m: [f64; 3],
    pub tau_s: f64,
}

impl GpsBias {
    /// Per-axis decay and process variance of the bias over `dt` seconds.
    fn step(&self, dt: f64) -> (f64, [f64; 3]) {
        let decay = (-dt / self.tau_s).exp();
        (decay, self.sigma_m.map(|s| s * s * (1.0 - decay * decay)))
    }
}

/// Belief `N(x, P)` over `[p, v, b]` (`b` zero without a bias model).
#[derive(Clone, Debug, PartialEq)]
pub struct PositionFilter {
    pub x: Vector9,
    pub p: Matrix9,
    bias: Option<GpsBias>,
}

impl PositionFilter {
    /// Starts at `position` (velocity zero) with standard deviations `sigma_p` and `sigma_v`,
    /// without a bias model.
    pub fn new(position: Vector3<f64>, sigma_p: Vector3<f64>, sigma_v: f64) -> PositionFilter {
        let mut x = Vector9::zeros();
        x.fixed_rows_mut::<3>(P).copy_from(&position);
        let mut p = Matrix9::zeros();
        for i in 0..3 {
            p[(P + i, P + i)] = sigma_p[i] * sigma_p[i];
            p[(V + i, V + i)] = sigma_v * sigma_v;
        }
        PositionFilter { x, p, bias: None }
    }

    /// Also models the GPS bias, starting from its stationary prior `N(0, σ_b²)`. With
    /// `from_fix`, the position came from one fix, `p = z − b − w`, so it and the bias are
    /// anti-correlated by `−σ_b²`; otherwise (a known take-off point) they are independent.
    pub fn with_gps_bias(mut self, bias: GpsBias, from_fix: bool) -> PositionFilter {
        for i in 0..3 {
            let s2 = bias.sigma_m[i] * bias.sigma_m[i];
            self.p[(B + i, B + i)] = s2;
            if from_fix {
                self.p[(P + i, B + i)] = -s2;
                self.p[(B + i, P + i)] = -s2;
            }
        }
        self.bias = Some(bias);
        self
    }

    pub fn position(&self) -> Vector3<f64> {
        self.x.fixed_rows::<3>(P).into_owned()
    }

    pub fn velocity(&self) -> Vector3<f64> {
        self.x.fixed_rows::<3>(V).into_owned()
    }

    /// The GPS bias the filter believes in (zero without a bias model), m.
    pub fn gps_bias(&self) -> Vector3<f64> {
        self.x.fixed_rows::<3>(B).into_owned()
    }

    /// Position standard deviations, m.
    pub fn position_sigma(&self) -> Vector3<f64> {
        Vector3::new(self.p[(P, P)].sqrt(), self.p[(P + 1, P + 1)].sqrt(), self.p[(P + 2, P + 2)].sqrt())
    }

    /// The bias block of a transition over `dt`: `F_bb` and `Q_bb` (zero without a model).
    fn bias_step(&self, f: &mut Matrix9, q: &mut Matrix9, dt: f64) {
        if let Some(bias) = self.bias {
            let (decay, variance) = bias.step(dt);
            for i in 0..3 {
                f[(B + i, B + i)] = decay;
                q[(B + i, B + i)] = variance[i];
            }
        }
    }

    fn propagate(&mut self, f: &Matrix9, q: &Matrix9) {
        self.x = f * self.x;
        self.p = f * self.p * f.transpose() + q;
    }

    /// Learned-model prediction: moves by `displacement` over `dt` seconds; `variance` is the
    /// model's one-step displacement error variance per axis (from validation residuals).
    pub fn predict_displacement(&mut self, displacement: Vector3<f64>, dt: f64, variance: Vector3<f64>) {
        let mut f = Matrix9::zeros();
        let mut q = Matrix9::zeros();
        for i in 0..3 {
            f[(P + i, P + i)] = 1.0;
            q[(P + i, P + i)] = variance[i];
            q[(V + i, V + i)] = variance[i] / (dt * dt);
            q[(P + i, V + i)] = variance[i] / dt;
            q[(V + i, P + i)] = variance[i] / dt;
        }
        self.bias_step(&mut f, &mut q, dt);
        self.propagate(&f, &q);
        let p = self.position() + displacement;
        self.x.fixed_rows_mut::<3>(P).copy_from(&p);
        self.x.fixed_rows_mut::<3>(V).copy_from(&(displacement / dt));
    }

    /// Constant-velocity prediction over `dt` with white acceleration noise `sigma_accel`.
    pub fn predict_constant_velocity(&mut self, dt: f64, sigma_accel: f64) {
        self.predict_accelerating(dt, Vector3::zeros(), Vector3::repeat(sigma_accel));
    }

    /// Prediction over `dt` under a known mean acceleration `accel` (m/s², the control input
    /// `p ← p + v Δt + a Δt²/2`, `v ← v + a Δt`) with white acceleration noise `sigma_accel`
    /// per axis around it.
    pub fn predict_accelerating(&mut self, dt: f64, accel: Vector3<f64>, sigma_accel: Vector3<f64>) {
        let mut f = Matrix9::zeros();
        let mut q = Matrix9::zeros();
        for i in 0..3 {
            let s2 = sigma_accel[i] * sigma_accel[i];
            f[(P + i, P + i)] = 1.0;
            f[(V + i, V + i)] = 1.0;
            f[(P + i, V + i)] = dt;
            q[(P + i, P + i)] = s2 * dt.powi(3) / 3.0;
            q[(P + i, V + i)] = s2 * dt * dt / 2.0;
            q[(V + i, P + i)] = s2 * dt * dt / 2.0;
            q[(V + i, V + i)] = s2 * dt;
        }
        self.bias_step(&mut f, &mut q, dt);
        self.propagate(&f, &q);
        for i in 0..3 {
            self.x[P + i] += accel[i] * dt * dt / 2.0;
            self.x[V + i] += accel[i] * dt;
        }
    }

    /// Velocity pseudo-measurement `z` (m/s) with variance `variance` per axis, `H = [0 I 0]`.
    pub fn update_velocity(&mut self, z: Vector3<f64>, variance: Vector3<f64>) {
        let h = SMatrix::<f64, 3, 9>::from_fn(|r, c| if c == V + r { 1.0 } else { 0.0 });
        let innovation = z - self.velocity();
        self.correct(&h, innovation, variance);
    }

    /// Returns the innovation covariance's diagonal `H P Hᵀ + R`.
    fn correct(&mut self, h: &SMatrix<f64, 3, 9>, innovation: Vector3<f64>, variance: Vector3<f64>) -> Vector3<f64> {
        let r = Matrix3::from_diagonal(&variance);
        let s = h * self.p * h.transpose() + r;
        // S is symmetric positive definite (P is, R > 0): its inverse exists.
        let s_inv = s.try_inverse().unwrap_or_else(Matrix3::zeros);
        let k = self.p * h.transpose() * s_inv;
        self.x += k * innovation;
        // Joseph form keeps P symmetric positive semi-definite.
        let i_kh = Matrix9::identity() - k * h;
        self.p = i_kh * self.p * i_kh.transpose() + k * r * k.transpose();
        s.diagonal()
    }

    /// GPS update: `z` is the fix, `predicted` the filter's position at the fix's measurement
    /// time (the current position when there is no latency), `variance` the part of a fix's
    /// error per axis the filter does not model as bias. The innovation is `z − predicted − b`.
    /// Returns it with its covariance's diagonal.
    pub fn update_position(&mut self, z: Vector3<f64>, predicted: Vector3<f64>, variance: Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
        let innovation = z - predicted - self.gps_bias();
        let with_bias = self.bias.is_some();
        let h = SMatrix::<f64, 3, 9>::from_fn(|r, c| if c == P + r || (with_bias && c == B + r) { 1.0 } else { 0.0 });
        let s = self.correct(&h, innovation, variance);
        (innovation, s)
    }
}
