//! Simulator parameters: typed, defaulted, checked. The same struct is the `sim.propeller`
//! operator's params and the `eventpro sim` scene file.

use eventpro_params::{InRange, Ranged};
use serde::{Deserialize, Serialize};

/// Which world the camera looks at.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum SceneKind {
    /// One propeller on a motor in front of the camera (paper section 5.2 testbed).
    IndoorTestbed,
    /// A multirotor (4 or 6 propellers) at 10-60 m (paper section 5.2 outdoor).
    Drone,
}

/// Rain streaks crossing the view (paper section 5.4).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Rain {
    None,
    Slight,
    Moderate,
    Severe,
}

/// How a propeller's speed evolves; the rotation phase is its integral.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Profile {
    /// `rpm` throughout.
    Constant,
    /// Linear from `from_rpm` at `t0_s` to `to_rpm` at `t1_s`, constant outside.
    Ramp { from_rpm: f64, to_rpm: f64, t0_s: f64, t1_s: f64 },
    /// Piecewise constant: `[t_s, rpm]` pairs, sorted by time; `rpm` before the first.
    Steps { steps: Vec<[f64; 2]> },
    /// `rpm + amplitude_rpm * sin(2 pi freq_hz t)`.
    Ripple { amplitude_rpm: f64, freq_hz: f64 },
    /// A CSV time series `t_us,propeller,rpm` (linear between samples, held at the ends);
    /// e.g. written by the flight simulator. Relative to the graph or scene file.
    File { path: std::path::PathBuf },
}

/// Pinhole camera; defaults: Prophesee EVK4 HD (IMX636, 1280x720, 4.86 um pixels) with the
/// paper's 8 mm-class lens.
#[eventpro_params::params]
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CameraParams {
    /// Pixels per row (EVT 3.0 addresses up to 2048).
    #[param(default = 1280, range = 16..=2048)]
    pub width: u32,
    /// Pixel rows (EVT 3.0 addresses up to 2048).
    #[param(default = 720, range = 16..=2048)]
    pub height: u32,
    /// Focal length, mm.
    #[param(default = 8.0, range = 0.5..=500.0)]
    pub focal_mm: f64,
    /// Pixel pitch, micrometres.
    #[param(default = 4.86, range = 0.5..=100.0)]
    pub pixel_um: f64,
}

impl CameraParams {
    /// Focal length in pixels.
    pub fn focal_px(&self) -> f64 {
        self.focal_mm * 1e3 / self.pixel_um
    }
}

