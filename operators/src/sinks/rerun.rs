//! `sink.rerun`: the only module that knows Rerun. Saves `logs/<name>.rrd` on the
//! `sensor_time` timeline (seconds of sensor time): per window of `frame_us`, an image of the
//! events of its last `exposure_us` (ON blue, OFF red on black; a pixel takes the colour of its
//! last event) at `camera/events`, as an indexed PNG of two bits per pixel
//! ([`super::event_frame`]), and the window's event count (all of its events) at
//! `camera/event_count`. With `truth` connected (a simulator), the ground-truth rotor outlines
//! and blades at the frame's end (the latest sample at or before it) are drawn over the frame
//! at `camera/truth` (green), and each propeller's speed is logged at
//! `truth/propeller_<k>/rpm`. Optional inputs add the Count Every Rotation views: the
//! segmentation (`camera/segments/events`, `/discs`, `/centres`: each propeller's events, up
//! to `max_segment_points` of them, in its colour (class `propeller k`), its disc and centre,
//! once per frame), estimated speeds
//! (`speed/propeller_<k>/rpm`, beside the truth series) and the estimator's image of warped
//! events next to the unwarped one (`cmax/propeller_<k>/warped` and `/unwarped`, the
//! paper's Fig. 9 picture).
//!
//! The defaults keep the log at about 5 % of a run's CPU (issue 17; docs/decisions.md has the
//! measurements): 25 frames per second of sensor time, a 2.5 ms exposure (drawing is the cost
//! per event), 500 points per segmentation, time series sent as columns, and Rerun's chunks
//! batched for a file rather than for a live viewer.
//!
//! Inputs are taken as they arrive ([`FanIn::Arrival`]): everything is logged at its own
//! sensor time, so their interleaving changes only the order of the log, and waiting for the
//! estimates (a batch behind the events) would hold the whole event stream in memory.

use std::collections::{BTreeMap, VecDeque};
use std::sync::Arc;

use eventpro_graph::cpu_time::Helpers;
use eventpro_graph::events::SensorSize;
use eventpro_graph::{
    BuildContext, EventMsg, FanIn, Message, OpError, OpSpec, Operator, OperatorFactory, Outputs, ParamProblem, Params, PortSpec, PortType,
    PrepareContext, PropellerEvents, PropellerTruth, Role, Windows, checked, params_schema, prepare,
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

use super::event_frame::EventFrame;
use super::rrd_file::RrdFile;

#[eventpro_params::params]
#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RerunSinkParams {
    /// File stem of the recording under logs/ (default: the graph's name).
    #[serde(default)]
    pub name: Option<String>,
    /// Sensor time per frame, µs: the rate of the event frames, segmentations and event
    /// counts on the timeline. Each frame costs the log a PNG and a segmentation per
    /// propeller: at 50 frames a second a hexacopter's log took 7.7 % of a run's CPU, at 25
    /// (with 500 segmentation points) 5.9 % (docs/decisions.md).
    #[param(default = 40_000.0, range = 100.0..=1e7)]
    pub frame_us: f64,
    /// Sensor time of the events a frame draws, ending at the frame's end, µs (at most the
    /// frame; 0: the whole frame). Drawing is the sink's cost per event, and a 2.5 ms
    /// exposure shows a rotor's blades where a whole 40 ms frame shows a disc (at 4,000 RPM
    /// a blade sweeps 60° in 2.5 ms).
    #[param(default = 2_500.0, range = 0.0..=1e7)]
    pub exposure_us: f64,
    /// Stop logging frames after this many (the counts keep going), to bound file size.
    #[param(default = 2000)]
    pub max_frames: u32,
    /// Points drawn per propeller's segmentation log, at most (an even subset; 0: all): a
    /// close rotor's window holds ~10^5 events, which look the same as a few hundred and
    /// cost the log most of its CPU (docs/decisions.md).
    #[param(default = 500)]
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
    file: RrdFile,
    rerun_threads: Helpers,
    frame_us: i64,
    /// Events drawn per frame: the last `exposure_us` of it.
    exposure_us: i64,
    max_frames: u32,
    max_segment_points: u32,
    frames: u32,
    sensor: Option<SensorSize>,
    /// The frame being drawn (`None` until the sensor's size is known).
    frame: Option<EventFrame>,
    /// The open window's runs of events that end within `exposure_us` of its latest event.
    tail: VecDeque<(Arc<EventMsg>, std::ops::Range<usize>)>,
    frames_clock: Windows,
    count: u64,
    /// Truth samples per propeller not yet behind the frames, in time order.
    truth: BTreeMap<u32, VecDeque<PropellerTruth>>,
    /// The segmentation of the frame being gathered: logged when a later frame's arrives.
    segments: Option<SegmentFrame>,
    /// Propellers the segmentation's annotation context names.
    segment_classes_logged: std::collections::BTreeSet<u32>,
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
        // A file has no viewer waiting on it: chunks of up to 2 s or 8 MiB instead of Rerun's
        // 200 ms / 2 MiB, which made a chunk per entity every 200 ms and a file write each
        // (the `RERUN_FLUSH_*` variables still override it).
        let batching = rerun::log::ChunkBatcherConfig {
            flush_tick: std::time::Duration::from_secs(2),
            flush_num_bytes: 8 << 20,
            ..rerun::log::ChunkBatcherConfig::DEFAULT
        };
        let batching = batching.apply_env().map_err(rerun_err)?;
        let file = RrdFile::create(&path).map_err(rerun_err)?;
        // Rerun batches and encodes on threads of its own: their CPU is the log's too.
        let (rec, rerun_threads) = Helpers::spawned_by(|| {
            file.recording(
                rerun::RecordingStreamBuilder::new("eventpro")
                    .recording_id(format!("{}-{}", ctx.graph_name, ctx.trial))
                    .batcher_config(batching),
            )
        });
        let rec = rec.map_err(rerun_err)?;
        let frame_us = p.frame_us.round() as i64;
        Ok(Box::new(RerunSink {
            rec,
            file,
            rerun_threads,
            frame_us,
            exposure_us: if p.exposure_us > 0.0 { (p.exposure_us.round() as i64).min(frame_us) } else { frame_us },
            max_frames: p.max_frames,
            max_segment_points: p.max_segment_points,
            frames: 0,
            sensor: None,
            frame: None,
            tail: VecDeque::new(),
            frames_clock: Windows::new(frame_us),
            count: 0,
            truth: BTreeMap::new(),
            segments: None,
            segment_classes_logged: Default::default(),
        }))
    }
}

