//! Airframe presets: mass, inertia, rotor layout and spin, rotor and motor constants, drag.
//!
//! Frames: the world is ENU (x east, y north, z up); the body is FLU (x forward, y left,
//! z up). A rotor's `yaw_sign` is the sign of the reaction torque its drag puts on the body
//! about body +z: +1 for a rotor spinning clockwise seen from above, -1 counter-clockwise.
//!
//! Hover speeds (`Σ k_f ω² = m g`, nominal mass), printed by `eventpro flight --airframe A`:
//!
//! | preset | rotors | mass | hover ω | hover RPM |
//! |---|---|---|---|---|
//! | `crazyflie2` | 4 (X) | 0.029 kg | 1758 rad/s | 16.8 k |
//! | `quad_10in` | 4 (X, Iris) | 1.535 kg | 803 rad/s | 7.67 k |
//! | `delivery_hex` | 6 (hex X, Typhoon H480) | 2.665 kg | 714 rad/s | 6.82 k |

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Standard gravity, m/s².
pub const GRAVITY: f64 = 9.80665;

/// Real-flight signatures every airframe borrows, identified on the real PX4 quadrotor log of
/// `../shared/data/flightlogs` (px4_fmuv3, ESC RPM, regression over its 122 airborne ESC
/// samples; `real_quadrotor_rotor_signatures_compared_with_the_simulator` re-measures them):
/// the clockwise-minus-counter-clockwise rotor speed split per deg/s of yaw rate (the torque
/// that steady yawing takes against the air), and the trailing-minus-leading rotor speed split
/// per m/s of airspeed (the moment that blade flapping puts on a translating rotor, which
/// the controller holds with its trailing rotors). Without them steady yaw and steady
/// translation look like hover to the rotors. Our choice: the same normalised signatures on
/// every airframe, through [`Airframe::yaw_damping`] and [`Airframe::flap_coefficient`].
pub const REAL_YAW_SPLIT_PER_DPS: f64 = 0.00065;
pub const REAL_TRANSLATION_SPLIT_PER_MPS: f64 = 0.044;

/// Most rotors an airframe may have (fixed-size arrays in the hot loop).
pub const MAX_ROTORS: usize = 8;

/// The presets, by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum AirframeKind {
    /// Bitcraze Crazyflie 2.x, quad X, ~29 g.
    Crazyflie2,
    /// Iris-class quad X with 10-inch propellers, ~1.5 kg.
    #[serde(rename = "quad_10in")]
    Quad10in,
    /// Typhoon-H480-class delivery hexacopter, ~2.7 kg (the paper's outdoor drone is a
    /// delivery hexacopter).
    DeliveryHex,
}

impl AirframeKind {
    pub const ALL: [AirframeKind; 3] = [AirframeKind::Crazyflie2, AirframeKind::Quad10in, AirframeKind::DeliveryHex];

    pub fn name(self) -> &'static str {
        match self {
            AirframeKind::Crazyflie2 => "crazyflie2",
            AirframeKind::Quad10in => "quad_10in",
            AirframeKind::DeliveryHex => "delivery_hex",
        }
    }

    pub fn parse(name: &str) -> Option<AirframeKind> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }

    pub fn airframe(self) -> Airframe {
        match self {
            AirframeKind::Crazyflie2 => crazyflie2(),
            AirframeKind::Quad10in => quad_10in(),
            AirframeKind::DeliveryHex => delivery_hex(),
        }
    }
}

/// One rotor: where it is (body FLU, m) and which way its reaction torque yaws the body.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rotor {
    pub position: Vector3<f64>,
    /// +1 clockwise seen from above (yaws the body counter-clockwise), -1 counter-clockwise.
    pub yaw_sign: f64,
    /// Where it sits, for tables and docs ("front-right", ...).
    pub label: &'static str,
}

