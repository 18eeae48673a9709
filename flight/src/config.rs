//! Flight parameters as written (YAML, `deny_unknown_fields`, every default declared once)
//! and their checked form.

use eventpro_params::{InRange, Ranged};
use serde::{Deserialize, Serialize};

use crate::airframe::{Airframe, AirframeKind};
use crate::gps::GpsModel;
use crate::reference::{Mission, MissionLimits, Motion, MotionScript, SpeedClass};

/// What the drone flies.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum MissionKind {
    /// The six basic motions as labelled episodes (section 4.1).
    Motions,
    /// Take off, climb to `altitude_m`, hover `hover_s`, land (section 5.4).
    Vertical,
    /// Take off, `loops` square-spiral loops at `altitude_m`, land (section 5.4).
    Spiral,
}

/// GPS receiver presets.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum GpsPreset {
    /// ≈ 1-2 m horizontal, 2-4 m vertical, 5 Hz, 120 ms.
    Consumer,
    /// ≈ 2 cm, 10 Hz, 50 ms.
    Rtk,
    /// `consumer`'s total error per axis as white noise alone, no bias: what the bias does
    /// to a filter, by its absence (Fig. 17's `_white` cases).
    ConsumerWhite,
}

impl GpsPreset {
    pub fn model(self) -> GpsModel {
        match self {
            GpsPreset::Consumer => GpsModel::consumer(),
            GpsPreset::Rtk => GpsModel::rtk(),
            GpsPreset::ConsumerWhite => GpsModel::consumer().white_only(),
        }
    }
}

/// Wind.
#[eventpro_params::params]
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct WindParams {
    /// Mean wind speed at 20 ft (W20 of MIL-F-8785C), m/s.
    #[param(default = 0.0, range = 0.0..=25.0)]
    pub speed_mps: f64,
    /// Direction the wind blows towards, degrees from east counter-clockwise; random per
    /// flight when absent.
    #[serde(default)]
    #[param(range = -360.0..=360.0)]
    pub direction_deg: Option<f64>,
    /// Dryden turbulence on top of the mean wind.
    #[param(default = true)]
    pub turbulence: bool,
}

/// Every parameter of a flight (see `eventpro ops sim.flight`).
#[eventpro_params::params]
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct FlightParams {
    /// `delivery_hex` (default), `quad_10in` or `crazyflie2`.
    #[param(default = AirframeKind::DeliveryHex)]
    pub airframe: AirframeKind,
    /// `motions` (default), `vertical` or `spiral`.
    #[param(default = MissionKind::Motions)]
    pub mission: MissionKind,
    /// Stops the flight early (s, > 0); the plan's own length when absent. A longer duration
    /// hovers at the plan's end.
    #[serde(default)]
    #[param(range = 1e-3..=1e5)]
    pub duration_s: Option<f64>,
    /// Integration step, s (at most a fifth of the motor time constant).
    #[param(default = 0.001, range = 1e-4..=0.01)]
    pub dt_s: f64,
    /// Controller rate, Hz (a divisor of 1/dt_s).
    #[param(default = 500.0)]
    pub control_rate_hz: f64,
    /// Rate of the rotor_speeds and flight_truth rows, Hz (a divisor of 1/dt_s).
    #[param(default = 200.0)]
    pub output_rate_hz: f64,
    /// Missions: cruise altitude, m.
    #[param(default = 50.0, range = 1.0..=500.0)]
    pub altitude_m: f64,
    /// Missions: cruise speed, m/s (the paper flies 4 m/s).
    #[param(default = 4.0, range = 0.1..=20.0)]
    pub cruise_mps: f64,
    /// Acceleration limit of every translation, m/s² (Fig. 17c varies 1-4).
    #[param(default = 2.0, range = 0.1..=10.0)]
    pub accel_mps2: f64,
    /// Hover time: the vertical mission's, and each hover episode's, s.
    #[param(default = 4.0, range = 0.0..=3600.0)]
    pub hover_s: f64,
    /// Spiral: loops, first side (m), growth every second leg (m), pause at corners (s).
    #[param(default = 3)]
    pub loops: u32,
    #[param(default = 20.0, range = 1.0..=1000.0)]
    pub side_m: f64,
    #[param(default = 10.0, range = 0.0..=1000.0)]
    pub side_step_m: f64,
    #[param(default = 1.0, range = 0.0..=60.0)]
    pub pause_s: f64,
    /// Motions: which, how many episodes each, and the Table 1 speed classes cycled through.
    #[param(default = Motion::ALL.to_vec())]
    pub motions: Vec<Motion>,
    #[param(default = 4)]
    pub episodes_per_motion: u32,
    #[param(default = vec![SpeedClass::Moderate])]
    pub speed_classes: Vec<SpeedClass>,
    /// Motions: cruise time of each episode and the settling hover after it, s.
    #[param(default = 2.0, range = 0.0..=600.0)]
    pub cruise_s: f64,
    #[param(default = 1.0, range = 0.0..=60.0)]
    pub settle_s: f64,
    /// Motions: yaw acceleration limit, deg/s².
    #[param(default = 100.0, range = 1.0..=2000.0)]
    pub yaw_accel_dps2: f64,
    /// Motions: the lowest altitude of any descent, m.
    #[param(default = 20.0, range = 1.0..=500.0)]
    pub min_altitude_m: f64,
    /// Motions: fly the episodes in random order (default) or as listed.
    #[param(default = true)]
    pub shuffle: bool,
    #[serde(default)]
    #[param(nested)]
    pub wind: WindParams,
    /// `consumer` (default), `rtk` or `consumer_white` (consumer's total error as white noise).
    #[param(default = GpsPreset::Consumer)]
    pub gps: GpsPreset,
    /// Replaces the preset's error model.
    #[serde(default)]
    pub gps_model: Option<GpsModel>,
    /// Per-flight mass and thrust-coefficient variation, ± fraction drawn uniformly.
    #[param(default = 0.03, range = 0.0..=0.2)]
    pub mass_variation: f64,
    #[param(default = 0.02, range = 0.0..=0.2)]
    pub thrust_variation: f64,
    /// A fixed seed for this flight (default: the node's), so that a `sim.flight` node and a
    /// `sim.propeller` watching a flight can fly the same one.
    #[serde(default)]
    pub seed: Option<u64>,
}

