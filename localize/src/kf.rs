//! The position filter of the paper's multi-modal fusion (section 4.2, after Thrun et al.,
//! *Probabilistic Robotics*): a Gaussian belief over position and velocity, `x = [p, v]` in
//! world metres, with two prediction models (per axis) and two measurement models; optionally also
//! over the GPS receiver's slowly varying bias `b` (our extension, [`GpsBias`]) and over the
//! flight's own thrust scale `s` (our extension, [`ThrustScale`]).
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
//! - [`PositionFilter::predict`]: each axis by one of those two models ([`AxisMotion`]), e.g.
//!   the vertical by thrust and the horizontal by the learned model; the other three are it
//!   with the same model on every axis.
//! - [`PositionFilter::update_velocity`]: a velocity pseudo-measurement, `H = [0 I]`;
//!   [`PositionFilter::update_horizontal_velocity`] the same on `x` and `y` only.
//! - [`PositionFilter::update_position`]: a GPS fix, `H = [I 0]`, diagonal `R`; with the bias
//!   modelled, `H = [I 0 I]` and `R` the receiver's white part only.
//!
//! The bias is the receiver's first-order Gauss-Markov error (the simulator's GPS model,
//! `eventpro_flight::GpsModel`): `b ← e^{−Δt/τ} b` with process variance
//! `σ_b² (1 − e^{−2Δt/τ})` per axis. Without [`GpsBias`] its states stay at zero with zero
//! variance, and the filter is exactly the `[p, v]` one.
//!
//! The thrust scale is the relative error `s` of the thrust fit for this flight (its mass and
//! rotor constant differ from the training flights' mean by a few per cent, which at hover is
//! a constant ±0.1-0.3 m/s² error that integrates without bound): an axis driven by thrust
//! `T` m/s² accelerates by `a + s T`, so `F_vs = T Δt` and `F_ps = T Δt²/2`; `s` is a slow
//! random walk. Without [`ThrustScale`] it stays at zero with zero variance.

use nalgebra::{SMatrix, SVector, Vector2, Vector3};

/// The state's size: position, velocity, GPS bias (three each), thrust scale.
pub const STATES: usize = 10;
pub type StateVector = SVector<f64, STATES>;
pub type StateMatrix = SMatrix<f64, STATES, STATES>;

/// Where the blocks of the state sit: position, velocity, GPS bias, thrust scale.
const P: usize = 0;
const V: usize = 3;
const B: usize = 6;
const S: usize = 9;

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

/// The flight's thrust scale as the filter models it: its prior standard deviation (the
/// spread of the training flights' scales) and how fast it may drift, per √s.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ThrustScale {
    pub sigma: f64,
    pub drift_per_sqrt_s: f64,
}

/// How one axis moves over a prediction step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AxisMotion {
    /// The learned model's displacement `d`, m, with its one-step error variance, m².
    Displacement { d: f64, variance: f64 },
    /// A known mean acceleration `accel` (m/s²) with white acceleration noise `sigma` around
    /// it; `thrust` (m/s²) is the part of it the thrust scale multiplies (0: none).
    Accelerating { accel: f64, sigma: f64, thrust: f64 },
}

/// Belief `N(x, P)` over `[p, v, b, s]` (`b` and `s` zero without their models).
#[derive(Clone, Debug, PartialEq)]
pub struct PositionFilter {
    pub x: StateVector,
    pub p: StateMatrix,
    bias: Option<GpsBias>,
    thrust_scale: Option<ThrustScale>,
}

