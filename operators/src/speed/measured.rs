//! `speed.measured`: the "measured speeds" path for studies too large for event simulation
//! (paper section 4 consumes speeds, section 5.2 measures their error). Turns true rotor
//! speeds into what Count Every Rotation would report: resampled at its update rate and
//! perturbed by its relative error.
//!
//! Model (our choice): each estimate is the true speed (linear between truth samples) times
//! `1 + σ n`, `n` standard normal, `σ = rel_error · √(π/2)` so that the mean relative error —
//! the paper's RMAE — equals `rel_error`. Estimates are independent (CMax batches do not
//! share events). `latency_us` is reported on every estimate, not applied as a delay.
//!
//! Defaults come from our own measurement, `experiments/erc/speed_error_by_distance.yaml`
//! (Count Every Rotation on the simulated hexacopter at 3000 RPM, 2 trials per distance, see
//! [`MEASURED_BY_DISTANCE`]); the paper's own figures (0.23-0.31 %, 0.65 % at 60 m) are not
//! used. `rel_error` overrides the table.

use std::collections::BTreeMap;
use std::sync::Arc;

use eventpro_graph::{
    BuildContext, Message, OpError, OpSpec, Operator, OperatorFactory, Outputs, ParamProblem, Params, PortSpec, PortType, PrepareContext,
    Role, SpeedEstimate, SpeedMsg, params_schema, prepare,
};
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};

/// Port indices, in the order of `SPEC`'s lists.
const OUT_ESTIMATES: usize = 0;

pub const SPEC: OpSpec = OpSpec {
    name: "speed.measured",
    role: Role::Transform,
    doc: "Turns true rotor speeds into Count Every Rotation-like estimates: resampled at update_rate_hz, multiplied by \
          1 + N(0, (rel_error·√(π/2))²); rel_error and the rate default to our measured figures at distance_m (10-60 m).",
    inputs: &[PortSpec::new("speeds", PortType::SpeedEstimate, "true speeds (e.g. sim.flight rotor_speeds)")],
    outputs: &[PortSpec::new("estimates", PortType::SpeedEstimate, "perturbed estimates, method `measured`")],
    params_schema: params_schema::<MeasuredParams>,
    prepare: prepare::<Measured>,
};

/// Our measured Count Every Rotation figures by distance: (distance m, RMAE as a fraction,
/// estimates per second per propeller). Measured by `eventpro run
/// experiments/erc/speed_error_by_distance.yaml` at commit 903bde9 (simulated hexacopter,
/// 3000 RPM, 0.6 s clips, 2 trials per distance, method cmax: 168, 84, 48, 36, 35 and 24
/// estimates); the rate is over each propeller's first to last estimate, so it excludes the
/// batcher's warm-up. These are worse than the paper's 0.23-0.31 % beyond 10 m.
pub const MEASURED_BY_DISTANCE: [(f64, f64, f64); 6] =
    [(10.0, 0.00236, 24.2), (20.0, 0.00456, 12.1), (30.0, 0.00507, 8.1), (40.0, 0.00632, 6.3), (50.0, 0.01097, 5.0), (60.0, 0.01162, 4.0)];

/// Our measured median CPU time per CMax estimate in the same runs (600-770 us by distance).
pub const MEASURED_LATENCY_US: f64 = 650.0;

#[eventpro_params::params]
#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct MeasuredParams {
    /// Camera-to-drone distance, m: picks `rel_error` from our measured table
    /// (linear between its points).
    #[param(default = 20.0, range = 10.0..=60.0)]
    pub distance_m: f64,
    /// Mean relative error (fraction), replacing the table's.
    #[serde(default)]
    #[param(range = 0.0..=0.5)]
    pub rel_error: Option<f64>,
    /// Estimates per second per propeller, replacing the table's.
    #[serde(default)]
    #[param(range = 1.0..=10_000.0)]
    pub update_rate_hz: Option<f64>,
    /// Reported on each estimate, µs.
    #[param(default = MEASURED_LATENCY_US, range = 0.0..=1e6)]
    pub latency_us: f64,
}

