//! Messages that travel on edges, and the port types that check them.

use std::sync::Arc;

pub use eventpro_events::PropellerTruth;
use eventpro_events::{EventPacket, SensorSize};

use crate::table::Table;

/// The type of a port; an edge connects ports of equal type.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize)]
pub enum PortType {
    /// [`EventMsg`]: a time-ordered packet of camera events.
    EventPacket,
    /// [`RowsMsg`]: rows for a table sink.
    Rows,
    /// [`TruthMsg`]: ground truth of propellers (simulators).
    PropellerTruth,
    /// [`PropellerEvents`]: one propeller's events with its centre (segmentation output).
    PropellerEvents,
    /// [`EventBatch`]: a batch of one propeller's events ready for a speed estimator.
    EventBatch,
    /// [`SpeedMsg`]: speed estimates.
    SpeedEstimate,
    /// [`WarpedImage`]: an estimator's image of warped events, for viewing.
    WarpedImage,
    /// [`ModelMsg`]: a trained model, serialised, for a sink to save.
    Model,
}

impl PortType {
    pub fn name(self) -> &'static str {
        match self {
            PortType::EventPacket => "EventPacket",
            PortType::Rows => "Rows",
            PortType::PropellerTruth => "PropellerTruth",
            PortType::PropellerEvents => "PropellerEvents",
            PortType::EventBatch => "EventBatch",
            PortType::SpeedEstimate => "SpeedEstimate",
            PortType::WarpedImage => "WarpedImage",
            PortType::Model => "Model",
        }
    }

    /// Whether an input of this type takes messages of type `from`: `Rows` inputs (table
    /// sinks) take every message that converts to a table.
    pub fn accepts(self, from: PortType) -> bool {
        self == from || (self == PortType::Rows && from.is_tabular())
    }

    fn is_tabular(self) -> bool {
        matches!(self, PortType::Rows | PortType::PropellerTruth | PortType::SpeedEstimate)
    }
}

