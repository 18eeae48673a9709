//! Every Rotation Counts, localization (paper section 4.2): estimators of a drone's position
//! from its propeller speeds, inferred commands and GPS fixes (kernels in crate
//! `eventpro-localize`), and their error against a reference track.
//!
//! The estimators collect their inputs over the stream and run at its end, causally (each
//! step sees only what had arrived by then): the EKF feeds the trajectory model its own past
//! estimates, a loop the graph's acyclic edges cannot express, so it lives inside one node.

pub mod ekf;
pub mod kf_cv;
pub mod lstm;

use std::collections::BTreeMap;
use std::sync::Arc;

use eventpro_flight::{GpsPreset, Motion};
use eventpro_graph::{ColumnData as C, Message, OpError, Outputs, ParamProblem, PrepareContext, RowsMsg, Table};
use eventpro_localize::{Estimate, Estimator, FlightInputs, FusionParams, GpsBias, GpsFix, Grid, Takeoff, step_means};
use serde::{Deserialize, Serialize};

/// Inputs of the model-based estimators (`fuse.ekf`, `predict.lstm`): port 0 speeds, 1 GPS
/// rows, 2 commands rows (see [`take`]).
/// Indices of [`MODEL_INPUTS`].
const IN_SPEEDS: usize = 0;
const IN_GPS: usize = 1;
const IN_COMMANDS: usize = 2;

pub const MODEL_INPUTS: &[eventpro_graph::PortSpec] = &[
    eventpro_graph::PortSpec::new(
        "speeds",
        eventpro_graph::PortType::SpeedEstimate,
        "per-propeller speeds, in the model's propeller order",
    ),
    eventpro_graph::PortSpec::new("gps", eventpro_graph::PortType::Rows, "gps rows: t_us (delivered), t_measured_us (optional), x, y, z"),
    eventpro_graph::PortSpec::optional(
        "commands",
        eventpro_graph::PortType::Rows,
        "command_predictions rows: t_us, predicted (classify.commands); or motions rows (sim.flight): the plan's commands, an ablation",
    ),
];

/// GPS measurement noise the filters assume.
#[eventpro_params::params]
#[derive(Clone, Debug, Default, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct GpsNoise {
    /// Receiver preset whose total error (bias and white, per axis) is the measurement
    /// variance: `consumer` (default), `rtk` or `consumer_white`; match the `sim.flight`
    /// node's `gps`.
    #[serde(default)]
    pub gps: Option<GpsPreset>,
    /// `ignore` (default) or `model`: see [`GpsBiasUse`].
    #[serde(default)]
    pub gps_bias: GpsBiasUse,
    /// Replaces the preset: horizontal and vertical standard deviation per axis, m (of the
    /// white part when `gps_bias: model`).
    #[serde(default)]
    #[param(range = 1e-4..=100.0)]
    pub gps_sigma_h_m: Option<f64>,
    #[serde(default)]
    #[param(range = 1e-4..=100.0)]
    pub gps_sigma_v_m: Option<f64>,
}

impl GpsNoise {
    /// Filter settings for this noise: [`fusion_for`] the preset, with the given sigmas
    /// replacing its measurement variance.
    pub fn fusion(&self) -> FusionParams {
        let mut f = fusion_for(&self.gps.unwrap_or(GpsPreset::Consumer).model(), self.gps_bias);
        let h = self.gps_sigma_h_m.unwrap_or(f.gps_variance[0].sqrt());
        let v = self.gps_sigma_v_m.unwrap_or(f.gps_variance[2].sqrt());
        f.gps_variance = [h * h, h * h, v * v];
        f
    }
}

/// The defaults of [`FusionParams::new`] for a receiver: its total error per axis as the
/// measurement variance, or with `Model` its white part, the bias a state of the filter
/// (`None` for a receiver without one).
pub fn fusion_for(gps: &eventpro_flight::GpsModel, bias: GpsBiasUse) -> FusionParams {
    let modelled = (bias == GpsBiasUse::Model && gps.bias_sigma().iter().any(|s| *s > 0.0))
        .then_some(GpsBias { sigma_m: gps.bias_sigma(), tau_s: gps.bias_tau_s });
    let variance = if modelled.is_some() { gps.white_variance() } else { gps.variance() };
    FusionParams { gps_bias: modelled, ..FusionParams::new(variance) }
}