impl RerunSink {
    /// Logs the window starting at `start`. A window whose events stop before its exposure
    /// begins (the stream's last, a gap) would show none: it draws the exposure before its
    /// last event instead.
    fn close_window(&mut self, start: i64) -> Result<(), OpError> {
        let exposure_start = start.saturating_add(self.frame_us).saturating_sub(self.exposure_us);
        let tail = std::mem::take(&mut self.tail);
        let last_t = tail.back().map(|(m, r)| m.events.t[r.end - 1]);
        if let (Some(last_t), Some(frame)) = (last_t, &mut self.frame)
            && last_t < exposure_start
            && self.frames < self.max_frames
        {
            let from_t = last_t.saturating_sub(self.exposure_us);
            for (m, run) in &tail {
                draw_since(frame, &m.events, run.clone(), from_t);
            }
        }
        self.log_window(start)
    }

    fn log_segments(&mut self) -> Result<(), OpError> {
        let Some(f) = self.segments.take() else { return Ok(()) };
        self.rec.set_duration_secs("sensor_time", f.t_us as f64 * 1e-6);
        let classes: Vec<u16> = f.propellers.iter().map(|&p| segment_class(p)).collect();
        let fresh: Vec<u32> = f.propellers.iter().copied().filter(|p| !self.segment_classes_logged.contains(p)).collect();
        if !fresh.is_empty() {
            self.segment_classes_logged.extend(fresh);
            let labels: Vec<(u32, String)> = self.segment_classes_logged.iter().map(|&p| (p, format!("propeller {p}"))).collect();
            let context = rerun::AnnotationContext::new(labels.iter().map(|(p, label)| {
                let c = PALETTE[*p as usize % PALETTE.len()];
                (segment_class(*p), label.as_str(), rerun::Rgba32::from_rgb(c[0], c[1], c[2]))
            }));
            self.rec.log_static("camera/segments", &context).map_err(rerun_err)?;
        }
        let events = rerun::Points2D::new(f.points).with_class_ids(f.point_classes).with_radii([0.5f32]);
        self.rec.log("camera/segments/events", &events).map_err(rerun_err)?;
        self.rec.log("camera/segments/discs", &rerun::LineStrips2D::new(f.discs).with_class_ids(classes)).map_err(rerun_err)?;
        let centres = rerun::Points2D::new(f.centres).with_radii([3.0f32]).with_colors([rerun::Color::from_rgb(255, 255, 255)]);
        self.rec.log("camera/segments/centres", &centres).map_err(rerun_err)?;
        Ok(())
    }

