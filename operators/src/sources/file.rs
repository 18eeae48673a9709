//! `source.file`: streams a recording (Prophesee EVT 2.0/3.0/DAT, AEDAT 4, CSV) in bounded
//! packets. The format is detected from the header unless given; the sensor size comes from
//! the header, else the `sensor` param, else one pre-scan of the file (largest x and y + 1).

use std::path::PathBuf;
use std::sync::Arc;

use eventpro_graph::events::{self, EventPacket, EventReader, Format, SensorSize};
use eventpro_graph::{
    BuildContext, EventMsg, Message, OpError, OpSpec, Operator, OperatorFactory, Outputs, ParamProblem, Params, PortSpec, PortType,
    PrepareContext, Role, checked, params_schema, prepare,
};
use serde::{Deserialize, Serialize};

/// Port indices, in the order of `SPEC`'s lists.
const OUT_EVENTS: usize = 0;

pub const SPEC: OpSpec = OpSpec {
    name: "source.file",
    role: Role::Source,
    doc: "Reads an event recording (EVT 2.0, EVT 3.0, DAT, AEDAT 4, CSV t,x,y,p) and streams it in time order as packets of \
          `packet_events` events, lengthened to span `min_packet_us` up to `max_packet_events`. Truncated or corrupt input stops the run with the file and byte offset.",
    inputs: &[],
    outputs: &[PortSpec::new("events", PortType::EventPacket, "the recording's events")],
    params_schema: params_schema::<FileSourceParams>,
    prepare: prepare::<FileSource>,
};

/// Params of `source.file`.
#[eventpro_params::params]
#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct FileSourceParams {
    /// Recording to read; relative paths are resolved against the graph file's folder.
    pub path: PathBuf,
    /// `auto` (detect from the header) or one of evt2, evt3, dat, aedat4, csv.
    #[param(default = "auto".into())]
    pub format: String,
    /// Sensor `[width, height]`, overriding the header (needed when it has none).
    #[serde(default)]
    pub sensor: Option<[u32; 2]>,
    /// Events per packet, at least (the last read may add a few).
    #[param(default = 8192, range = 1..=10_000_000)]
    pub packet_events: u32,
    /// Sensor time a packet spans, at least, µs, up to `max_packet_events` (0: packets of
    /// `packet_events`). Every packet is a message to each node that reads the events, and a
    /// dense recording's 8,192 events span a few tens of µs: a 0.2 m close-up (280 M events/s)
    /// sent 6,800 packets per 0.2 s. A packet is lengthened in reads of `packet_events`, so
    /// in sparse data its last read may span more.
    #[param(default = 1000.0, range = 0.0..=1e6)]
    pub min_packet_us: f64,
    /// Events per packet, at most (and a decoder's few of overshoot), when `min_packet_us`
    /// lengthens it.
    #[param(default = 131_072, range = 1..=10_000_000)]
    pub max_packet_events: u32,
}

pub struct CheckedFileSource {
    path: PathBuf,
    format: Option<Format>,
    sensor: Option<SensorSize>,
    packets: Packets,
}

/// How events are cut into packets.
#[derive(Clone, Copy, Debug)]
struct Packets {
    /// Events per read (and per packet, at least).
    events: usize,
    /// Sensor time a packet spans, at least, µs.
    min_us: i64,
    /// Events per packet, at most (before a decoder's overshoot).
    max_events: usize,
}

impl Params for FileSourceParams {
    type Checked = CheckedFileSource;

    fn recorded(&self, ctx: &PrepareContext) -> Self {
        let path = ctx.resolve("path", &self.path);
        FileSourceParams { path: path.canonicalize().unwrap_or(path), ..self.clone() }
    }

    fn check(self, ctx: &PrepareContext) -> Result<CheckedFileSource, Vec<ParamProblem>> {
        let mut problems = Vec::new();
        let path = ctx.resolve("path", &self.path);
        if !path.is_file() {
            problems.push(ParamProblem::field(
                "path",
                format!("`{}` is not a readable file (resolved to {})", self.path.display(), path.display()),
            ));
        }
        let format = match self.format.as_str() {
            "auto" => None,
            f => match f.parse::<Format>() {
                Ok(f) => Some(f),
                Err(e) => {
                    problems.push(ParamProblem::field("format", format!("{e}, or auto")));
                    None
                }
            },
        };
        let sensor = match self.sensor {
            Some([w, h]) if (1..=65_536).contains(&w) && (1..=65_536).contains(&h) => Some(SensorSize { width: w, height: h }),
            Some([w, h]) => {
                problems.push(ParamProblem::field("sensor", format!("[{w}, {h}]: expected width and height from 1 to 65536")));
                None
            }
            None => None,
        };
        if self.max_packet_events < self.packet_events {
            problems.push(ParamProblem::field(
                "max_packet_events",
                format!("{}: expected at least packet_events ({})", self.max_packet_events, self.packet_events),
            ));
        }
        checked(
            problems,
            CheckedFileSource {
                path,
                format,
                sensor,
                packets: Packets {
                    events: self.packet_events as usize,
                    min_us: self.min_packet_us.round() as i64,
                    max_events: self.max_packet_events as usize,
                },
            },
        )
    }
}

