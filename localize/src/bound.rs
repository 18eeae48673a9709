//! How far any causal estimator can get below a receiver's error, given how well its motion
//! model knows the acceleration: the floor the GPS error structure sets (issue: "show why a
//! slowly varying bias cannot be averaged away by a motion model").
//!
//! One axis, linear and Gaussian: the drone's acceleration is known up to continuous white
//! noise of intensity `σ_a` (the motion model's error, as the filters' constant-velocity model
//! has it: the velocity's variance grows by `σ_a²` per second), and a receiver reports
//! `p + b + w` at its rate, `b` its first-order Gauss-Markov bias and `w` white. For such a
//! system the Kalman filter over `[p, v, b]` is the minimum-mean-square estimator among all
//! causal estimators, linear or not, and its covariance does not depend on the measurements:
//! the filter's position variance over a flight is the floor. It is computed here with
//! [`PositionFilter`] itself (the same transition and updates as the estimators), fed zeros.
//!
//! The floor is reported as the expected absolute error, `√(2/π) σ_p(t)`, averaged over the
//! flight's steps: the quantity the paper's metric averages per axis. For an axis driven by
//! the rotors' thrust the flight's own thrust scale is a state too ([`MotionKnowledge`]): a
//! drone a few per cent heavier than the fit's mean accelerates a few tenths of m/s² less,
//! which only the (biased) fixes reveal.

use nalgebra::Vector3;

use crate::fusion::{TAKEOFF_SIGMA_M, TAKEOFF_SIGMA_V, flight_thrust_scale};
use crate::kf::{AxisMotion, GpsBias, PositionFilter};
use crate::thrust::GRAVITY;

/// One axis of a receiver: its bias's stationary standard deviation and correlation time, its
/// white noise, and its rate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReceiverAxis {
    pub bias_sigma_m: f64,
    pub bias_tau_s: f64,
    pub white_sigma_m: f64,
    pub rate_hz: f64,
}

/// Where the belief starts: on a known pad, the position to `sigma_m` (the bias independent
/// of it), the velocity to `sigma_v_mps`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Start {
    pub sigma_m: f64,
    pub sigma_v_mps: f64,
}

impl Start {
    /// On the pad as `fuse.ekf` starts an anchored filter ([`TAKEOFF_SIGMA_M`],
    /// [`TAKEOFF_SIGMA_V`]).
    pub const PAD: Start = Start { sigma_m: TAKEOFF_SIGMA_M, sigma_v_mps: TAKEOFF_SIGMA_V };
    /// On the pad at rest: the position to [`TAKEOFF_SIGMA_M`], the velocity exactly zero
    /// (what a drone standing on its pad has; the floor's most favourable start).
    pub const AT_REST: Start = Start { sigma_m: TAKEOFF_SIGMA_M, sigma_v_mps: 0.0 };
}

/// What the motion model knows: its acceleration error's intensity, and for an axis driven
/// by thrust, how well it knows the flight's thrust scale (its mass and rotor constant against
/// the fit's mean: the EKF's [`crate::kf::ThrustScale`] prior; 0: known exactly).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotionKnowledge {
    pub accel_sigma_mps2: f64,
    pub thrust_scale_sigma: f64,
}

/// The expected absolute position error of the optimal filter, averaged over a flight of
/// `duration_s` stepped at `step_s`, for a motion model that knows what `motion` says, m. A
/// thrust scale multiplies a thrust of `g` throughout (a hovering drone's; a climb's is
/// briefly more, a descent's less).
pub fn error_floor(receiver: &ReceiverAxis, motion: MotionKnowledge, start: Start, step_s: f64, duration_s: f64) -> f64 {
    let bias = GpsBias { sigma_m: [receiver.bias_sigma_m; 3], tau_s: receiver.bias_tau_s };
    let white = Vector3::repeat(receiver.white_sigma_m * receiver.white_sigma_m);
    let mut f = PositionFilter::new(Vector3::zeros(), Vector3::repeat(start.sigma_m), start.sigma_v_mps).with_gps_bias(bias, false);
    if motion.thrust_scale_sigma > 0.0 {
        f = f.with_thrust_scale(flight_thrust_scale(motion.thrust_scale_sigma));
    }
    let thrust = if motion.thrust_scale_sigma > 0.0 { GRAVITY } else { 0.0 };
    let axis = AxisMotion::Accelerating { accel: 0.0, sigma: motion.accel_sigma_mps2, thrust };
    let steps = (duration_s / step_s).round().max(1.0) as usize;
    // Fixes at one receiver period after the start and every period on (the start is the
    // pad's knowledge, not a fix).
    let fix_every = 1.0 / receiver.rate_hz;
    let (mut next_fix, mut sum) = (fix_every, 0.0);
    for k in 0..steps {
        let t = (k + 1) as f64 * step_s;
        f.predict(step_s, [axis; 3]);
        while next_fix <= t + 1e-9 {
            f.update_position(Vector3::zeros(), Vector3::zeros(), white);
            next_fix += fix_every;
        }
        sum += f.position_sigma().x;
    }
    expected_abs(sum / steps as f64)
}

/// The receiver's expected absolute error on this axis, m: what GPS alone scores.
pub fn receiver_error(receiver: &ReceiverAxis) -> f64 {
    expected_abs((receiver.bias_sigma_m.powi(2) + receiver.white_sigma_m.powi(2)).sqrt())
}

/// The expected absolute value of a zero-mean Gaussian of standard deviation `sigma`.
fn expected_abs(sigma: f64) -> f64 {
    (2.0 / std::f64::consts::PI).sqrt() * sigma
}

/// The largest acceleration error intensity in `[1e-4, 10]` at which `floor` (of the
/// intensity, increasing) is at most `target_m`, by bisection in the logarithm; `None` when
/// even 1e-4 does not reach it.
pub fn largest_accel_sigma(target_m: f64, floor: impl Fn(f64) -> f64) -> Option<f64> {
    let (mut lo, mut hi) = (1e-4f64, 10.0f64);
    if floor(lo) > target_m {
        return None;
    }
    if floor(hi) <= target_m {
        return Some(hi);
    }
    for _ in 0..40 {
        let mid = (lo * hi).sqrt();
        if floor(mid) <= target_m {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(lo)
}
