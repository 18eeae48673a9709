//! `sink.rerun`: the only module that knows Rerun. Saves `logs/<name>.rrd` on the
//! `sensor_time` timeline (seconds of sensor time): per window of `frame_us`, an image of the
//! accumulated events (ON blue, OFF red on black; a pixel takes the colour of its last event)
//! at `camera/events`, as a segmentation image (one byte per pixel, its three classes coloured
//! by an annotation context: a third of an RGB frame to copy, compress and store), and the
//! window's event count at `camera/event_count`. With `truth` connected (a simulator), the
//! ground-truth rotor outlines and blades at the frame's end (the latest sample at or before
//! it) are drawn over the frame at `camera/truth` (green), and each propeller's speed is logged
//! at `truth/propeller_<k>/rpm`. Optional inputs add the Count Every Rotation views: the
//! segmentation (`camera/segments`: each propeller's events, up to `max_segment_points` of
//! them, in its colour, its centre and disc, at most once per frame), estimated speeds
//! (`speed/propeller_<k>/rpm`, beside the truth series) and the estimator's image of warped
//! events next to the unwarped one (`cmax/propeller_<k>/warped` and `/unwarped`, the
//! paper's Fig. 9 picture).
//!
//! Inputs are taken as they arrive ([`FanIn::Arrival`]): everything is logged at its own
//! sensor time, so their interleaving changes only the order of the log, and waiting for the
//! estimates (a batch behind the events) would hold the whole event stream in memory.

use std::collections::{BTreeMap, VecDeque};

use eventpro_graph::events::SensorSize;
use eventpro_graph::{
    BuildContext, FanIn, Message, OpError, OpSpec, Operator, OperatorFactory, Outputs, ParamProblem, Params, PortSpec, PortType,
    PrepareContext, PropellerTruth, Role, Windows, checked, params_schema, prepare,
};
use serde::{Deserialize, Serialize};

pub const SPEC: OpSpec = OpSpec {
    name: "sink.rerun",
    role: Role::Sink,
    doc: "Logs event frames (ON/OFF coloured, one per `frame_us` of sensor time) and per-frame event counts to \
          logs/<name>.rrd, viewable offline with `rerun logs/<name>.rrd` or `eventpro view RUN`.",
    inputs: &[
        PortSpec::new("events", PortType::EventPacket, "events to draw"),
        PortSpec::optional("truth", PortType::PropellerTruth, "ground truth to overlay"),
        PortSpec::optional("segments", PortType::PropellerEvents, "segmentation: events coloured by propeller, centres"),
        PortSpec::optional("estimates", PortType::SpeedEstimate, "speed series"),
        PortSpec::optional("images", PortType::WarpedImage, "warped / unwarped event images"),
    ],
    outputs: &[],
    params_schema: params_schema::<RerunSinkParams>,
    prepare: prepare::<RerunSink>,
};

/// The event frame's classes: no event, last event ON, last event OFF.
const NO_EVENT: u8 = 0;
const ON_CLASS: u8 = 1;
const OFF_CLASS: u8 = 2;
const ON_RGB: [u8; 3] = [64, 160, 255];
const OFF_RGB: [u8; 3] = [255, 80, 48];

#[eventpro_params::params]
#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RerunSinkParams {
    /// File stem of the recording under logs/ (default: the graph's name).
    #[serde(default)]
    pub name: Option<String>,
    /// Sensor time per frame, µs.
    #[param(default = 10_000.0, range = 100.0..=1e7)]
    pub frame_us: f64,
    /// Stop logging frames after this many (the counts keep going), to bound file size.
    #[param(default = 2000)]
    pub max_frames: u32,
    /// Points drawn per propeller's segmentation log, at most (an even subset; 0: all): a
    /// close rotor's window holds ~10^5 events, which look the same as a few thousand and
    /// cost the log most of its CPU (docs/decisions.md).
    #[param(default = 4000)]
    pub max_segment_points: u32,
}

impl Params for RerunSinkParams {
    type Checked = RerunSinkParams;

