//! The event camera watching a simulated flight (crate `eventpro-flight`): each rotor spins
//! at the flight's rotor speed and its disc sits where the drone's pose puts it.
//!
//! The camera looks straight up from `camera_position_m` (a precision-landing camera on the
//! pad): camera x is east and camera y (image rows) north, both turned by `camera_yaw_deg`
//! about the vertical. A rotor disc projects, to first order about its centre (weak
//! perspective per rotor), by the 2x2 map `M = J [e1 e2]` from disc-plane metres (body x, y)
//! to image pixels, `J` the Jacobian of the pinhole projection at the rotor centre and `e1`,
//! `e2` the body axes in camera coordinates: tilting the drone turns discs into rotated
//! ellipses and moves them; the blades' phase is the body-frame phase, so a yawing drone's
//! blades turn in the image at rotor speed plus yaw rate (the truth stays the rotor's speed
//! relative to the body, what an ESC reports).

use eventpro_flight::{FlightConfig, FlightSim};
use nalgebra::{UnitQuaternion, Vector3};

/// Where a rotor disc is on the image at one time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RotorGeometry {
    /// Image centre, px.
    pub centre: [f64; 2],
    /// Disc-plane metres → image pixels.
    pub map: [[f64; 2]; 2],
    /// Image pixels → disc-plane metres.
    pub inv: [[f64; 2]; 2],
}

impl RotorGeometry {
    /// An axis-aligned disc: `scale` px/m horizontally, `scale_y` vertically.
    pub fn axis_aligned(centre: [f64; 2], scale: f64, scale_y: f64) -> RotorGeometry {
        RotorGeometry { centre, map: [[scale, 0.0], [0.0, scale_y]], inv: [[1.0 / scale, 0.0], [0.0, 1.0 / scale_y]] }
    }

    /// Half extents of the disc of radius `r` on the image (x, y), px.
    pub fn half_extent(&self, r: f64) -> [f64; 2] {
        [r * self.map[0][0].hypot(self.map[0][1]), r * self.map[1][0].hypot(self.map[1][1])]
    }

    /// Semi-axes (major, minor) of the disc of radius `r` on the image, px: the singular
    /// values of the map.
    pub fn semi_axes(&self, r: f64) -> [f64; 2] {
        let [[a, b], [c, d]] = self.map;
        if b == 0.0 && c == 0.0 {
            return [r * a.abs().max(d.abs()), r * a.abs().min(d.abs())];
        }
        let s = a * a + b * b + c * c + d * d;
        let det = (a * d - b * c).abs();
        let root = (s * s - 4.0 * det * det).max(0.0).sqrt();
        [r * ((s + root) / 2.0).sqrt(), r * ((s - root) / 2.0).max(0.0).sqrt()]
    }

    /// How far (px) any point of a disc of radius `r` moves between `self` and `other`.
    pub fn moved(&self, other: &RotorGeometry, r: f64) -> f64 {
        let dc = (self.centre[0] - other.centre[0]).hypot(self.centre[1] - other.centre[1]);
        let dm: f64 = (0..2).flat_map(|i| (0..2).map(move |j| (i, j))).map(|(i, j)| (self.map[i][j] - other.map[i][j]).abs()).sum();
        dc + r * dm
    }
}

/// A flight sampled every step, and the camera that watches it.
#[derive(Clone, Debug)]
pub struct FlightTrack {
    dt_us: i64,
    p: Vec<Vector3<f64>>,
    q: Vec<UnitQuaternion<f64>>,
    /// Per rotor: (t_us, rad/s) at every step.
    pub rotor_speeds: Vec<Vec<(i64, f64)>>,
    /// Rotor positions in the body frame (FLU), m.
    rotors: Vec<Vector3<f64>>,
    /// +1 when the rotor turns counter-clockwise seen from above.
    pub directions: Vec<i8>,
    camera: Vector3<f64>,
    camera_yaw: f64,
    focal_px: f64,
    principal: [f64; 2],
    pub warnings: Vec<String>,
}

/// Closest a rotor may come to the camera plane before it is not drawn, m.
const MIN_DEPTH_M: f64 = 0.5;