/// All simulator parameters. Scene-dependent defaults are `None` here and resolved by
/// [`SimParams::resolved`] (indoor: a 5-inch propeller at 1 m; drone: six 15-inch
/// propellers on 0.6 m arms at 20 m).
#[eventpro_params::params]
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SimParams {
    #[param(default = SceneKind::IndoorTestbed)]
    pub scene: SceneKind,
    /// Simulated time, s.
    #[param(default = 1.0, range = 1e-3..=3600.0)]
    pub duration_s: f64,
    /// Rotation speed, RPM (the base of every profile).
    #[param(default = 3000.0, range = 0.0..=60_000.0)]
    pub rpm: f64,
    /// Per-propeller speeds, RPM, overriding `rpm` (one per propeller).
    #[serde(default)]
    #[param(range = 0.0..=60_000.0)]
    pub rpm_per_propeller: Option<Vec<f64>>,
    #[param(default = Profile::Constant)]
    pub profile: Profile,
    /// Blades per propeller (1: a single blade, as on counterweighted one-blade props).
    #[param(default = 2, range = 1..=12)]
    pub blades: u32,
    /// Propellers: 1 indoors; 4 or 6 on a drone (default 6, as the paper's delivery drone).
    #[serde(default)]
    pub propellers: Option<u32>,
    /// Propeller radius, m.
    #[serde(default)]
    pub radius_m: Option<f64>,
    /// Hub radius, m (no edges inside it).
    #[serde(default)]
    pub hub_radius_m: Option<f64>,
    /// Blade chord at the hub, m.
    #[serde(default)]
    pub chord_m: Option<f64>,
    /// Chord taper: tip chord = (1 - taper) * root chord.
    #[param(default = 0.5, range = 0.0..=0.95)]
    pub taper: f64,
    /// Log intensity ratio ln(I_blade / I_background): negative for dark blades on a bright
    /// background (ON/OFF follow its sign).
    #[param(default = -0.9)]
    pub blade_contrast: f64,
    /// Spin direction of the first propeller: +1 when atan2(y - cy, x - cx) grows with time
    /// (pixel rows down), -1 otherwise. Drone propellers alternate.
    #[param(default = 1)]
    pub direction: i8,
    /// Per-propeller directions (+1/-1), overriding `direction` and the alternation.
    #[serde(default)]
    pub direction_per_propeller: Option<Vec<i8>>,
    /// Camera to rotor-plane distance, m.
    #[serde(default)]
    pub distance_m: Option<f64>,
    /// Angle between the view axis and the rotor axis, degrees (0-80): discs become ellipses.
    #[serde(default)]
    #[param(range = 0.0..=80.0)]
    pub view_angle_deg: f64,
    /// Drone arm length (hub to rotor centre), m.
    #[param(default = 0.6)]
    pub arm_m: f64,
    /// Drone body radius, m (its edges fire when it moves).
    #[param(default = 0.3, range = 0.0..=5.0)]
    pub body_radius_m: f64,
    /// ln(I_body / I_background).
    #[param(default = -1.2, range = -5.0..=5.0)]
    pub body_contrast: f64,
    /// Amplitude of body vibration jitter of the rotor centres, pixels.
    #[serde(default)]
    pub vibration_px: Option<f64>,
    /// Frequency of that vibration, Hz.
    #[param(default = 120.0, range = 0.0..=5000.0)]
    pub vibration_hz: f64,
    /// Slow drift of the whole drone across the image, pixels/s `[vx, vy]`.
    #[serde(default)]
    #[param(range = -1e4..=1e4)]
    pub drift_px_s: [f64; 2],
    /// Scene illumination, lux (paper L1-L5: 10, 100, 1000, 10000, 100000). Latency, jitter
    /// and background activity scale with sqrt(1000 / lux).
    #[param(default = 1000.0, range = 0.1..=200_000.0)]
    pub lux: f64,
    /// Contrast threshold C (log intensity) of an event.
    #[param(default = 0.25, range = 0.01..=2.0)]
    pub contrast_threshold: f64,
    /// Per-pixel threshold mismatch, standard deviation as a fraction of C.
    #[param(default = 0.03, range = 0.0..=0.5)]
    pub threshold_mismatch: f64,
    /// Refractory period, us: a pixel fires at most once per period.
    #[param(default = 20.0, range = 0.0..=1e5)]
    pub refractory_us: f64,
    /// Mean timestamp latency at 1000 lux, us.
    #[param(default = 60.0, range = 0.0..=1e5)]
    pub latency_us: f64,
    /// Timestamp jitter (standard deviation) at 1000 lux, us.
    #[param(default = 5.0, range = 0.0..=1e4)]
    pub jitter_us: f64,
    /// Background activity per pixel at 1000 lux, Hz.
    #[param(default = 0.1, range = 0.0..=1e3)]
    pub background_rate_hz: f64,
    /// Fraction of hot pixels (their rate scales with illumination like background activity).
    #[param(default = 1e-4, range = 0.0..=0.1)]
    pub hot_pixel_fraction: f64,
    /// Firing rate of a hot pixel, Hz.
    #[param(default = 200.0, range = 0.0..=1e5)]
    pub hot_pixel_rate_hz: f64,
    /// Light flicker frequency, Hz (0 = off): a fraction of the pixels sees the light's
    /// intensity modulation (1/f-like low-frequency background changes).
    #[serde(default)]
    #[param(range = 0.0..=1e4)]
    pub flicker_hz: f64,
    /// Fraction of pixels that see the flicker.
    #[param(default = 0.05, range = 0.0..=1.0)]
    pub flicker_fraction: f64,
    /// Flicker amplitude, log intensity (peak).
    #[param(default = 0.3, range = 0.0..=3.0)]
    pub flicker_amplitude: f64,
    #[param(default = Rain::None)]
    pub rain: Rain,
    #[serde(default)]
    #[param(nested)]
    pub camera: CameraParams,
    /// Events per output packet (does not change the events).
    #[param(default = 8192, range = 1..=10_000_000)]
    pub packet_events: u32,
    /// Ground-truth sample interval, us.
    #[param(default = 1000, range = 10..=10_000_000)]
    pub truth_interval_us: i64,
    /// A simulated flight to watch (`sim.flight` params; `scene: drone` only): its rotors,
    /// their speeds and the drone's pose replace `propellers`, `rpm`, `profile`, `direction`,
    /// `arm_m`, `distance_m`, `view_angle_deg` and `drift_px_s`; `radius_m` defaults to the
    /// airframe's propellers. The flight lasts `duration_s` (hovering at its plan's end).
    #[serde(default)]
    pub flight: Option<eventpro_flight::FlightParams>,
    /// Flights: where the camera is (world ENU, m). It looks straight up; image x is east and
    /// rows north, turned by `camera_yaw_deg`.
    #[serde(default)]
    #[param(range = -1e4..=1e4)]
    pub camera_position_m: [f64; 3],
    /// Flights: the camera's turn about its view axis, degrees.
    #[serde(default)]
    #[param(range = -360.0..=360.0)]
    pub camera_yaw_deg: f64,
}

