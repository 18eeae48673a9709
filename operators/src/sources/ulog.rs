//! `source.ulog`: a real PX4 flight log (crate `eventpro-flightlog`) as the same streams as
//! `sim.flight`, so a real flight and a simulated one go through the same graph.
//!
//! - `rotor_speeds`: `esc_status` RPM (method `esc_rpm`); where no RPM is logged, the
//!   normalised `actuator_motors` commands 0-1 in the `rpm` column, flagged by method
//!   `motor_command` and a provenance warning. Propeller ids are PX4's motor order.
//! - `truth`: `vehicle_local_position` turned from NED into ENU, with `vehicle_attitude`
//!   (nearest sample) turned from FRD→NED into FLU→ENU. It is PX4's own estimate (IMU + GPS +
//!   baro), not ground truth. Samples that jump faster than 100 m/s from the previous one are
//!   dropped as corrupt and counted in a warning. `motion` is empty, `segment` 0.
//! - `gps`: `vehicle_gps_position` projected (equirectangular) to ENU metres about the local
//!   position's reference; when that reference is more than 5 km from the first fix (logs
//!   with scrubbed positions) about the first fix instead, with a warning.
//!
//! - `motions`: labels derived from that track and attitude by `eventpro_erc::labels` (yaw
//!   above 15 deg/s, else climb/descent above 0.3 m/s, else pitch/roll above 1 m/s by the
//!   larger body component, else hover; yaw rate over ±150 ms of attitude), also written
//!   into `truth`'s `motion` and `segment` columns.
//!
//! Corrupt records are reported as warnings and skipped; times are the log's (µs since boot).

use std::path::PathBuf;
use std::sync::Arc;

use eventpro_erc::{MotionThresholds, TrackSample};
use eventpro_flightlog::{AttitudeSample, FlightLog, GpsSample, LocalSample};
use eventpro_graph::{
    BuildContext, ColumnData as C, Message, OpError, OpSpec, Operator, OperatorFactory, Outputs, ParamProblem, Params, PortSpec, PortType,
    PrepareContext, Role, RowsMsg, SpeedEstimate, SpeedMsg, Table, params_schema, prepare,
};
use nalgebra::{Quaternion, UnitQuaternion};
use serde::{Deserialize, Serialize};

/// Port indices, in the order of `SPEC`'s lists.
const OUT_ROTOR_SPEEDS: usize = 0;
const OUT_MOTIONS: usize = 3;

pub const SPEC: OpSpec = OpSpec {
    name: "source.ulog",
    role: Role::Source,
    doc: "Reads a PX4 ULog flight log into sim.flight's streams: rotor speeds (esc_status RPM, else normalised actuator_motors \
          commands, flagged), PX4's position estimate and attitude in ENU/FLU as flight_truth rows, GPS fixes in local ENU \
          metres. Corrupt records are reported (provenance warnings) and skipped.",
    inputs: &[],
    outputs: &[
        PortSpec::new("rotor_speeds", PortType::SpeedEstimate, "rotor speeds (method esc_rpm) or motor commands (method motor_command)"),
        PortSpec::new("truth", PortType::Rows, "flight_truth rows from PX4's estimate: t_us, x, y, z, vx, vy, vz, qw, qx, qy, qz"),
        PortSpec::new("gps", PortType::Rows, "gps rows: t_us, x, y, z (ENU m), eph, epv, fix_type"),
        PortSpec::new("motions", PortType::Rows, "motions derived from the track: segment, t_start_us, t_end_us, motion"),
    ],
    params_schema: params_schema::<UlogParams>,
    prepare: prepare::<UlogSource>,
};

#[eventpro_params::params]
#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct UlogParams {
    /// The `.ulg` file (relative to the graph file).
    pub path: PathBuf,
}

impl Params for UlogParams {
    type Checked = PathBuf;

    fn check(self, ctx: &PrepareContext) -> Result<PathBuf, Vec<ParamProblem>> {
        let path = ctx.resolve("path", &self.path);
        if path.is_file() { Ok(path) } else { Err(vec![ParamProblem::field("path", format!("{}: no such file", path.display()))]) }
    }

    fn recorded(&self, ctx: &PrepareContext) -> Self {
        UlogParams { path: ctx.resolve("path", &self.path) }
    }
}

