//! Cascaded position → attitude → rate control (the SE(3) geometric controller of Lee et
//! al., in RotorPy's form) and control allocation.
//!
//! Allocation inverts the rotor matrix `A` (rows: thrust, roll, pitch and yaw torque per
//! newton of each rotor) by its Moore-Penrose pseudo-inverse, which serves 4 and 6 rotors
//! alike. Saturation keeps thrust and roll/pitch before yaw: the thrust + roll/pitch part is
//! shifted (collective) and, if it still does not fit, its roll/pitch part scaled; then the
//! largest fraction of the yaw part that fits is added.

use nalgebra::{DMatrix, Matrix3, Vector3};

use crate::airframe::{GRAVITY, MAX_ROTORS};
use crate::dynamics::{State, Vehicle};

/// Where the drone should be now.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Setpoint {
    pub p: Vector3<f64>,
    pub v: Vector3<f64>,
    pub a: Vector3<f64>,
    pub yaw: f64,
    pub yaw_rate: f64,
}

/// The controller of one flight. It knows the airframe's nominal mass, not this flight's.
#[derive(Clone, Debug)]
pub struct Controller {
    mass_kg: f64,
    k_f: f64,
    inertia: Matrix3<f64>,
    kp_pos: Vector3<f64>,
    kd_pos: Vector3<f64>,
    kp_att: f64,
    kd_att: f64,
    max_tilt: f64,
    n: usize,
    /// Rotor thrusts per unit (thrust, τx, τy, τz): the pseudo-inverse's columns.
    alloc: [[f64; 4]; MAX_ROTORS],
    thrust_min: f64,
    thrust_max: f64,
    /// How often the last commands saturated a rotor.
    pub saturated: bool,
}

impl Controller {
    pub fn new(vehicle: &Vehicle) -> Controller {
        let a = &vehicle.airframe;
        let n = a.rotors.len();
        let mut m = DMatrix::<f64>::zeros(4, n);
        for (i, r) in a.rotors.iter().enumerate() {
            m[(0, i)] = 1.0;
            m[(1, i)] = r.position.y;
            m[(2, i)] = -r.position.x;
            m[(3, i)] = a.kappa * r.yaw_sign;
        }
        let pinv = m.pseudo_inverse(1e-12).unwrap_or_else(|_| DMatrix::zeros(n, 4));
        let mut alloc = [[0.0; 4]; MAX_ROTORS];
        for (i, row) in alloc.iter_mut().enumerate().take(n) {
            for (j, x) in row.iter_mut().enumerate() {
                *x = pinv[(i, j)];
            }
        }
        let g = a.gains;
        Controller {
            mass_kg: a.mass_kg,
            k_f: a.k_f,
            inertia: Matrix3::from_diagonal(&a.inertia),
            kp_pos: g.kp_pos,
            kd_pos: g.kd_pos,
            kp_att: g.kp_att,
            kd_att: g.kd_att,
            max_tilt: a.max_tilt_rad,
            n,
            alloc,
            thrust_min: a.k_f * a.omega_min * a.omega_min,
            thrust_max: a.k_f * a.omega_max * a.omega_max,
            saturated: false,
        }
    }

    /// Rotor speed commands (rad/s) for `state` to follow `sp`.
    pub fn command(&mut self, state: &State, sp: &Setpoint) -> [f64; MAX_ROTORS] {
        let (thrust, moment) = self.wrench(state, sp);
        let f = self.allocate(thrust, &moment);
        let mut cmd = [0.0; MAX_ROTORS];
        for i in 0..self.n {
            cmd[i] = (f[i].max(0.0) / self.k_f).sqrt();
        }
        cmd
    }

    /// Collective thrust (N) and body moment (N·m).
    pub fn wrench(&self, s: &State, sp: &Setpoint) -> (f64, Vector3<f64>) {
        let e_p = s.p - sp.p;
        let e_v = s.v - sp.v;
        let mut acc = -self.kp_pos.component_mul(&e_p) - self.kd_pos.component_mul(&e_v) + sp.a;
        // Tilt limit: the horizontal demand is cut so the thrust vector stays inside the cone.
        let vertical = (acc.z + GRAVITY).max(0.2 * GRAVITY);
        let horizontal = (acc.x * acc.x + acc.y * acc.y).sqrt();
        let max_h = vertical * self.max_tilt.tan();
        if horizontal > max_h {
            acc.x *= max_h / horizontal;
            acc.y *= max_h / horizontal;
        }
        let f_des = self.mass_kg * Vector3::new(acc.x, acc.y, vertical);
        let r = s.q.to_rotation_matrix();
        let b3 = r * Vector3::z();
        let thrust = f_des.dot(&b3).max(0.0);
        let b3_des = f_des.normalize();
        let c1 = Vector3::new(sp.yaw.cos(), sp.yaw.sin(), 0.0);
        let b2_des = b3_des.cross(&c1).normalize();
        let b1_des = b2_des.cross(&b3_des);
        let r_des = Matrix3::from_columns(&[b1_des, b2_des, b3_des]);
        let r_m = *r.matrix();
        let e_r_m = 0.5 * (r_des.transpose() * r_m - r_m.transpose() * r_des);
        let e_r = Vector3::new(e_r_m[(2, 1)], e_r_m[(0, 2)], e_r_m[(1, 0)]);
        let w_des = r_m.transpose() * r_des * Vector3::new(0.0, 0.0, sp.yaw_rate);
        let e_w = s.w - w_des;
        let moment = self.inertia * (-self.kp_att * e_r - self.kd_att * e_w) + s.w.cross(&(self.inertia * s.w));
        (thrust, moment)
    }