/// Controller gains, normalised by mass (position) and inertia (attitude) as in RotorPy's
/// SE(3) controller, so one set carries across vehicles of similar agility.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gains {
    pub kp_pos: Vector3<f64>,
    pub kd_pos: Vector3<f64>,
    pub kp_att: f64,
    pub kd_att: f64,
}

impl Gains {
    /// RotorPy `controllers/quadrotor_control.py` L59-62.
    pub fn rotorpy() -> Gains {
        Gains { kp_pos: Vector3::new(6.5, 6.5, 15.0), kd_pos: Vector3::new(4.0, 4.0, 9.0), kp_att: 544.0, kd_att: 46.64 }
    }
}

/// A multirotor's physical constants.
#[derive(Clone, Debug, PartialEq)]
pub struct Airframe {
    pub kind: AirframeKind,
    pub mass_kg: f64,
    /// Principal moments of inertia (body x, y, z), kg·m².
    pub inertia: Vector3<f64>,
    /// Rotor order is fixed per airframe: it is the order of `propeller` ids in every table
    /// and of the classifier's features.
    pub rotors: Vec<Rotor>,
    /// Propeller radius, m (what the event camera sees).
    pub prop_radius_m: f64,
    /// Thrust per rotor `k_f ω²`, N/(rad/s)².
    pub k_f: f64,
    /// Yaw torque per unit thrust `κ` (k_m / k_f), m.
    pub kappa: f64,
    /// Motor time constants, s: spin-up and spin-down differ (ESCs brake less than they drive).
    pub tau_up_s: f64,
    pub tau_down_s: f64,
    /// Rotor speed limits, rad/s.
    pub omega_min: f64,
    pub omega_max: f64,
    /// Rotor (H-force) drag per rotor: `-k_d ω v⊥`, N/((m/s)(rad/s)).
    pub rotor_drag: f64,
    /// Parasitic body drag `-c ⊙ |v| v` in the body frame, N/(m/s)².
    pub body_drag: Vector3<f64>,
    /// Largest tilt the controller commands, rad.
    pub max_tilt_rad: f64,
    pub gains: Gains,
    /// Where the numbers come from.
    pub source: &'static str,
}

impl Airframe {
    pub fn rotor_count(&self) -> usize {
        self.rotors.len()
    }

    /// Rotor speed at which the rotors carry `mass_kg` (level, no wind), rad/s.
    pub fn hover_omega(&self, mass_kg: f64, k_f: f64) -> f64 {
        (mass_kg * GRAVITY / (self.rotors.len() as f64 * k_f)).sqrt()
    }

    /// Aerodynamic yaw damping, N·m per rad/s: steady yaw at rate r splits the rotor speeds
    /// by [`REAL_YAW_SPLIT_PER_DPS`] per deg/s (torque `κ m g δ` for a speed split δ).
    pub fn yaw_damping(&self) -> f64 {
        self.kappa * self.mass_kg * GRAVITY * REAL_YAW_SPLIT_PER_DPS * 180.0 / std::f64::consts::PI
    }

    /// Blade-flapping moment coefficient `k`: the moment `k Σω (v_y, -v_x, 0)` (body airspeed
    /// v) tilts a translating drone back; holding it splits trailing and leading rotors by
    /// [`REAL_TRANSLATION_SPLIT_PER_MPS`] per m/s (moment `mean|x| m g δ`).
    pub fn flap_coefficient(&self) -> f64 {
        let n = self.rotors.len() as f64;
        let lever = self.rotors.iter().map(|r| r.position.x.abs()).sum::<f64>() / n;
        lever * self.mass_kg * GRAVITY * REAL_TRANSLATION_SPLIT_PER_MPS / (n * self.hover_omega(self.mass_kg, self.k_f))
    }

    /// Thrust-to-weight ratio at full speed.
    pub fn thrust_to_weight(&self) -> f64 {
        self.rotors.len() as f64 * self.k_f * self.omega_max * self.omega_max / (self.mass_kg * GRAVITY)
    }
}

