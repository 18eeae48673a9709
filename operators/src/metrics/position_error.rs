//! `metrics.position_error`: scores up to six position tracks against a reference (paper
//! section 5.4). Every estimate row is compared with the reference interpolated at its time; the
//! paper's metric, "the average positioning error across latitude, longitude, and altitude",
//! is read as `(|e_x| + |e_y| + |e_z|) / 3` (`mean_axis_m`), the Euclidean error beside it.
//! The reference is the simulator's truth or, on a real log, PX4's own estimate. GPS rows
//! can be scored directly: each fix at its delivery time, so its latency counts. A track is
//! named by its rows' `source` column (`gps` for GPS rows, which have none).
//!
//! Outputs: `errors` (t_us, source, ex, ey, ez, mean_axis_m, euclidean_m) and `summary` (a
//! row per track: source, count, mean_axis_m, euclidean_mean_m, p50_m, p90_m, mean_abs_x_m,
//! mean_abs_y_m, mean_abs_z_m), at the end of the stream.

use std::sync::Arc;

use eventpro_graph::{
    BuildContext, ColumnData as C, Message, OpError, OpSpec, Operator, OperatorFactory, Outputs, ParamProblem, Params, PortSpec, PortType,
    PrepareContext, Role, RowsMsg, Table, params_schema, prepare,
};
use eventpro_localize::{Estimate, position_errors, summarise};
use serde::{Deserialize, Serialize};

use crate::localize::track;

/// Port indices, in the order of `SPEC`'s lists.
const OUT_ERRORS: usize = 0;
const OUT_SUMMARY: usize = 1;
const IN_REFERENCE: usize = 0;
/// The track ports after the reference, and a track's name when its rows carry none.
const TRACK_PORTS: [&str; 6] = ["a", "b", "c", "d", "e", "f"];

pub const SPEC: OpSpec = OpSpec {
    name: "metrics.position_error",
    role: Role::Transform,
    doc: "Position error of a track (positions or gps rows) against a reference (flight_truth, or a log's own estimate): \
          per-row errors and a summary with the paper's mean-over-axes error.",
    inputs: &[
        PortSpec::new("reference", PortType::Rows, "rows with t_us, x, y, z (flight_truth)"),
        PortSpec::new("a", PortType::Rows, "a track: rows with t_us, x, y, z [, source] (positions, gps)"),
        PortSpec::optional("b", PortType::Rows, "another track"),
        PortSpec::optional("c", PortType::Rows, "another track"),
        PortSpec::optional("d", PortType::Rows, "another track"),
        PortSpec::optional("e", PortType::Rows, "another track"),
        PortSpec::optional("f", PortType::Rows, "another track"),
    ],
    outputs: &[
        PortSpec::new("errors", PortType::Rows, "position_errors: t_us, source, ex, ey, ez, mean_axis_m, euclidean_m"),
        PortSpec::new(
            "summary",
            PortType::Rows,
            "a row per track: source, count, mean_axis_m, euclidean_mean_m, p50_m, p90_m, mean_abs_{x,y,z}_m",
        ),
    ],
    params_schema: params_schema::<ErrorParams>,
    prepare: prepare::<PositionError>,
};

#[eventpro_params::params]
#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ErrorParams {
    /// Leave out estimates before this flight time, s: e.g. the ground before take-off.
    #[serde(default)]
    #[param(range = 0.0..=1e6)]
    pub skip_s: f64,
}

impl Params for ErrorParams {
    type Checked = ErrorParams;

    fn check(self, _ctx: &PrepareContext) -> Result<ErrorParams, Vec<ParamProblem>> {
        Ok(self)
    }
}

/// Tracks per input port: (source name, estimates).
pub struct PositionError {
    p: ErrorParams,
    tracks: [(Option<String>, Vec<Estimate>); TRACK_PORTS.len()],
    reference: Vec<(i64, [f64; 3])>,
}

impl OperatorFactory for PositionError {
    type Params = ErrorParams;

    fn build(p: ErrorParams, _ctx: &BuildContext) -> Result<Box<dyn Operator>, OpError> {
        Ok(Box::new(PositionError { p, tracks: Default::default(), reference: Vec::new() }))
    }
}

