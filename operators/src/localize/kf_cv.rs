//! `fuse.kf_const_velocity`: the classical baseline of Fig. 17-18, a Kalman filter over
//! position and velocity with a constant-velocity (white-acceleration) process model on GPS
//! fixes alone: what a GPS track can be smoothed to without propeller information. Same
//! filter, latency handling and step grid as `fuse.ekf`.

use eventpro_graph::{
    BuildContext, Message, OpError, OpSpec, Operator, OperatorFactory, Outputs, ParamProblem, Params, PortSpec, PortType, PrepareContext,
    Role, params_schema, prepare,
};
use eventpro_localize::{Estimator, FusionParams};
use serde::{Deserialize, Serialize};

use super::{Collected, GpsNoise, TrackStart, emit_positions};

/// Port indices, in the order of `SPEC`'s lists.
const IN_GPS: usize = 0;

pub const SPEC: OpSpec = OpSpec {
    name: "fuse.kf_const_velocity",
    role: Role::Transform,
    doc: "Constant-velocity Kalman filter on GPS fixes (the baseline without propeller information); emits positions, \
          source kf_const_velocity unless `source` is set.",
    inputs: &[PortSpec::new("gps", PortType::Rows, "gps rows: t_us (delivered), t_measured_us, x, y, z")],
    outputs: &[PortSpec::new("positions", PortType::Rows, "positions: t_us, source, x, y, z, sigma_x, sigma_y, sigma_z")],
    params_schema: params_schema::<CvParams>,
    prepare: prepare::<Cv>,
};

#[eventpro_params::params]
#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CvParams {
    /// Estimates per second, Hz: the same grid as the trajectory model's.
    #[param(default = 10.0, range = 1.0..=1000.0)]
    pub rate_hz: f64,
    /// White acceleration noise, m/s².
    #[param(default = 2.0, range = 1e-3..=100.0)]
    pub sigma_accel_mps2: f64,
    #[serde(flatten)]
    #[param(nested)]
    pub noise: GpsNoise,
    #[serde(flatten)]
    #[param(nested)]
    pub start: TrackStart,
}

pub struct Checked {
    rate_hz: f64,
    params: FusionParams,
    source: Option<String>,
}

impl Params for CvParams {
    type Checked = Checked;

    fn check(self, _ctx: &PrepareContext) -> Result<Checked, Vec<ParamProblem>> {
        Ok(Checked {
            rate_hz: self.rate_hz,
            params: FusionParams { sigma_accel: self.sigma_accel_mps2, takeoff: self.start.takeoff(), ..self.noise.fusion() },
            source: self.start.source,
        })
    }
}

pub struct Cv {
    p: Checked,
    collected: Collected,
}

impl OperatorFactory for Cv {
    type Params = CvParams;

    fn build(p: Checked, _ctx: &BuildContext) -> Result<Box<dyn Operator>, OpError> {
        Ok(Box::new(Cv { p, collected: Collected::default() }))
    }
}

impl Operator for Cv {
    fn process(&mut self, port: usize, msg: &Message, _out: &mut Outputs) -> Result<(), OpError> {
        match msg {
            Message::Rows(r) if port == IN_GPS => self.collected.gps(&r.table),
            _ => Ok(()),
        }
    }

    fn finish(&mut self, out: &mut Outputs) -> Result<(), OpError> {
        let estimator = Estimator::ConstantVelocity;
        let estimates = self.collected.run(estimator, self.p.rate_hz, None, &self.p.params)?;
        emit_positions(out, 0, super::source_or(&self.p.source, estimator.name()), &estimates);
        Ok(())
    }
}
