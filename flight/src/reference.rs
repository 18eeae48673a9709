//! What the drone is asked to fly: labelled basic motions (paper section 4.1) and missions
//! (section 5.4), as a plan of legs with trapezoidal speed profiles.
//!
//! Every leg accelerates at the limit, cruises and decelerates to rest, so windows near its
//! ends see the transients that separate the motions (with drag, cruising differs from hover
//! too). A motion episode is its leg plus a settling hover, labelled with the episode's
//! motion; `hover` episodes are plain hovers.

use nalgebra::Vector3;
use rand::Rng;
use rand::seq::SliceRandom;
use serde::{Deserialize, Serialize};

use crate::control::Setpoint;

/// The six basic motions of section 4.1.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Motion {
    Hover,
    Yaw,
    Roll,
    Pitch,
    Climb,
    Descent,
}

impl Motion {
    pub const ALL: [Motion; 6] = [Motion::Hover, Motion::Yaw, Motion::Roll, Motion::Pitch, Motion::Climb, Motion::Descent];

    /// The names, in class order (`Motion::ALL`'s): what tables and classifiers use.
    pub const NAMES: [&'static str; 6] = ["hover", "yaw", "roll", "pitch", "climb", "descent"];

    pub fn name(self) -> &'static str {
        Self::NAMES[self as usize]
    }

    pub fn parse(name: &str) -> Option<Motion> {
        Self::ALL.into_iter().find(|m| m.name() == name)
    }

    /// The unit of the motion's speed.
    pub fn unit(self) -> &'static str {
        match self {
            Motion::Yaw => "deg/s",
            Motion::Hover => "",
            _ => "m/s",
        }
    }
}

/// The speed bins of the paper's Table 1.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum SpeedClass {
    Slow,
    Moderate,
    Fast,
}

impl SpeedClass {
    pub const ALL: [SpeedClass; 3] = [SpeedClass::Slow, SpeedClass::Moderate, SpeedClass::Fast];

    pub fn name(self) -> &'static str {
        match self {
            SpeedClass::Slow => "slow",
            SpeedClass::Moderate => "moderate",
            SpeedClass::Fast => "fast",
        }
    }

    /// Translation speeds drawn, m/s. Table 1 puts Slow at 0-1 m/s; a motion at 0 m/s is a
    /// hover, so we draw Slow from 0.25-1 m/s (our choice).
    pub fn translation_mps(self) -> (f64, f64) {
        match self {
            SpeedClass::Slow => (0.25, 1.0),
            SpeedClass::Moderate => (3.0, 5.0),
            SpeedClass::Fast => (8.0, 10.0),
        }
    }

    /// Yaw rates drawn, deg/s (Table 1: 0-20, 30-60, 70-100; Slow from 5, as above).
    pub fn yaw_dps(self) -> (f64, f64) {
        match self {
            SpeedClass::Slow => (5.0, 20.0),
            SpeedClass::Moderate => (30.0, 60.0),
            SpeedClass::Fast => (70.0, 100.0),
        }
    }
}

/// Accelerate at `accel` to `peak`, hold for `cruise_s`, decelerate to rest.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Trapezoid {
    pub peak: f64,
    pub accel: f64,
    pub cruise_s: f64,
}

impl Trapezoid {
    /// The profile that covers `distance` at most at `peak` (a triangle when too short).
    pub fn over_distance(distance: f64, peak: f64, accel: f64) -> Trapezoid {
        if distance >= peak * peak / accel {
            Trapezoid { peak, accel, cruise_s: (distance - peak * peak / accel) / peak }
        } else {
            Trapezoid { peak: (distance * accel).sqrt(), accel, cruise_s: 0.0 }
        }
    }

    fn ramp_s(&self) -> f64 {
        if self.accel > 0.0 { self.peak / self.accel } else { 0.0 }
    }

    pub fn duration_s(&self) -> f64 {
        2.0 * self.ramp_s() + self.cruise_s
    }

    pub fn distance(&self) -> f64 {
        self.peak * (self.ramp_s() + self.cruise_s)
    }

