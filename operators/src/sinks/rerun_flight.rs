//! `sink.rerun_flight`: a flight in 3-D, saved as `logs/<name>.rrd` on the `sensor_time`
//! timeline (seconds). `world/drone` carries the pose (translation + attitude, with body axes
//! and a box the size of the airframe), `world/gps` each delivered fix; at the end the whole
//! true path (`world/trajectory`, green), the reference (`world/reference`, grey) and every
//! fix (`world/gps_all`) are logged once. Rotor speeds go to `rotors/propeller_<k>/rpm`,
//! estimates (e.g. `speed.measured` or Count Every Rotation) to `speed/propeller_<k>/rpm`,
//! altitude to `flight/altitude_m`. The flight's motion label is logged at each change
//! (`flight/motion`, text); with `predictions` connected, each window's true and predicted
//! motion (`commands/true`, `commands/predicted`: class index 0 hover .. 5 descent, beside the
//! rotor series) and the misclassified windows (`commands/errors`, text). Position estimates
//! (`positions`, `positions_b`, `positions_c`: rows of `fuse.ekf`, `fuse.kf_const_velocity`,
//! `predict.lstm`) go to `world/estimates/<source>` (the current point on the timeline, the
//! whole track at the end), their errors (`errors`: `metrics.position_error` rows) to
//! `error/<source>/mean_axis_m`. Works for simulated flights and PX4 logs (`source.ulog`:
//! the reference track is then PX4's own estimate).

use eventpro_graph::{
    BuildContext, ColumnData, Message, OpError, OpSpec, Operator, OperatorFactory, Outputs, ParamProblem, Params, PortSpec, PortType,
    PrepareContext, Role, Table, checked, params_schema, prepare,
};
use serde::{Deserialize, Serialize};

use super::rrd_file::RrdFile;

/// Port indices, in the order of `SPEC`'s lists.
const IN_TRUTH: usize = 0;
const IN_GPS: usize = 1;
const IN_ROTOR_SPEEDS: usize = 2;
const IN_ESTIMATES: usize = 3;
const IN_PREDICTIONS: usize = 4;
const IN_POSITIONS: usize = 5;
const IN_POSITIONS_C: usize = 7;
const IN_ERRORS: usize = 8;

pub const SPEC: OpSpec = OpSpec {
    name: "sink.rerun_flight",
    role: Role::Sink,
    doc: "Logs a flight in 3-D to logs/<name>.rrd: the drone's pose, its path and reference, GPS fixes, rotor speed series.",
    inputs: &[
        PortSpec::new("truth", PortType::Rows, "flight_truth rows (t_us, x, y, z, qw, qx, qy, qz; x_ref.. optional)"),
        PortSpec::optional("gps", PortType::Rows, "gps rows (t_us, x, y, z)"),
        PortSpec::optional("rotor_speeds", PortType::SpeedEstimate, "true or logged rotor speeds"),
        PortSpec::optional("estimates", PortType::SpeedEstimate, "estimated rotor speeds"),
        PortSpec::optional("predictions", PortType::Rows, "command_predictions rows (t_us, motion, predicted) of classify.commands"),
        PortSpec::optional("positions", PortType::Rows, "positions rows (t_us, source, x, y, z) of an estimator"),
        PortSpec::optional("positions_b", PortType::Rows, "positions rows of another estimator"),
        PortSpec::optional("positions_c", PortType::Rows, "positions rows of another estimator"),
        PortSpec::optional("errors", PortType::Rows, "position_errors rows (t_us, source, mean_axis_m) of metrics.position_error"),
    ],
    outputs: &[],
    params_schema: params_schema::<RerunFlightParams>,
    prepare: prepare::<RerunFlight>,
};

#[eventpro_params::params]
#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RerunFlightParams {
    /// File stem of the recording under logs/ (default: `flight`).
    #[param(default = "flight".into())]
    pub name: String,
    /// Sensor time between logged poses, µs.
    #[param(default = 50_000.0, range = 1000.0..=1e7)]
    pub every_us: f64,
    /// Half size of the drone's box, m.
    #[param(default = 0.3, range = 0.01..=5.0)]
    pub half_size_m: f64,
}

impl Params for RerunFlightParams {
    type Checked = RerunFlightParams;

    fn check(self, _ctx: &PrepareContext) -> Result<Self, Vec<ParamProblem>> {
        let mut problems = Vec::new();
        if self.name.is_empty() || !self.name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-') {
            problems.push(ParamProblem::field("name", format!("`{}`: expected letters, digits, `_` or `-`", self.name)));
        }
        checked(problems, self)
    }
}

pub struct RerunFlight {
    rec: rerun::RecordingStream,
    file: RrdFile,
    every_us: i64,
    half: f32,
    next_pose_us: i64,
    path: Vec<[f32; 3]>,
    reference: Vec<[f32; 3]>,
    fixes: Vec<[f32; 3]>,
    motion: String,
    /// Estimated tracks by source, in arrival order of sources.
    estimates: Vec<(String, Vec<[f32; 3]>)>,
}