impl FlightTrack {
    /// Flies `config` for `duration_s` (sampled at every step).
    pub fn new(
        mut config: FlightConfig,
        seed: u64,
        duration_s: f64,
        camera: [f64; 3],
        camera_yaw_deg: f64,
        focal_px: f64,
        principal: [f64; 2],
    ) -> Result<FlightTrack, String> {
        config.params.duration_s = Some(duration_s);
        config.steps_per_output = 1;
        let (sim, out) = FlightSim::run(config, seed).map_err(|e| e.to_string())?;
        let airframe = &sim.vehicle().airframe;
        let n = airframe.rotor_count();
        let mut rotor_speeds = vec![Vec::with_capacity(out.truth.len()); n];
        for row in &out.truth {
            for (k, series) in rotor_speeds.iter_mut().enumerate() {
                series.push((row.t_us, row.state.rotor[k]));
            }
        }
        Ok(FlightTrack {
            dt_us: sim.config.dt_us,
            p: out.truth.iter().map(|r| r.state.p).collect(),
            q: out.truth.iter().map(|r| r.state.q).collect(),
            rotor_speeds,
            rotors: airframe.rotors.iter().map(|r| r.position).collect(),
            directions: airframe.rotors.iter().map(|r| if r.yaw_sign > 0.0 { -1 } else { 1 }).collect(),
            camera: Vector3::from(camera),
            camera_yaw: camera_yaw_deg.to_radians(),
            focal_px,
            principal,
            warnings: sim.warnings.clone(),
        })
    }

    pub fn rotor_count(&self) -> usize {
        self.rotors.len()
    }

    /// The drone's pose at `t_us` (linear between steps, clamped to the flight).
    fn pose(&self, t_us: f64) -> (Vector3<f64>, UnitQuaternion<f64>) {
        let last = self.p.len().saturating_sub(1);
        let x = (t_us / self.dt_us as f64).clamp(0.0, last as f64);
        let i = (x as usize).min(last.saturating_sub(1));
        let f = x - i as f64;
        let j = (i + 1).min(last);
        (self.p[i].lerp(&self.p[j], f), self.q[i].nlerp(&self.q[j], f))
    }

    /// A world point in camera coordinates (x east-ish, y north-ish, z depth up).
    fn to_camera(&self, w: &Vector3<f64>) -> Vector3<f64> {
        let (s, c) = self.camera_yaw.sin_cos();
        Vector3::new(c * w.x + s * w.y, -s * w.x + c * w.y, w.z)
    }

    fn project(&self, p: &Vector3<f64>) -> Option<[f64; 2]> {
        let pc = self.to_camera(&(p - self.camera));
        (pc.z > MIN_DEPTH_M).then(|| [self.principal[0] + self.focal_px * pc.x / pc.z, self.principal[1] + self.focal_px * pc.y / pc.z])
    }

    /// Rotor `k`'s centre on the image at `t_us` (no disc map: what the renderer's motion
    /// tables sample 50 times a chunk); `None` behind or too close to the camera.
    pub fn rotor_centre(&self, k: usize, t_us: f64) -> Option<[f64; 2]> {
        let (p, q) = self.pose(t_us);
        self.project(&(p + q * self.rotors[k]))
    }

    /// Rotor `k` on the image at `t_us`; `None` when it is behind or too close to the camera
    /// or seen edge-on.
    pub fn rotor_geometry(&self, k: usize, t_us: f64) -> Option<RotorGeometry> {
        let (p, q) = self.pose(t_us);
        let centre_world = p + q * self.rotors[k];
        let pc = self.to_camera(&(centre_world - self.camera));
        if pc.z <= MIN_DEPTH_M {
            return None;
        }
        let centre = self.project(&centre_world)?;
        let f = self.focal_px / pc.z;
        let jac = |e: Vector3<f64>| [f * (e.x - pc.x / pc.z * e.z), f * (e.y - pc.y / pc.z * e.z)];
        let e1 = jac(self.to_camera(&(q * Vector3::x())));
        let e2 = jac(self.to_camera(&(q * Vector3::y())));
        let map = [[e1[0], e2[0]], [e1[1], e2[1]]];
        let det = map[0][0] * map[1][1] - map[0][1] * map[1][0];
        if det.abs() < 1e-9 * f * f {
            return None;
        }
        let inv = [[map[1][1] / det, -map[0][1] / det], [-map[1][0] / det, map[0][0] / det]];
        Some(RotorGeometry { centre, map, inv })
    }

    /// The drone's centre on the image and its pixels per metre there.
    pub fn body(&self, t_us: f64) -> Option<([f64; 2], f64)> {
        let (p, _) = self.pose(t_us);
        let depth = p.z - self.camera.z;
        Some((self.project(&p)?, self.focal_px / depth))
    }
}
