//! Multi-modal fusion (paper section 4.2, Fig. 7): the estimators compared in Fig. 17-18,
//! run causally over one flight on the model's step grid.
//!
//! - [`Estimator::Fused`] (ours): the EKF of [`crate::kf`] predicts each step with the
//!   learned model's next displacement, fed the filter's **own past estimates** as history
//!   (never the truth), and is updated by every GPS fix delivered during the step.
//! - [`Estimator::ConstantVelocity`]: the same filter with a constant-velocity process model,
//!   the classical answer without propeller information.
//! - [`Estimator::ModelOnly`]: the learned model integrated open-loop from the GPS-initialised
//!   state, no updates after its warm-up.
//! - [`Estimator::Gps`]: the latest delivered fix.
//!
//! Choices (ours; the paper does not specify them):
//! - Every estimator starts when the first fix is delivered (at that fix, or at the take-off
//!   point when one is given); until the model has `history` steps of
//!   the filter's own estimates, [`Estimator::Fused`] and [`Estimator::ModelOnly`] predict
//!   with the constant-velocity model and take GPS updates.
//! - GPS latency: a fix measured at `t_m` and delivered later is compared with the filter's
//!   estimate at `t_m` (linear between its step estimates), and the innovation corrects the
//!   current state with the current covariance. Over a latency of a few steps the position
//!   transition is the identity, so this is the standard delayed-measurement approximation;
//!   ignoring latency would bias every estimator along the track by speed × latency.
//! - Measurement variance `R`: the receiver's total per-axis variance (bias and white) from
//!   the GPS model, or set by the caller; its white part alone when the bias is a state.
//! - The learned model's process noise is its closed-loop validation residual, inflated per
//!   axis by the running mean of the normalised innovation squared `ν²/S` over
//!   `adaptive_window` fixes when that exceeds 1 (innovation-based adaptive estimation,
//!   Mehra 1970): the model's error is not stationary (a descent starting is mispredicted far
//!   more than level flight), and a fixed variance either ignores the model or trusts it too
//!   long.
//! - Those two knobs and where the model enters ([`ModelUse`]) are chosen per model on its
//!   validation flights by [`tune_fusion`] (lowest mean-over-axes error of the fused track
//!   against their truth), since the closed-loop residual variance treats the model's error
//!   as white while it persists over the steps of a manoeuvre.
//! - Our extension, off by default: the GPS bias as a state ([`FusionParams::gps_bias`],
//!   `R` then the white part) and a known take-off point ([`Takeoff`]) the belief starts from
//!   when the first fix arrives, at rest. Consumer GPS error is mostly a bias correlated over
//!   tens of seconds, which no filter started at a fix can remove; the pad the drone takes off
//!   from (the camera's) makes it observable at the start. Without a motion model that tells
//!   motion from drift, that knowledge fades within the bias's correlation time.
//! - Our extension, off by default: the rotors' thrust ([`FusionParams::thrust`], the fit of
//!   [`crate::thrust`]) drives the vertical axis in every model use, the learned model then
//!   moving the horizontal axes only: the thrust law is physics the network would have to
//!   learn, and its error is what the bias filter above needs small. The flight's own thrust
//!   scale is a state ([`FusionParams::thrust_scale`]): a drone 1 % heavier than the fit's
//!   mean accelerates 0.1 m/s² less at hover, for the whole flight.
//! - Our extension, off by default: zero-velocity updates from the inferred commands
//!   ([`FusionParams::still`], [`StillCommands`]): while the classifier says the drone hovers,
//!   yaws, climbs or descends, its horizontal velocity is measured as zero, so an anchored
//!   filter with the bias as a state tells the receiver's drift from motion for as long as the
//!   drone holds still. This is where the commands of section 4.1 enter the fusion beyond the
//!   network's input: the network, fed the filter's own noisy track, does not learn to trust a
//!   hover command over it.

use nalgebra::Vector3;
use rayon::prelude::*;

use crate::LocalizeError;
use crate::kf::{AxisMotion, GpsBias, PositionFilter, ThrustScale};
use crate::model::{StepInput, TrajectoryModel};
use crate::series::Grid;
use crate::thrust::GRAVITY;

/// One GPS fix as the receiver delivers it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GpsFix {
    pub t_measured_us: i64,
    pub t_delivered_us: i64,
    pub position: [f64; 3],
}

