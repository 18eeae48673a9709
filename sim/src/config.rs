//! Simulator parameters: typed, defaulted, checked. The same struct is the `sim.propeller`
//! operator's params and the `eventpro sim` scene file.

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
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CameraParams {
    #[serde(default = "d_width")]
    pub width: u32,
    #[serde(default = "d_height")]
    pub height: u32,
    /// Focal length, mm.
    #[serde(default = "d_focal")]
    pub focal_mm: f64,
    /// Pixel pitch, micrometres.
    #[serde(default = "d_pixel")]
    pub pixel_um: f64,
}

impl Default for CameraParams {
    fn default() -> Self {
        CameraParams { width: d_width(), height: d_height(), focal_mm: d_focal(), pixel_um: d_pixel() }
    }
}

impl CameraParams {
    /// Focal length in pixels.
    pub fn focal_px(&self) -> f64 {
        self.focal_mm * 1e3 / self.pixel_um
    }
}

fn d_width() -> u32 {
    1280
}
fn d_height() -> u32 {
    720
}
fn d_focal() -> f64 {
    8.0
}
fn d_pixel() -> f64 {
    4.86
}

/// All simulator parameters. Scene-dependent defaults are `None` here and resolved by
/// [`SimParams::resolved`] (indoor: a 5-inch propeller at 1 m; drone: six 15-inch
/// propellers on 0.6 m arms at 20 m).
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SimParams {
    #[serde(default = "d_scene")]
    pub scene: SceneKind,
    /// Simulated time, s.
    #[serde(default = "d_duration")]
    pub duration_s: f64,
    /// Rotation speed, RPM (the base of every profile).
    #[serde(default = "d_rpm")]
    pub rpm: f64,
    /// Per-propeller speeds, RPM, overriding `rpm` (one per propeller).
    #[serde(default)]
    pub rpm_per_propeller: Option<Vec<f64>>,
    #[serde(default = "d_profile")]
    pub profile: Profile,
    /// Blades per propeller (2 or more).
    #[serde(default = "d_blades")]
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
    #[serde(default = "d_taper")]
    pub taper: f64,
    /// Log intensity ratio ln(I_blade / I_background): negative for dark blades on a bright
    /// background (ON/OFF follow its sign).
    #[serde(default = "d_blade_contrast")]
    pub blade_contrast: f64,
    /// Spin direction of the first propeller: +1 when atan2(y - cy, x - cx) grows with time
    /// (pixel rows down), -1 otherwise. Drone propellers alternate.
    #[serde(default = "d_direction")]
    pub direction: i8,
    /// Per-propeller directions (+1/-1), overriding `direction` and the alternation.
    #[serde(default)]
    pub direction_per_propeller: Option<Vec<i8>>,
    /// Camera to rotor-plane distance, m.
    #[serde(default)]
    pub distance_m: Option<f64>,
    /// Angle between the view axis and the rotor axis, degrees (0-80): discs become ellipses.
    #[serde(default)]
    pub view_angle_deg: f64,
    /// Drone arm length (hub to rotor centre), m.
    #[serde(default = "d_arm")]
    pub arm_m: f64,
    /// Drone body radius, m (its edges fire when it moves).
    #[serde(default = "d_body_radius")]
    pub body_radius_m: f64,
    /// ln(I_body / I_background).
    #[serde(default = "d_body_contrast")]
    pub body_contrast: f64,
    /// Amplitude of body vibration jitter of the rotor centres, pixels.
    #[serde(default)]
    pub vibration_px: Option<f64>,
    /// Frequency of that vibration, Hz.
    #[serde(default = "d_vibration_hz")]
    pub vibration_hz: f64,
    /// Slow drift of the whole drone across the image, pixels/s `[vx, vy]`.
    #[serde(default)]
    pub drift_px_s: [f64; 2],
    /// Scene illumination, lux (paper L1-L5: 10, 100, 1000, 10000, 100000). Latency, jitter
    /// and background activity scale with sqrt(1000 / lux).
    #[serde(default = "d_lux")]
    pub lux: f64,
    /// Contrast threshold C (log intensity) of an event.
    #[serde(default = "d_threshold")]
    pub contrast_threshold: f64,
    /// Per-pixel threshold mismatch, standard deviation as a fraction of C.
    #[serde(default = "d_mismatch")]
    pub threshold_mismatch: f64,
    /// Refractory period, us: a pixel fires at most once per period.
    #[serde(default = "d_refractory")]
    pub refractory_us: f64,
    /// Mean timestamp latency at 1000 lux, us.
    #[serde(default = "d_latency")]
    pub latency_us: f64,
    /// Timestamp jitter (standard deviation) at 1000 lux, us.
    #[serde(default = "d_jitter")]
    pub jitter_us: f64,
    /// Background activity per pixel at 1000 lux, Hz.
    #[serde(default = "d_ba")]
    pub background_rate_hz: f64,
    /// Fraction of hot pixels (their rate scales with illumination like background activity).
    #[serde(default = "d_hot_fraction")]
    pub hot_pixel_fraction: f64,
    /// Firing rate of a hot pixel, Hz.
    #[serde(default = "d_hot_rate")]
    pub hot_pixel_rate_hz: f64,
    /// Light flicker frequency, Hz (0 = off): a fraction of the pixels sees the light's
    /// intensity modulation (1/f-like low-frequency background changes).
    #[serde(default)]
    pub flicker_hz: f64,
    /// Fraction of pixels that see the flicker.
    #[serde(default = "d_flicker_fraction")]
    pub flicker_fraction: f64,
    /// Flicker amplitude, log intensity (peak).
    #[serde(default = "d_flicker_amplitude")]
    pub flicker_amplitude: f64,
    #[serde(default = "d_rain")]
    pub rain: Rain,
    #[serde(default)]
    pub camera: CameraParams,
    /// Events per output packet (does not change the events).
    #[serde(default = "d_packet")]
    pub packet_events: u32,
    /// Ground-truth sample interval, us.
    #[serde(default = "d_truth_interval")]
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
    pub camera_position_m: [f64; 3],
    #[serde(default)]
    pub camera_yaw_deg: f64,
}