/// Zero-velocity updates under the commands that hold the horizontal position (hover, yaw,
/// climb, descent), of standard deviation `sigma_mps` and gated at `gate`
/// ([`eventpro_localize::StillCommands`]).
pub fn hold_position(sigma_mps: f64, gate: f64) -> eventpro_localize::StillCommands {
    eventpro_localize::StillCommands {
        holds_position: Motion::ALL.iter().map(|m| matches!(m, Motion::Hover | Motion::Yaw | Motion::Climb | Motion::Descent)).collect(),
        sigma_mps,
        gate,
    }
}

/// Whether a filter models the receiver's slowly varying bias.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum GpsBiasUse {
    /// A fix's whole error is white noise of the receiver's total variance (the paper's EKF
    /// over position and velocity).
    #[default]
    Ignore,
    /// The bias is a Gauss-Markov state of the filter (the preset's σ and τ), fixes carry only
    /// the white part: our extension, which pays only with a known take-off point
    /// (`takeoff_m`), since without one the first fix's bias is indistinguishable from
    /// the position.
    Model,
}

/// Where an estimator's belief starts, and what its track is called.
#[eventpro_params::params]
#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TrackStart {
    /// The pad the drone takes off from, world [x, y, z] m (the simulator's missions start at
    /// the origin; on a PX4 log, its local frame's origin). The belief starts there, at rest,
    /// when the first fix arrives. Unset: it starts at the first fix. A wrong point costs
    /// metres for tens of seconds (a real PX4 log that starts 12 m up, scored with the origin:
    /// 2.8 m against 0.9 m), so set it only for flights that start on a known pad.
    #[serde(default)]
    pub takeoff_m: Option<[f64; 3]>,
    /// Standard deviation of the take-off point per axis, m.
    #[param(default = eventpro_localize::TAKEOFF_SIGMA_M, range = 1e-3..=100.0)]
    pub takeoff_sigma_m: f64,
    /// The track's `source` name in `positions` tables. Unset: the estimator's own
    /// (ekf_lstm, kf_const_velocity, lstm_only).
    #[serde(default)]
    pub source: Option<String>,
}

impl TrackStart {
    pub fn takeoff(&self) -> Option<Takeoff> {
        self.takeoff_m.map(|position| Takeoff { position, sigma_m: self.takeoff_sigma_m })
    }
}

/// An estimator's track name: `source` when set, else the estimator's own.
pub fn source_or<'a>(source: &'a Option<String>, estimator: &'a str) -> &'a str {
    source.as_deref().unwrap_or(estimator)
}

/// The class index of a motion name in `row` of a `what` table.
fn motion_class(what: &str, row: usize, name: &str) -> Result<usize, OpError> {
    Motion::NAMES
        .iter()
        .position(|n| *n == name)
        .ok_or_else(|| OpError::msg(format!("{what} row {row}: `{name}`: expected one of {}", Motion::NAMES.join(", "))))
}

/// When a speed estimate or a predicted command reaches the estimator.
#[eventpro_params::params]
#[derive(Clone, Debug, Default, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct InputTiming {
    /// Delay from a speed estimate's batch end, or a command window's end, to its use, ms.
    /// Unset: each row's own `latency_us`, which Count Every Rotation on events
    /// measures on the wall clock, so runs may differ in the step an input lands on; set it
    /// for tables that are the same run to run.
    #[serde(default)]
    #[param(range = 0.0..=10_000.0)]
    pub input_delay_ms: Option<f64>,
}

impl InputTiming {
    /// The delay in µs.
    pub fn delay_us(&self) -> Option<i64> {
        let d = self.input_delay_ms?;
        Some((d * 1e3).round() as i64)
    }
}

/// What an estimator node has received: speeds per propeller, GPS fixes, predicted commands.
#[derive(Default)]
pub struct Collected {
    speeds: BTreeMap<u32, Vec<(i64, f64)>>,
    gps: Vec<GpsFix>,
    /// (t_us when the prediction is available, motion index).
    commands: Vec<(i64, usize)>,
    /// Replaces each speed's and prediction's own latency ([`InputTiming`]).
    pub input_delay_us: Option<i64>,
}

/// A `what rows: …` error for a missing or mistyped column.
fn rows_err(what: &str) -> impl Fn(eventpro_graph::ColumnError) -> OpError + '_ {
    move |e| OpError::msg(format!("{what} rows: {e}"))
}

