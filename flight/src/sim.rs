//! One simulated flight: plan → controller → motors → rigid body, in wind, with a GPS.
//!
//! Deterministic: the seed feeds independent streams for the plan, the per-flight variation,
//! the wind and the GPS, so changing the GPS model leaves the trajectory unchanged.

use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

use crate::airframe::MAX_ROTORS;
use crate::config::FlightConfig;
use crate::control::{Controller, Setpoint};
use crate::dynamics::{State, Vehicle};
use crate::gps::{Fix, Gps};
use crate::reference::{Plan, Segment};
use crate::wind::Wind;

/// A flight that went wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FlightError {
    #[error("the simulation diverged at t = {t_s:.3} s: {cause}")]
    Diverged { t_s: f64, cause: String },
}

/// The true state at one output time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TruthRow {
    pub t_us: i64,
    pub state: State,
    pub setpoint: Setpoint,
    pub wind: Vector3<f64>,
    /// Index into [`Plan::segments`].
    pub segment: u32,
}

/// What a stretch of flight produced.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FlightChunk {
    pub truth: Vec<TruthRow>,
    /// GPS fixes delivered in the stretch (in delivery order).
    pub gps: Vec<Fix>,
}

fn mix(seed: u64, salt: u64) -> u64 {
    let mut z = seed ^ salt.wrapping_mul(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// How long saturation or a large tracking error may last before it is reported, s.
const WARN_AFTER_S: f64 = 1.0;
/// Tracking error worth reporting, m.
const TRACKING_WARN_M: f64 = 5.0;

/// A flight in progress.
pub struct FlightSim {
    pub config: FlightConfig,
    pub plan: Plan,
    vehicle: Vehicle,
    controller: Controller,
    state: State,
    wind: Wind,
    gps: Gps,
    wind_rng: Pcg64Mcg,
    gps_rng: Pcg64Mcg,
    step: u64,
    end_step: u64,
    leg: usize,
    command: [f64; MAX_ROTORS],
    setpoint: Setpoint,
    pending_fixes: std::collections::VecDeque<Fix>,
    saturated_since: Option<f64>,
    off_track_since: Option<f64>,
    warned_saturation: bool,
    warned_tracking: bool,
    pub warnings: Vec<String>,
}

impl FlightSim {
    pub fn new(config: FlightConfig, seed: u64) -> FlightSim {
        let mut plan_rng = Pcg64Mcg::seed_from_u64(mix(seed, 1));
        let plan = match config.mission() {
            Some((mission, limits)) => mission.plan(&limits, &mut plan_rng),
            None => config.script().plan(&mut plan_rng),
        };
        let mut var_rng = Pcg64Mcg::seed_from_u64(mix(seed, 2));
        let p = &config.params;
        let a = config.airframe.clone();
        let mass = a.mass_kg * (1.0 + p.mass_variation * var_rng.gen_range(-1.0..=1.0));
        let k_f = a.k_f * (1.0 + p.thrust_variation * var_rng.gen_range(-1.0..=1.0));
        let direction = p.wind.direction_deg.map_or_else(|| var_rng.gen_range(0.0..std::f64::consts::TAU), f64::to_radians);
        let dt = config.dt_us as f64 * 1e-6;
        let vehicle = Vehicle::new(a.clone(), mass, k_f, dt);
        let controller = Controller::new(&vehicle);
        let n = a.rotors.len();
        let rotor_speed = if plan.starts_on_ground { a.omega_min } else { a.hover_omega(mass, k_f) };
        let state = State::at_rest(plan.start, plan.start_yaw, rotor_speed, n, plan.starts_on_ground);
        let mut wind_rng = Pcg64Mcg::seed_from_u64(mix(seed, 3));
        let mut wind = Wind::new(p.wind.speed_mps, direction, p.wind.turbulence);
        wind.start(plan.start.z, &mut wind_rng);
        let mut gps_rng = Pcg64Mcg::seed_from_u64(mix(seed, 4));
        let gps = Gps::new(config.gps, &mut gps_rng);
        let duration = p.duration_s.unwrap_or_else(|| plan.duration_s());
        let end_step = (duration * 1e6 / config.dt_us as f64).round() as u64;
        let mut command = [0.0; MAX_ROTORS];
        command[..n].fill(rotor_speed);
        let warnings = config.warnings.clone();
        FlightSim {
            config,
            plan,
            vehicle,
            controller,
            state,
            wind,
            gps,
            wind_rng,
            gps_rng,
            step: 0,
            end_step,
            leg: 0,
            command,
            setpoint: Setpoint::default(),
            pending_fixes: Default::default(),
            saturated_since: None,
            off_track_since: None,
            warned_saturation: false,
            warned_tracking: false,
            warnings,
        }
    }

    pub fn vehicle(&self) -> &Vehicle {
        &self.vehicle
    }

    pub fn state(&self) -> &State {
        &self.state
    }

    pub fn t_s(&self) -> f64 {
        self.step as f64 * self.config.dt_us as f64 * 1e-6
    }

    pub fn t_us(&self) -> i64 {
        self.step as i64 * self.config.dt_us
    }

    pub fn duration_us(&self) -> i64 {
        self.end_step as i64 * self.config.dt_us
    }

    pub fn done(&self) -> bool {
        self.step > self.end_step
    }

    /// Segment in force now.
    pub fn segment(&self) -> &Segment {
        self.plan.segment_of_leg(self.leg)
    }

    /// Simulates up to and including `t_end_us` (or the flight's end), appending outputs.
    pub fn advance(&mut self, t_end_us: i64, out: &mut FlightChunk) -> Result<(), FlightError> {
        let dt = self.config.dt_us as f64 * 1e-6;
        while !self.done() && self.t_us() <= t_end_us {
            let t = self.t_s();
            if self.step.is_multiple_of(self.config.steps_per_control) {
                self.control(t);
            }
            if self.step.is_multiple_of(self.config.steps_per_output) {
                out.truth.push(TruthRow {
                    t_us: self.t_us(),
                    state: self.state,
                    setpoint: self.setpoint,
                    wind: self.wind.velocity(),
                    segment: self.plan.segment_of_leg(self.leg).id,
                });
            }
            if t + 1e-9 >= self.gps.next_time_s() {
                let fix = self.gps.measure(&self.state.p, &mut self.gps_rng);
                self.pending_fixes.push_back(fix);
            }
            while self.pending_fixes.front().is_some_and(|f| f.t_delivered_s <= t + 1e-9) {
                out.gps.extend(self.pending_fixes.pop_front());
            }
            self.vehicle.step_motors(&mut self.state.rotor, &self.command);
            let airspeed = (self.state.v - self.wind.velocity()).norm();
            self.wind.step(dt, self.state.p.z, airspeed, &mut self.wind_rng);
            self.vehicle.step_body(&mut self.state, &self.wind.velocity(), dt);
            self.step += 1;
            if !self.state.is_finite() {
                return Err(FlightError::Diverged {
                    t_s: self.t_s(),
                    cause: format!("non-finite state (position {:?}, rates {:?})", self.state.p, self.state.w),
                });
            }
        }
        Ok(())
    }

    fn control(&mut self, t: f64) {
        self.leg = self.plan.leg_at(t, self.leg);
        self.setpoint = self.plan.setpoint(self.leg, t);
        self.command = self.controller.command(&self.state, &self.setpoint);
        // Saturation that lasts means the airframe cannot do what it is asked.
        if self.controller.saturated && !self.state.on_ground {
            let since = *self.saturated_since.get_or_insert(t);
            if t - since > WARN_AFTER_S && !self.warned_saturation {
                self.warned_saturation = true;
                self.warnings.push(format!(
                    "rotors saturated for more than {WARN_AFTER_S} s from t = {since:.2} s (segment {}, {}): the airframe cannot follow its reference",
                    self.segment().id,
                    self.segment().motion.name()
                ));
            }
        } else {
            self.saturated_since = None;
        }
        let error = (self.state.p - self.setpoint.p).norm();
        if error > TRACKING_WARN_M {
            let since = *self.off_track_since.get_or_insert(t);
            if t - since > WARN_AFTER_S && !self.warned_tracking {
                self.warned_tracking = true;
                self.warnings
                    .push(format!("more than {TRACKING_WARN_M} m off its reference for over {WARN_AFTER_S} s from t = {since:.2} s"));
            }
        } else {
            self.off_track_since = None;
        }
    }

    /// The whole flight at once.
    pub fn run(config: FlightConfig, seed: u64) -> Result<(FlightSim, FlightChunk), FlightError> {
        let mut sim = FlightSim::new(config, seed);
        let mut out = FlightChunk::default();
        sim.advance(i64::MAX, &mut out)?;
        Ok((sim, out))
    }
}

/// Rotor speed in RPM from rad/s.
pub fn rpm(omega: f64) -> f64 {
    omega * 60.0 / std::f64::consts::TAU
}