fn d_scene() -> SceneKind {
    SceneKind::IndoorTestbed
}
fn d_duration() -> f64 {
    1.0
}
fn d_rpm() -> f64 {
    3000.0
}
fn d_profile() -> Profile {
    Profile::Constant
}
fn d_blades() -> u32 {
    2
}
fn d_taper() -> f64 {
    0.5
}
fn d_blade_contrast() -> f64 {
    -0.9
}
fn d_direction() -> i8 {
    1
}
fn d_arm() -> f64 {
    0.6
}
fn d_body_radius() -> f64 {
    0.3
}
fn d_body_contrast() -> f64 {
    -1.2
}
fn d_vibration_hz() -> f64 {
    120.0
}
fn d_lux() -> f64 {
    1000.0
}
fn d_threshold() -> f64 {
    0.25
}
fn d_mismatch() -> f64 {
    0.03
}
fn d_refractory() -> f64 {
    20.0
}
fn d_latency() -> f64 {
    60.0
}
fn d_jitter() -> f64 {
    5.0
}
fn d_ba() -> f64 {
    0.1
}
fn d_hot_fraction() -> f64 {
    1e-4
}
fn d_hot_rate() -> f64 {
    200.0
}
fn d_flicker_fraction() -> f64 {
    0.05
}
fn d_flicker_amplitude() -> f64 {
    0.3
}
fn d_rain() -> Rain {
    Rain::None
}
fn d_packet() -> u32 {
    8192
}
fn d_truth_interval() -> i64 {
    1000
}

impl SimParams {
    /// Every field at its default (as an empty params map gives).
    pub fn defaults() -> Result<SimParams, serde_json::Error> {
        serde_json::from_str("{}")
    }
}

/// A params problem: the field (dotted path) and what is wrong.
#[derive(Clone, Debug, PartialEq)]
pub struct Problem {
    pub field: String,
    pub message: String,
}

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

fn range(problems: &mut Vec<Problem>, field: &str, v: f64, lo: f64, hi: f64) {
    if !(v >= lo && v <= hi) {
        problems.push(Problem { field: field.into(), message: format!("{v} is out of range: expected {lo} to {hi}") });
    }
}