pub struct FileSource {
    reader: Box<dyn EventReader>,
    sensor: SensorSize,
    packets: Packets,
    last_t: Option<i64>,
    /// Events of the last packet.
    last_len: usize,
}

impl FileSource {
    /// The first event of `events` out of time order or outside the sensor, as the error.
    fn first_problem(&self, events: &EventPacket) -> OpError {
        let path = self.reader.info().path.display();
        let mut last = self.last_t;
        for (i, &t) in events.t.iter().enumerate() {
            if let Some(last) = last.filter(|&last| t < last) {
                return OpError::msg(format!(
                    "{path}: events go back in time ({t} us after {last} us, event {i} of a packet); only time-ordered recordings are supported"
                ));
            }
            last = Some(t);
            if events.x[i] as u32 >= self.sensor.width || events.y[i] as u32 >= self.sensor.height {
                return OpError::msg(format!(
                    "{path}: event at x={}, y={} lies outside the {} sensor; set `sensor: [width, height]`",
                    events.x[i], events.y[i], self.sensor
                ));
            }
        }
        OpError::msg(format!("{path}: a packet was refused but no event in it is out of order or outside the sensor"))
    }
}

impl OperatorFactory for FileSource {
    type Params = FileSourceParams;

    fn build(p: CheckedFileSource, _ctx: &BuildContext) -> Result<Box<dyn Operator>, OpError> {
        let reader = events::open_with(&p.path, p.format)?;
        let sensor = match p.sensor.or(reader.info().sensor) {
            Some(s) => s,
            None => scan_sensor_size(&p.path, p.format)?,
        };
        Ok(Box::new(FileSource { reader, sensor, packets: p.packets, last_t: None, last_len: 0 }))
    }
}

/// Smallest sensor holding every event of the file.
fn scan_sensor_size(path: &std::path::Path, format: Option<Format>) -> Result<SensorSize, OpError> {
    let mut reader = events::open_with(path, format)?;
    let (mut w, mut h) = (1u32, 1u32);
    let mut packet = EventPacket::default();
    loop {
        packet.clear();
        if reader.read_into(&mut packet, 1 << 16)? == 0 {
            break;
        }
        w = w.max(packet.x.iter().copied().max().unwrap_or(0) as u32 + 1);
        h = h.max(packet.y.iter().copied().max().unwrap_or(0) as u32 + 1);
    }
    Ok(SensorSize { width: w, height: h })
}

impl Operator for FileSource {
    fn produce(&mut self, out: &mut Outputs) -> Result<bool, OpError> {
        let Packets { events: per_read, min_us, max_events } = self.packets;
        // Sized for what the last packet held: a dense stream's packets grow to
        // `max_events`, and growing each from `per_read` copied it several times over.
        let mut events = EventPacket::with_capacity(self.last_len.max(per_read) + events::MAX_READ_OVERSHOOT);
        if self.reader.read_into(&mut events, per_read)? == 0 {
            return Ok(false);
        }
        // Each read's events are checked as they come, while they are in cache (a dense
        // stream's whole packet, 1.7 MB, is not), in branch-free passes: the commonest packet
        // has no problem, and the first is looked for only when there is one.
        let mut in_order = events.in_order_on(0, self.sensor, self.last_t.unwrap_or(i64::MIN));
        // Lengthen a packet that spans less than min_packet_us, in reads of packet_events.
        while let (Some(&first), Some(last)) = (events.t.first(), events.last_t()) {
            let (room, before) = (max_events.saturating_sub(events.len()).min(per_read), events.len());
            if last.saturating_sub(first) >= min_us || room == 0 || self.reader.read_into(&mut events, room)? == 0 {
                break;
            }
            in_order &= events.in_order_on(before, self.sensor, last);
        }
        self.last_len = events.len();
        if !in_order {
            return Err(self.first_problem(&events));
        }
        self.last_t = events.last_t().or(self.last_t);
        // Events with the last timestamp may continue in the next packet.
        let t_end_us = events.last_t().unwrap_or_default();
        out.emit(OUT_EVENTS, Message::Events(Arc::new(EventMsg { sensor: self.sensor, events, t_end_us })));
        Ok(true)
    }
}
