//! `sim.flight`: the multirotor flight simulator (crate `eventpro-flight`; paper section 4,
//! evaluated in 5.3-5.4) as a graph source. Streams, every 100 ms of flight time, the true
//! rotor speeds (`speed_estimates` shape, method `flight_truth`), the true state
//! (`flight_truth` rows), the GPS fixes delivered (`gps` rows), and once at the start the
//! labelled segments (`motions` rows). Warnings (saturation, a reference it cannot follow, a
//! wind it cannot fight) go into the run's provenance; a diverging simulation fails the node
//! with the time and cause.

use std::sync::Arc;

use eventpro_flight::{FlightChunk, FlightConfig, FlightParams, FlightSim, Plan, TruthRow, rpm};
use eventpro_graph::{
    BuildContext, ColumnData as C, Message, OpError, OpSpec, Operator, OperatorFactory, Outputs, ParamProblem, Params, PortSpec, PortType,
    PrepareContext, Role, RowsMsg, SpeedEstimate, SpeedMsg, Table, params_schema, prepare,
};
use serde::{Deserialize, Serialize};

/// Port indices, in the order of `SPEC`'s lists.
const OUT_ROTOR_SPEEDS: usize = 0;
const OUT_TRUTH: usize = 1;
const OUT_GPS: usize = 2;
const OUT_MOTIONS: usize = 3;

pub const SPEC: OpSpec = OpSpec {
    name: "sim.flight",
    role: Role::Source,
    doc: "Simulates a multirotor flight (paper section 4): 6-DOF rigid body, motor lag, rotor and body drag, SE(3) control, \
          Dryden wind, GPS receiver; the six labelled basic motions (section 4.1) or the vertical / square-spiral missions \
          (section 5.4), airframes delivery_hex (default), quad_10in, crazyflie2. Ports: true rotor speeds, true state, GPS \
          fixes, motion segments.",
    inputs: &[],
    outputs: &[
        PortSpec::new("rotor_speeds", PortType::SpeedEstimate, "true rotor speeds (propeller, t_us, rpm), method flight_truth"),
        PortSpec::new(
            "truth",
            PortType::Rows,
            "flight_truth rows: t_us, position, velocity, attitude, rates, reference, wind, motion, segment",
        ),
        PortSpec::new("gps", PortType::Rows, "gps rows: t_us (delivered), t_measured_us, x, y, z"),
        PortSpec::new(
            "motions",
            PortType::Rows,
            "motions rows: segment, t_start_us, t_end_us, motion, speed_class, speed, unit, steady_start_us, steady_end_us",
        ),
    ],
    params_schema: params_schema::<FlightSourceParams>,
    prepare: prepare::<FlightSource>,
};

/// The flight's parameters (see `eventpro ops sim.flight`).
#[eventpro_params::params]
#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(transparent)]
pub struct FlightSourceParams(pub FlightParams);

impl Params for FlightSourceParams {
    type Checked = FlightConfig;

    fn check(self, _ctx: &PrepareContext) -> Result<FlightConfig, Vec<ParamProblem>> {
        self.0.check().map_err(|problems| problems.into_iter().map(|p| ParamProblem::field(&p.field, p.message)).collect())
    }
}

/// Flight time simulated per `produce`.
const CHUNK_US: i64 = 100_000;

pub struct FlightSource {
    sim: FlightSim,
    motions_sent: bool,
}

impl OperatorFactory for FlightSource {
    type Params = FlightSourceParams;

    fn build(config: FlightConfig, ctx: &BuildContext) -> Result<Box<dyn Operator>, OpError> {
        Ok(Box::new(FlightSource { sim: FlightSim::new(config.clone(), config.params.seed.unwrap_or(ctx.seed)), motions_sent: false }))
    }
}

impl Operator for FlightSource {
    fn produce(&mut self, out: &mut Outputs) -> Result<bool, OpError> {
        if !self.motions_sent {
            self.motions_sent = true;
            out.emit(OUT_MOTIONS, Message::Rows(Arc::new(RowsMsg { table: motions_table(&self.sim.plan), t_us: 0 })));
        }
        let mut chunk = FlightChunk::default();
        let until = self.sim.t_us() + CHUNK_US - 1;
        self.sim.advance(until, &mut chunk).map_err(|e| OpError::msg(e.to_string()))?;
        let t_us = chunk.truth.last().map_or(until, |r| r.t_us);
        if !chunk.truth.is_empty() {
            let estimates = rotor_estimates(&chunk.truth, self.sim.vehicle().rotor_count());
            out.emit(OUT_ROTOR_SPEEDS, Message::Speed(Arc::new(SpeedMsg { estimates, t_us })));
            out.emit(OUT_TRUTH, Message::Rows(Arc::new(RowsMsg { table: truth_table(&chunk.truth, &self.sim.plan), t_us })));
        }
        if !chunk.gps.is_empty() {
            out.emit(OUT_GPS, Message::Rows(Arc::new(RowsMsg { table: gps_table(&chunk.gps), t_us })));
        }
        Ok(!self.sim.done())
    }

