//! `metrics.speed_error`: joins speed estimates with ground truth into the `speed_estimates`
//! rows. Each estimate is matched to the truth propeller whose centre is nearest its own
//! (segmentation ids are arbitrary) and compared with the truth speed interpolated at the
//! estimate's time. Without a `truth` input (real recordings) `rpm_truth` is null. Rows are
//! written at the end of the stream, when all truth is in.
//!
//! Columns: `propeller` (u32), `cx`, `cy` (px), `t_us` (i64, batch end), `rpm` (f64),
//! `direction` (i8), `rpm_truth` (f64, null without truth), `method`, `batch_events` (u32),
//! `latency_us` (f64), `compute_us` (f64, CPU per estimate), `objective` (f64), `rel_error` (f64, |rpm - truth| / truth, null
//! without truth). The paper's RMAE (section 5.2.1) is the mean of `rel_error` times 100 %.

use std::collections::BTreeMap;
use std::sync::Arc;

use eventpro_graph::{
    BuildContext, Message, NoParams, OpError, OpSpec, Operator, OperatorFactory, Outputs, PortSpec, PortType, Role, RowsMsg, SpeedEstimate,
    params_schema, prepare,
};

/// Port indices, in the order of `SPEC`'s lists.
const OUT_ROWS: usize = 0;

pub const SPEC: OpSpec = OpSpec {
    name: "metrics.speed_error",
    role: Role::Transform,
    doc: "Joins speed estimates with ground truth (optional) into `speed_estimates` rows: propeller, cx, cy, t_us, rpm, \
          direction, rpm_truth, method, batch_events, latency_us, compute_us, objective, rel_error.",
    inputs: &[
        PortSpec::new("estimates", PortType::SpeedEstimate, "speed estimates"),
        PortSpec::optional("truth", PortType::PropellerTruth, "ground truth"),
    ],
    outputs: &[PortSpec::new("rows", PortType::Rows, "speed_estimates rows")],
    params_schema: params_schema::<NoParams>,
    prepare: prepare::<SpeedError>,
};

pub struct SpeedError {
    estimates: Vec<SpeedEstimate>,
    /// Per truth propeller: (t_us, rpm, cx, cy), time-ordered.
    truth: BTreeMap<u32, Vec<(i64, f64, f64, f64)>>,
}

impl OperatorFactory for SpeedError {
    type Params = NoParams;

    fn build(_: (), _ctx: &BuildContext) -> Result<Box<dyn Operator>, OpError> {
        Ok(Box::new(SpeedError { estimates: Vec::new(), truth: BTreeMap::new() }))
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
                self.truth
                    .values()
                    .filter_map(|s| truth_at(s, x.t_us))
                    .min_by(|a, b| (a.1 - x.cx).hypot(a.2 - x.cy).total_cmp(&(b.1 - x.cx).hypot(b.2 - x.cy)))
                    .map(|t| t.0)
            })
            .collect();
        let rel: Vec<Option<f64>> = e.iter().zip(&truth).map(|(x, t)| t.filter(|t| *t > 0.0).map(|t| (x.rpm - t).abs() / t)).collect();
        let t_us = e.iter().map(|x| x.t_us).max().unwrap_or(0);
        let table = eventpro_graph::message::estimates_table(&e, Some((truth, rel)));
        out.emit(OUT_ROWS, Message::Rows(Arc::new(RowsMsg { table, t_us })));
        Ok(())
    }
}