/// Log time emitted per `produce`.
const CHUNK_US: u64 = 1_000_000;
/// Faster than this between two position samples is a corrupt sample, m/s.
const MAX_SPEED_MPS: f64 = 100.0;
/// A local reference farther than this from the first fix is not trusted, m.
const MAX_ORIGIN_OFFSET_M: f64 = 5000.0;
const EARTH_RADIUS_M: f64 = 6_371_000.0;

pub struct UlogSource {
    speeds: Vec<SpeedEstimate>,
    truth: Table,
    truth_t: Vec<i64>,
    gps: Table,
    gps_t: Vec<i64>,
    motions: Option<Table>,
    warnings: Vec<String>,
    next_us: i64,
    end_us: i64,
    cursors: [usize; 3],
}

impl OperatorFactory for UlogSource {
    type Params = UlogParams;

    fn build(path: PathBuf, _ctx: &BuildContext) -> Result<Box<dyn Operator>, OpError> {
        let log = FlightLog::read(&path).map_err(|e| OpError::msg(e.to_string()))?;
        let mut warnings: Vec<String> =
            log.corruptions.iter().map(|c| format!("{}: corrupt record skipped at {c}", path.display())).collect();
        let speeds = rotor_speeds(&log, &mut warnings).ok_or_else(|| {
            OpError::msg(format!("{}: no esc_status RPM and no actuator_motors commands: nothing to give as rotor speeds", path.display()))
        })?;
        let (truth, truth_t, motions) = truth_rows(&log.local, &log.attitude, &mut warnings);
        let (gps, gps_t) = gps_rows(&log.gps, log.local.first(), &mut warnings);
        let all = speeds.iter().map(|s| s.t_us).chain(truth_t.iter().copied()).chain(gps_t.iter().copied());
        let (start, end) = all.fold((i64::MAX, i64::MIN), |(a, b), t| (a.min(t), b.max(t)));
        Ok(Box::new(UlogSource {
            speeds,
            truth,
            truth_t,
            gps,
            gps_t,
            motions: Some(motions),
            warnings,
            next_us: start,
            end_us: end,
            cursors: [0; 3],
        }))
    }
}

fn rotor_speeds(log: &FlightLog, warnings: &mut Vec<String>) -> Option<Vec<SpeedEstimate>> {
    let estimate =
        |propeller: usize, t_us: u64, rpm: f64, method: &str| SpeedEstimate::without_image(propeller as u32, t_us as i64, rpm, method);
    if !log.esc.is_empty() {
        return Some(log.esc.iter().flat_map(|s| s.rpm.iter().enumerate().map(|(k, &r)| estimate(k, s.t_us, r, "esc_rpm"))).collect());
    }
    if log.motors.is_empty() {
        return None;
    }
    warnings
        .push("no esc_status RPM in this log: rotor_speeds holds normalised actuator_motors commands (0-1), method motor_command".into());
    Some(log.motors.iter().flat_map(|s| s.command.iter().enumerate().map(|(k, &c)| estimate(k, s.t_us, c, "motor_command"))).collect())
}

/// FRD→NED attitude as FLU→ENU.
fn enu_flu(q: &[f64; 4]) -> UnitQuaternion<f64> {
    let h = std::f64::consts::FRAC_1_SQRT_2;
    let enu_from_ned = UnitQuaternion::new_unchecked(Quaternion::new(0.0, h, h, 0.0));
    let frd_from_flu = UnitQuaternion::new_unchecked(Quaternion::new(0.0, 1.0, 0.0, 0.0));
    let ned_from_frd = UnitQuaternion::new_normalize(Quaternion::new(q[0], q[1], q[2], q[3]));
    enu_from_ned * ned_from_frd * frd_from_flu
}

