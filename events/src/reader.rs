use std::fs::File;
use std::io::Read;
use std::path::{Path, PathBuf};

use crate::error::{ReadError, ReadErrorKind};
use crate::format::Format;
use crate::packet::{EventPacket, SensorSize};
use crate::raw_header::PercentHeader;

/// What a reader knows about its stream before decoding events.
#[derive(Clone, Debug)]
pub struct StreamInfo {
    pub path: PathBuf,
    pub format: Format,
    /// From the header; `None` when the file does not say.
    pub sensor: Option<SensorSize>,
    /// Header key/value lines, for `eventpro inspect`.
    pub header: Vec<(String, String)>,
}

/// A streaming decoder: hands out events in time order, in bounded packets.
pub trait EventReader: Send {
    fn info(&self) -> &StreamInfo;

    /// Appends about `max_events` events (at most `max_events + MAX_READ_OVERSHOOT`: a
    /// vectorised EVT3 word is never split) to `out`. Returns the number appended; 0 means end
    /// of file.
    fn read_into(&mut self, out: &mut EventPacket, max_events: usize) -> Result<usize, ReadError>;
}

/// How many events past `max_events` one `read_into` may append. A packet allocated with
/// `max_events + MAX_READ_OVERSHOOT` capacity is never reallocated by the reader.
pub const MAX_READ_OVERSHOOT: usize = 11;

/// Opens `path`, detecting the format from its first bytes (and, for CSV, its extension).
pub fn open(path: &Path) -> Result<Box<dyn EventReader>, ReadError> {
    open_with(path, None)
}

/// Opens `path` as `format`, or detects it when `None`.
pub fn open_with(path: &Path, format: Option<Format>) -> Result<Box<dyn EventReader>, ReadError> {
    let io_err = |e| ReadError::new(path, 0, ReadErrorKind::Io(e));
    let mut file = File::open(path).map_err(io_err)?;
    let mut head = vec![0u8; 64 * 1024];
    let n = read_full(&mut file, &mut head).map_err(io_err)?;
    head.truncate(n);
    let format = match format {
        Some(f) => f,
        None => detect(path, &head)?,
    };
    match format {
        Format::Evt2 | Format::Evt3 | Format::Dat => {
            let header = PercentHeader::parse(&head);
            let info = StreamInfo { path: path.to_path_buf(), format, sensor: header.sensor_size(), header: header.lines.clone() };
            match format {
                Format::Evt2 => Ok(Box::new(crate::evt2::Evt2Reader::new(info, file, head, header.len))),
                Format::Evt3 => Ok(Box::new(crate::evt3::Evt3Reader::new(info, file, head, header.len))),
                _ => Ok(Box::new(crate::dat::DatReader::new(info, file, head, header.len)?)),
            }
        }
        Format::Aedat4 => Ok(Box::new(crate::aedat4::Aedat4Reader::new(path, file, head)?)),
        Format::Csv => Ok(Box::new(crate::csv::CsvReader::new(path, file, head)?)),
    }
}

/// Decodes a whole file into one packet (tests, small files, `inspect`).
pub fn read_all(reader: &mut dyn EventReader) -> Result<EventPacket, ReadError> {
    let mut all = EventPacket::default();
    while reader.read_into(&mut all, 1 << 16)? > 0 {}
    Ok(all)
}

fn detect(path: &Path, head: &[u8]) -> Result<Format, ReadError> {
    if head.starts_with(b"#!AER-DAT4") {
        return Ok(Format::Aedat4);
    }
    if head.starts_with(b"#!AER-DAT") {
        let version = String::from_utf8_lossy(&head[..head.len().min(16)]).into_owned();
        return Err(ReadError::new(
            path,
            0,
            ReadErrorKind::Unsupported(format!("`{}`: only AEDAT 4 is supported", version.lines().next().unwrap_or(""))),
        ));
    }
    let header = PercentHeader::parse(head);
    if let Some(v) = header.evt_version() {
        return Ok(if v == 2 { Format::Evt2 } else { Format::Evt3 });
    }
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    if ext == "dat" || header.lines.iter().any(|(k, v)| k == "data" && v.contains("Event")) {
        return Ok(Format::Dat);
    }
    if ext == "csv" || ext == "txt" {
        return Ok(Format::Csv);
    }
    Err(ReadError::new(
        path,
        0,
        ReadErrorKind::UnknownFormat(
            "no `% evt 2.0`/`% evt 3.0` header, no `#!AER-DAT4` magic and no .dat/.csv/.txt extension; \
             pass the format explicitly (evt2, evt3, dat, aedat4, csv)"
                .into(),
        ),
    ))
}

pub(crate) fn read_full(file: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match file.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

/// A file read in chunks of whole `word`-byte words, tracking the file offset.
pub(crate) struct WordFile {
    pub path: PathBuf,
    file: File,
    word: usize,
    /// Read bytes are `buf[..filled]`; the rest is room for the next read, zeroed once
    /// (zeroing a chunk before each read cost the close-up's decoder 1-2 % of its time).
    buf: Vec<u8>,
    filled: usize,
    pub pos: usize,
    /// File offset of `buf[0]`.
    base: u64,
    eof: bool,
}

const CHUNK: usize = 1 << 20;

impl WordFile {
    /// `head` holds the first bytes of the file; data starts at `start`.
    pub fn new(path: PathBuf, file: File, head: Vec<u8>, start: usize, word: usize) -> Self {
        let eof = head.len() < 64 * 1024;
        WordFile { path, file, word, filled: head.len(), buf: head, pos: start, base: 0, eof }
    }

    /// Bytes of whole words available at `pos`.
    #[inline]
    pub fn available(&self) -> &[u8] {
        let n = (self.filled - self.pos) / self.word * self.word;
        &self.buf[self.pos..self.pos + n]
    }

    pub fn offset(&self) -> u64 {
        self.base + self.pos as u64
    }

    /// Reads more data. Returns `false` at a clean end of file; a trailing partial word is an
    /// error.
    pub fn refill(&mut self, what: &'static str) -> Result<bool, ReadError> {
        let leftover = self.filled - self.pos;
        if self.eof {
            if leftover > 0 {
                return Err(ReadError::new(
                    &self.path,
                    self.offset(),
                    ReadErrorKind::Truncated { what, missing: (self.word - leftover) as u64 },
                ));
            }
            return Ok(false);
        }
        self.buf.copy_within(self.pos..self.filled, 0);
        self.base += self.pos as u64;
        self.pos = 0;
        if self.buf.len() < leftover + CHUNK {
            self.buf.resize(leftover + CHUNK, 0);
        }
        let n = read_full(&mut self.file, &mut self.buf[leftover..leftover + CHUNK])
            .map_err(|e| ReadError::new(&self.path, self.base + leftover as u64, ReadErrorKind::Io(e)))?;
        self.filled = leftover + n;
        if n < CHUNK {
            self.eof = true;
        }
        if self.available().is_empty() {
            return self.refill(what);
        }
        Ok(true)
    }
}

/// Rejects an event outside the sensor, which only a corrupt file produces.
#[inline]
pub(crate) fn check_bounds(sensor: Option<SensorSize>, x: u32, y: u32, path: &Path, offset: u64) -> Result<(), ReadError> {
    if let Some(s) = sensor
        && (x >= s.width || y >= s.height)
    {
        return Err(ReadError::new(path, offset, ReadErrorKind::Corrupt(format!("event at x={x}, y={y} lies outside the {s} sensor"))));
    }
    Ok(())
}