fn rotor(x: f64, y: f64, yaw_sign: f64, label: &'static str) -> Rotor {
    Rotor { position: Vector3::new(x, y, 0.0), yaw_sign, label }
}

/// A rotor on a circle of radius `arm` at `bearing_deg` measured from forward towards the
/// right (PX4's geometry convention), converted to FLU.
fn rotor_at(arm: f64, bearing_deg: f64, yaw_sign: f64, label: &'static str) -> Rotor {
    let b = bearing_deg.to_radians();
    rotor(arm * b.cos(), -arm * b.sin(), yaw_sign, label)
}

/// Crazyflie 2.x. Mass 0.029 kg (`_cf2.h` L54), inertia from the firmware's
/// `platform_defaults.h` (Förster's identification), arm 0.046 m, 47 mm propellers, κ = THRUST2TORQUE
/// 0.005964552 m; k_f 2.3e-8, ω_max 2500 rad/s, rotor drag 1.025e-6 and body drag from RotorPy
/// `crazyflie_params.py`. Motor time constant: RotorPy's 0.072 s is slower than the brushed
/// motors' measured response; we take 0.025 s up and 0.035 s down (our choice).
/// Rotor order is the firmware's: M1 front-right, M2 back-right, M3 back-left, M4
/// front-left; spins from the firmware X mixer (`power_distribution_quadrotor.c` L95-117, in
/// the firmware's FLU frame: M1, M3 counter-clockwise; M2, M4 clockwise).
fn crazyflie2() -> Airframe {
    let a = 0.046 * std::f64::consts::FRAC_1_SQRT_2;
    Airframe {
        kind: AirframeKind::Crazyflie2,
        mass_kg: 0.029,
        inertia: Vector3::new(16.57e-6, 16.66e-6, 29.26e-6),
        rotors: vec![
            rotor(a, -a, -1.0, "M1 front-right"),
            rotor(-a, -a, 1.0, "M2 back-right"),
            rotor(-a, a, -1.0, "M3 back-left"),
            rotor(a, a, 1.0, "M4 front-left"),
        ],
        prop_radius_m: 0.0235,
        k_f: 2.3e-8,
        kappa: 0.005964552,
        tau_up_s: 0.025,
        tau_down_s: 0.035,
        omega_min: 0.0,
        omega_max: 2500.0,
        rotor_drag: 1.025e-6,
        body_drag: Vector3::new(0.5e-2, 0.5e-2, 1e-2),
        max_tilt_rad: 35f64.to_radians(),
        gains: Gains::rotorpy(),
        source: "Crazyflie firmware platform_defaults.h / _cf2.h; RotorPy crazyflie_params.py",
    }
}

/// Iris-class quad with 10-inch propellers, from PX4 SITL `models/iris/iris.sdf.jinja`:
/// links summing to 1.535 kg, inertia (0.029125, 0.029125, 0.055225), rotors at (±0.13,
/// ±0.22) m, 10-inch propellers, k_f 5.84e-6, moment constant 0.06 m, time constants 0.0125 s up / 0.025 s down,
/// ω_max 1100 rad/s, rotor drag 8.06428e-5. Idle speed 15 % of ω_max and body drag
/// (C_d·A ≈ 0.05 m² sideways, 0.08 m² vertically, ρ 1.225) are our estimates.
/// Rotor order is PX4's quad X: 1 front-right CCW, 2 back-left CCW, 3 front-left CW,
/// 4 back-right CW.
fn quad_10in() -> Airframe {
    Airframe {
        kind: AirframeKind::Quad10in,
        mass_kg: 1.535,
        inertia: Vector3::new(0.029125, 0.029125, 0.055225),
        rotors: vec![
            rotor(0.13, -0.22, -1.0, "1 front-right"),
            rotor(-0.13, 0.22, -1.0, "2 back-left"),
            rotor(0.13, 0.22, 1.0, "3 front-left"),
            rotor(-0.13, -0.22, 1.0, "4 back-right"),
        ],
        prop_radius_m: 0.127,
        k_f: 5.84e-6,
        kappa: 0.06,
        tau_up_s: 0.0125,
        tau_down_s: 0.025,
        omega_min: 165.0,
        omega_max: 1100.0,
        rotor_drag: 8.06428e-5,
        body_drag: Vector3::new(0.03, 0.03, 0.05),
        max_tilt_rad: 40f64.to_radians(),
        gains: Gains::rotorpy(),
        source: "PX4-SITL_gazebo-classic models/iris/iris.sdf.jinja",
    }
}