/// An estimator of Fig. 17-18.
#[derive(Clone, Copy)]
pub enum Estimator<'a> {
    Gps,
    ConstantVelocity,
    Fused(&'a TrajectoryModel),
    ModelOnly(&'a TrajectoryModel),
}

impl Estimator<'_> {
    /// The `source` name in `positions` tables.
    pub fn name(&self) -> &'static str {
        match self {
            Estimator::Gps => "gps",
            Estimator::ConstantVelocity => "kf_const_velocity",
            Estimator::Fused(_) => "ekf_lstm",
            Estimator::ModelOnly(_) => "lstm_only",
        }
    }
}

/// Filter settings.
#[derive(Clone, Debug, PartialEq)]
pub struct FusionParams {
    /// GPS measurement variance per axis, m².
    pub gps_variance: [f64; 3],
    /// White acceleration noise of the constant-velocity model, m/s².
    pub sigma_accel: f64,
    /// Multiplies the learned model's process variance (1: as validated).
    pub process_scale: f64,
    /// How the EKF uses the learned model.
    pub model_use: ModelUse,
    /// Fixes over which the normalised innovation is averaged to inflate the learned model's
    /// process noise where it errs more than validated (0: fixed noise).
    pub adaptive_window: f64,
    /// The GPS bias as a state of the filter (then `gps_variance` is the white part only).
    pub gps_bias: Option<GpsBias>,
    /// A known take-off point the belief starts from instead of the first fix.
    pub takeoff: Option<Takeoff>,
    /// The vertical acceleration from the propellers' thrust as the constant-velocity step's
    /// input on `z` (with the fit's residual as its noise), in every model use: the learned
    /// model then moves `x` and `y` only.
    pub thrust: Option<crate::thrust::ThrustModel>,
    /// With `thrust`, the flight's own thrust scale as a state of the filter (prior: the
    /// fit's spread of flights' scales; [`THRUST_SCALE_DRIFT`] per √s), so a heavier or
    /// lighter drone than the training flights' mean does not carry a constant acceleration
    /// error. Off: the fit's mean scale, as fitted models without a spread have.
    pub thrust_scale: bool,
    /// Zero-velocity updates from the inferred commands (our extension): while the command
    /// says the drone does not translate, its horizontal velocity is measured as zero.
    pub still: Option<StillCommands>,
}

/// Which inferred commands hold the drone's horizontal position, and how still it is then
/// ([`FusionParams::still`]). A drone commanded to hover, yaw, climb or descend holds its
/// horizontal position against the wind within centimetres (its controller does); a filter
/// that knows it pins its horizontal velocity, and with a known take-off point and the GPS
/// bias as a state it tells the receiver's drift from motion for as long as the drone holds
/// still, which a motion model fed GPS alone cannot. This is a zero-velocity update (ZUPT, as
/// in pedestrian inertial navigation) triggered by the command classifier instead of a foot
/// contact. Its failure is the classifier's, a translating drone labelled still: the update is
/// skipped when the filter's own velocity belief makes zero implausible (normalised innovation
/// above [`StillCommands::gate`] on an axis).
///
/// The gate reads the filter's own velocity belief, so a filter sure it cruises refuses a real
/// stop labelled still until the fixes (or the learned model's velocity) bring its velocity
/// down: the updates resume then.
///
/// Not for the vertical axis: a climb at constant speed leaves rotor speeds much like a
/// hover's (only drag tells them apart), and the classifier confuses the two. Not for
/// [`Estimator::ModelOnly`], the learned model alone.
#[derive(Clone, Debug, PartialEq)]
pub struct StillCommands {
    /// Per command class (the classifier's index), whether it holds the horizontal position.
    pub holds_position: Vec<bool>,
    /// Standard deviation of the horizontal velocity of a drone holding its position, m/s.
    pub sigma_mps: f64,
    /// Largest normalised innovation squared, per axis, at which the update is applied.
    pub gate: f64,
}

/// The horizontal velocity's standard deviation while a command holds the position, m/s, as
/// `train-lstm` tunes the anchored filter with it and the localization graphs run it: the
/// simulator's hovering, climbing or descending drone moves 0.010 m/s rms per horizontal axis
/// at 1 m/s wind, 0.032 at 3 m/s (docs/decisions.md, session 19).
pub const HOLD_POSITION_SIGMA_MPS: f64 = 0.05;
/// The default gate of a zero-velocity update: three standard deviations.
pub const HOLD_GATE: f64 = 9.0;

