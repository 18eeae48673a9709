//! Scene geometry: where the rotor discs and the drone body appear on the image, under weak
//! perspective (the propeller is small against its distance): a rotor plane at distance Z
//! viewed at angle alpha maps plane metres to pixels by `s = f / Z` horizontally and
//! `s cos(alpha)` vertically, so a disc of radius R is an ellipse with semi-axes `R s` and
//! `R s cos(alpha)`.

use rand::Rng;

use crate::config::{Resolved, SceneKind};
use crate::flight_view::{FlightTrack, RotorGeometry};
use crate::profile::{Speed, rpm_to_rad_s};

#[derive(Clone, Debug)]
pub struct Rotor {
    pub index: u32,
    /// Nominal image centre, px.
    pub centre: [f64; 2],
    pub direction: i8,
    pub speed: Speed,
    /// Phase at t = 0, rad.
    pub phase0: f64,
}

#[derive(Clone, Debug)]
pub struct Body {
    pub centre: [f64; 2],
    /// Semi-axes, px.
    pub axes: [f64; 2],
    pub contrast: f64,
}

/// Everything the renderer needs, in pixels.
#[derive(Clone, Debug)]
pub struct Scene {
    pub width: u32,
    pub height: u32,
    /// Pixels per metre in x on the rotor plane.
    pub scale: f64,
    pub cos_tilt: f64,
    pub blades: u32,
    pub radius_m: f64,
    pub hub_radius_m: f64,
    pub chord_m: f64,
    pub taper: f64,
    pub blade_contrast: f64,
    pub rotors: Vec<Rotor>,
    pub body: Option<Body>,
    pub vibration_px: f64,
    pub vibration_hz: f64,
    /// Phases of the x and y vibration, rad.
    pub vibration_phase: [f64; 2],
    pub drift_px_s: [f64; 2],
    /// The flight being watched, when there is one: it places and spins the rotors.
    pub flight: Option<FlightTrack>,
}