    /// Distance, speed and acceleration at `t` (clamped to the profile).
    pub fn at(&self, t: f64) -> (f64, f64, f64) {
        let ramp = self.ramp_s();
        let t = t.clamp(0.0, self.duration_s());
        if t < ramp {
            (0.5 * self.accel * t * t, self.accel * t, self.accel)
        } else if t < ramp + self.cruise_s {
            (0.5 * self.peak * ramp + self.peak * (t - ramp), self.peak, 0.0)
        } else {
            let r = self.duration_s() - t;
            (self.distance() - 0.5 * self.accel * r * r, self.accel * r, -self.accel)
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum LegKind {
    Hold,
    Translate { dir: Vector3<f64>, profile: Trapezoid },
    Turn { sign: f64, profile: Trapezoid },
}

/// One piece of the plan: from `t0_s` to `t1_s`, starting at rest at `p0` facing `yaw0`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Leg {
    t0_s: f64,
    t1_s: f64,
    p0: Vector3<f64>,
    yaw0: f64,
    kind: LegKind,
    segment: usize,
}

impl Leg {
    fn setpoint(&self, t: f64) -> Setpoint {
        let tau = t - self.t0_s;
        match self.kind {
            LegKind::Hold => Setpoint { p: self.p0, yaw: self.yaw0, ..Setpoint::default() },
            LegKind::Translate { dir, profile } => {
                let (s, v, a) = profile.at(tau);
                Setpoint { p: self.p0 + dir * s, v: dir * v, a: dir * a, yaw: self.yaw0, yaw_rate: 0.0 }
            }
            LegKind::Turn { sign, profile } => {
                let (s, v, _) = profile.at(tau);
                Setpoint { p: self.p0, yaw: self.yaw0 + sign * s, yaw_rate: sign * v, ..Setpoint::default() }
            }
        }
    }

    fn end(&self) -> (Vector3<f64>, f64) {
        let sp = self.setpoint(self.t1_s);
        (sp.p, sp.yaw)
    }
}

/// A labelled stretch of the flight: one row of the `motions` table.
#[derive(Clone, Debug, PartialEq)]
pub struct Segment {
    pub id: u32,
    pub t_start_s: f64,
    pub t_end_s: f64,
    pub motion: Motion,
    pub speed_class: Option<SpeedClass>,
    /// Cruise speed (m/s) or yaw rate (deg/s), signed by direction; 0 for hover.
    pub speed: f64,
    /// Where the reference holds its cruise speed: the segment's first leg's cruise (after
    /// the acceleration, before the deceleration and the settling hover), the whole segment
    /// for hovers. Windows inside it see the motion without its transients, in which
    /// "stop climbing" and "start descending" ask the rotors for the same thrust change.
    pub steady_start_s: f64,
    pub steady_end_s: f64,
}

/// The whole reference of a flight.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    legs: Vec<Leg>,
    pub segments: Vec<Segment>,
    /// Where the flight starts, and whether on the ground (missions) or hovering (motions).
    pub start: Vector3<f64>,
    pub start_yaw: f64,
    pub starts_on_ground: bool,
}

impl Plan {
    pub fn duration_s(&self) -> f64 {
        self.legs.last().map_or(0.0, |l| l.t1_s)
    }

    /// The leg index in force at `t`, searching from `from` (times only move forward).
    pub fn leg_at(&self, t: f64, from: usize) -> usize {
        let mut i = from.min(self.legs.len().saturating_sub(1));
        while i + 1 < self.legs.len() && t >= self.legs[i].t1_s {
            i += 1;
        }
        i
    }

    pub fn setpoint(&self, leg: usize, t: f64) -> Setpoint {
        self.legs.get(leg).map_or_else(Setpoint::default, |l| l.setpoint(t))
    }

    pub fn segment_of_leg(&self, leg: usize) -> &Segment {
        &self.segments[self.legs.get(leg).map_or(0, |l| l.segment)]
    }
}

struct Builder {
    legs: Vec<Leg>,
    segments: Vec<Segment>,
    t: f64,
    p: Vector3<f64>,
    yaw: f64,
}

impl Builder {
    fn new(p: Vector3<f64>, yaw: f64) -> Builder {
        Builder { legs: Vec::new(), segments: Vec::new(), t: 0.0, p, yaw }
    }

    fn segment(&mut self, motion: Motion, speed_class: Option<SpeedClass>, speed: f64) -> usize {
        let id = self.segments.len();
        self.segments.push(Segment {
            id: id as u32,
            t_start_s: self.t,
            t_end_s: self.t,
            motion,
            speed_class,
            speed,
            steady_start_s: f64::NAN,
            steady_end_s: f64::NAN,
        });
        id
    }

