//! Event packets (struct of arrays), propeller ground truth, and streaming readers/writers for
//! event-camera files.
//!
//! Readers never panic on bad input and never stop silently: a truncated or corrupt file gives
//! a [`ReadError`] naming the file and the byte offset where decoding failed.
//!
//! Supported: Prophesee EVT 2.0, EVT 3.0 (incl. vectorised words), DAT (Event2D), iniVation
//! AEDAT 4 (uncompressed, LZ4 and zstd event packets), and CSV/TXT `t,x,y,p`.

mod aedat4;
mod csv;
mod dat;
mod disc;
mod error;
mod evt2;
mod evt3;
mod evt3_writer;
mod format;
pub mod hostile;
mod nominee;
mod packet;
mod raw_header;
mod reader;
mod simd;
mod truth;

pub use crate::csv::CsvWriter;
pub use disc::Disc;
pub use error::{ReadError, ReadErrorKind};
pub use evt3_writer::Evt3Writer;
pub use format::Format;
pub use nominee::Nominee;
pub use packet::{EventPacket, SensorSize};
pub use reader::{EventReader, MAX_READ_OVERSHOOT, StreamInfo, open, open_with, read_all};
pub use truth::PropellerTruth;

#[cfg(test)]
mod manifest_tests;