    fn check(self, _ctx: &PrepareContext) -> Result<Self, Vec<ParamProblem>> {
        let mut problems = Vec::new();
        if let Some(n) = &self.name
            && (n.is_empty() || !n.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-'))
        {
            problems.push(ParamProblem::field("name", format!("`{n}`: expected letters, digits, `_` or `-`")));
        }
        checked(problems, self)
    }
}

pub struct RerunSink {
    rec: rerun::RecordingStream,
    frame_us: i64,
    max_frames: u32,
    max_segment_points: u32,
    frames: u32,
    sensor: Option<SensorSize>,
    image: Vec<u8>,
    frames_clock: Windows,
    count: u64,
    /// Truth samples per propeller not yet behind the frames, in time order.
    truth: BTreeMap<u32, VecDeque<PropellerTruth>>,
    /// Frame start of the last segmentation logged, per propeller.
    segments_logged: BTreeMap<u32, i64>,
}

const PALETTE: [[u8; 3]; 6] = [[255, 200, 40], [40, 220, 255], [255, 90, 200], [120, 255, 80], [255, 140, 40], [160, 120, 255]];

/// Counts to 8-bit grey, scaled by the image's maximum.
fn grey(values: &[f32]) -> Vec<u8> {
    let max = values.iter().copied().fold(0.0f32, f32::max).max(1e-9);
    values.iter().map(|v| (255.0 * v / max).round().clamp(0.0, 255.0) as u8).collect()
}

fn rerun_err(e: impl std::fmt::Display) -> OpError {
    OpError::msg(format!("rerun: {e}"))
}

impl OperatorFactory for RerunSink {
    type Params = RerunSinkParams;

    fn build(p: RerunSinkParams, ctx: &BuildContext) -> Result<Box<dyn Operator>, OpError> {
        let name = p.name.clone().unwrap_or_else(|| ctx.graph_name.clone());
        let dir = ctx.run_dir.join("logs");
        std::fs::create_dir_all(&dir)?;
        let path = dir.join(format!("{name}.rrd"));
        let rec = rerun::RecordingStreamBuilder::new("eventpro")
            .recording_id(format!("{}-{}", ctx.graph_name, ctx.trial))
            .save(&path)
            .map_err(rerun_err)?;
        Ok(Box::new(RerunSink {
            rec,
            frame_us: p.frame_us.round() as i64,
            max_frames: p.max_frames,
            max_segment_points: p.max_segment_points,
            frames: 0,
            sensor: None,
            image: Vec::new(),
            frames_clock: Windows::new(p.frame_us.round() as i64),
            count: 0,
            truth: BTreeMap::new(),
            segments_logged: BTreeMap::new(),
        }))
    }
}

impl RerunSink {
    fn log_window(&mut self, start: i64) -> Result<(), OpError> {
        let Some(sensor) = self.sensor else { return Ok(()) };
        self.rec.set_duration_secs("sensor_time", (start + self.frame_us) as f64 * 1e-6);
        if self.frames < self.max_frames {
            // The frame's buffer goes to the log (no copy) and a zeroed one takes its place.
            let zeroed = vec![NO_EVENT; self.image.len()];
            let frame = std::mem::replace(&mut self.image, zeroed);
            let format = rerun::datatypes::ImageFormat::segmentation([sensor.width, sensor.height], rerun::datatypes::ChannelDatatype::U8);
            let image = rerun::SegmentationImage::new(frame, format).with_opacity(1.0);
            self.rec.log("camera/events", &image).map_err(rerun_err)?;
            self.frames += 1;
        } else {
            self.image.fill(NO_EVENT);
        }
        self.rec.log("camera/event_count", &rerun::Scalars::single(self.count as f64)).map_err(rerun_err)?;
        if !self.truth.is_empty() {
            let frame_end = start + self.frame_us;
            for samples in self.truth.values_mut() {
                // Keep the latest sample at or before the frame's end, and the later ones.
                while samples.len() > 1 && samples[1].t_us <= frame_end {
                    samples.pop_front();
                }
            }
            let strips: Vec<Vec<[f32; 2]>> = self.truth.values().filter_map(|s| s.front()).flat_map(outline).collect();
            let lines = rerun::LineStrips2D::new(strips).with_colors([rerun::Color::from_rgb(80, 255, 120)]);
            self.rec.log("camera/truth", &lines).map_err(rerun_err)?;
        }
        self.count = 0;
        Ok(())
    }
}

/// A rotor's disc outline (ellipse) and one line per blade, in pixels.
fn outline(t: &PropellerTruth) -> Vec<Vec<[f32; 2]>> {
    let at = |angle: f64, r: f64| [(t.cx + r * angle.cos() * t.radius_px) as f32, (t.cy + r * angle.sin() * t.radius_minor_px) as f32];
    let mut strips = vec![(0..=64).map(|i| at(std::f64::consts::TAU * i as f64 / 64.0, 1.0)).collect()];
    for k in 0..t.blades {
        let a = t.phase_rad + std::f64::consts::TAU * k as f64 / t.blades as f64;
        strips.push(vec![at(a, 0.1), at(a, 1.0)]);
    }
    strips
}

impl Operator for RerunSink {
    fn fan_in(&self) -> FanIn {
        FanIn::Arrival
    }

