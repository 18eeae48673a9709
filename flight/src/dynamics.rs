//! Rigid-body 6-DOF dynamics of a multirotor (Newton-Euler, body rates in the body frame)
//! and the rotors' first-order motor lag.
//!
//! One step: the rotor speeds move towards their commands with the lag discretised exactly
//! (`ω ← ω_cmd + (ω − ω_cmd)·e^{−dt/τ}`, τ the spin-up or spin-down constant), then the rigid
//! body advances by classic RK4 with those rotor speeds held over the step. The step must stay
//! well under the motor time constant (checked in [`crate::FlightConfig`]).

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};

use crate::airframe::{Airframe, GRAVITY, MAX_ROTORS};

/// What the drone is doing physically.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct State {
    /// World ENU position, m.
    pub p: Vector3<f64>,
    /// World velocity, m/s.
    pub v: Vector3<f64>,
    /// Attitude: rotates body vectors into the world.
    pub q: UnitQuaternion<f64>,
    /// Body rates, rad/s.
    pub w: Vector3<f64>,
    /// Rotor speeds, rad/s (first `n` used).
    pub rotor: [f64; MAX_ROTORS],
    /// Resting on the ground (z = 0): no motion until the rotors lift the weight.
    pub on_ground: bool,
}

impl State {
    pub fn at_rest(p: Vector3<f64>, yaw: f64, rotor_speed: f64, n: usize, on_ground: bool) -> State {
        let mut rotor = [0.0; MAX_ROTORS];
        rotor[..n].fill(rotor_speed);
        State { p, v: Vector3::zeros(), q: UnitQuaternion::from_euler_angles(0.0, 0.0, yaw), w: Vector3::zeros(), rotor, on_ground }
    }

    pub fn is_finite(&self) -> bool {
        self.p.iter().chain(self.v.iter()).chain(self.w.iter()).all(|x| x.is_finite())
            && self.q.coords.iter().all(|x| x.is_finite())
            && self.rotor.iter().all(|x| x.is_finite())
    }

    pub fn yaw(&self) -> f64 {
        self.q.euler_angles().2
    }
}

/// The physical vehicle of one flight: an airframe with this flight's mass and thrust
/// coefficient, and what the hot loop needs precomputed.
#[derive(Clone, Debug)]
pub struct Vehicle {
    pub airframe: Airframe,
    pub mass_kg: f64,
    pub k_f: f64,
    n: usize,
    inertia: Matrix3<f64>,
    inertia_inv: Matrix3<f64>,
    /// Per rotor: body torque per newton of thrust (r × e3 plus κ·yaw_sign about z).
    torque_per_newton: [Vector3<f64>; MAX_ROTORS],
    alpha_up: f64,
    alpha_down: f64,
    yaw_damping: f64,
    flap: f64,
}

impl Vehicle {
    pub fn new(airframe: Airframe, mass_kg: f64, k_f: f64, dt: f64) -> Vehicle {
        let n = airframe.rotors.len();
        let inertia = Matrix3::from_diagonal(&airframe.inertia);
        let inertia_inv = Matrix3::from_diagonal(&airframe.inertia.map(|x| 1.0 / x));
        let mut torque_per_newton = [Vector3::zeros(); MAX_ROTORS];
        for (t, r) in torque_per_newton.iter_mut().zip(&airframe.rotors) {
            *t = Vector3::new(r.position.y, -r.position.x, airframe.kappa * r.yaw_sign);
        }
        let alpha_up = (-dt / airframe.tau_up_s).exp();
        let alpha_down = (-dt / airframe.tau_down_s).exp();
        let (yaw_damping, flap) = (airframe.yaw_damping(), airframe.flap_coefficient());
        Vehicle { airframe, mass_kg, k_f, n, inertia, inertia_inv, torque_per_newton, alpha_up, alpha_down, yaw_damping, flap }
    }

    pub fn rotor_count(&self) -> usize {
        self.n
    }

    /// Exact discretisation of the first-order motor lag over one step; commands are clipped
    /// to the speed limits.
    pub fn step_motors(&self, rotor: &mut [f64; MAX_ROTORS], command: &[f64; MAX_ROTORS]) {
        let (lo, hi) = (self.airframe.omega_min, self.airframe.omega_max);
        for (w, &c) in rotor[..self.n].iter_mut().zip(&command[..self.n]) {
            let c = c.clamp(lo, hi);
            let alpha = if c > *w { self.alpha_up } else { self.alpha_down };
            *w = c + (*w - c) * alpha;
        }
    }

    /// Total thrust (N) and body torque (N·m) of the rotors at `rotor` speeds.
    fn rotor_wrench(&self, rotor: &[f64; MAX_ROTORS]) -> (f64, Vector3<f64>, f64) {
        let mut thrust = 0.0;
        let mut torque = Vector3::zeros();
        let mut speed_sum = 0.0;
        for (&w, per_newton) in rotor[..self.n].iter().zip(&self.torque_per_newton) {
            let f = self.k_f * w * w;
            thrust += f;
            torque += per_newton * f;
            speed_sum += w;
        }
        (thrust, torque, speed_sum)
    }