/// Our measured (RMAE fraction, update rate Hz) at `distance_m`, linear between measured
/// points, clamped at the ends.
pub fn measured_at(distance_m: f64) -> (f64, f64) {
    let t = &MEASURED_BY_DISTANCE;
    let d = distance_m.clamp(t[0].0, t[t.len() - 1].0);
    let i = t.iter().position(|p| p.0 >= d).unwrap_or(t.len() - 1).max(1);
    let ((d0, e0, r0), (d1, e1, r1)) = (t[i - 1], t[i]);
    let f = (d - d0) / (d1 - d0);
    (e0 + (e1 - e0) * f, r0 + (r1 - r0) * f)
}

pub struct Checked {
    rel_error: f64,
    period_us: f64,
    latency_us: f64,
}

impl Params for MeasuredParams {
    type Checked = Checked;

    fn check(self, _ctx: &PrepareContext) -> Result<Checked, Vec<ParamProblem>> {
        let (table_error, table_rate) = measured_at(self.distance_m);
        let rel_error = self.rel_error.unwrap_or(table_error);
        let rate = self.update_rate_hz.unwrap_or(table_rate);
        Ok(Checked { rel_error, period_us: 1e6 / rate, latency_us: self.latency_us })
    }
}

pub struct Measured {
    p: Checked,
    rng: Pcg64Mcg,
    /// Per propeller: the last truth sample and the next update.
    last: BTreeMap<u32, Sampling>,
}

impl OperatorFactory for Measured {
    type Params = MeasuredParams;

    fn build(p: Checked, ctx: &BuildContext) -> Result<Box<dyn Operator>, OpError> {
        Ok(Box::new(Measured { p, rng: Pcg64Mcg::seed_from_u64(ctx.seed), last: BTreeMap::new() }))
    }
}

/// One propeller's last truth sample and when its next measured speed is due (µs,
/// fractional: the period need not be a whole number of µs).
#[derive(Clone, Copy)]
struct Sampling {
    truth_t_us: i64,
    truth_rpm: f64,
    next_us: f64,
}

impl Operator for Measured {
    fn process(&mut self, _port: usize, msg: &Message, out: &mut Outputs) -> Result<(), OpError> {
        let Message::Speed(m) = msg else { return Ok(()) };
        let sigma = self.p.rel_error * std::f64::consts::FRAC_PI_2.sqrt();
        let mut estimates = Vec::new();
        for s in &m.estimates {
            let Some(&Sampling { truth_t_us: t0, truth_rpm: rpm0, next_us: next }) = self.last.get(&s.propeller) else {
                self.last.insert(s.propeller, Sampling { truth_t_us: s.t_us, truth_rpm: s.rpm, next_us: s.t_us as f64 + self.p.period_us });
                continue;
            };
            let mut next = next;
            while next <= s.t_us as f64 && s.t_us > t0 {
                let f = (next - t0 as f64) / (s.t_us - t0) as f64;
                let truth = rpm0 + (s.rpm - rpm0) * f;
                let n: f64 = StandardNormal.sample(&mut self.rng);
                estimates.push(SpeedEstimate {
                    t_us: next.round() as i64,
                    t_start_us: next.round() as i64,
                    rpm: truth * (1.0 + sigma * n),
                    method: "measured".into(),
                    latency_us: self.p.latency_us,
                    compute_us: f64::NAN,
                    ..s.clone()
                });
                next += self.p.period_us;
            }
            self.last.insert(s.propeller, Sampling { truth_t_us: s.t_us, truth_rpm: s.rpm, next_us: next });
        }
        if !estimates.is_empty() {
            estimates.sort_by_key(|e| (e.t_us, e.propeller));
            let t_us = estimates.last().map_or(m.t_us, |e| e.t_us);
            out.emit(OUT_ESTIMATES, Message::Speed(Arc::new(SpeedMsg { estimates, t_us })));
        }
        Ok(())
    }
}