impl StillCommands {
    /// Whether `command` holds the horizontal position.
    pub fn holds(&self, command: Option<usize>) -> bool {
        command.is_some_and(|c| self.holds_position.get(c).copied().unwrap_or(false))
    }
}

/// How fast a flight's thrust scale may drift, per √s: mass and rotor constant do not change
/// in flight, so only slowly (air density, a warming motor); small enough that it is learned,
/// not chased.
pub const THRUST_SCALE_DRIFT: f64 = 3e-4;

/// A flight's thrust scale as the filter models it: prior `sigma` (the fit's spread of
/// flights), drifting by [`THRUST_SCALE_DRIFT`].
pub fn flight_thrust_scale(sigma: f64) -> ThrustScale {
    ThrustScale { sigma, drift_per_sqrt_s: THRUST_SCALE_DRIFT }
}

/// Where the drone stands when the estimate starts: the pad it takes off from, which the
/// camera on that pad sees it on. Anchoring the belief there is what lets a filter that
/// models the GPS bias learn it; without a bias model it only replaces the first fix.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Takeoff {
    pub position: [f64; 3],
    /// Standard deviation of that position per axis, m (the velocity starts at zero with
    /// [`TAKEOFF_SIGMA_V`]).
    pub sigma_m: f64,
}

/// The velocity's standard deviation of a drone standing on its pad, m/s.
pub const TAKEOFF_SIGMA_V: f64 = 0.1;
/// The default standard deviation of a take-off point per axis, m.
pub const TAKEOFF_SIGMA_M: f64 = 0.1;

impl FusionParams {
    /// For GPS of `gps_variance`: white acceleration 2 m/s² for the constant-velocity model,
    /// the model's validated process noise as the paper's prediction step, no adaptation.
    pub fn new(gps_variance: [f64; 3]) -> FusionParams {
        FusionParams {
            gps_variance,
            sigma_accel: 2.0,
            process_scale: 1.0,
            model_use: ModelUse::Prediction,
            adaptive_window: 0.0,
            gps_bias: None,
            takeoff: None,
            thrust: None,
            thrust_scale: true,
            still: None,
        }
    }
}

/// EKF settings chosen on a model's validation flights ([`tune_fusion`]), saved with it.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct TunedFusion {
    pub process_scale: f64,
    pub adaptive_window: f64,
    pub model_use: ModelUse,
    /// Mean over axes of the fused track's absolute error on the validation flights, m, with
    /// these settings and with the untuned ones (scale 1, no adaptation, prediction).
    pub validation_error_m: f64,
    pub untuned_error_m: f64,
    /// Whether the filter tuned had the commands' holds ([`FusionParams::still`]); unknown
    /// (`None`) in files from before it was recorded.
    #[serde(default)]
    pub holds: Option<bool>,
}

impl TunedFusion {
    /// `base` with these settings.
    pub fn apply(&self, base: &FusionParams) -> FusionParams {
        FusionParams { process_scale: self.process_scale, adaptive_window: self.adaptive_window, model_use: self.model_use, ..base.clone() }
    }
}

/// The grid [`tune_fusion`] searches: process scales of the displacement uses, of
/// [`ModelUse::Acceleration`] (where the scale multiplies the constant-velocity model's
/// acceleration variance), adaptation windows.
pub const TUNING_SCALES: [f64; 8] = [0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0];
pub const TUNING_ACCELERATION_SCALES: [f64; 5] = [0.05, 0.1, 0.2, 0.5, 1.0];
pub const TUNING_WINDOWS: [f64; 3] = [0.0, 5.0, 20.0];

/// The paper's mean-over-axes error of [`Estimator::Fused`], pooled over `flights`' steps.
fn fused_error(model: &TrajectoryModel, flights: &[(FlightInputs, Vec<[f64; 3]>)], params: &FusionParams) -> Result<f64, LocalizeError> {
    let mut errors = Vec::new();
    for (flight, truth) in flights {
        let track: Vec<(i64, [f64; 3])> = flight.grid.times().into_iter().zip(truth.iter().copied()).collect();
        errors.extend(crate::metrics::position_errors(&run(Estimator::Fused(model), flight, params)?, &track));
    }
    if errors.is_empty() {
        return Err(LocalizeError::Data("no validation step to tune the fusion on".into()));
    }
    Ok(crate::metrics::summarise(&errors).mean_axis_m)
}