/// `(t_us, [x, y, z])` of rows with columns `t_us, x, y, z` (positions, truth, GPS).
pub fn track(t: &Table, what: &str) -> Result<Vec<(i64, [f64; 3])>, OpError> {
    let err = rows_err(what);
    let (ts, x, y, z) = (t.i64s("t_us").map_err(&err)?, t.f64s("x").map_err(&err)?, t.f64s("y").map_err(&err)?, t.f64s("z").map_err(&err)?);
    Ok((0..t.rows()).map(|i| (ts[i], [x[i], y[i], z[i]])).collect())
}

impl Collected {
    pub fn speeds(&mut self, m: &eventpro_graph::SpeedMsg) {
        for e in &m.estimates {
            if e.rpm.is_finite() {
                // A prediction can use a speed only once it has been estimated.
                let own = if e.latency_us.is_finite() { e.latency_us.round() as i64 } else { 0 };
                let ready = e.t_us + self.input_delay_us.unwrap_or(own);
                self.speeds.entry(e.propeller).or_default().push((ready, e.rpm));
            }
        }
    }

    /// `gps` rows: `t_us` (delivered), `t_measured_us` (optional: no latency), `x, y, z`.
    pub fn gps(&mut self, t: &Table) -> Result<(), OpError> {
        let fixes = track(t, "gps")?;
        let measured = match t.column("t_measured_us") {
            Some(C::I64(v)) => Some(v),
            _ => None,
        };
        for (i, (t_us, p)) in fixes.into_iter().enumerate() {
            if p.iter().all(|v| v.is_finite()) {
                self.gps.push(GpsFix { t_measured_us: measured.map_or(t_us, |m| m[i]), t_delivered_us: t_us, position: p });
            }
        }
        Ok(())
    }

    /// `command_predictions` rows: `t_us` (window end), `predicted`, and `latency_us` when
    /// present (the prediction is usable that much later).
    pub fn commands(&mut self, t: &Table) -> Result<(), OpError> {
        if t.column("t_start_us").is_some() && t.column("motion").is_some() {
            return self.planned_commands(t);
        }
        let err = rows_err("command_predictions");
        let (ts, predicted) = (t.i64s("t_us").map_err(&err)?, t.strs("predicted").map_err(&err)?);
        let latency = match t.column("latency_us") {
            Some(C::F64(v)) => Some(v),
            _ => None,
        };
        for i in 0..t.rows() {
            let c = motion_class("command_predictions", i, &predicted[i])?;
            let delay = self.input_delay_us.unwrap_or_else(|| latency.map_or(0, |l| l[i].round() as i64));
            self.commands.push((ts[i] + delay, c));
        }
        Ok(())
    }

    /// `motions` rows (`segment, t_start_us, t_end_us, motion`): the flight plan's commands,
    /// each known from its segment's start (an ablation: what the estimator does with the
    /// commands a ground station sent, instead of those inferred from the speeds).
    fn planned_commands(&mut self, t: &Table) -> Result<(), OpError> {
        let err = rows_err("motions");
        let (ts, motion) = (t.i64s("t_start_us").map_err(&err)?, t.strs("motion").map_err(&err)?);
        for i in 0..t.rows() {
            self.commands.push((ts[i], motion_class("motions", i, &motion[i])?));
        }
        Ok(())
    }