    fn log_window(&mut self, start: i64) -> Result<(), OpError> {
        self.rec.set_duration_secs("sensor_time", start.saturating_add(self.frame_us) as f64 * 1e-6);
        if let Some(frame) = &mut self.frame
            && self.frames < self.max_frames
        {
            let png = frame.encode_png_and_clear().map_err(rerun_err)?;
            let image = rerun::EncodedImage::new(png).with_media_type(rerun::MediaType::png()).with_opacity(1.0);
            self.rec.log("camera/events", &image).map_err(rerun_err)?;
            self.frames += 1;
        }
        self.rec.log("camera/event_count", &rerun::Scalars::single(self.count as f64)).map_err(rerun_err)?;
        if !self.truth.is_empty() {
            let frame_end = start.saturating_add(self.frame_us);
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

/// One frame's segmentation, every propeller's first of the frame: logged as three entities
/// for all propellers (their events, discs and centres; colours by class id, one class per
/// propeller), not three per propeller: each call costs Rerun a row to batch and encode. On
/// a hexacopter the segmentation was a third of the sink's CPU; one call per entity instead
/// of six took about 0.6 % of the run's CPU off (docs/decisions.md).
#[derive(Default)]
struct SegmentFrame {
    frame: i64,
    t_us: i64,
    propellers: Vec<u32>,
    points: Vec<[f32; 2]>,
    point_classes: Vec<u16>,
    discs: Vec<Vec<[f32; 2]>>,
    centres: Vec<[f32; 2]>,
}

impl SegmentFrame {
    fn add(&mut self, m: &PropellerEvents, max_points: usize) {
        if self.propellers.contains(&m.propeller) {
            return;
        }
        self.propellers.push(m.propeller);
        self.t_us = self.t_us.max(m.t_end_us);
        let stride = if max_points > 0 { m.events.len().div_ceil(max_points).max(1) } else { 1 };
        self.points.extend(m.events.x.iter().zip(&m.events.y).step_by(stride).map(|(&x, &y)| [x as f32, y as f32]));
        self.point_classes.resize(self.points.len(), segment_class(m.propeller));
        self.discs.push(m.disc.outline(64).iter().map(|p| [p[0] as f32, p[1] as f32]).collect());
        self.centres.push([m.disc.cx as f32, m.disc.cy as f32]);
    }
}

/// Draws the events of `run` from sensor time `from_t` on.
fn draw_since(frame: &mut EventFrame, e: &eventpro_graph::events::EventPacket, run: std::ops::Range<usize>, from_t: i64) {
    let from = run.start + e.t[run.clone()].partition_point(|&t| t < from_t);
    frame.draw(&e.x[from..run.end], &e.y[from..run.end], &e.p[from..run.end]);
}

/// A propeller's class in the segmentation's annotation context (0 is no propeller).
fn segment_class(propeller: u32) -> u16 {
    (propeller.min(u32::from(u16::MAX) - 1) + 1) as u16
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
                if self.segments.as_ref().is_some_and(|s| s.frame != frame) {
                    self.log_segments()?;
                }
                let pending = self.segments.get_or_insert_with(|| SegmentFrame { frame, t_us: i64::MIN, ..SegmentFrame::default() });
                pending.add(m, self.max_segment_points as usize);
                return Ok(());
            }
            _ => {}
        }
        if let Some(t) = msg.truth() {
            // One chunk per propeller and message: a truth table holds thousands of samples,
            // and a log call per sample cost the sink a tenth of its CPU.
            let mut series: BTreeMap<u32, (Vec<f64>, Vec<f64>)> = BTreeMap::new();
            for s in &t.samples {
                let (times, rpms) = series.entry(s.propeller).or_default();
                times.push(s.t_us as f64 * 1e-6);
                rpms.push(s.rpm);
                self.truth.entry(s.propeller).or_default().push_back(s.clone());
            }
            for (propeller, (times, rpms)) in series {
                let time = rerun::TimeColumn::new_duration_secs("sensor_time", times);
                let rpm = rerun::Scalars::new(rpms).columns_of_unit_batches().map_err(rerun_err)?;
                self.rec.send_columns(format!("truth/propeller_{propeller}/rpm"), [time], rpm).map_err(rerun_err)?;
            }
            return Ok(());
        }
        let Some(m) = msg.events() else { return Ok(()) };
        if self.sensor != Some(m.sensor) {
            self.sensor = Some(m.sensor);
            self.frame = EventFrame::new(m.sensor.width, m.sensor.height);
        }
        let e = &m.events;
        for (closed, run) in self.frames_clock.segments(&e.t) {
            if let Some(closed) = closed {
                self.close_window(closed)?;
            }
            self.count += run.len() as u64;
            if self.frames >= self.max_frames {
                continue;
            }
            let frame_end = e.t[run.start].div_euclid(self.frame_us).saturating_add(1).saturating_mul(self.frame_us);
            if let Some(frame) = &mut self.frame {
                draw_since(frame, e, run.clone(), frame_end.saturating_sub(self.exposure_us));
            }
            // The window's latest runs, in case its events stop before its exposure begins
            // (runs come in time order: the stale ones are at the front).
            let keep_from = e.t[run.end - 1].saturating_sub(self.exposure_us);
            while self.tail.front().is_some_and(|(m, r)| m.events.t[r.end - 1] < keep_from) {
                self.tail.pop_front();
            }
            self.tail.push_back((m.clone(), run));
        }
        Ok(())
    }

    fn finish(&mut self, _out: &mut Outputs) -> Result<(), OpError> {
        if let Some(s) = self.frames_clock.finish() {
            self.close_window(s)?;
        }
        self.log_segments()?;
        self.file.finish(&self.rec).map_err(rerun_err)
    }

    fn helper_cpu(&self) -> Option<std::time::Duration> {
        self.rerun_threads.cpu_time()
    }
}