impl Operator for PositionError {
    fn process(&mut self, port: usize, msg: &Message, _out: &mut Outputs) -> Result<(), OpError> {
        let Message::Rows(r) = msg else { return Ok(()) };
        if port == IN_REFERENCE {
            self.reference.extend(track(&r.table, "reference")?);
            return Ok(());
        }
        let (name, estimates) = &mut self.tracks[port - 1];
        if name.is_none() {
            *name = match r.table.column("source") {
                Some(C::Str(s)) => s.first().cloned(),
                _ if r.table.column("t_measured_us").is_some() || r.table.column("fix_type").is_some() => Some("gps".into()),
                _ => Some(TRACK_PORTS[port - 1].into()),
            };
        }
        estimates.extend(track(&r.table, "estimates")?.into_iter().map(|(t_us, position)| Estimate {
            t_us,
            position,
            model_displacement: [f64::NAN; 3],
            sigma: [f64::NAN; 3],
        }));
        Ok(())
    }

    fn finish(&mut self, out: &mut Outputs) -> Result<(), OpError> {
        self.reference.sort_by_key(|r| r.0);
        let start = self.reference.first().map_or(0, |r| r.0) + (self.p.skip_s * 1e6).round() as i64;
        let mut table = Table::new();
        let mut summary = Table::new();
        let mut seen = std::collections::BTreeSet::new();
        for (name, estimates) in &mut self.tracks {
            let Some(source) = name.clone() else { continue };
            if !seen.insert(source.clone()) {
                out.warn(format!("two tracks are named {source}: their summary rows cannot be told apart (set a `source` on one)"));
            }
            estimates.sort_by_key(|e| e.t_us);
            let kept: Vec<Estimate> = estimates.iter().copied().filter(|e| e.t_us >= start).collect();
            let errors = position_errors(&kept, &self.reference);
            if errors.is_empty() {
                out.warn(format!("{source}: no estimate falls inside the reference's time span"));
            }
            let s = summarise(&errors);
            let f = |g: &dyn Fn(&eventpro_localize::PositionError) -> f64| C::F64(errors.iter().map(g).collect());
            let rows = Table::new()
                .with("t_us", "us", C::I64(errors.iter().map(|e| e.t_us).collect()))
                .with("source", "", C::Str(vec![source.clone(); errors.len()]))
                .with("ex", "m", f(&|e| e.error[0]))
                .with("ey", "m", f(&|e| e.error[1]))
                .with("ez", "m", f(&|e| e.error[2]))
                .with("mean_axis_m", "m", f(&|e| e.mean_axis_m))
                .with("euclidean_m", "m", f(&|e| e.euclidean_m));
            let row = Table::new()
                .with("source", "", C::Str(vec![source]))
                .with("count", "", C::U32(vec![s.count as u32]))
                .with("mean_axis_m", "m", C::F64(vec![s.mean_axis_m]))
                .with("euclidean_mean_m", "m", C::F64(vec![s.euclidean_mean_m]))
                .with("p50_m", "m", C::F64(vec![s.mean_axis_p50_m]))
                .with("p90_m", "m", C::F64(vec![s.mean_axis_p90_m]))
                .with("mean_abs_x_m", "m", C::F64(vec![s.axis_mean_abs_m[0]]))
                .with("mean_abs_y_m", "m", C::F64(vec![s.axis_mean_abs_m[1]]))
                .with("mean_abs_z_m", "m", C::F64(vec![s.axis_mean_abs_m[2]]));
            append(&mut table, rows)?;
            append(&mut summary, row)?;
        }
        let t_us = self.reference.last().map_or(0, |r| r.0);
        out.emit(OUT_ERRORS, Message::Rows(Arc::new(RowsMsg { table, t_us })));
        out.emit(OUT_SUMMARY, Message::Rows(Arc::new(RowsMsg { table: summary, t_us })));
        Ok(())
    }
}

fn append(into: &mut Table, rows: Table) -> Result<(), OpError> {
    into.append(&rows).map_err(|e| OpError::msg(e.to_string()))
}