impl std::fmt::Display for PortType {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Events of one sensor. `t_end_us` is a watermark: the stream holds no more events before it.
#[derive(Clone, Debug, PartialEq)]
pub struct EventMsg {
    pub sensor: SensorSize,
    pub events: EventPacket,
    pub t_end_us: i64,
}

/// A chunk of table rows. `t_us` orders chunks of different streams when a node merges them.
#[derive(Clone, Debug, PartialEq)]
pub struct RowsMsg {
    pub table: Table,
    pub t_us: i64,
}

/// Truth samples up to `t_us`.
#[derive(Clone, Debug, PartialEq)]
pub struct TruthMsg {
    pub samples: Vec<PropellerTruth>,
    pub t_us: i64,
}

impl TruthMsg {
    /// Columns: `propeller`, `t_us` (µs), `rpm`, `phase_rad` (rad), `cx`, `cy`, `radius_px`,
    /// `radius_minor_px` (px), `blades`, `direction` (+1/-1).
    pub fn to_table(&self) -> Table {
        use crate::table::ColumnData as C;
        let s = &self.samples;
        Table::new()
            .with("propeller", "", C::U32(s.iter().map(|x| x.propeller).collect()))
            .with("t_us", "us", C::I64(s.iter().map(|x| x.t_us).collect()))
            .with("rpm", "rpm", C::F64(s.iter().map(|x| x.rpm).collect()))
            .with("phase_rad", "rad", C::F64(s.iter().map(|x| x.phase_rad).collect()))
            .with("cx", "px", C::F64(s.iter().map(|x| x.cx).collect()))
            .with("cy", "px", C::F64(s.iter().map(|x| x.cy).collect()))
            .with("radius_px", "px", C::F64(s.iter().map(|x| x.radius_px).collect()))
            .with("radius_minor_px", "px", C::F64(s.iter().map(|x| x.radius_minor_px).collect()))
            .with("blades", "", C::U32(s.iter().map(|x| x.blades).collect()))
            .with("direction", "", C::I8(s.iter().map(|x| x.direction).collect()))
    }
}

/// One propeller's events of a window, with its rotation centre and disc radius (px).
#[derive(Clone, Debug, PartialEq)]
pub struct PropellerEvents {
    pub propeller: u32,
    /// Where the rotor disc is: its centre is the rotation centre.
    pub disc: eventpro_events::Disc,
    /// Whether the segmentation has watched the disc long enough to know its shape (an
    /// oblique view's ellipse); before that `disc` is a circle, and a speed measured in its
    /// frame is biased on oblique views.
    pub shape_settled: bool,
    pub sensor: SensorSize,
    pub events: EventPacket,
    pub t_end_us: i64,
}

/// A batch of one propeller's events (possibly downsampled) for a speed estimator.
#[derive(Clone, Debug)]
pub struct EventBatch {
    pub propeller: u32,
    pub disc: eventpro_events::Disc,
    /// The segmentation's `shape_settled` for the batch's last window.
    pub shape_settled: bool,
    pub events: EventPacket,
    pub t_start_us: i64,
    pub t_end_us: i64,
    /// Events in the batch before downsampling.
    pub events_total: u32,
    /// Bundles the batch holds (adaptive mode), else 1.
    pub bundles: u32,
    /// The batcher's current speed (rad/s, signed), a prior for the estimator.
    pub prior_omega: Option<f64>,
    /// What the batcher's own global scan of this batch nominated (empty when it searched
    /// about a prior): an estimator of the batch may refine these instead of scanning the
    /// whole speed range again.
    pub nominees: Vec<eventpro_events::Nominee>,
    /// Wall-clock time the batch's last event was available, for latency.
    pub ready_at: std::time::Instant,
}

/// A speed estimate of one propeller.
#[derive(Clone, Debug, PartialEq)]
pub struct SpeedEstimate {
    pub propeller: u32,
    /// End of the batch, us.
    pub t_us: i64,
    /// Start of the data the speed describes (the batch's first bundle, an EEPPR read's first
    /// batch, the start of the earlier of Ev-Tach's two slices, the first batch of a CMax
    /// window of turns), us; `t_us` for a speed known at an instant.
    pub t_start_us: i64,
    pub rpm: f64,
    /// +1 when atan2(y - cy, x - cx) grows with time (rows down).
    pub direction: i8,
    pub cx: f64,
    pub cy: f64,
    pub method: String,
    /// Events the estimate was computed on (for a CMax window of turns, its subset).
    pub batch_events: u32,
    pub objective: f64,
    /// Wall-clock from the batch's last event being available to the estimate, us
    /// (includes waiting in queues when the estimator falls behind the stream).
    pub latency_us: f64,
    /// CPU time the estimator spent on this estimate, us (NaN without a thread clock).
    pub compute_us: f64,
}

impl SpeedEstimate {
    /// A speed known without an image (a simulator's truth, an ESC): no centre, batch,
    /// objective or compute time.
    pub fn without_image(propeller: u32, t_us: i64, rpm: f64, method: &str) -> SpeedEstimate {
        SpeedEstimate {
            propeller,
            t_us,
            t_start_us: t_us,
            rpm,
            direction: 0,
            cx: f64::NAN,
            cy: f64::NAN,
            method: method.to_string(),
            batch_events: 0,
            objective: f64::NAN,
            latency_us: 0.0,
            compute_us: 0.0,
        }
    }
}

/// Speed estimates up to `t_us`.
#[derive(Clone, Debug, PartialEq)]
pub struct SpeedMsg {
    pub estimates: Vec<SpeedEstimate>,
    pub t_us: i64,
}

impl SpeedMsg {
    /// The `speed_estimates` columns without truth (see [`estimates_table`]).
    pub fn to_table(&self) -> Table {
        estimates_table(&self.estimates, None)
    }
}

/// Per estimate: the truth speed (RPM) and the relative error, each when known.
pub type TruthColumns = (Vec<Option<f64>>, Vec<Option<f64>>);

/// The `speed_estimates` table: `propeller`, `cx`, `cy` (px), `t_us` (µs, batch end), `rpm`,
/// `direction` (+1/-1, 0 unknown), [`rpm_truth`], `method`, `batch_events`, `latency_us`,
/// `compute_us` (µs), `objective`, [`rel_error`], `t_start_us` (µs, what the speed describes
/// starts); the bracketed columns come with `truth` (per estimate: the truth speed and the
/// relative error, when known).
pub fn estimates_table(s: &[SpeedEstimate], truth: Option<TruthColumns>) -> Table {
    use crate::table::ColumnData as C;
    let (rpm_truth, rel_error) = truth.unzip();
    let mut t = Table::new()
        .with("propeller", "", C::U32(s.iter().map(|x| x.propeller).collect()))
        .with("cx", "px", C::F64(s.iter().map(|x| x.cx).collect()))
        .with("cy", "px", C::F64(s.iter().map(|x| x.cy).collect()))
        .with("t_us", "us", C::I64(s.iter().map(|x| x.t_us).collect()))
        .with("rpm", "rpm", C::F64(s.iter().map(|x| x.rpm).collect()))
        .with("direction", "", C::I8(s.iter().map(|x| x.direction).collect()));
    if let Some(v) = rpm_truth {
        t = t.with("rpm_truth", "rpm", C::OptF64(v));
    }
    t = t
        .with("method", "", C::Str(s.iter().map(|x| x.method.clone()).collect()))
        .with("batch_events", "events", C::U32(s.iter().map(|x| x.batch_events).collect()))
        .with("latency_us", "us", C::F64(s.iter().map(|x| x.latency_us).collect()))
        .with("compute_us", "us", C::F64(s.iter().map(|x| x.compute_us).collect()))
        .with("objective", "", C::F64(s.iter().map(|x| x.objective).collect()));
    if let Some(v) = rel_error {
        t = t.with("rel_error", "", C::OptF64(v));
    }
    t.with("t_start_us", "us", C::I64(s.iter().map(|x| x.t_start_us).collect()))
}

/// The image of a batch's events warped at the estimated speed, next to the same events
/// unwarped (the paper's Fig. 9 picture): `side x side` counts, row-major, covering
/// `[cx - side/2, cx + side/2]` and likewise in y.
#[derive(Clone, Debug, PartialEq)]
pub struct WarpedImage {
    pub propeller: u32,
    pub t_us: i64,
    pub rpm: f64,
    pub cx: f64,
    pub cy: f64,
    pub side: usize,
    pub warped: Vec<f32>,
    pub unwarped: Vec<f32>,
}

/// A trained model as its own serialisation (JSON), which the operator that trained it
/// defines; `format` names it (e.g. `eventpro-commands-model/1`).
#[derive(Clone, Debug, PartialEq)]
pub struct ModelMsg {
    pub format: String,
    pub json: String,
    /// Sensor time of the last data it was trained on.
    pub t_us: i64,
}

/// What an edge carries. Payloads are shared (`Arc`) so fan-out costs no copy.
#[derive(Clone, Debug)]
pub enum Message {
    Events(Arc<EventMsg>),
    Rows(Arc<RowsMsg>),
    Truth(Arc<TruthMsg>),
    Propeller(Arc<PropellerEvents>),
    Batch(Arc<EventBatch>),
    Speed(Arc<SpeedMsg>),
    Image(Arc<WarpedImage>),
    Model(Arc<ModelMsg>),
}

impl Message {
    pub fn port_type(&self) -> PortType {
        match self {
            Message::Events(_) => PortType::EventPacket,
            Message::Rows(_) => PortType::Rows,
            Message::Truth(_) => PortType::PropellerTruth,
            Message::Propeller(_) => PortType::PropellerEvents,
            Message::Batch(_) => PortType::EventBatch,
            Message::Speed(_) => PortType::SpeedEstimate,
            Message::Image(_) => PortType::WarpedImage,
            Message::Model(_) => PortType::Model,
        }
    }