fn rerun_err(e: impl std::fmt::Display) -> OpError {
    OpError::msg(format!("rerun: {e}"))
}

impl OperatorFactory for RerunFlight {
    type Params = RerunFlightParams;

    fn build(p: RerunFlightParams, ctx: &BuildContext) -> Result<Box<dyn Operator>, OpError> {
        let dir = ctx.run_dir.join("logs");
        std::fs::create_dir_all(&dir)?;
        let file = RrdFile::create(&dir.join(format!("{}.rrd", p.name))).map_err(rerun_err)?;
        let rec = file
            .recording(rerun::RecordingStreamBuilder::new("eventpro").recording_id(format!("{}-{}-flight", ctx.graph_name, ctx.trial)))
            .map_err(rerun_err)?;
        let half = p.half_size_m as f32;
        rec.log_static("world", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP()).map_err(rerun_err)?;
        rec.log_static("world/drone/body", &rerun::Boxes3D::from_half_sizes([[half, half, half * 0.2]])).map_err(rerun_err)?;
        rec.log_static("world/drone/axes", &rerun::TransformAxes3D::new(half * 1.5)).map_err(rerun_err)?;
        Ok(Box::new(RerunFlight {
            rec,
            file,
            every_us: p.every_us.round() as i64,
            half,
            next_pose_us: i64::MIN,
            path: Vec::new(),
            reference: Vec::new(),
            fixes: Vec::new(),
            motion: String::new(),
            estimates: Vec::new(),
        }))
    }
}

impl RerunFlight {
    fn truth(&mut self, t: &Table) -> Result<(), OpError> {
        let ts = t.i64s("t_us")?;
        let (x, y, z) = (t.f64s("x")?, t.f64s("y")?, t.f64s("z")?);
        let q = [t.f64s("qw")?, t.f64s("qx")?, t.f64s("qy")?, t.f64s("qz")?];
        let reference = match (t.f64s("x_ref"), t.f64s("y_ref"), t.f64s("z_ref")) {
            (Ok(a), Ok(b), Ok(c)) => Some((a, b, c)),
            _ => None,
        };
        let motions = match t.column("motion") {
            Some(ColumnData::Str(v)) => Some(v),
            _ => None,
        };
        for i in 0..ts.len() {
            if let Some(m) = motions.and_then(|m| m.get(i))
                && *m != self.motion
            {
                self.motion = m.clone();
                self.rec.set_duration_secs("sensor_time", ts[i] as f64 * 1e-6);
                self.rec.log("flight/motion", &rerun::TextLog::new(m.clone())).map_err(rerun_err)?;
            }
            let p = [x[i] as f32, y[i] as f32, z[i] as f32];
            if !p.iter().all(|v| v.is_finite()) {
                continue;
            }
            self.path.push(p);
            if let Some((a, b, c)) = reference {
                self.reference.push([a[i] as f32, b[i] as f32, c[i] as f32]);
            }
            if ts[i] < self.next_pose_us {
                continue;
            }
            self.next_pose_us = ts[i] + self.every_us;
            self.rec.set_duration_secs("sensor_time", ts[i] as f64 * 1e-6);
            let rotation = rerun::Quaternion::from_xyzw([q[1][i] as f32, q[2][i] as f32, q[3][i] as f32, q[0][i] as f32]);
            self.rec.log("world/drone", &rerun::Transform3D::from_translation_rotation(p, rotation)).map_err(rerun_err)?;
            self.rec.log("flight/altitude_m", &rerun::Scalars::single(z[i])).map_err(rerun_err)?;
        }
        Ok(())
    }

    fn gps(&mut self, t: &Table) -> Result<(), OpError> {
        let ts = t.i64s("t_us")?;
        let (x, y, z) = (t.f64s("x")?, t.f64s("y")?, t.f64s("z")?);
        for i in 0..ts.len() {
            let p = [x[i] as f32, y[i] as f32, z[i] as f32];
            self.fixes.push(p);
            self.rec.set_duration_secs("sensor_time", ts[i] as f64 * 1e-6);
            let point = rerun::Points3D::new([p]).with_radii([self.half * 0.5]).with_colors([rerun::Color::from_rgb(255, 160, 40)]);
            self.rec.log("world/gps", &point).map_err(rerun_err)?;
        }
        Ok(())
    }
}

impl RerunFlight {
    fn predictions(&mut self, t: &Table) -> Result<(), OpError> {
        let ts = t.i64s("t_us")?;
        let (truth, predicted) = (t.strs("motion")?, t.strs("predicted")?);
        let index = |m: &str| eventpro_flight::Motion::NAMES.iter().position(|x| *x == m).map_or(f64::NAN, |i| i as f64);
        for i in 0..ts.len() {
            self.rec.set_duration_secs("sensor_time", ts[i] as f64 * 1e-6);
            self.rec.log("commands/true", &rerun::Scalars::single(index(&truth[i]))).map_err(rerun_err)?;
            self.rec.log("commands/predicted", &rerun::Scalars::single(index(&predicted[i]))).map_err(rerun_err)?;
            if truth[i] != predicted[i] {
                let text = format!("{} taken for {}", truth[i], predicted[i]);
                self.rec.log("commands/errors", &rerun::TextLog::new(text)).map_err(rerun_err)?;
            }
        }
        Ok(())
    }
}