impl SimParams {
    /// Fills scene defaults and checks every field; all problems at once. `resolve_path`
    /// turns a relative profile file path into a readable one.
    pub fn resolved(&self, resolve_path: impl Fn(&std::path::Path) -> std::path::PathBuf) -> Result<Resolved, Vec<Problem>> {
        let p = self.clone();
        let indoor = p.scene == SceneKind::IndoorTestbed;
        let mut pr = Vec::new();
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
        for (i, v) in p.camera_position_m.iter().enumerate() {
            range(&mut pr, &format!("camera_position_m.{i}"), *v, -1e4, 1e4);
        }
        range(&mut pr, "camera_yaw_deg", p.camera_yaw_deg, -360.0, 360.0);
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
        range(&mut pr, "duration_s", p.duration_s, 1e-3, 3600.0);
        range(&mut pr, "rpm", p.rpm, 0.0, 60_000.0);
        if let Some(v) = &p.rpm_per_propeller {
            if v.len() != propellers as usize {
                pr.push(Problem { field: "rpm_per_propeller".into(), message: format!("{} values for {propellers} propellers", v.len()) });
            }
            for (i, r) in v.iter().enumerate() {
                range(&mut pr, &format!("rpm_per_propeller.{i}"), *r, 0.0, 60_000.0);
            }
        }
        if !(2..=12).contains(&p.blades) {
            pr.push(Problem { field: "blades".into(), message: format!("{} is out of range: expected 2 to 12", p.blades) });
        }
        range(&mut pr, "radius_m", radius_m, 0.005, 2.0);
        range(&mut pr, "hub_radius_m", hub_radius_m, 0.0, radius_m * 0.9);
        range(&mut pr, "chord_m", chord_m, 1e-4, radius_m);
        range(&mut pr, "taper", p.taper, 0.0, 0.95);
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
        range(&mut pr, "view_angle_deg", p.view_angle_deg, 0.0, 80.0);
        if flight.is_none() {
            range(&mut pr, "arm_m", p.arm_m, radius_m, 10.0);
        }
        range(&mut pr, "body_radius_m", p.body_radius_m, 0.0, 5.0);
        range(&mut pr, "body_contrast", p.body_contrast, -5.0, 5.0);
        range(&mut pr, "vibration_px", vibration_px, 0.0, 5.0);
        range(&mut pr, "vibration_hz", p.vibration_hz, 0.0, 5000.0);
        range(&mut pr, "drift_px_s.0", p.drift_px_s[0], -1e4, 1e4);
        range(&mut pr, "drift_px_s.1", p.drift_px_s[1], -1e4, 1e4);
        range(&mut pr, "lux", p.lux, 0.1, 200_000.0);
        range(&mut pr, "contrast_threshold", p.contrast_threshold, 0.01, 2.0);
        range(&mut pr, "threshold_mismatch", p.threshold_mismatch, 0.0, 0.5);
        range(&mut pr, "refractory_us", p.refractory_us, 0.0, 1e5);
        range(&mut pr, "latency_us", p.latency_us, 0.0, 1e5);
        range(&mut pr, "jitter_us", p.jitter_us, 0.0, 1e4);
        range(&mut pr, "background_rate_hz", p.background_rate_hz, 0.0, 1e3);
        range(&mut pr, "hot_pixel_fraction", p.hot_pixel_fraction, 0.0, 0.1);
        range(&mut pr, "hot_pixel_rate_hz", p.hot_pixel_rate_hz, 0.0, 1e5);
        range(&mut pr, "flicker_hz", p.flicker_hz, 0.0, 1e4);
        range(&mut pr, "flicker_fraction", p.flicker_fraction, 0.0, 1.0);
        range(&mut pr, "flicker_amplitude", p.flicker_amplitude, 0.0, 3.0);
        if !(16..=2048).contains(&p.camera.width) || !(16..=2048).contains(&p.camera.height) {
            pr.push(Problem {
                field: "camera".into(),
                message: format!("{}x{}: expected 16 to 2048 pixels a side (EVT 3.0 limit)", p.camera.width, p.camera.height),
            });
        }
        range(&mut pr, "camera.focal_mm", p.camera.focal_mm, 0.5, 500.0);
        range(&mut pr, "camera.pixel_um", p.camera.pixel_um, 0.5, 100.0);
        if !(1..=10_000_000).contains(&p.packet_events) {
            pr.push(Problem { field: "packet_events".into(), message: format!("{}: expected 1 to 10000000", p.packet_events) });
        }
        if !(10..=10_000_000).contains(&p.truth_interval_us) {
            pr.push(Problem { field: "truth_interval_us".into(), message: format!("{}: expected 10 to 10000000", p.truth_interval_us) });
        }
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