/// Chooses `process_scale`, `adaptive_window` and `model_use` on validation flights (each
/// with its truth on the grid and its GPS fixes): the grid of every model use x its scales
/// ([`TUNING_SCALES`], [`TUNING_ACCELERATION_SCALES`]) x [`TUNING_WINDOWS`], lowest fused
/// error first, ties to the earlier setting. The truth is read here, in training, never by the estimator.
pub fn tune_fusion(
    model: &TrajectoryModel,
    flights: &[(FlightInputs, Vec<[f64; 3]>)],
    base: &FusionParams,
) -> Result<TunedFusion, LocalizeError> {
    let untuned = FusionParams { process_scale: 1.0, adaptive_window: 0.0, model_use: ModelUse::Prediction, ..base.clone() };
    let untuned_error_m = fused_error(model, flights, &untuned)?;
    let mut best = TunedFusion {
        process_scale: 1.0,
        adaptive_window: 0.0,
        model_use: ModelUse::Prediction,
        validation_error_m: untuned_error_m,
        untuned_error_m,
        holds: Some(base.still.is_some()),
    };
    let mut candidates = Vec::new();
    for model_use in [ModelUse::Prediction, ModelUse::VelocityMeasurement, ModelUse::Acceleration] {
        if model_use == ModelUse::Acceleration && model.config.horizon < 2 {
            continue; // no predicted acceleration
        }
        let scales: &[f64] = if model_use == ModelUse::Acceleration { &TUNING_ACCELERATION_SCALES } else { &TUNING_SCALES };
        for adaptive_window in TUNING_WINDOWS {
            for &process_scale in scales {
                let candidate = FusionParams { process_scale, adaptive_window, model_use, ..base.clone() };
                if candidate != untuned {
                    candidates.push(candidate); // the untuned one is measured above
                }
            }
        }
    }
    // Each candidate's run is independent: measured in parallel, chosen in grid order.
    let errors: Vec<f64> = candidates.par_iter().map(|c| fused_error(model, flights, c)).collect::<Result<_, _>>()?;
    for (c, error) in candidates.iter().zip(errors) {
        if error < best.validation_error_m {
            best = TunedFusion {
                process_scale: c.process_scale,
                adaptive_window: c.adaptive_window,
                model_use: c.model_use,
                validation_error_m: error,
                ..best
            };
        }
    }
    Ok(best)
}

/// Largest inflation of the learned model's process noise.
pub const MAX_INFLATION: f64 = 400.0;

/// Where the learned model's next-step displacement `d̂` enters the EKF.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Deserialize, serde::Serialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ModelUse {
    /// The paper's reading: `d̂` is the prediction step, `p ← p + d̂`, `v ← d̂ / Δt`, with the
    /// model's process variance.
    #[default]
    Prediction,
    /// The constant-velocity prediction, then `d̂ / Δt` as a measurement of the velocity with
    /// variance `process variance / Δt²`: the filter keeps its own velocity memory and weighs
    /// the model against it (our variant, for when the model's closed-loop error is large).
    VelocityMeasurement,
    /// The constant-velocity prediction driven by the acceleration the model predicts, the
    /// change between its next two displacements, with white acceleration noise of
    /// `sigma_accel · √(process_scale)`: the model's absolute velocity, which inherits the
    /// noise of the filter's own history, is not used (our variant). That change is centred at
    /// the end of the step it drives, half a step early; a model of horizon 1 has none (zero
    /// acceleration: the constant-velocity model), and tuning skips this use for it.
    Acceleration,
}

/// What the estimator sees of a flight on the step grid.
#[derive(Clone, Debug)]
pub struct FlightInputs<'a> {
    pub grid: Grid,
    /// Per step, per propeller, RPM (sampled and held).
    pub rpm: &'a [Vec<f64>],
    /// Per step, the commanded motion predicted so far.
    pub command: &'a [Option<usize>],
    /// Fixes in delivery order.
    pub gps: &'a [GpsFix],
}

/// One estimate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    pub t_us: i64,
    pub position: [f64; 3],
    /// The learned model's displacement for this step, m (NaN without a model's prediction).
    pub model_displacement: [f64; 3],
    /// Position standard deviation per axis, m (NaN when the estimator has none).
    pub sigma: [f64; 3],
}