    /// Advances the rigid body by `dt` (RK4) in air moving at `wind` (world, m/s).
    pub fn step_body(&self, s: &mut State, wind: &Vector3<f64>, dt: f64) {
        let (thrust, torque, speed_sum) = self.rotor_wrench(&s.rotor);
        if s.on_ground {
            // Lift-off once the rotors carry the weight; until then the ground holds the drone.
            if thrust * s.q.transform_vector(&Vector3::z()).z <= self.mass_kg * GRAVITY {
                s.v = Vector3::zeros();
                s.w = Vector3::zeros();
                return;
            }
            s.on_ground = false;
        }
        let f = |x: &Body| self.derivative(x, thrust, &torque, speed_sum, wind);
        let x0 = Body { p: s.p, v: s.v, q: *s.q.quaternion(), w: s.w };
        let k1 = f(&x0);
        let k2 = f(&x0.add(&k1, dt / 2.0));
        let k3 = f(&x0.add(&k2, dt / 2.0));
        let k4 = f(&x0.add(&k3, dt));
        let sum = Body {
            p: k1.p + 2.0 * k2.p + 2.0 * k3.p + k4.p,
            v: k1.v + 2.0 * k2.v + 2.0 * k3.v + k4.v,
            q: k1.q + k2.q * 2.0 + k3.q * 2.0 + k4.q,
            w: k1.w + 2.0 * k2.w + 2.0 * k3.w + k4.w,
        };
        let x1 = x0.add(&sum, dt / 6.0);
        s.p = x1.p;
        s.v = x1.v;
        s.q = UnitQuaternion::new_normalize(x1.q);
        s.w = x1.w;
        if s.p.z < 0.0 {
            // Touch-down: the ground stops the drone and levels it (keeping its heading).
            s.p.z = 0.0;
            s.v = Vector3::zeros();
            s.w = Vector3::zeros();
            s.q = UnitQuaternion::from_euler_angles(0.0, 0.0, s.yaw());
            s.on_ground = true;
        }
    }

    fn derivative(&self, x: &Body, thrust: f64, torque: &Vector3<f64>, speed_sum: f64, wind: &Vector3<f64>) -> Body {
        let q = UnitQuaternion::new_unchecked(x.q);
        let r = q.to_rotation_matrix();
        let air_body = r.inverse_transform_vector(&(x.v - wind));
        // Rotor H-force opposes the in-plane airflow through the discs; parasitic drag all of it.
        let rotor_drag = -self.airframe.rotor_drag * speed_sum * Vector3::new(air_body.x, air_body.y, 0.0);
        let body_drag = -self.airframe.body_drag.component_mul(&air_body) * air_body.norm();
        let force_body = Vector3::new(0.0, 0.0, thrust) + rotor_drag + body_drag;
        let accel = r * force_body / self.mass_kg - Vector3::new(0.0, 0.0, GRAVITY);
        // Blade flapping tilts translating rotors back; the air resists yawing.
        let aero = Vector3::new(self.flap * speed_sum * air_body.y, -self.flap * speed_sum * air_body.x, -self.yaw_damping * x.w.z);
        let w_dot = self.inertia_inv * (torque + aero - x.w.cross(&(self.inertia * x.w)));
        let q_dot = x.q * Quaternion::from_imag(x.w) * 0.5;
        Body { p: x.v, v: accel, q: q_dot, w: w_dot }
    }
}

/// The RK4 state (quaternion not normalised between stages).
#[derive(Clone, Copy)]
struct Body {
    p: Vector3<f64>,
    v: Vector3<f64>,
    q: Quaternion<f64>,
    w: Vector3<f64>,
}

impl Body {
    fn add(&self, d: &Body, h: f64) -> Body {
        Body { p: self.p + d.p * h, v: self.v + d.v * h, q: self.q + d.q * h, w: self.w + d.w * h }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::airframe::AirframeKind;

    #[test]
    fn motor_step_response_is_first_order() {
        let a = AirframeKind::DeliveryHex.airframe();
        let dt = 1e-3;
        let v = Vehicle::new(a.clone(), a.mass_kg, a.k_f, dt);
        let (w0, w1) = (400.0, 1000.0);
        let mut rotor = [w0; MAX_ROTORS];
        let cmd = [w1; MAX_ROTORS];
        for k in 1..=100 {
            v.step_motors(&mut rotor, &cmd);
            let t = k as f64 * dt;
            let expected = w0 + (w1 - w0) * (1.0 - (-t / a.tau_up_s).exp());
            assert!((rotor[0] - expected).abs() < 1e-9, "t {t}: {} vs {expected}", rotor[0]);
        }
        let down = [w0; MAX_ROTORS];
        let start = rotor[0];
        for k in 1..=50 {
            v.step_motors(&mut rotor, &down);
            let t = k as f64 * dt;
            let expected = w0 + (start - w0) * (-t / a.tau_down_s).exp();
            assert!((rotor[0] - expected).abs() < 1e-9);
        }
        let mut r = [0.0; MAX_ROTORS];
        for _ in 0..2000 {
            v.step_motors(&mut r, &[1e6; MAX_ROTORS]);
        }
        assert!((r[0] - a.omega_max).abs() < 1e-6, "speed limit");
    }

    #[test]
    fn free_fall_and_hover_balance() {
        let a = AirframeKind::Quad10in.airframe();
        let dt = 1e-3;
        let v = Vehicle::new(a.clone(), a.mass_kg, a.k_f, dt);
        let mut s = State::at_rest(Vector3::new(0.0, 0.0, 100.0), 0.3, 0.0, 4, false);
        for _ in 0..1000 {
            v.step_body(&mut s, &Vector3::zeros(), dt);
        }
        // 1 s of free fall; body drag takes a few tenths of a metre off the 4.9 m.
        let fallen = 100.0 - s.p.z;
        assert!(fallen > 4.4 && fallen < GRAVITY / 2.0, "{fallen}");
        let hover = a.hover_omega(a.mass_kg, a.k_f);
        let mut s = State::at_rest(Vector3::new(0.0, 0.0, 10.0), 0.3, hover, 4, false);
        for _ in 0..1000 {
            v.step_body(&mut s, &Vector3::zeros(), dt);
        }
        assert!((s.p.z - 10.0).abs() < 1e-9 && s.w.norm() < 1e-9, "{:?}", s);
    }
}
