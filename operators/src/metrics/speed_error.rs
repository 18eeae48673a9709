//! `metrics.speed_error`: joins speed estimates with ground truth into the `speed_estimates`
//! rows. Each estimate is matched to the truth propeller whose centre is nearest its own
//! (segmentation ids are arbitrary) and compared with the truth speed interpolated at the
//! estimate's time (`truth_at: batch_end`, the default: what a reader of the stream has at
//! that moment, half a batch's lag included) or averaged over the data the estimate
//! describes, `t_start_us`..`t_us` (`truth_at: batch_mean`: the estimator's own error; under
//! a changing speed, a batch's mean is what contrast maximisation measures). Without a
//! `truth` input (real recordings) `rpm_truth` is null. Rows are written at the end of the
//! stream, when all truth is in.
//!
//! Columns: `propeller` (u32), `cx`, `cy` (px), `t_us` (i64, batch end), `rpm` (f64),
//! `direction` (i8), `rpm_truth` (f64, null without truth), `method`, `batch_events` (u32),
//! `latency_us` (f64), `compute_us` (f64, CPU per estimate), `objective` (f64), `rel_error` (f64, |rpm - truth| / truth, null
//! without truth), `t_start_us` (i64). The paper's RMAE (section 5.2.1) is the mean of `rel_error` times 100 %.

use std::collections::BTreeMap;
use std::sync::Arc;

use eventpro_graph::{
    BuildContext, Message, OpError, OpSpec, Operator, OperatorFactory, Outputs, ParamProblem, Params, PortSpec, PortType, PrepareContext,
    Role, RowsMsg, SpeedEstimate, checked, params_schema, prepare,
};
use serde::{Deserialize, Serialize};

/// Port indices, in the order of `SPEC`'s lists.
const OUT_ROWS: usize = 0;

pub const SPEC: OpSpec = OpSpec {
    name: "metrics.speed_error",
    role: Role::Transform,
    doc: "Joins speed estimates with ground truth (optional) into `speed_estimates` rows: propeller, cx, cy, t_us, rpm, \
          direction, rpm_truth, method, batch_events, latency_us, compute_us, objective, rel_error, t_start_us; the truth at \
          each batch's end or its mean over the batch (truth_at).",
    inputs: &[
        PortSpec::new("estimates", PortType::SpeedEstimate, "speed estimates"),
        PortSpec::optional("truth", PortType::PropellerTruth, "ground truth"),
    ],
    outputs: &[PortSpec::new("rows", PortType::Rows, "speed_estimates rows")],
    params_schema: params_schema::<SpeedErrorParams>,
    prepare: prepare::<SpeedError>,
};

/// Which truth an estimate is compared with.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum TruthAt {
    /// The truth at the estimate's time, its batch's end.
    #[default]
    BatchEnd,
    /// The truth's mean over the data the estimate describes (`t_start_us`..`t_us`).
    BatchMean,
}

#[eventpro_params::params]
#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SpeedErrorParams {
    /// `batch_end` (default) or `batch_mean`: see the module doc.
    #[serde(default)]
    pub truth_at: TruthAt,
}

impl Params for SpeedErrorParams {
    type Checked = TruthAt;

    fn check(self, _ctx: &PrepareContext) -> Result<TruthAt, Vec<ParamProblem>> {
        checked(Vec::new(), self.truth_at)
    }
}

pub struct SpeedError {
    truth_at: TruthAt,
    estimates: Vec<SpeedEstimate>,
    /// Per truth propeller: (t_us, rpm, cx, cy), time-ordered.
    truth: BTreeMap<u32, Vec<(i64, f64, f64, f64)>>,
}

impl OperatorFactory for SpeedError {
    type Params = SpeedErrorParams;

    fn build(truth_at: TruthAt, _ctx: &BuildContext) -> Result<Box<dyn Operator>, OpError> {
        Ok(Box::new(SpeedError { truth_at, estimates: Vec::new(), truth: BTreeMap::new() }))
    }
}

/// Truth speed at `t` (linear between samples, held at the ends) and the centre there.
fn truth_at(s: &[(i64, f64, f64, f64)], t: i64) -> Option<(f64, f64, f64)> {
    let i = s.partition_point(|x| x.0 <= t);
    match (i.checked_sub(1).and_then(|j| s.get(j)), s.get(i)) {
        (Some(a), Some(b)) if b.0 > a.0 => {
            let f = (t - a.0) as f64 / (b.0 - a.0) as f64;
            Some((a.1 + f * (b.1 - a.1), a.2, a.3))
        }
        (Some(a), _) => Some((a.1, a.2, a.3)),
        (None, Some(b)) => Some((b.1, b.2, b.3)),
        (None, None) => None,
    }
}

/// The mean over `t0..t1` of the truth speed as [`truth_at`] interpolates it (exact: the
/// trapezoids between the truth's own samples); the truth at `t1` when the span is empty.
/// Samples are `(t_us, rpm, cx, cy)`. Public for its known-answer test.
pub fn mean_truth(s: &[(i64, f64, f64, f64)], t0: i64, t1: i64) -> Option<f64> {
    if t1 <= t0 {
        return truth_at(s, t1).map(|t| t.0);
    }
    let (a, b) = (s.partition_point(|x| x.0 <= t0), s.partition_point(|x| x.0 < t1));
    let inside = s[a..b.max(a)].iter().map(|x| x.0);
    let knots: Vec<i64> = std::iter::once(t0).chain(inside).chain(std::iter::once(t1)).collect();
    let mut area = 0.0;
    for w in knots.windows(2) {
        let (a, b) = (truth_at(s, w[0])?.0, truth_at(s, w[1])?.0);
        area += 0.5 * (a + b) * (w[1] - w[0]) as f64;
    }
    Some(area / (t1 - t0) as f64)
}

impl Operator for SpeedError {
    fn process(&mut self, _port: usize, msg: &Message, _out: &mut Outputs) -> Result<(), OpError> {
        match msg {
            Message::Speed(m) => self.estimates.extend(m.estimates.iter().cloned()),
            Message::Truth(m) => {
                for s in &m.samples {
                    self.truth.entry(s.propeller).or_default().push((s.t_us, s.rpm, s.cx, s.cy));
                }
            }
            _ => {}
        }
        Ok(())
    }

    fn finish(&mut self, out: &mut Outputs) -> Result<(), OpError> {
        let e = std::mem::take(&mut self.estimates);
        let truth: Vec<Option<f64>> = e
            .iter()
            .map(|x| {
                let nearest = self
                    .truth
                    .values()
                    .filter_map(|s| truth_at(s, x.t_us).map(|t| (t, s)))
                    .min_by(|(a, _), (b, _)| (a.1 - x.cx).hypot(a.2 - x.cy).total_cmp(&(b.1 - x.cx).hypot(b.2 - x.cy)));
                nearest.map(|(at_end, s)| match self.truth_at {
                    TruthAt::BatchEnd => at_end.0,
                    TruthAt::BatchMean => mean_truth(s, x.t_start_us.min(x.t_us), x.t_us).unwrap_or(at_end.0),
                })
            })
            .collect();
        let rel: Vec<Option<f64>> = e.iter().zip(&truth).map(|(x, t)| t.filter(|t| *t > 0.0).map(|t| (x.rpm - t).abs() / t)).collect();
        let t_us = e.iter().map(|x| x.t_us).max().unwrap_or(0);
        let table = eventpro_graph::message::estimates_table(&e, Some((truth, rel)));
        out.emit(OUT_ROWS, Message::Rows(Arc::new(RowsMsg { table, t_us })));
        Ok(())
    }
}
