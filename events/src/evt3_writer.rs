//! Writes Prophesee EVT 3.0 recordings that Prophesee's own tools (and our reader) open.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::packet::{EventPacket, SensorSize};

/// Streaming EVT 3.0 writer. Events must come in non-decreasing time order. The file is
/// written under a temporary name and renamed into place by [`Evt3Writer::finish`], so a crash
/// never leaves a half-written recording under the final name.
pub struct Evt3Writer {
    out: BufWriter<File>,
    tmp: PathBuf,
    path: PathBuf,
    sensor: SensorSize,
    /// Time-high including wraps (t >> 12), once written.
    high: Option<i64>,
    low: Option<i64>,
    y: Option<u16>,
    last_t: i64,
    words: Vec<u8>,
}

pub(crate) fn temp_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().map(|n| n.to_os_string()).unwrap_or_default();
    name.push(format!(".tmp{}", std::process::id()));
    path.with_file_name(name)
}

impl Evt3Writer {
    pub fn create(path: &Path, sensor: SensorSize) -> std::io::Result<Self> {
        if sensor.width > 2048 || sensor.height > 2048 {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!("EVT 3.0 addresses at most 2048x2048 pixels, not {sensor}"),
            ));
        }
        let tmp = temp_path(path);
        let mut out = BufWriter::with_capacity(1 << 20, File::create(&tmp)?);
        write!(
            out,
            "% evt 3.0\n% format EVT3;height={h};width={w}\n% geometry {w}x{h}\n% integrator_name eventpro\n% generator eventpro {v}\n% end\n",
            w = sensor.width,
            h = sensor.height,
            v = env!("CARGO_PKG_VERSION"),
        )?;
        Ok(Evt3Writer { out, tmp, path: path.to_path_buf(), sensor, high: None, low: None, y: None, last_t: 0, words: Vec::new() })
    }

    #[inline]
    fn word(&mut self, kind: u16, payload: u16) {
        self.words.extend_from_slice(&((kind << 12) | (payload & 0xFFF)).to_le_bytes());
    }

    pub fn write(&mut self, events: &EventPacket) -> std::io::Result<()> {
        self.words.clear();
        for i in 0..events.len() {
            let (t, x, y, p) = (events.t[i], events.x[i], events.y[i], events.p[i]);
            if t < self.last_t || t < 0 {
                return Err(std::io::Error::new(
                    std::io::ErrorKind::InvalidInput,
                    format!("events must be in non-decreasing time order from 0: t={t} after t={}", self.last_t),
                ));
            }
            if x as u32 >= self.sensor.width || y as u32 >= self.sensor.height {
                return Err(std::io::Error::new(
                    std::io::ErrorKind::InvalidInput,
                    format!("event at x={x}, y={y} outside the {} sensor", self.sensor),
                ));
            }
            self.last_t = t;
            let high = t >> 12;
            match self.high {
                Some(h) if h == high => {}
                _ => {
                    // Step at most half the 12-bit range per word so that a reader detects
                    // every wrap of the 24-bit time base.
                    let mut h = self.high.unwrap_or(high);
                    if self.high.is_none() {
                        self.word(0x8, (h & 0xFFF) as u16);
                    }
                    while h < high {
                        h += (high - h).min(0x7FF);
                        self.word(0x8, (h & 0xFFF) as u16);
                    }
                    self.high = Some(high);
                    self.low = None;
                }
            }
            let low = t & 0xFFF;
            if self.low != Some(low) {
                self.word(0x6, low as u16);
                self.low = Some(low);
            }
            if self.y != Some(y) {
                self.word(0x0, y);
                self.y = Some(y);
            }
            self.word(0x2, ((p as u16 & 1) << 11) | x);
        }
        self.out.write_all(&self.words)
    }

    pub fn finish(mut self) -> std::io::Result<()> {
        self.out.flush()?;
        self.out.get_ref().sync_all()?;
        std::fs::rename(&self.tmp, &self.path)
    }
}