    fn leg(&mut self, kind: LegKind, duration: f64, segment: usize) {
        let leg = Leg { t0_s: self.t, t1_s: self.t + duration, p0: self.p, yaw0: self.yaw, kind, segment };
        let s = &mut self.segments[segment];
        if s.steady_start_s.is_nan() {
            (s.steady_start_s, s.steady_end_s) = match kind {
                LegKind::Hold => (leg.t0_s, leg.t1_s),
                LegKind::Translate { profile, .. } | LegKind::Turn { profile, .. } => {
                    (leg.t0_s + profile.ramp_s(), leg.t0_s + profile.ramp_s() + profile.cruise_s)
                }
            };
        }
        self.t = leg.t1_s;
        (self.p, self.yaw) = leg.end();
        self.segments[segment].t_end_s = self.t;
        self.legs.push(leg);
    }

    fn hold(&mut self, duration: f64, segment: usize) {
        if duration > 0.0 {
            self.leg(LegKind::Hold, duration, segment);
        }
    }

    fn translate(&mut self, dir: Vector3<f64>, profile: Trapezoid, segment: usize) {
        self.leg(LegKind::Translate { dir, profile }, profile.duration_s(), segment);
    }

    /// A translation leg labelled by its direction in the body frame at the current heading.
    fn move_by(&mut self, delta: Vector3<f64>, peak: f64, accel: f64, settle_s: f64) {
        let distance = delta.norm();
        if distance < 1e-9 {
            return;
        }
        let dir = delta / distance;
        let (c, s) = (self.yaw.cos(), self.yaw.sin());
        let forward = (dir.x * c + dir.y * s).abs();
        let lateral = (-dir.x * s + dir.y * c).abs();
        let motion = if dir.z.abs() >= forward.max(lateral) {
            if dir.z > 0.0 { Motion::Climb } else { Motion::Descent }
        } else if forward >= lateral {
            Motion::Pitch
        } else {
            Motion::Roll
        };
        let seg = self.segment(motion, None, peak);
        self.translate(dir, Trapezoid::over_distance(distance, peak, accel), seg);
        self.hold(settle_s, seg);
    }

    fn finish(mut self, start: Vector3<f64>, start_yaw: f64, starts_on_ground: bool) -> Plan {
        for s in &mut self.segments {
            if s.steady_start_s.is_nan() {
                (s.steady_start_s, s.steady_end_s) = (s.t_start_s, s.t_end_s);
            }
        }
        Plan { legs: self.legs, segments: self.segments, start, start_yaw, starts_on_ground }
    }
}

/// The labelled basic-motion script.
#[derive(Clone, Debug, PartialEq)]
pub struct MotionScript {
    pub motions: Vec<Motion>,
    pub episodes_per_motion: u32,
    pub speed_classes: Vec<SpeedClass>,
    pub cruise_s: f64,
    pub hover_s: f64,
    pub settle_s: f64,
    pub accel_mps2: f64,
    pub yaw_accel_dps2: f64,
    /// Lowest altitude any descent reaches, m.
    pub min_altitude_m: f64,
    /// Random episode order; `false` flies them as listed (all of `motions[0]` first).
    pub shuffle: bool,
}

impl MotionScript {
    /// Episodes in random order (or as listed), each with a speed drawn from its class bin, a random sign
    /// (yaw, roll, pitch) and, for the flight, a random initial heading. Hover episodes get a
    /// class too (drawn like the others) so per-class scores include hover windows.
    pub fn plan(&self, rng: &mut impl Rng) -> Plan {
        let mut episodes: Vec<(Motion, SpeedClass)> = Vec::new();
        for &m in &self.motions {
            for k in 0..self.episodes_per_motion {
                let class = self.speed_classes[(k as usize) % self.speed_classes.len()];
                episodes.push((m, class));
            }
        }
        if self.shuffle {
            episodes.shuffle(rng);
        }
        let draws: Vec<(f64, f64)> = episodes
            .iter()
            .map(|(m, c)| {
                let (lo, hi) = if *m == Motion::Yaw { c.yaw_dps() } else { c.translation_mps() };
                let sign = if rng.gen_bool(0.5) { 1.0 } else { -1.0 };
                (rng.gen_range(lo..=hi), sign)
            })
            .collect();
        // Start high enough that every descent ends above `min_altitude_m`.
        let descent: f64 = episodes
            .iter()
            .zip(&draws)
            .filter(|((m, _), _)| *m == Motion::Descent)
            .map(|(_, (v, _))| self.translation(*v).distance())
            .sum();
        let start = Vector3::new(0.0, 0.0, self.min_altitude_m + descent);
        let start_yaw = rng.gen_range(-std::f64::consts::PI..std::f64::consts::PI);
        let mut b = Builder::new(start, start_yaw);
        for ((motion, class), (speed, sign)) in episodes.into_iter().zip(draws) {
            let signed = if matches!(motion, Motion::Descent) {
                -speed
            } else if motion == Motion::Climb {
                speed
            } else {
                sign * speed
            };
            let seg = b.segment(motion, Some(class), if motion == Motion::Hover { 0.0 } else { signed });
            let (c, s) = (b.yaw.cos(), b.yaw.sin());
            match motion {
                Motion::Hover => b.hold(self.hover_s, seg),
                Motion::Yaw => {
                    let profile = Trapezoid { peak: speed.to_radians(), accel: self.yaw_accel_dps2.to_radians(), cruise_s: self.cruise_s };
                    b.leg(LegKind::Turn { sign, profile }, profile.duration_s(), seg);
                }
                Motion::Pitch => b.translate(Vector3::new(c, s, 0.0) * sign, self.translation(speed), seg),
                Motion::Roll => b.translate(Vector3::new(-s, c, 0.0) * sign, self.translation(speed), seg),
                Motion::Climb => b.translate(Vector3::z(), self.translation(speed), seg),
                Motion::Descent => b.translate(-Vector3::z(), self.translation(speed), seg),
            }
            if motion != Motion::Hover {
                b.hold(self.settle_s, seg);
            }
        }
        b.finish(start, start_yaw, false)
    }