fn truth_rows(local: &[LocalSample], attitude: &[AttitudeSample], warnings: &mut Vec<String>) -> (Table, Vec<i64>, Table) {
    let mut kept: Vec<&LocalSample> = Vec::with_capacity(local.len());
    let mut dropped = 0;
    for s in local {
        let finite = s.ned.iter().all(|v| v.is_finite());
        let plausible = kept.last().is_none_or(|p| {
            let dt = (s.t_us.saturating_sub(p.t_us)) as f64 * 1e-6;
            let d = (0..3).map(|k| (s.ned[k] - p.ned[k]).powi(2)).sum::<f64>().sqrt();
            d <= MAX_SPEED_MPS * dt.max(1e-3)
        });
        if finite && plausible {
            kept.push(s);
        } else {
            dropped += 1;
        }
    }
    if dropped > 0 {
        warnings.push(format!("{dropped} vehicle_local_position samples dropped: non-finite or jumping faster than {MAX_SPEED_MPS} m/s"));
    }
    let q: Vec<UnitQuaternion<f64>> = kept
        .iter()
        .map(|s| {
            let i = attitude.partition_point(|a| a.t_us < s.t_us);
            let nearest = [i.checked_sub(1), (i < attitude.len()).then_some(i)]
                .into_iter()
                .flatten()
                .min_by_key(|&j| attitude[j].t_us.abs_diff(s.t_us));
            nearest.map_or_else(UnitQuaternion::identity, |j| enu_flu(&attitude[j].q))
        })
        .collect();
    let t: Vec<i64> = kept.iter().map(|s| s.t_us as i64).collect();
    let yaw = |q: &UnitQuaternion<f64>| q.euler_angles().2;
    let att_t: Vec<i64> = attitude.iter().map(|a| a.t_us as i64).collect();
    let att_yaw: Vec<f64> = attitude.iter().map(|a| yaw(&enu_flu(&a.q))).collect();
    let track: Vec<TrackSample> = kept
        .iter()
        .zip(&q)
        .map(|(s, q)| {
            let (ve, vn) = (s.ned_velocity[1], s.ned_velocity[0]);
            let psi = yaw(q);
            TrackSample {
                t_us: s.t_us as i64,
                up: -s.ned_velocity[2],
                forward: psi.cos() * ve + psi.sin() * vn,
                left: -psi.sin() * ve + psi.cos() * vn,
                yaw_rate_dps: yaw_rate_dps(&att_t, &att_yaw, s.t_us as i64),
            }
        })
        .collect();
    let segments = eventpro_erc::labels::segments(&track, &MotionThresholds::default());
    let names = crate::erc::commands::motion_names();
    // Segments tile the track in time order: each sample lies in the first one ending after
    // it (the last sample at the last one's end).
    let segment_of = |i: usize| {
        let j = segments.partition_point(|s| s.t_end_us <= t[i]);
        segments.get(j).filter(|s| s.t_start_us <= t[i]).or_else(|| segments.last().filter(|s| i + 1 == t.len() && s.t_end_us == t[i]))
    };
    let (motion, segment): (Vec<String>, Vec<u32>) =
        (0..kept.len()).map(|i| segment_of(i).map_or((String::new(), 0), |s| (names[s.class].to_string(), s.id))).unzip();
    let motions = Table::new()
        .with("segment", "", C::U32(segments.iter().map(|s| s.id).collect()))
        .with("t_start_us", "us", C::I64(segments.iter().map(|s| s.t_start_us).collect()))
        .with("t_end_us", "us", C::I64(segments.iter().map(|s| s.t_end_us).collect()))
        .with("motion", "", C::Str(segments.iter().map(|s| names[s.class].to_string()).collect()));
    let f = |g: &dyn Fn(usize) -> f64| C::F64((0..kept.len()).map(g).collect());
    let table = Table::new()
        .with("t_us", "us", C::I64(t.clone()))
        .with("x", "m", f(&|i| kept[i].ned[1]))
        .with("y", "m", f(&|i| kept[i].ned[0]))
        .with("z", "m", f(&|i| -kept[i].ned[2]))
        .with("vx", "m/s", f(&|i| kept[i].ned_velocity[1]))
        .with("vy", "m/s", f(&|i| kept[i].ned_velocity[0]))
        .with("vz", "m/s", f(&|i| -kept[i].ned_velocity[2]))
        .with("qw", "", f(&|i| q[i].w))
        .with("qx", "", f(&|i| q[i].i))
        .with("qy", "", f(&|i| q[i].j))
        .with("qz", "", f(&|i| q[i].k))
        .with("motion", "", C::Str(motion))
        .with("segment", "", C::U32(segment));
    (table, t, motions)
}