    fn process(&mut self, _port: usize, msg: &Message, _out: &mut Outputs) -> Result<(), OpError> {
        match msg {
            Message::Speed(m) => {
                for e in &m.estimates {
                    self.rec.set_duration_secs("sensor_time", e.t_us as f64 * 1e-6);
                    self.rec.log(format!("speed/propeller_{}/rpm", e.propeller), &rerun::Scalars::single(e.rpm)).map_err(rerun_err)?;
                }
                return Ok(());
            }
            Message::Image(m) => {
                self.rec.set_duration_secs("sensor_time", m.t_us as f64 * 1e-6);
                let side = [m.side as u32, m.side as u32];
                let base = format!("cmax/propeller_{}", m.propeller);
                self.rec.log(format!("{base}/warped"), &rerun::Image::from_l8(grey(&m.warped), side)).map_err(rerun_err)?;
                self.rec.log(format!("{base}/unwarped"), &rerun::Image::from_l8(grey(&m.unwarped), side)).map_err(rerun_err)?;
                return Ok(());
            }
            Message::Propeller(m) => {
                let frame = m.t_end_us.div_euclid(self.frame_us) * self.frame_us;
                if self.segments_logged.get(&m.propeller) == Some(&frame) {
                    return Ok(());
                }
                self.segments_logged.insert(m.propeller, frame);
                self.rec.set_duration_secs("sensor_time", m.t_end_us as f64 * 1e-6);
                let colour = PALETTE[m.propeller as usize % PALETTE.len()];
                let stride = if self.max_segment_points > 0 { m.events.len().div_ceil(self.max_segment_points as usize).max(1) } else { 1 };
                let points: Vec<[f32; 2]> =
                    m.events.x.iter().zip(&m.events.y).step_by(stride).map(|(&x, &y)| [x as f32, y as f32]).collect();
                let base = format!("camera/segments/propeller_{}", m.propeller);
                let pts = rerun::Points2D::new(points)
                    .with_colors([rerun::Color::from_rgb(colour[0], colour[1], colour[2])])
                    .with_radii([0.5f32]);
                self.rec.log(format!("{base}/events"), &pts).map_err(rerun_err)?;
                let disc: Vec<[f32; 2]> = m.disc.outline(64).iter().map(|p| [p[0] as f32, p[1] as f32]).collect();
                self.rec
                    .log(
                        format!("{base}/disc"),
                        &rerun::LineStrips2D::new([disc]).with_colors([rerun::Color::from_rgb(colour[0], colour[1], colour[2])]),
                    )
                    .map_err(rerun_err)?;
                let centre = rerun::Points2D::new([[m.disc.cx as f32, m.disc.cy as f32]])
                    .with_radii([3.0f32])
                    .with_colors([rerun::Color::from_rgb(255, 255, 255)]);
                self.rec.log(format!("{base}/centre"), &centre).map_err(rerun_err)?;
                return Ok(());
            }
            _ => {}
        }
        if let Some(t) = msg.truth() {
            for s in &t.samples {
                self.rec.set_duration_secs("sensor_time", s.t_us as f64 * 1e-6);
                self.rec.log(format!("truth/propeller_{}/rpm", s.propeller), &rerun::Scalars::single(s.rpm)).map_err(rerun_err)?;
                self.truth.entry(s.propeller).or_default().push_back(s.clone());
            }
            return Ok(());
        }
        let Some(m) = msg.events() else { return Ok(()) };
        if self.sensor != Some(m.sensor) {
            self.sensor = Some(m.sensor);
            self.image = vec![NO_EVENT; m.sensor.width as usize * m.sensor.height as usize];
            let classes = rerun::AnnotationContext::new([
                (NO_EVENT as u16, "no event", rerun::Rgba32::from_rgb(0, 0, 0)),
                (ON_CLASS as u16, "ON", rerun::Rgba32::from_rgb(ON_RGB[0], ON_RGB[1], ON_RGB[2])),
                (OFF_CLASS as u16, "OFF", rerun::Rgba32::from_rgb(OFF_RGB[0], OFF_RGB[1], OFF_RGB[2])),
            ]);
            self.rec.log_static("camera/events", &classes).map_err(rerun_err)?;
        }
        let w = m.sensor.width as usize;
        let e = &m.events;
        for (closed, run) in self.frames_clock.segments(&e.t) {
            if let Some(closed) = closed {
                self.log_window(closed)?;
            }
            self.count += run.len() as u64;
            for ((&x, &y), &p) in e.x[run.clone()].iter().zip(&e.y[run.clone()]).zip(&e.p[run]) {
                if let Some(dst) = self.image.get_mut(y as usize * w + x as usize) {
                    *dst = if p != 0 { ON_CLASS } else { OFF_CLASS };
                }
            }
        }
        Ok(())
    }

    fn finish(&mut self, _out: &mut Outputs) -> Result<(), OpError> {
        if let Some(s) = self.frames_clock.finish() {
            self.log_window(s)?;
        }
        self.rec.flush_blocking().map_err(rerun_err)?;
        Ok(())
    }
}