/// A problem with one parameter.
pub type Problem = eventpro_params::RangeProblem;

/// Checked parameters: what [`crate::FlightSim`] runs.
#[derive(Clone, Debug, PartialEq)]
pub struct FlightConfig {
    pub params: FlightParams,
    pub airframe: Airframe,
    pub gps: GpsModel,
    pub dt_us: i64,
    pub steps_per_control: u64,
    pub steps_per_output: u64,
    /// Problems that do not stop a flight but go into its provenance.
    pub warnings: Vec<String>,
}

/// A range that applies only in some missions, or to a derived value.
fn range(pr: &mut Vec<Problem>, field: &str, v: f64, lo: f64, hi: f64) {
    v.check_in(field, lo, hi, pr);
}

/// Steps of `dt_us` per period of `rate_hz`, when it divides exactly.
fn divisor(pr: &mut Vec<Problem>, field: &str, rate_hz: f64, dt_us: i64) -> u64 {
    let period_us = 1e6 / rate_hz;
    let steps = (period_us / dt_us as f64).round();
    if rate_hz.is_nan() || rate_hz <= 0.0 || steps < 1.0 || (steps * dt_us as f64 - period_us).abs() > 1e-6 * period_us {
        pr.push(Problem {
            field: field.into(),
            message: format!("{rate_hz} Hz: expected a rate whose period is a whole number of {dt_us} us steps"),
        });
        return 1;
    }
    steps as u64
}

