//! Messages that travel on edges, and the port types that check them.

use std::sync::Arc;

use eventpro_events::{EventPacket, SensorSize};

use crate::table::Table;

/// The type of a port; an edge connects ports of equal type.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize)]
pub enum PortType {
    /// [`EventMsg`]: a time-ordered packet of camera events.
    EventPacket,
    /// [`RowsMsg`]: rows for a table sink.
    Rows,
}

impl PortType {
    pub fn name(self) -> &'static str {
        match self {
            PortType::EventPacket => "EventPacket",
            PortType::Rows => "Rows",
        }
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

/// What an edge carries. Payloads are shared (`Arc`) so fan-out costs no copy.
#[derive(Clone, Debug)]
pub enum Message {
    Events(Arc<EventMsg>),
    Rows(Arc<RowsMsg>),
}

impl Message {
    pub fn port_type(&self) -> PortType {
        match self {
            Message::Events(_) => PortType::EventPacket,
            Message::Rows(_) => PortType::Rows,
        }
    }

    /// Sensor time this message covers up to; the key of deterministic fan-in.
    pub fn time_key(&self) -> i64 {
        match self {
            Message::Events(m) => m.t_end_us,
            Message::Rows(m) => m.t_us,
        }
    }

    /// Items for metrics: events or rows.
    pub fn items(&self) -> u64 {
        match self {
            Message::Events(m) => m.events.len() as u64,
            Message::Rows(m) => m.table.rows() as u64,
        }
    }

    pub fn events(&self) -> Option<&Arc<EventMsg>> {
        match self {
            Message::Events(m) => Some(m),
            _ => None,
        }
    }

    pub fn rows(&self) -> Option<&Arc<RowsMsg>> {
        match self {
            Message::Rows(m) => Some(m),
            _ => None,
        }
    }
}