/// Colours of estimated tracks, by order of arrival.
const TRACK_COLOURS: [(u8, u8, u8); 3] = [(80, 160, 255), (255, 80, 200), (240, 240, 80)];

impl RerunFlight {
    fn positions(&mut self, t: &Table) -> Result<(), OpError> {
        let (ts, src) = (t.i64s("t_us")?, t.strs("source")?);
        let (x, y, z) = (t.f64s("x")?, t.f64s("y")?, t.f64s("z")?);
        for i in 0..ts.len() {
            let k = match self.estimates.iter().position(|e| e.0 == src[i]) {
                Some(k) => k,
                None => {
                    self.estimates.push((src[i].clone(), Vec::new()));
                    self.estimates.len() - 1
                }
            };
            let p = [x[i] as f32, y[i] as f32, z[i] as f32];
            self.estimates[k].1.push(p);
            let (r, g, b) = TRACK_COLOURS[k % TRACK_COLOURS.len()];
            self.rec.set_duration_secs("sensor_time", ts[i] as f64 * 1e-6);
            let point = rerun::Points3D::new([p]).with_radii([self.half * 0.4]).with_colors([rerun::Color::from_rgb(r, g, b)]);
            self.rec.log(format!("world/estimates/{}", src[i]), &point).map_err(rerun_err)?;
        }
        Ok(())
    }

    fn errors(&mut self, t: &Table) -> Result<(), OpError> {
        let (ts, src, e) = (t.i64s("t_us")?, t.strs("source")?, t.f64s("mean_axis_m")?);
        for i in 0..ts.len() {
            self.rec.set_duration_secs("sensor_time", ts[i] as f64 * 1e-6);
            self.rec.log(format!("error/{}/mean_axis_m", src[i]), &rerun::Scalars::single(e[i])).map_err(rerun_err)?;
        }
        Ok(())
    }
}

impl Operator for RerunFlight {
    fn process(&mut self, port: usize, msg: &Message, _out: &mut Outputs) -> Result<(), OpError> {
        match (port, msg) {
            (IN_TRUTH, Message::Rows(r)) => self.truth(&r.table),
            (IN_GPS, Message::Rows(r)) => self.gps(&r.table),
            (IN_PREDICTIONS, Message::Rows(r)) => self.predictions(&r.table),
            (IN_POSITIONS..=IN_POSITIONS_C, Message::Rows(r)) => self.positions(&r.table),
            (IN_ERRORS, Message::Rows(r)) => self.errors(&r.table),
            (IN_ROTOR_SPEEDS | IN_ESTIMATES, Message::Speed(m)) => {
                let base = if port == IN_ROTOR_SPEEDS { "rotors" } else { "speed" };
                for e in &m.estimates {
                    self.rec.set_duration_secs("sensor_time", e.t_us as f64 * 1e-6);
                    self.rec.log(format!("{base}/propeller_{}/rpm", e.propeller), &rerun::Scalars::single(e.rpm)).map_err(rerun_err)?;
                }
                Ok(())
            }
            _ => Ok(()),
        }
    }

    fn finish(&mut self, _out: &mut Outputs) -> Result<(), OpError> {
        let green = rerun::Color::from_rgb(80, 255, 120);
        self.rec.log_static("world/trajectory", &rerun::LineStrips3D::new([self.path.clone()]).with_colors([green])).map_err(rerun_err)?;
        if !self.reference.is_empty() {
            let grey = rerun::Color::from_rgb(160, 160, 160);
            self.rec
                .log_static("world/reference", &rerun::LineStrips3D::new([self.reference.clone()]).with_colors([grey]))
                .map_err(rerun_err)?;
        }
        if !self.fixes.is_empty() {
            let pts =
                rerun::Points3D::new(self.fixes.clone()).with_radii([self.half * 0.3]).with_colors([rerun::Color::from_rgb(255, 160, 40)]);
            self.rec.log_static("world/gps_all", &pts).map_err(rerun_err)?;
        }
        for (k, (source, track)) in self.estimates.iter().enumerate() {
            let (r, g, b) = TRACK_COLOURS[k % TRACK_COLOURS.len()];
            let line = rerun::LineStrips3D::new([track.clone()]).with_colors([rerun::Color::from_rgb(r, g, b)]);
            self.rec.log_static(format!("world/estimates/{source}/track"), &line).map_err(rerun_err)?;
        }
        self.file.finish(&self.rec).map_err(rerun_err)
    }
}