impl FlightParams {
    /// Checks every field, reporting all problems at once.
    pub fn check(self) -> Result<FlightConfig, Vec<Problem>> {
        let p = self;
        let mut pr = p.out_of_range();
        let airframe = p.airframe.airframe();
        let tau = airframe.tau_up_s.min(airframe.tau_down_s);
        if p.dt_s > tau / 5.0 {
            pr.push(Problem {
                field: "dt_s".into(),
                message: format!("{} s: expected at most a fifth of {}'s motor time constant ({tau} s)", p.dt_s, airframe.kind.name()),
            });
        }
        let dt_us = (p.dt_s * 1e6).round().max(1.0) as i64;
        let steps_per_control = divisor(&mut pr, "control_rate_hz", p.control_rate_hz, dt_us);
        let steps_per_output = divisor(&mut pr, "output_rate_hz", p.output_rate_hz, dt_us);
        if p.mission == MissionKind::Spiral && !(1..=20).contains(&p.loops) {
            pr.push(Problem { field: "loops".into(), message: format!("{} is out of range: expected 1 to 20", p.loops) });
        }
        if p.mission == MissionKind::Motions {
            if p.motions.is_empty() {
                pr.push(Problem {
                    field: "motions".into(),
                    message: "empty: expected one or more of hover, yaw, roll, pitch, climb, descent".into(),
                });
            }
            if p.speed_classes.is_empty() {
                pr.push(Problem { field: "speed_classes".into(), message: "empty: expected one or more of slow, moderate, fast".into() });
            }
            if !(1..=10_000).contains(&p.episodes_per_motion) {
                pr.push(Problem {
                    field: "episodes_per_motion".into(),
                    message: format!("{} is out of range: expected 1 to 10000", p.episodes_per_motion),
                });
            }
        }
        let gps = p.gps_model.unwrap_or(p.gps.model());
        range(&mut pr, "gps_model.rate_hz", gps.rate_hz, 0.1, 100.0);
        range(&mut pr, "gps_model.latency_s", gps.latency_s, 0.0, 5.0);
        range(&mut pr, "gps_model.bias_tau_s", gps.bias_tau_s, 0.1, 1e5);
        for (f, v) in [
            ("gps_model.bias_sigma_h_m", gps.bias_sigma_h_m),
            ("gps_model.bias_sigma_v_m", gps.bias_sigma_v_m),
            ("gps_model.white_sigma_h_m", gps.white_sigma_h_m),
            ("gps_model.white_sigma_v_m", gps.white_sigma_v_m),
        ] {
            range(&mut pr, f, v, 0.0, 100.0);
        }
        let mut warnings = Vec::new();
        // Steady wind the airframe cannot hold against at its tilt limit.
        let drag = airframe.body_drag.x * p.wind.speed_mps * p.wind.speed_mps;
        let holdable = airframe.mass_kg * crate::airframe::GRAVITY * airframe.max_tilt_rad.tan();
        if drag > holdable {
            warnings.push(format!(
                "wind.speed_mps {}: its drag ({drag:.1} N) exceeds what {} can hold at its tilt limit ({holdable:.1} N); expect it to drift",
                p.wind.speed_mps,
                airframe.kind.name()
            ));
        }
        if pr.is_empty() {
            Ok(FlightConfig { params: p, airframe, gps, dt_us, steps_per_control, steps_per_output, warnings })
        } else {
            Err(pr)
        }
    }
}

impl FlightConfig {
    pub fn script(&self) -> MotionScript {
        let p = &self.params;
        MotionScript {
            motions: p.motions.clone(),
            episodes_per_motion: p.episodes_per_motion,
            speed_classes: p.speed_classes.clone(),
            cruise_s: p.cruise_s,
            hover_s: p.hover_s,
            settle_s: p.settle_s,
            accel_mps2: p.accel_mps2,
            yaw_accel_dps2: p.yaw_accel_dps2,
            min_altitude_m: p.min_altitude_m,
            shuffle: p.shuffle,
        }
    }

    pub fn mission(&self) -> Option<(Mission, MissionLimits)> {
        let p = &self.params;
        let limits = MissionLimits { cruise_mps: p.cruise_mps, accel_mps2: p.accel_mps2, pause_s: p.pause_s };
        match p.mission {
            MissionKind::Motions => None,
            MissionKind::Vertical => Some((Mission::Vertical { altitude_m: p.altitude_m, hover_s: p.hover_s }, limits)),
            MissionKind::Spiral => {
                Some((Mission::Spiral { altitude_m: p.altitude_m, loops: p.loops, side_m: p.side_m, side_step_m: p.side_step_m }, limits))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_check_and_bad_values_are_all_reported() {
        let c = FlightParams::default().check().expect("defaults are valid");
        assert_eq!((c.dt_us, c.steps_per_control, c.steps_per_output), (1000, 2, 5));
        let bad = FlightParams {
            dt_s: 0.01,
            output_rate_hz: 300.0,
            accel_mps2: f64::NAN,
            mass_variation: -0.1,
            motions: vec![],
            wind: WindParams { speed_mps: 40.0, ..WindParams::default() },
            ..FlightParams::default()
        };
        let problems = bad.check().expect_err("invalid");
        let fields: Vec<&str> = problems.iter().map(|p| p.field.as_str()).collect();
        for f in ["dt_s", "output_rate_hz", "accel_mps2", "mass_variation", "motions", "wind.speed_mps"] {
            assert!(fields.contains(&f), "{f} not reported: {problems:?}");
        }
        let strong = FlightParams {
            airframe: AirframeKind::Crazyflie2,
            wind: WindParams { speed_mps: 12.0, ..WindParams::default() },
            ..FlightParams::default()
        };
        assert!(!strong.check().expect("valid").warnings.is_empty(), "a wind the Crazyflie cannot fight warns");
    }
}