    /// Per-rotor thrusts (N) within the rotors' limits, yaw given up first.
    pub fn allocate(&mut self, thrust: f64, moment: &Vector3<f64>) -> [f64; MAX_ROTORS] {
        let n = self.n;
        let (lo, hi) = (self.thrust_min, self.thrust_max);
        let mut base = [0.0; MAX_ROTORS];
        let mut rp = [0.0; MAX_ROTORS];
        let mut yaw = [0.0; MAX_ROTORS];
        for i in 0..n {
            let c = &self.alloc[i];
            base[i] = c[0] * thrust;
            rp[i] = c[1] * moment.x + c[2] * moment.y;
            yaw[i] = c[3] * moment.z;
        }
        let (rp_lo, rp_hi) = min_max(&rp[..n]);
        // Roll/pitch scaled only when their spread exceeds the rotors' whole range.
        let spread = rp_hi - rp_lo;
        let scale = if spread > hi - lo { (hi - lo) / spread } else { 1.0 };
        let mut f = [0.0; MAX_ROTORS];
        for i in 0..n {
            f[i] = base[i] + scale * rp[i];
        }
        let (f_lo, f_hi) = min_max(&f[..n]);
        let shift = if f_hi > hi {
            hi - f_hi
        } else if f_lo < lo {
            lo - f_lo
        } else {
            0.0
        };
        let mut saturated = scale < 1.0 || shift != 0.0;
        for x in f.iter_mut().take(n) {
            *x += shift;
        }
        // The largest fraction of the yaw part every rotor can take.
        let mut fraction: f64 = 1.0;
        for i in 0..n {
            let room = if yaw[i] > 0.0 { hi - f[i] } else { f[i] - lo };
            if yaw[i].abs() > room.max(0.0) {
                fraction = fraction.min(room.max(0.0) / yaw[i].abs());
            }
        }
        saturated |= fraction < 1.0;
        for i in 0..n {
            f[i] = (f[i] + fraction * yaw[i]).clamp(lo, hi);
        }
        self.saturated = saturated;
        f
    }
}

fn min_max(v: &[f64]) -> (f64, f64) {
    v.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::airframe::AirframeKind;
    use nalgebra::Vector4;

    /// The wrench that rotor thrusts `f` produce (thrust, τx, τy, τz).
    fn wrench_of(vehicle: &Vehicle, f: &[f64]) -> Vector4<f64> {
        let a = &vehicle.airframe;
        let mut w = Vector4::zeros();
        for (r, &fi) in a.rotors.iter().zip(f) {
            w += Vector4::new(fi, r.position.y * fi, -r.position.x * fi, a.kappa * r.yaw_sign * fi);
        }
        w
    }

    fn vehicle(kind: AirframeKind) -> Vehicle {
        let a = kind.airframe();
        Vehicle::new(a.clone(), a.mass_kg, a.k_f, 1e-3)
    }

    #[test]
    fn allocation_reproduces_the_wrench_when_unsaturated() {
        for kind in AirframeKind::ALL {
            let v = vehicle(kind);
            let mut c = Controller::new(&v);
            let weight = v.mass_kg * GRAVITY;
            let arm = v.airframe.rotors[0].position.norm();
            let m = Vector3::new(0.02 * weight * arm, -0.03 * weight * arm, 0.01 * weight * v.airframe.kappa);
            let f = c.allocate(weight, &m);
            let w = wrench_of(&v, &f[..v.rotor_count()]);
            let want = Vector4::new(weight, m.x, m.y, m.z);
            assert!((w - want).norm() < 1e-9 * weight, "{}: {w:?} vs {want:?}", kind.name());
            assert!(!c.saturated);
        }
    }

    #[test]
    fn saturation_gives_up_yaw_before_roll_pitch_and_thrust() {
        let v = vehicle(AirframeKind::DeliveryHex);
        let mut c = Controller::new(&v);
        let weight = v.mass_kg * GRAVITY;
        let huge_yaw = 100.0 * weight * v.airframe.kappa;
        let m = Vector3::new(0.5, -0.3, huge_yaw);
        let f = c.allocate(weight, &m);
        let w = wrench_of(&v, &f[..6]);
        assert!(c.saturated);
        assert!((w[0] - weight).abs() < 1e-9 * weight, "thrust kept: {}", w[0]);
        assert!((w[1] - 0.5).abs() < 1e-9 && (w[2] + 0.3).abs() < 1e-9, "roll/pitch kept: {w:?}");
        assert!(w[3] > 0.0 && w[3] < huge_yaw, "yaw partly: {}", w[3]);
    }
}