    /// Sensor time this message covers up to; the key of deterministic fan-in.
    pub fn time_key(&self) -> i64 {
        match self {
            Message::Events(m) => m.t_end_us,
            Message::Rows(m) => m.t_us,
            Message::Truth(m) => m.t_us,
            Message::Propeller(m) => m.t_end_us,
            Message::Batch(m) => m.t_end_us,
            Message::Speed(m) => m.t_us,
            Message::Image(m) => m.t_us,
            Message::Model(m) => m.t_us,
        }
    }

    /// Items for metrics: events or rows.
    pub fn items(&self) -> u64 {
        match self {
            Message::Events(m) => m.events.len() as u64,
            Message::Rows(m) => m.table.rows() as u64,
            Message::Truth(m) => m.samples.len() as u64,
            Message::Propeller(m) => m.events.len() as u64,
            Message::Batch(m) => m.events.len() as u64,
            Message::Speed(m) => m.estimates.len() as u64,
            Message::Image(_) | Message::Model(_) => 1,
        }
    }

    pub fn events(&self) -> Option<&Arc<EventMsg>> {
        match self {
            Message::Events(m) => Some(m),
            _ => None,
        }
    }

    pub fn truth(&self) -> Option<&Arc<TruthMsg>> {
        match self {
            Message::Truth(m) => Some(m),
            _ => None,
        }
    }

    /// The message as table rows, when it is tabular.
    pub fn to_table(&self) -> Option<std::borrow::Cow<'_, Table>> {
        match self {
            Message::Rows(m) => Some(std::borrow::Cow::Borrowed(&m.table)),
            Message::Truth(m) => Some(std::borrow::Cow::Owned(m.to_table())),
            Message::Speed(m) => Some(std::borrow::Cow::Owned(m.to_table())),
            Message::Events(_) | Message::Propeller(_) | Message::Batch(_) | Message::Image(_) | Message::Model(_) => None,
        }
    }

    pub fn rows(&self) -> Option<&Arc<RowsMsg>> {
        match self {
            Message::Rows(m) => Some(m),
            _ => None,
        }
    }
}
