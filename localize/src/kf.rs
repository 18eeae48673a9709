//! The position filter of the paper's multi-modal fusion (section 4.2, after Thrun et al.,
//! *Probabilistic Robotics*): a Gaussian belief over position and velocity, `x = [p, v]` in
//! world metres, with two prediction models and one measurement model.
//!
//! - [`PositionFilter::predict_displacement`]: the learned model's next-step displacement `d`
//!   is the process model, `p ← p + d`, `v ← d / Δt`. The network sees only relative inputs
//!   (displacements, speeds, commands), so its output does not depend on the absolute
//!   position: the Jacobian of the transition with respect to `p` is the identity and with
//!   respect to `v` zero, `F = [[I, 0], [0, 0]]`. This is the EKF linearisation of that model.
//! - [`PositionFilter::predict_constant_velocity`]: the classical baseline, `p ← p + v Δt`,
//!   white-noise acceleration of standard deviation `σ_a` (`Q` of the discretised
//!   continuous white-noise acceleration model).
//! - [`PositionFilter::update_position`]: a GPS fix, `H = [I 0]`, diagonal `R`.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

pub type Vector6 = SVector<f64, 6>;
pub type Matrix6 = SMatrix<f64, 6, 6>;

/// Belief `N(x, P)` over `[p, v]`.
#[derive(Clone, Debug, PartialEq)]
pub struct PositionFilter {
    pub x: Vector6,
    pub p: Matrix6,
}

impl PositionFilter {
    /// Starts at `position` (velocity zero) with standard deviations `sigma_p` and `sigma_v`.
    pub fn new(position: Vector3<f64>, sigma_p: Vector3<f64>, sigma_v: f64) -> PositionFilter {
        let mut x = Vector6::zeros();
        x.fixed_rows_mut::<3>(0).copy_from(&position);
        let mut p = Matrix6::zeros();
        for i in 0..3 {
            p[(i, i)] = sigma_p[i] * sigma_p[i];
            p[(i + 3, i + 3)] = sigma_v * sigma_v;
        }
        PositionFilter { x, p }
    }

    pub fn position(&self) -> Vector3<f64> {
        self.x.fixed_rows::<3>(0).into_owned()
    }

    pub fn velocity(&self) -> Vector3<f64> {
        self.x.fixed_rows::<3>(3).into_owned()
    }

    /// Position standard deviations, m.
    pub fn position_sigma(&self) -> Vector3<f64> {
        Vector3::new(self.p[(0, 0)].sqrt(), self.p[(1, 1)].sqrt(), self.p[(2, 2)].sqrt())
    }

    /// Learned-model prediction: moves by `displacement` over `dt` seconds; `variance` is the
    /// model's one-step displacement error variance per axis (from validation residuals).
    pub fn predict_displacement(&mut self, displacement: Vector3<f64>, dt: f64, variance: Vector3<f64>) {
        let mut f = Matrix6::zeros();
        f.fixed_view_mut::<3, 3>(0, 0).copy_from(&Matrix3::identity());
        let mut x = Vector6::zeros();
        x.fixed_rows_mut::<3>(0).copy_from(&(self.position() + displacement));
        x.fixed_rows_mut::<3>(3).copy_from(&(displacement / dt));
        let mut q = Matrix6::zeros();
        for i in 0..3 {
            q[(i, i)] = variance[i];
            q[(i + 3, i + 3)] = variance[i] / (dt * dt);
            q[(i, i + 3)] = variance[i] / dt;
            q[(i + 3, i)] = variance[i] / dt;
        }
        self.x = x;
        self.p = f * self.p * f.transpose() + q;
    }

    /// Constant-velocity prediction over `dt` with white acceleration noise `sigma_accel`.
    pub fn predict_constant_velocity(&mut self, dt: f64, sigma_accel: f64) {
        let mut f = Matrix6::identity();
        let s2 = sigma_accel * sigma_accel;
        let mut q = Matrix6::zeros();
        for i in 0..3 {
            f[(i, i + 3)] = dt;
            q[(i, i)] = s2 * dt.powi(3) / 3.0;
            q[(i, i + 3)] = s2 * dt * dt / 2.0;
            q[(i + 3, i)] = s2 * dt * dt / 2.0;
            q[(i + 3, i + 3)] = s2 * dt;
        }
        self.x = f * self.x;
        self.p = f * self.p * f.transpose() + q;
    }

    /// Velocity pseudo-measurement `z` (m/s) with variance `variance` per axis, `H = [0 I]`.
    pub fn update_velocity(&mut self, z: Vector3<f64>, variance: Vector3<f64>) {
        let h = SMatrix::<f64, 3, 6>::from_fn(|r, c| if c == r + 3 { 1.0 } else { 0.0 });
        let innovation = z - self.velocity();
        self.correct(&h, innovation, variance);
    }

    fn correct(&mut self, h: &SMatrix<f64, 3, 6>, innovation: Vector3<f64>, variance: Vector3<f64>) {
        let r = Matrix3::from_diagonal(&variance);
        let s = h * self.p * h.transpose() + r;
        // S is symmetric positive definite (P is, R > 0): its inverse exists.
        let s_inv = s.try_inverse().unwrap_or_else(Matrix3::zeros);
        let k = self.p * h.transpose() * s_inv;
        self.x += k * innovation;
        // Joseph form keeps P symmetric positive semi-definite.
        let i_kh = Matrix6::identity() - k * h;
        self.p = i_kh * self.p * i_kh.transpose() + k * r * k.transpose();
    }

    /// GPS update with innovation `z − predicted`, where `predicted` is the filter's position
    /// at the fix's measurement time (the current position when there is no latency), and
    /// measurement variance `variance` per axis. Returns the innovation.
    pub fn update_position(&mut self, z: Vector3<f64>, predicted: Vector3<f64>, variance: Vector3<f64>) -> Vector3<f64> {
        let innovation = z - predicted;
        let h = SMatrix::<f64, 3, 6>::from_fn(|r, c| if r == c { 1.0 } else { 0.0 });
        self.correct(&h, innovation, variance);
        innovation
    }
}