impl PositionFilter {
    /// Starts at `position` (velocity zero) with standard deviations `sigma_p` and `sigma_v`,
    /// without a bias model.
    pub fn new(position: Vector3<f64>, sigma_p: Vector3<f64>, sigma_v: f64) -> PositionFilter {
        let mut x = StateVector::zeros();
        x.fixed_rows_mut::<3>(P).copy_from(&position);
        let mut p = StateMatrix::zeros();
        for i in 0..3 {
            p[(P + i, P + i)] = sigma_p[i] * sigma_p[i];
            p[(V + i, V + i)] = sigma_v * sigma_v;
        }
        PositionFilter { x, p, bias: None, thrust_scale: None }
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

    /// Also models the flight's thrust scale, starting from `N(0, σ_s²)`.
    pub fn with_thrust_scale(mut self, scale: ThrustScale) -> PositionFilter {
        self.p[(S, S)] = scale.sigma * scale.sigma;
        self.thrust_scale = Some(scale);
        self
    }

    /// Whether the filter estimates the flight's thrust scale.
    pub fn models_thrust_scale(&self) -> bool {
        self.thrust_scale.is_some()
    }

    /// The thrust scale the filter believes in (zero without its model): the thrust fit's
    /// relative error for this flight.
    pub fn thrust_scale(&self) -> f64 {
        self.x[S]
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
    fn bias_step(&self, f: &mut StateMatrix, q: &mut StateMatrix, dt: f64) {
        if let Some(bias) = self.bias {
            let (decay, variance) = bias.step(dt);
            for i in 0..3 {
                f[(B + i, B + i)] = decay;
                q[(B + i, B + i)] = variance[i];
            }
        }
    }

    fn propagate(&mut self, f: &StateMatrix, q: &StateMatrix) {
        self.x = f * self.x;
        self.p = f * self.p * f.transpose() + q;
    }

    /// Learned-model prediction: moves by `displacement` over `dt` seconds; `variance` is the
    /// model's one-step displacement error variance per axis (from validation residuals).
    pub fn predict_displacement(&mut self, displacement: Vector3<f64>, dt: f64, variance: Vector3<f64>) {
        self.predict(dt, std::array::from_fn(|i| AxisMotion::Displacement { d: displacement[i], variance: variance[i] }));
    }

    /// Constant-velocity prediction over `dt` with white acceleration noise `sigma_accel`.
    pub fn predict_constant_velocity(&mut self, dt: f64, sigma_accel: f64) {
        self.predict_accelerating(dt, Vector3::zeros(), Vector3::repeat(sigma_accel));
    }

    /// Prediction over `dt` under a known mean acceleration `accel` (m/s², the control input
    /// `p ← p + v Δt + a Δt²/2`, `v ← v + a Δt`) with white acceleration noise `sigma_accel`
    /// per axis around it.
    pub fn predict_accelerating(&mut self, dt: f64, accel: Vector3<f64>, sigma_accel: Vector3<f64>) {
        self.predict(dt, std::array::from_fn(|i| AxisMotion::Accelerating { accel: accel[i], sigma: sigma_accel[i], thrust: 0.0 }));
    }

    /// Prediction over `dt`, each axis by its own motion model. A displacement axis is the
    /// learned model's: `F = [[1, 0], [0, 0]]` on `[p, v]`, then `p += d`, `v = d / Δt`, with
    /// the model's variance in `Q`. An accelerating axis is the constant-velocity model with
    /// its input (and the thrust scale's share of it when that is modelled).
    pub fn predict(&mut self, dt: f64, motion: [AxisMotion; 3]) {
        let mut f = StateMatrix::zeros();
        let mut q = StateMatrix::zeros();
        for (i, m) in motion.iter().enumerate() {
            f[(P + i, P + i)] = 1.0;
            match *m {
                AxisMotion::Displacement { variance, .. } => {
                    q[(P + i, P + i)] = variance;
                    q[(V + i, V + i)] = variance / (dt * dt);
                    q[(P + i, V + i)] = variance / dt;
                    q[(V + i, P + i)] = variance / dt;
                }
                AxisMotion::Accelerating { sigma, thrust, .. } => {
                    let s2 = sigma * sigma;
                    f[(V + i, V + i)] = 1.0;
                    f[(P + i, V + i)] = dt;
                    q[(P + i, P + i)] = s2 * dt.powi(3) / 3.0;
                    q[(P + i, V + i)] = s2 * dt * dt / 2.0;
                    q[(V + i, P + i)] = s2 * dt * dt / 2.0;
                    q[(V + i, V + i)] = s2 * dt;
                    if self.thrust_scale.is_some() {
                        f[(P + i, S)] = thrust * dt * dt / 2.0;
                        f[(V + i, S)] = thrust * dt;
                    }
                }
            }
        }
        self.bias_step(&mut f, &mut q, dt);
        f[(S, S)] = 1.0;
        if let Some(scale) = self.thrust_scale {
            q[(S, S)] = scale.drift_per_sqrt_s * scale.drift_per_sqrt_s * dt;
        }
        self.propagate(&f, &q);
        for (i, m) in motion.iter().enumerate() {
            match *m {
                AxisMotion::Displacement { d, .. } => {
                    self.x[P + i] += d;
                    self.x[V + i] = d / dt;
                }
                AxisMotion::Accelerating { accel, .. } => {
                    self.x[P + i] += accel * dt * dt / 2.0;
                    self.x[V + i] += accel * dt;
                }
            }
        }
    }

    /// Velocity pseudo-measurement `z` (m/s) with variance `variance` per axis, `H = [0 I 0]`.
    pub fn update_velocity(&mut self, z: Vector3<f64>, variance: Vector3<f64>) {
        let h = SMatrix::<f64, 3, STATES>::from_fn(|r, c| if c == V + r { 1.0 } else { 0.0 });
        let innovation = z - self.velocity();
        self.correct(&h, innovation, variance);
    }

    /// Horizontal velocity pseudo-measurement `z` (m/s, x and y) with variance `variance`
    /// per axis (`H` picks `v_x` and `v_y`): for when the vertical axis has a model of its own.
    pub fn update_horizontal_velocity(&mut self, z: Vector2<f64>, variance: Vector2<f64>) {
        let h = SMatrix::<f64, 2, STATES>::from_fn(|r, c| if c == V + r { 1.0 } else { 0.0 });
        let innovation = z - self.velocity().xy();
        self.correct(&h, innovation, variance);
    }

    /// A zero horizontal velocity measurement of standard deviation `sigma` m/s per axis,
    /// applied unless its normalised innovation squared `v² / (P_vv + σ²)` exceeds `gate` on
    /// an axis (the belief is then sure the drone moves). Returns whether it was applied.
    pub fn update_zero_horizontal_velocity(&mut self, sigma: f64, gate: f64) -> bool {
        let variance = Vector2::repeat(sigma * sigma);
        let v = self.velocity().xy();
        let plausible = (0..2).all(|a| v[a] * v[a] / (self.p[(V + a, V + a)] + variance[a]) <= gate);
        if plausible {
            self.update_horizontal_velocity(Vector2::zeros(), variance);
        }
        plausible
    }

    /// Returns the innovation covariance's diagonal `H P Hᵀ + R`.
    fn correct<const M: usize>(
        &mut self,
        h: &SMatrix<f64, M, STATES>,
        innovation: SVector<f64, M>,
        variance: SVector<f64, M>,
    ) -> SVector<f64, M> {
        let r = SMatrix::<f64, M, M>::from_diagonal(&variance);
        let s = h * self.p * h.transpose() + r;
        // S is symmetric positive definite (P is, R > 0): its inverse exists.
        let s_inv = s.try_inverse().unwrap_or_else(SMatrix::<f64, M, M>::zeros);
        let k = self.p * h.transpose() * s_inv;
        self.x += k * innovation;
        // Joseph form keeps P symmetric positive semi-definite.
        let i_kh = StateMatrix::identity() - k * h;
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
        let h = SMatrix::<f64, 3, STATES>::from_fn(|r, c| if c == P + r || (with_bias && c == B + r) { 1.0 } else { 0.0 });
        let s = self.correct(&h, innovation, variance);
        (innovation, s)
    }
}