    fn translation(&self, speed: f64) -> Trapezoid {
        Trapezoid { peak: speed, accel: self.accel_mps2, cruise_s: self.cruise_s }
    }
}

/// Final descent speed of a landing, m/s.
const TOUCHDOWN_MPS: f64 = 0.5;
/// How far below the ground a landing's reference ends, m.
const TOUCHDOWN_DEPTH_M: f64 = 0.25;

/// The missions of the localization study (section 5.4).
#[derive(Clone, Debug, PartialEq)]
pub enum Mission {
    /// Take off, climb to `altitude_m`, hover, land.
    Vertical { altitude_m: f64, hover_s: f64 },
    /// Take off, fly `loops` square-spiral loops at `altitude_m` (legs `side_m`, growing by
    /// `side_step_m` every second leg), land where it ends.
    Spiral { altitude_m: f64, loops: u32, side_m: f64, side_step_m: f64 },
}

/// Mission speeds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MissionLimits {
    pub cruise_mps: f64,
    pub accel_mps2: f64,
    /// Settling pause at each corner and after take-off, s.
    pub pause_s: f64,
}

impl Mission {
    /// Starts on the ground at the origin facing a random heading.
    pub fn plan(&self, limits: &MissionLimits, rng: &mut impl Rng) -> Plan {
        let start = Vector3::zeros();
        let start_yaw = rng.gen_range(-std::f64::consts::PI..std::f64::consts::PI);
        let mut b = Builder::new(start, start_yaw);
        let (v, a, pause) = (limits.cruise_mps, limits.accel_mps2, limits.pause_s);
        let ground = b.segment(Motion::Hover, None, 0.0);
        b.hold(1.0, ground);
        let altitude = match self {
            Mission::Vertical { altitude_m, .. } | Mission::Spiral { altitude_m, .. } => *altitude_m,
        };
        b.move_by(Vector3::new(0.0, 0.0, altitude), v, a, 0.0);
        match self {
            Mission::Vertical { hover_s, .. } => {
                let seg = b.segment(Motion::Hover, None, 0.0);
                b.hold(*hover_s, seg);
            }
            Mission::Spiral { loops, side_m, side_step_m, .. } => {
                let seg = b.segment(Motion::Hover, None, 0.0);
                b.hold(pause, seg);
                let (c, s) = (start_yaw.cos(), start_yaw.sin());
                let axes = [Vector3::new(c, s, 0.0), Vector3::new(-s, c, 0.0), Vector3::new(-c, -s, 0.0), Vector3::new(s, -c, 0.0)];
                for leg in 0..(4 * loops) as usize {
                    let side = side_m + side_step_m * (leg / 2) as f64;
                    b.move_by(axes[leg % 4] * side, v, a, pause);
                }
            }
        }
        // Land: down to 1 m at cruise speed, then through the ground at a touchdown speed so
        // contact happens (a reference that stops at z = 0 only approaches it).
        let above = b.p.z - 1.0;
        if above > 0.0 {
            b.move_by(Vector3::new(0.0, 0.0, -above), v, a, 0.0);
        } else {
            b.segment(Motion::Descent, None, TOUCHDOWN_MPS);
        }
        let seg = b.segments.len() - 1;
        let through = b.p.z + TOUCHDOWN_DEPTH_M;
        b.translate(-Vector3::z(), Trapezoid::over_distance(through, TOUCHDOWN_MPS.min(v), a), seg);
        let landed = b.segment(Motion::Hover, None, 0.0);
        b.hold(1.0, landed);
        b.finish(start, start_yaw, true)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn trapezoid_covers_its_distance_continuously() {
        for p in [Trapezoid { peak: 4.0, accel: 2.0, cruise_s: 3.0 }, Trapezoid::over_distance(3.0, 4.0, 2.0)] {
            let (d, v, _) = p.at(p.duration_s());
            assert!((d - p.distance()).abs() < 1e-12 && v.abs() < 1e-12);
            let mut prev = 0.0;
            let n = 1000;
            for k in 1..=n {
                let t = p.duration_s() * k as f64 / n as f64;
                let (d, v, _) = p.at(t);
                assert!(v <= p.peak + 1e-12 && d >= prev);
                prev = d;
            }
        }
        assert!((Trapezoid::over_distance(3.0, 4.0, 2.0).distance() - 3.0).abs() < 1e-12);
        assert!((Trapezoid::over_distance(50.0, 4.0, 2.0).distance() - 50.0).abs() < 1e-12);
    }

    #[test]
    fn motion_script_labels_every_episode_and_never_goes_underground() {
        let script = MotionScript {
            motions: Motion::ALL.to_vec(),
            episodes_per_motion: 3,
            speed_classes: SpeedClass::ALL.to_vec(),
            cruise_s: 2.0,
            hover_s: 3.0,
            settle_s: 1.0,
            accel_mps2: 2.0,
            yaw_accel_dps2: 100.0,
            min_altitude_m: 20.0,
            shuffle: true,
        };
        let plan = script.plan(&mut rand_pcg::Pcg64Mcg::seed_from_u64(5));
        assert_eq!(plan.segments.len(), 18);
        for m in Motion::ALL {
            assert_eq!(plan.segments.iter().filter(|s| s.motion == m).count(), 3);
        }
        let mut leg = 0;
        let mut t = 0.0;
        while t < plan.duration_s() {
            leg = plan.leg_at(t, leg);
            assert!(plan.setpoint(leg, t).p.z >= 20.0 - 1e-9);
            t += 0.01;
        }
        for w in plan.segments.windows(2) {
            assert!((w[0].t_end_s - w[1].t_start_s).abs() < 1e-12, "segments tile the flight");
        }
        for s in &plan.segments {
            let (a, b) = (s.steady_start_s, s.steady_end_s);
            if s.motion == Motion::Hover {
                assert_eq!((a, b), (s.t_start_s, s.t_end_s), "a hover is steady throughout");
            } else {
                assert!((b - a - 2.0).abs() < 1e-9, "{:?}: the steady span is the cruise", s.motion);
                assert!(a > s.t_start_s + 1e-3 && b < s.t_end_s - 1.0 + 1e-9, "after the ramp up, before the ramp down and settle");
                // At the steady span the reference holds the cruise speed.
                let leg = plan.leg_at(0.5 * (a + b), 0);
                let sp = plan.setpoint(leg, 0.5 * (a + b));
                let cruising = if s.motion == Motion::Yaw { sp.yaw_rate.to_degrees().abs() } else { sp.v.norm() };
                assert!((cruising - s.speed.abs()).abs() < 1e-9, "{:?}: {cruising} vs {}", s.motion, s.speed);
            }
        }
    }

    #[test]
    fn spiral_mission_labels_translations_by_body_axis() {
        let m = Mission::Spiral { altitude_m: 50.0, loops: 3, side_m: 20.0, side_step_m: 10.0 };
        let plan = m.plan(&MissionLimits { cruise_mps: 4.0, accel_mps2: 2.0, pause_s: 1.0 }, &mut rand_pcg::Pcg64Mcg::seed_from_u64(1));
        let motions: Vec<Motion> = plan.segments.iter().map(|s| s.motion).collect();
        assert_eq!(motions.iter().filter(|&&m| m == Motion::Pitch).count(), 6);
        assert_eq!(motions.iter().filter(|&&m| m == Motion::Roll).count(), 6);
        assert_eq!(motions[1], Motion::Climb);
        assert_eq!(motions[motions.len() - 2], Motion::Descent);
        let last = plan.setpoint(plan.leg_at(plan.duration_s(), 0), plan.duration_s());
        assert!((last.p.z + TOUCHDOWN_DEPTH_M).abs() < 1e-9, "lands through the ground: {}", last.p.z);
    }
}