    /// Runs `estimator` on a grid of `rate_hz` over the span of the speeds and fixes.
    /// `rotors`: the number of propellers the estimator expects (None: any).
    pub fn run(
        &mut self,
        estimator: Estimator,
        rate_hz: f64,
        rotors: Option<usize>,
        params: &FusionParams,
    ) -> Result<Vec<Estimate>, OpError> {
        if self.gps.is_empty() {
            return Err(OpError::msg("no GPS fixes arrived: every estimator starts when the first fix arrives"));
        }
        self.gps.sort_by_key(|f| f.t_delivered_us);
        self.commands.sort_by_key(|c| c.0);
        let mut speeds: Vec<Vec<(i64, f64)>> = std::mem::take(&mut self.speeds).into_values().collect();
        for s in &mut speeds {
            s.sort_by_key(|x| x.0);
        }
        if let Some(n) = rotors
            && speeds.len() != n
        {
            return Err(OpError::msg(format!("speeds of {} propellers arrived; the trajectory model was trained on {n}", speeds.len())));
        }
        let t_start = self.gps[0].t_delivered_us.min(speeds.iter().filter_map(|s| s.first()).map(|x| x.0).min().unwrap_or(i64::MAX));
        let t_end = self
            .gps
            .last()
            .map_or(t_start, |f| f.t_delivered_us)
            .max(speeds.iter().filter_map(|s| s.last()).map(|x| x.0).max().unwrap_or(0));
        let grid = Grid::covering(t_start, t_end, rate_hz);
        let per_rotor: Vec<Vec<f64>> = speeds.iter().map(|s| step_means(s, &grid)).collect();
        let rpm: Vec<Vec<f64>> = (0..grid.n).map(|i| per_rotor.iter().map(|r| r[i]).collect()).collect();
        let command: Vec<Option<usize>> = grid.times().iter().map(|&t| eventpro_localize::held_at(&self.commands, t)).collect();
        let flight = FlightInputs { grid, rpm: &rpm, command: &command, gps: &self.gps };
        eventpro_localize::run(estimator, &flight, params).map_err(|e| OpError::msg(e.to_string()))
    }
}

/// The `positions` table: t_us, source, x, y, z and the estimator's own sigma per axis.
pub fn positions_table(source: &str, estimates: &[Estimate]) -> Table {
    let f = |g: &dyn Fn(&Estimate) -> f64| C::F64(estimates.iter().map(g).collect());
    Table::new()
        .with("t_us", "us", C::I64(estimates.iter().map(|e| e.t_us).collect()))
        .with("source", "", C::Str(vec![source.to_string(); estimates.len()]))
        .with("x", "m", f(&|e| e.position[0]))
        .with("y", "m", f(&|e| e.position[1]))
        .with("z", "m", f(&|e| e.position[2]))
        .with("sigma_x", "m", f(&|e| e.sigma[0]))
        .with("sigma_y", "m", f(&|e| e.sigma[1]))
        .with("sigma_z", "m", f(&|e| e.sigma[2]))
}

pub fn emit_positions(out: &mut Outputs, port: usize, source: &str, estimates: &[Estimate]) {
    let t_us = estimates.last().map_or(0, |e| e.t_us);
    out.emit(port, Message::Rows(Arc::new(RowsMsg { table: positions_table(source, estimates), t_us })));
}

/// A model-based estimator's `model_file` (resolved against the graph file) loaded, and the
/// default fusion settings for its GPS noise.
pub fn load_model(
    model_file: &std::path::Path,
    noise: &GpsNoise,
    timing: &InputTiming,
    start: &TrackStart,
    ctx: &PrepareContext,
    pr: &mut Vec<ParamProblem>,
) -> ekf::Checked {
    let params = FusionParams { takeoff: start.takeoff(), ..noise.fusion() };
    let input_delay_us = timing.delay_us();
    let model = match eventpro_localize::SavedModel::load(&ctx.resolve("model_file", model_file)) {
        Ok((_, m)) => Some(Arc::new(m)),
        Err(e) => {
            pr.push(ParamProblem::field("model_file", e.to_string()));
            None
        }
    };
    ekf::Checked { model, params, input_delay_us, source: start.source.clone(), tuning_warning: None }
}

/// Shared input handling of the estimator nodes ([`MODEL_INPUTS`]).
pub fn take(collected: &mut Collected, port: usize, msg: &Message) -> Result<(), OpError> {
    match msg {
        Message::Speed(m) if port == IN_SPEEDS => {
            collected.speeds(m);
            Ok(())
        }
        Message::Rows(r) if port == IN_GPS => collected.gps(&r.table),
        Message::Rows(r) if port == IN_COMMANDS => collected.commands(&r.table),
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The commands that hold the horizontal position are the ones that do not translate:
    /// hover, yaw, climb and descent; roll and pitch move the drone, and no command is none.
    #[test]
    fn the_position_holds_under_hover_yaw_climb_and_descent_only() {
        let hold = hold_position(0.05, 9.0);
        let held: Vec<&str> = Motion::ALL.iter().filter(|m| hold.holds(Some(**m as usize))).map(|m| m.name()).collect();
        assert_eq!(held, ["hover", "yaw", "climb", "descent"]);
        assert!(!hold.holds(None) && !hold.holds(Some(Motion::ALL.len())));
    }
}