    fn finish(&mut self, out: &mut Outputs) -> Result<(), OpError> {
        for w in &self.sim.warnings {
            out.warn(w.clone());
        }
        Ok(())
    }
}

/// One estimate per rotor per truth row; image-only fields are unknown (NaN, 0).
pub fn rotor_estimates(rows: &[TruthRow], rotors: usize) -> Vec<SpeedEstimate> {
    let mut v = Vec::with_capacity(rows.len() * rotors);
    for r in rows {
        for (k, &w) in r.state.rotor[..rotors].iter().enumerate() {
            v.push(SpeedEstimate::without_image(k as u32, r.t_us, rpm(w), "flight_truth"));
        }
    }
    v
}

fn f64s(rows: &[TruthRow], f: impl Fn(&TruthRow) -> f64) -> C {
    C::F64(rows.iter().map(f).collect())
}

/// The `flight_truth` table: world ENU metres, body FLU rates, attitude body → world.
pub fn truth_table(rows: &[TruthRow], plan: &Plan) -> Table {
    let motion = |r: &TruthRow| plan.segments[r.segment as usize].motion.name().to_string();
    Table::new()
        .with("t_us", "us", C::I64(rows.iter().map(|r| r.t_us).collect()))
        .with("x", "m", f64s(rows, |r| r.state.p.x))
        .with("y", "m", f64s(rows, |r| r.state.p.y))
        .with("z", "m", f64s(rows, |r| r.state.p.z))
        .with("vx", "m/s", f64s(rows, |r| r.state.v.x))
        .with("vy", "m/s", f64s(rows, |r| r.state.v.y))
        .with("vz", "m/s", f64s(rows, |r| r.state.v.z))
        .with("qw", "", f64s(rows, |r| r.state.q.w))
        .with("qx", "", f64s(rows, |r| r.state.q.i))
        .with("qy", "", f64s(rows, |r| r.state.q.j))
        .with("qz", "", f64s(rows, |r| r.state.q.k))
        .with("wx", "rad/s", f64s(rows, |r| r.state.w.x))
        .with("wy", "rad/s", f64s(rows, |r| r.state.w.y))
        .with("wz", "rad/s", f64s(rows, |r| r.state.w.z))
        .with("x_ref", "m", f64s(rows, |r| r.setpoint.p.x))
        .with("y_ref", "m", f64s(rows, |r| r.setpoint.p.y))
        .with("z_ref", "m", f64s(rows, |r| r.setpoint.p.z))
        .with("yaw_ref", "rad", f64s(rows, |r| r.setpoint.yaw))
        .with("wind_x", "m/s", f64s(rows, |r| r.wind.x))
        .with("wind_y", "m/s", f64s(rows, |r| r.wind.y))
        .with("wind_z", "m/s", f64s(rows, |r| r.wind.z))
        .with("motion", "", C::Str(rows.iter().map(motion).collect()))
        .with("segment", "", C::U32(rows.iter().map(|r| r.segment).collect()))
}

/// The `gps` table: `t_us` when the fix is delivered, `t_measured_us` when it was measured.
pub fn gps_table(fixes: &[eventpro_flight::Fix]) -> Table {
    Table::new()
        .with("t_us", "us", C::I64(fixes.iter().map(|f| (f.t_delivered_s * 1e6).round() as i64).collect()))
        .with("t_measured_us", "us", C::I64(fixes.iter().map(|f| (f.t_measured_s * 1e6).round() as i64).collect()))
        .with("x", "m", C::F64(fixes.iter().map(|f| f.position.x).collect()))
        .with("y", "m", C::F64(fixes.iter().map(|f| f.position.y).collect()))
        .with("z", "m", C::F64(fixes.iter().map(|f| f.position.z).collect()))
}

/// The `motions` table: one row per labelled segment.
pub fn motions_table(plan: &Plan) -> Table {
    let s = &plan.segments;
    let us = |t: f64| (t * 1e6).round() as i64;
    Table::new()
        .with("segment", "", C::U32(s.iter().map(|x| x.id).collect()))
        .with("t_start_us", "us", C::I64(s.iter().map(|x| us(x.t_start_s)).collect()))
        .with("t_end_us", "us", C::I64(s.iter().map(|x| us(x.t_end_s)).collect()))
        .with("motion", "", C::Str(s.iter().map(|x| x.motion.name().to_string()).collect()))
        .with("speed_class", "", C::Str(s.iter().map(|x| x.speed_class.map_or("", |c| c.name()).to_string()).collect()))
        .with("speed", "", C::F64(s.iter().map(|x| x.speed).collect()))
        .with("unit", "", C::Str(s.iter().map(|x| x.motion.unit().to_string()).collect()))
        .with("steady_start_us", "us", C::I64(s.iter().map(|x| us(x.steady_start_s)).collect()))
        .with("steady_end_us", "us", C::I64(s.iter().map(|x| us(x.steady_end_s)).collect()))
}