/// Delivery hexacopter, Typhoon-H480-class, from PX4 SITL
/// `models/typhoon_h480/typhoon_h480.sdf.jinja`: links summing to 2.665 kg, base inertia
/// (0.011, 0.015, 0.021), rotors on a 0.243 m hex X, 9-inch propellers (adjacent rotors are
/// 0.243 m apart, so larger ones would overlap), k_f 8.54858e-6, moment constant 0.06 m,
/// 0.0125 s up / 0.025 s down, ω_max 1500 rad/s, rotor drag 8.06428e-5. Idle speed 15 % of
/// ω_max and body drag (C_d·A ≈ 0.08 m² sideways, 0.13 m² vertically) are our estimates.
/// Rotor order is PX4's hexa X (bearings from forward, clockwise): 1 right (90°) CW, 2 left
/// (270°) CCW, 3 front-left (330°) CW, 4 back-right (150°) CCW, 5 front-right (30°) CCW,
/// 6 back-left (210°) CW.
fn delivery_hex() -> Airframe {
    let arm = 0.243;
    Airframe {
        kind: AirframeKind::DeliveryHex,
        mass_kg: 2.665,
        inertia: Vector3::new(0.011, 0.015, 0.021),
        rotors: vec![
            rotor_at(arm, 90.0, 1.0, "1 right"),
            rotor_at(arm, 270.0, -1.0, "2 left"),
            rotor_at(arm, 330.0, 1.0, "3 front-left"),
            rotor_at(arm, 150.0, -1.0, "4 back-right"),
            rotor_at(arm, 30.0, -1.0, "5 front-right"),
            rotor_at(arm, 210.0, 1.0, "6 back-left"),
        ],
        prop_radius_m: 0.115,
        k_f: 8.54858e-6,
        kappa: 0.06,
        tau_up_s: 0.0125,
        tau_down_s: 0.025,
        omega_min: 225.0,
        omega_max: 1500.0,
        rotor_drag: 8.06428e-5,
        body_drag: Vector3::new(0.05, 0.05, 0.08),
        max_tilt_rad: 40f64.to_radians(),
        gains: Gains::rotorpy(),
        source: "PX4-SITL_gazebo-classic models/typhoon_h480/typhoon_h480.sdf.jinja",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_are_balanced_and_hover_where_documented() {
        let expected_rpm = [16.8e3, 7.67e3, 6.82e3];
        for (kind, rpm) in AirframeKind::ALL.into_iter().zip(expected_rpm) {
            let a = kind.airframe();
            let yaw: f64 = a.rotors.iter().map(|r| r.yaw_sign).sum();
            assert_eq!(yaw, 0.0, "{}: spins must cancel", kind.name());
            let hover_rpm = a.hover_omega(a.mass_kg, a.k_f) * 60.0 / std::f64::consts::TAU;
            assert!((hover_rpm - rpm).abs() / rpm < 0.01, "{}: hover {hover_rpm:.0} RPM", kind.name());
            assert!(a.thrust_to_weight() > 1.5, "{}: T/W {}", kind.name(), a.thrust_to_weight());
            assert_eq!(AirframeKind::parse(kind.name()), Some(kind));
            let serde_name = serde_json::to_value(kind).expect("serialisable");
            assert_eq!(serde_name.as_str(), Some(kind.name()), "the YAML name is the preset's name");
        }
    }
}