impl Scene {
    /// `seed` flies the flight (when the params have one and give no seed of their own).
    pub fn new(r: &Resolved, rng: &mut impl Rng, seed: u64) -> Result<Scene, String> {
        let p = &r.p;
        let mid = [p.camera.width as f64 / 2.0, p.camera.height as f64 / 2.0];
        if let Some(config) = &r.flight {
            return Scene::watching(r, rng, config, seed, mid);
        }
        let scale = p.camera.focal_px() / r.distance_m;
        let cos_tilt = p.view_angle_deg.to_radians().cos();
        let rpm_of = |k: usize| p.rpm_per_propeller.as_ref().and_then(|v| v.get(k).copied()).unwrap_or(p.rpm);
        let mut rotors = Vec::new();
        for k in 0..r.propellers as usize {
            let centre = match p.scene {
                SceneKind::IndoorTestbed => mid,
                SceneKind::Drone => {
                    // X configuration: arms at 45 degrees (quad) or 30 degrees (hexa) off the axes.
                    let n = r.propellers as f64;
                    let beta = std::f64::consts::TAU * (k as f64 + 0.5) / n;
                    [mid[0] + p.arm_m * beta.cos() * scale, mid[1] + p.arm_m * beta.sin() * scale * cos_tilt]
                }
            };
            let alternating = if k % 2 == 0 { p.direction } else { -p.direction };
            let direction = p.direction_per_propeller.as_ref().and_then(|d| d.get(k).copied()).unwrap_or(alternating);
            let speed = Speed::new(&p.profile, rpm_of(k), r.series.as_ref().and_then(|s| s.get(k)));
            rotors.push(Rotor { index: k as u32, centre, direction, speed, phase0: rng.r#gen::<f64>() * std::f64::consts::TAU });
        }
        let body = (p.scene == SceneKind::Drone && p.body_radius_m > 0.0).then_some(Body {
            centre: mid,
            axes: [p.body_radius_m * scale, p.body_radius_m * scale * cos_tilt],
            contrast: p.body_contrast,
        });
        Ok(Scene::assemble(r, rng, rotors, body, [scale, cos_tilt], p.drift_px_s, None))
    }

    fn assemble(
        r: &Resolved,
        rng: &mut impl Rng,
        rotors: Vec<Rotor>,
        body: Option<Body>,
        [scale, cos_tilt]: [f64; 2],
        drift_px_s: [f64; 2],
        flight: Option<FlightTrack>,
    ) -> Scene {
        let p = &r.p;
        Scene {
            width: p.camera.width,
            height: p.camera.height,
            scale,
            cos_tilt,
            blades: p.blades,
            radius_m: r.radius_m,
            hub_radius_m: r.hub_radius_m,
            chord_m: r.chord_m,
            taper: p.taper,
            blade_contrast: p.blade_contrast,
            rotors,
            body,
            vibration_px: r.vibration_px,
            vibration_hz: p.vibration_hz,
            vibration_phase: [rng.r#gen::<f64>() * std::f64::consts::TAU, rng.r#gen::<f64>() * std::f64::consts::TAU],
            drift_px_s,
            flight,
        }
    }

    /// A drone flying `config`, seen from the camera on the ground.
    fn watching(
        r: &Resolved,
        rng: &mut impl Rng,
        config: &eventpro_flight::FlightConfig,
        seed: u64,
        mid: [f64; 2],
    ) -> Result<Scene, String> {
        let p = &r.p;
        let seed = config.params.seed.unwrap_or(seed);
        let track = FlightTrack::new(config.clone(), seed, p.duration_s, p.camera_position_m, p.camera_yaw_deg, p.camera.focal_px(), mid)
            .map_err(|e| format!("flight: {e}"))?;
        let (body_centre, scale) = track.body(0.0).ok_or("flight: the drone starts below the camera (it looks up)")?;
        let rotors = (0..track.rotor_count())
            .map(|k| Rotor {
                index: k as u32,
                centre: track.rotor_geometry(k, 0.0).map_or(body_centre, |g| g.centre),
                direction: track.directions[k],
                speed: Speed::Series(track.rotor_speeds[k].clone()),
                phase0: rng.r#gen::<f64>() * std::f64::consts::TAU,
            })
            .collect();
        let body = (p.body_radius_m > 0.0).then_some(Body {
            centre: body_centre,
            axes: [p.body_radius_m * scale, p.body_radius_m * scale],
            contrast: p.body_contrast,
        });
        Ok(Scene::assemble(r, rng, rotors, body, [scale, 1.0], [0.0, 0.0], Some(track)))
    }

    /// Frame vibration at `t_us`, px.
    pub fn vibration(&self, t_us: f64) -> [f64; 2] {
        let w = std::f64::consts::TAU * self.vibration_hz * t_us * 1e-6;
        [self.vibration_px * (w + self.vibration_phase[0]).sin(), self.vibration_px * (w + self.vibration_phase[1]).sin()]
    }

    /// Displacement of the whole drone (drift or flight, plus frame vibration) at `t_us`, px.
    pub fn displacement(&self, t_us: f64) -> [f64; 2] {
        let v = self.vibration(t_us);
        let moved = match (&self.flight, &self.body) {
            (Some(track), Some(body)) => track.body(t_us).map_or([0.0, 0.0], |(c, _)| [c[0] - body.centre[0], c[1] - body.centre[1]]),
            (Some(_), None) => [0.0, 0.0],
            (None, _) => [self.drift_px_s[0] * t_us * 1e-6, self.drift_px_s[1] * t_us * 1e-6],
        };
        [moved[0] + v[0], moved[1] + v[1]]
    }

    /// The slow part of the motion that rotor geometry is built for (drift; flights place
    /// each rotor themselves): the renderer corrects for the rest to first order.
    pub fn drift(&self, t_us: f64) -> [f64; 2] {
        if self.flight.is_some() { [0.0, 0.0] } else { [self.drift_px_s[0] * t_us * 1e-6, self.drift_px_s[1] * t_us * 1e-6] }
    }

    /// Rotor `k`'s disc on the image at `t_us` without vibration (`None`: not in view).
    pub fn rotor_geometry(&self, k: usize, t_us: f64) -> Option<RotorGeometry> {
        match &self.flight {
            Some(track) => track.rotor_geometry(k, t_us),
            None => {
                let d = self.drift(t_us);
                let c = self.rotors[k].centre;
                Some(RotorGeometry::axis_aligned([c[0] + d[0], c[1] + d[1]], self.scale, self.scale * self.cos_tilt))
            }
        }
    }

    /// Where rotor `k`'s centre is at `t_us` relative to what its geometry is built for:
    /// the motion the renderer corrects to first order (vibration, and drift or flight).
    pub fn rotor_centre(&self, k: usize, t_us: f64) -> [f64; 2] {
        match &self.flight {
            Some(track) => {
                let v = self.vibration(t_us);
                track.rotor_centre(k, t_us).map_or(self.rotors[k].centre, |c| [c[0] + v[0], c[1] + v[1]])
            }
            None => self.displacement(t_us),
        }
    }

    /// Blade half-width (rad) at radius `r_m`: half the chord over the radius, the chord
    /// tapering linearly from hub to tip.
    pub fn half_width(&self, r_m: f64) -> f64 {
        let rho = ((r_m - self.hub_radius_m) / (self.radius_m - self.hub_radius_m)).clamp(0.0, 1.0);
        let chord = self.chord_m * (1.0 - self.taper * rho);
        let max = std::f64::consts::PI / self.blades as f64 * 0.9;
        (chord / (2.0 * r_m)).min(max)
    }

    pub fn rpm_at(&self, rotor: usize, t_us: f64) -> f64 {
        self.rotors[rotor].speed.at(t_us) / rpm_to_rad_s(1.0)
    }
}