/// Yaw rate (deg/s) at `t` from yaw samples over ±150 ms, unwrapped.
fn yaw_rate_dps(t: &[i64], yaw: &[f64], at: i64) -> f64 {
    if t.is_empty() {
        return 0.0;
    }
    let i = t.partition_point(|&x| x < at - 150_000).min(t.len() - 1);
    let j = t.partition_point(|&x| x <= at + 150_000).saturating_sub(1).max(i);
    if t[j] <= t[i] {
        return 0.0;
    }
    let d = (yaw[j] - yaw[i] + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
    (d / ((t[j] - t[i]) as f64 * 1e-6)).to_degrees()
}

fn gps_rows(gps: &[GpsSample], local: Option<&LocalSample>, warnings: &mut Vec<String>) -> (Table, Vec<i64>) {
    let project = |lat0: f64, lon0: f64, alt0: f64, g: &GpsSample| {
        let x = (g.lon_deg - lon0).to_radians() * EARTH_RADIUS_M * lat0.to_radians().cos();
        let y = (g.lat_deg - lat0).to_radians() * EARTH_RADIUS_M;
        (x, y, g.alt_m - alt0)
    };
    let origin = match (gps.first(), local) {
        (Some(first), Some(l)) if l.ref_lat_deg.is_finite() && l.ref_lon_deg.is_finite() && l.ref_alt_m.is_finite() => {
            let (x, y, _) = project(l.ref_lat_deg, l.ref_lon_deg, l.ref_alt_m, first);
            let offset = x.hypot(y);
            if offset > MAX_ORIGIN_OFFSET_M {
                warnings.push(format!(
                    "the local position's reference is {:.0} km from the first GPS fix (a scrubbed log?): GPS is projected about the first fix instead",
                    offset / 1e3
                ));
                Some((first.lat_deg, first.lon_deg, first.alt_m))
            } else {
                Some((l.ref_lat_deg, l.ref_lon_deg, l.ref_alt_m))
            }
        }
        (Some(first), _) => Some((first.lat_deg, first.lon_deg, first.alt_m)),
        (None, _) => None,
    };
    let (lat0, lon0, alt0) = origin.unwrap_or((0.0, 0.0, 0.0));
    let xyz: Vec<(f64, f64, f64)> = gps.iter().map(|g| project(lat0, lon0, alt0, g)).collect();
    let t: Vec<i64> = gps.iter().map(|g| g.t_us as i64).collect();
    let table = Table::new()
        .with("t_us", "us", C::I64(t.clone()))
        .with("x", "m", C::F64(xyz.iter().map(|p| p.0).collect()))
        .with("y", "m", C::F64(xyz.iter().map(|p| p.1).collect()))
        .with("z", "m", C::F64(xyz.iter().map(|p| p.2).collect()))
        .with("eph", "m", C::F64(gps.iter().map(|g| g.eph_m).collect()))
        .with("epv", "m", C::F64(gps.iter().map(|g| g.epv_m).collect()))
        .with("fix_type", "", C::U32(gps.iter().map(|g| u32::from(g.fix_type)).collect()));
    (table, t)
}

impl Operator for UlogSource {
    fn produce(&mut self, out: &mut Outputs) -> Result<bool, OpError> {
        if let Some(table) = self.motions.take() {
            out.emit(OUT_MOTIONS, Message::Rows(Arc::new(RowsMsg { table, t_us: self.next_us })));
        }
        if self.next_us > self.end_us {
            return Ok(false);
        }
        let until = self.next_us.saturating_add(CHUNK_US as i64);
        let s0 = self.cursors[0];
        let s1 = s0 + self.speeds[s0..].partition_point(|s| s.t_us < until);
        if s1 > s0 {
            out.emit(
                OUT_ROTOR_SPEEDS,
                Message::Speed(Arc::new(SpeedMsg { estimates: self.speeds[s0..s1].to_vec(), t_us: self.speeds[s1 - 1].t_us })),
            );
        }
        for (port, (table, times)) in [(1usize, (&self.truth, &self.truth_t)), (2, (&self.gps, &self.gps_t))] {
            let a = self.cursors[port];
            let b = a + times[a..].partition_point(|&t| t < until);
            if b > a {
                out.emit(port, Message::Rows(Arc::new(RowsMsg { table: table.slice(a..b), t_us: times[b - 1] })));
            }
            self.cursors[port] = b;
        }
        self.cursors[0] = s1;
        self.next_us = until;
        Ok(self.next_us <= self.end_us)
    }

    fn finish(&mut self, out: &mut Outputs) -> Result<(), OpError> {
        for w in self.warnings.drain(..) {
            out.warn(w);
        }
        Ok(())
    }
}