fn arr(v: Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// Runs `estimator` over the flight; one estimate per step from the first delivered fix on.
pub fn run(estimator: Estimator, flight: &FlightInputs, params: &FusionParams) -> Result<Vec<Estimate>, LocalizeError> {
    if flight.rpm.len() != flight.grid.n || flight.command.len() != flight.grid.n {
        return Err(LocalizeError::Data(format!(
            "{} steps of speeds and {} of commands for a grid of {} steps",
            flight.rpm.len(),
            flight.command.len(),
            flight.grid.n
        )));
    }
    let r = Vector3::from(params.gps_variance);
    let dt = flight.grid.dt_us as f64 * 1e-6;
    let model = match estimator {
        Estimator::Fused(m) | Estimator::ModelOnly(m) => Some(m),
        _ => None,
    };
    if let Some(m) = model
        && (m.config.dt_s() - dt).abs() > 1e-9
    {
        return Err(LocalizeError::Data(format!("the model steps at {} Hz, the flight grid at {} Hz", m.config.rate_hz, 1.0 / dt)));
    }
    let inference = model.map(TrajectoryModel::inference).transpose()?;
    let mut out: Vec<Estimate> = Vec::with_capacity(flight.grid.n);
    let mut filter: Option<PositionFilter> = None;
    let mut next_fix = 0usize;
    // History: per step since the start of the estimate, the model input.
    let mut history: Vec<StepInput> = Vec::new();
    // Per axis: running normalised innovation squared and the process-noise inflation.
    let (mut nis, mut adapt) = ([1.0; 3], Vector3::new(1.0, 1.0, 1.0));
    let model_only = matches!(estimator, Estimator::ModelOnly(_));
    for i in 0..flight.grid.n {
        let end = flight.grid.end_us(i);
        let first_fix = next_fix;
        while next_fix < flight.gps.len() && flight.gps[next_fix].t_delivered_us <= end {
            next_fix += 1;
        }
        let fixes = &flight.gps[first_fix..next_fix];
        if let Estimator::Gps = estimator {
            if next_fix > 0 {
                let position = flight.gps[next_fix - 1].position;
                out.push(Estimate { t_us: end, position, model_displacement: [f64::NAN; 3], sigma: [f64::NAN; 3] });
            }
            continue;
        }
        let (f, fixes) = match filter.as_mut() {
            Some(f) => (f, fixes),
            None => match start_filter(params, fixes) {
                Some((started, used)) => (filter.insert(started), &fixes[used..]),
                None => continue,
            },
        };
        let warm = model.is_some_and(|m| history.len() >= m.config.history);
        let mut model_displacement = [f64::NAN; 3];
        match (model, &inference) {
            (Some(m), Some(fast)) if warm => {
                let recent = &history[history.len() - m.config.history..];
                // Acceleration needs the next two displacements; the other uses one.
                let (d, then) = if params.model_use == ModelUse::Acceleration {
                    let ahead = fast.next_steps(recent, 2)?;
                    let Some(&d) = ahead.first() else {
                        return Err(LocalizeError::Data("the model predicted no displacement".into()));
                    };
                    (d, ahead.get(1).copied())
                } else {
                    (fast.next(recent)?, None)
                };
                model_displacement = d;
                let q = Vector3::from(m.process_variance).component_mul(&adapt) * params.process_scale;
                // With thrust, the vertical axis is the thrust's; the model moves the others.
                let vertical = thrust_motion(params, f, &flight.rpm[i], dt);
                match params.model_use {
                    ModelUse::Prediction => {
                        f.predict(
                            dt,
                            with_vertical(std::array::from_fn(|a| AxisMotion::Displacement { d: d[a], variance: q[a] }), vertical),
                        );
                    }
                    ModelUse::VelocityMeasurement => {
                        f.predict(dt, with_vertical(constant_velocity(params), vertical));
                        let velocity = Vector3::from(d) / dt;
                        if vertical.is_some() {
                            f.update_horizontal_velocity(velocity.xy(), q.xy() / (dt * dt));
                        } else {
                            f.update_velocity(velocity, q / (dt * dt));
                        }
                    }
                    ModelUse::Acceleration => {
                        let accel = then.map_or(Vector3::zeros(), |d2| (Vector3::from(d2) - Vector3::from(d)) / (dt * dt));
                        let sigma = adapt.map(|a| (a * params.process_scale).sqrt() * params.sigma_accel);
                        let motion = std::array::from_fn(|a| AxisMotion::Accelerating { accel: accel[a], sigma: sigma[a], thrust: 0.0 });
                        f.predict(dt, with_vertical(motion, vertical));
                    }
                }
            }
            _ => predict_constant_velocity(params, f, &flight.rpm[i], dt),
        }
        // The model alone is the model alone: no holds.
        if let Some(still) = params.still.as_ref().filter(|s| !model_only && s.holds(flight.command[i])) {
            f.update_zero_horizontal_velocity(still.sigma_mps, still.gate);
        }
        let open_loop = model_only && warm;
        if !open_loop {
            for fix in fixes {
                let now = arr(f.position());
                let then = if fix.t_measured_us >= end || out.is_empty() {
                    now
                } else {
                    position_at(&out[out.len().saturating_sub(DELAY_STEPS)..], (end, now), fix.t_measured_us)
                };
                let then = Vector3::from(then);
                let (innovation, s) = f.update_position(Vector3::from(fix.position), then, r);
                if params.adaptive_window > 0.0 {
                    // Innovation-based adaptation: where the normalised innovation runs above
                    // its expected 1, the model errs more than validated; inflate its noise.
                    let alpha = 1.0 / params.adaptive_window;
                    for a in 0..3 {
                        nis[a] = (1.0 - alpha) * nis[a] + alpha * innovation[a] * innovation[a] / s[a];
                        adapt[a] = nis[a].clamp(1.0, MAX_INFLATION);
                    }
                }
            }
        }
        let position = arr(f.position());
        let previous = out.last().map_or(position, |e| e.position);
        history.push(StepInput {
            command: flight.command[i],
            rpm: flight.rpm[i].clone(),
            displacement: [position[0] - previous[0], position[1] - previous[1], position[2] - previous[2]],
        });
        out.push(Estimate { t_us: end, position, model_displacement, sigma: arr(f.position_sigma()) });
    }
    Ok(out)
}

/// The belief at the step the first fix is delivered in, with how many of that step's
/// `fixes` it used: at the take-off point when one is known (every fix then updates it), else
/// at the first fix. `None` before any fix.
fn start_filter(params: &FusionParams, fixes: &[GpsFix]) -> Option<(PositionFilter, usize)> {
    let (f, used) = start_position_filter(params, fixes)?;
    let scale = params.thrust.filter(|t| params.thrust_scale && t.scale_sigma > 0.0);
    Some(match scale {
        Some(t) => (f.with_thrust_scale(flight_thrust_scale(t.scale_sigma)), used),
        None => (f, used),
    })
}

fn start_position_filter(params: &FusionParams, fixes: &[GpsFix]) -> Option<(PositionFilter, usize)> {
    let first = fixes.first()?;
    let white = Vector3::from(params.gps_variance);
    if let Some(t) = params.takeoff {
        let f = PositionFilter::new(Vector3::from(t.position), Vector3::repeat(t.sigma_m), TAKEOFF_SIGMA_V);
        let f = match params.gps_bias {
            Some(b) => f.with_gps_bias(b, false),
            None => f,
        };
        return Some((f, 0));
    }
    let f = match params.gps_bias {
        // The fix's error is bias plus white: σ_p² = σ_b² + σ_w², and p = z − b − w.
        Some(b) => {
            let total = white + Vector3::from(b.sigma_m.map(|s| s * s));
            PositionFilter::new(Vector3::from(first.position), total.map(f64::sqrt), 1.0).with_gps_bias(b, true)
        }
        None => PositionFilter::new(Vector3::from(first.position), white.map(f64::sqrt), 1.0),
    };
    Some((f, 1))
}

/// The constant-velocity step, its vertical axis driven by the thrust model when there is one.
fn predict_constant_velocity(params: &FusionParams, f: &mut PositionFilter, rpm: &[f64], dt: f64) {
    let vertical = thrust_motion(params, f, rpm, dt);
    f.predict(dt, with_vertical(constant_velocity(params), vertical));
}

/// The constant-velocity model on every axis.
fn constant_velocity(params: &FusionParams) -> [AxisMotion; 3] {
    [AxisMotion::Accelerating { accel: 0.0, sigma: params.sigma_accel, thrust: 0.0 }; 3]
}

/// `motion` with its vertical axis the thrust's, when there is one.
fn with_vertical(mut motion: [AxisMotion; 3], vertical: Option<AxisMotion>) -> [AxisMotion; 3] {
    if let Some(v) = vertical {
        motion[2] = v;
    }
    motion
}

/// The vertical axis's motion under the thrust model, when `params` has one and the step's
/// speeds are known: the model's acceleration (its thrust term scaled by the flight's thrust
/// scale when the filter models it) with the fit's residual as noise. The drone rests on
/// something (the pad, before take-off or after landing) when its thrust is under half its
/// weight, or when the thrust says down within `GROUND_CLEARANCE_M` of a known take-off
/// point's height: then its vertical velocity is brought to rest instead.
fn thrust_motion(params: &FusionParams, f: &PositionFilter, rpm: &[f64], dt: f64) -> Option<AxisMotion> {
    let model = params.thrust.as_ref()?;
    let vz = f.velocity().z;
    let (a, thrust) = (model.accel(rpm, vz), model.thrust(rpm));
    if !a.is_finite() {
        return None;
    }
    let near_ground = params.takeoff.is_some_and(|t| f.position().z - t.position[2] < GROUND_CLEARANCE_M);
    // About each flight's own scale when the filter estimates it; else the fit's mean scale's
    // error (older fits recorded only the first).
    let sigma =
        if f.models_thrust_scale() { model.residual_sigma_mps2 } else { model.residual_sigma_mps2.max(model.common_scale_residual_mps2) };
    if a < -0.5 * GRAVITY || (near_ground && a < 0.0) {
        return Some(AxisMotion::Accelerating { accel: -vz / dt, sigma, thrust: 0.0 });
    }
    // The filter's transition adds the scale's share, `s · thrust`, itself.
    Some(AxisMotion::Accelerating { accel: a, sigma, thrust })
}

/// Height above the take-off point within which a downward thrust means the ground holds the
/// drone, m.
const GROUND_CLEARANCE_M: f64 = 0.1;

/// How many past estimates a delayed fix is compared against (beyond: the oldest of them).
const DELAY_STEPS: usize = 64;

/// The estimate at `t_us` (< `now.0`), linear between the `recent` estimates and the current
/// one `now`, held at the oldest before them.
fn position_at(recent: &[Estimate], now: (i64, [f64; 3]), t_us: i64) -> [f64; 3] {
    let j = recent.partition_point(|e| e.t_us <= t_us);
    let Some(first) = recent.first() else { return now.1 };
    if j == 0 {
        return first.position;
    }
    let a = (recent[j - 1].t_us, recent[j - 1].position);
    let b = recent.get(j).map_or(now, |e| (e.t_us, e.position));
    let w = (t_us - a.0) as f64 / (b.0 - a.0).max(1) as f64;
    std::array::from_fn(|k| a.1[k] + w * (b.1[k] - a.1[k]))
}

/// Closed-loop calibration of the learned model's process variance on validation flights
/// (each with its truth on the grid and its GPS fixes): runs [`Estimator::Fused`], takes the
/// one-step residual `d_k − d̂_k` of the model's displacement (d̂ fed the filter's own history,
/// as at inference) against the true displacement, sets the variance to its mean square per
/// axis, and repeats `rounds` times (the residuals depend on the variance through the filter's
/// gain). Teacher-forced residuals (truth as history) understate the error the filter meets.
pub fn calibrate_process_variance(
    model: &mut TrajectoryModel,
    flights: &[(FlightInputs, Vec<[f64; 3]>)],
    params: &FusionParams,
    rounds: usize,
) -> Result<[f64; 3], LocalizeError> {
    for _ in 0..rounds {
        let (mut sq, mut n) = ([0.0; 3], 0usize);
        for (flight, truth) in flights {
            let estimates = run(Estimator::Fused(model), flight, params)?;
            let first = flight.grid.n - estimates.len();
            for (k, e) in estimates.iter().enumerate().skip(1) {
                let i = first + k;
                if e.model_displacement[0].is_nan() {
                    continue;
                }
                for a in 0..3 {
                    sq[a] += (truth[i][a] - truth[i - 1][a] - e.model_displacement[a]).powi(2);
                }
                n += 1;
            }
        }
        if n == 0 {
            return Err(LocalizeError::Data("no validation step to calibrate the process noise on".into()));
        }
        model.process_variance = sq.map(|v| (v / n as f64).max(1e-8));
    }
    Ok(model.process_variance)
}