impl SimParams {
    /// Every field at its default (as an empty params map gives).
    pub fn defaults() -> Result<SimParams, serde_json::Error> {
        serde_json::from_str("{}")
    }
}

/// A params problem: the field (dotted path) and what is wrong.
pub type Problem = eventpro_params::RangeProblem;

/// Parameters with every scene default filled in and every range checked.
#[derive(Clone, Debug)]
pub struct Resolved {
    pub p: SimParams,
    pub propellers: u32,
    pub radius_m: f64,
    pub hub_radius_m: f64,
    pub chord_m: f64,
    pub distance_m: f64,
    pub vibration_px: f64,
    /// Per propeller `(t_us, rpm)` samples when the profile is a file.
    pub series: Option<Vec<Vec<(i64, f64)>>>,
    /// The checked flight, when the camera watches one.
    pub flight: Option<eventpro_flight::FlightConfig>,
}

/// A range that depends on a resolved value, which no declaration can state.
fn range(problems: &mut Vec<Problem>, field: &str, v: f64, lo: f64, hi: f64) {
    v.check_in(field, lo, hi, problems);
}

impl SimParams {
    /// Fills scene defaults and checks every field; all problems at once. `resolve_path`
    /// turns a relative profile file path into a readable one.
    pub fn resolved(&self, resolve_path: impl Fn(&std::path::Path) -> std::path::PathBuf) -> Result<Resolved, Vec<Problem>> {
        let p = self.clone();
        let indoor = p.scene == SceneKind::IndoorTestbed;
        let mut pr = p.out_of_range();
        let mut flight = None;
        if let Some(f) = &p.flight {
            if indoor {
                pr.push(Problem { field: "flight".into(), message: "a flight needs `scene: drone`".into() });
            }
            match f.clone().check() {
                Ok(c) => flight = Some(c),
                Err(problems) => {
                    pr.extend(problems.into_iter().map(|x| Problem { field: format!("flight.{}", x.field), message: x.message }))
                }
            }
        }
        let flight_rotors = flight.as_ref().map(|f| f.airframe.rotor_count() as u32);
        if let (Some(n), Some(given)) = (flight_rotors, p.propellers)
            && n != given
        {
            pr.push(Problem { field: "propellers".into(), message: format!("{given}: the flight's airframe has {n} rotors") });
        }
        let propellers = flight_rotors.or(p.propellers).unwrap_or(if indoor { 1 } else { 6 });
        if indoor && propellers != 1 {
            pr.push(Problem { field: "propellers".into(), message: format!("{propellers}: the indoor testbed has exactly 1 propeller") });
        }
        if !indoor && flight.is_none() && !matches!(propellers, 4 | 6) {
            pr.push(Problem { field: "propellers".into(), message: format!("{propellers}: a drone has 4 or 6 propellers") });
        }
        let airframe_radius = flight.as_ref().map(|f| f.airframe.prop_radius_m);
        let radius_m = p.radius_m.or(airframe_radius).unwrap_or(if indoor { 0.0635 } else { 0.19 });
        let hub_radius_m = p.hub_radius_m.unwrap_or(radius_m * 0.12);
        let chord_m = p.chord_m.unwrap_or(radius_m * 0.3);
        let distance_m = p.distance_m.unwrap_or(if indoor { 1.0 } else { 20.0 });
        let vibration_px = p.vibration_px.unwrap_or(if indoor { 0.0 } else { 0.2 });
        if let Some(v) = &p.rpm_per_propeller
            && v.len() != propellers as usize
        {
            pr.push(Problem { field: "rpm_per_propeller".into(), message: format!("{} values for {propellers} propellers", v.len()) });
        }
        range(&mut pr, "radius_m", radius_m, 0.005, 2.0);
        range(&mut pr, "hub_radius_m", hub_radius_m, 0.0, radius_m * 0.9);
        range(&mut pr, "chord_m", chord_m, 1e-4, radius_m);
        range(&mut pr, "blade_contrast", p.blade_contrast.abs(), 1e-3, 5.0);
        if p.direction != 1 && p.direction != -1 {
            pr.push(Problem { field: "direction".into(), message: format!("{}: expected 1 or -1", p.direction) });
        }
        if let Some(v) = &p.direction_per_propeller {
            if v.len() != propellers as usize {
                pr.push(Problem {
                    field: "direction_per_propeller".into(),
                    message: format!("{} values for {propellers} propellers", v.len()),
                });
            }
            for (i, d) in v.iter().enumerate() {
                if *d != 1 && *d != -1 {
                    pr.push(Problem { field: format!("direction_per_propeller.{i}"), message: format!("{d}: expected 1 or -1") });
                }
            }
        }
        range(&mut pr, "distance_m", distance_m, 0.05, 500.0);
        if flight.is_none() {
            range(&mut pr, "arm_m", p.arm_m, radius_m, 10.0);
        }
        range(&mut pr, "vibration_px", vibration_px, 0.0, 5.0);
        let mut series = None;
        match &p.profile {
            Profile::Constant => {}
            Profile::Ramp { from_rpm, to_rpm, t0_s, t1_s } => {
                range(&mut pr, "profile.from_rpm", *from_rpm, 0.0, 60_000.0);
                range(&mut pr, "profile.to_rpm", *to_rpm, 0.0, 60_000.0);
                if !(t1_s > t0_s && *t0_s >= 0.0) {
                    pr.push(Problem { field: "profile.t1_s".into(), message: format!("need 0 <= t0_s < t1_s, got {t0_s} and {t1_s}") });
                }
            }
            Profile::Steps { steps } => {
                if steps.windows(2).any(|w| w[1][0] < w[0][0]) {
                    pr.push(Problem { field: "profile.steps".into(), message: "steps must be sorted by time".into() });
                }
                for (i, s) in steps.iter().enumerate() {
                    range(&mut pr, &format!("profile.steps.{i}.1"), s[1], 0.0, 60_000.0);
                    range(&mut pr, &format!("profile.steps.{i}.0"), s[0], 0.0, 3600.0);
                }
            }
            Profile::Ripple { amplitude_rpm, freq_hz } => {
                range(&mut pr, "profile.amplitude_rpm", *amplitude_rpm, 0.0, p.rpm);
                range(&mut pr, "profile.freq_hz", *freq_hz, 0.0, 1e4);
            }
            Profile::File { path } => match crate::profile::read_series(&resolve_path(path), propellers) {
                Ok(s) => series = Some(s),
                Err(e) => pr.push(Problem { field: "profile.path".into(), message: e }),
            },
        }
        if pr.is_empty() {
            Ok(Resolved { p, propellers, radius_m, hub_radius_m, chord_m, distance_m, vibration_px, series, flight })
        } else {
            Err(pr)
        }
    }
}
