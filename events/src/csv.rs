//! CSV/TXT events: one event a line, `t,x,y,p` by default (t in integer microseconds, p 1 for
//! ON and 0 or -1 for OFF). Separators `,`, `;`, tab or spaces. A header line naming the
//! columns (`t`/`ts`/`timestamp`, `x`, `y`, `p`/`pol`/`polarity`) sets their order; lines
//! starting with `%` or `#` are comments, except `%geometry:W,H` which gives the sensor size.

use std::fs::File;
use std::io::{BufRead, BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};

use crate::error::{ReadError, ReadErrorKind};
use crate::packet::{EventPacket, SensorSize};
use crate::reader::{EventReader, StreamInfo};

pub(crate) struct CsvReader {
    info: StreamInfo,
    input: BufReader<std::io::Chain<std::io::Cursor<Vec<u8>>, File>>,
    /// Column index of t, x, y, p.
    order: [usize; 4],
    offset: u64,
    line_no: u64,
    line: String,
    header_done: bool,
}

impl CsvReader {
    pub fn new(path: &Path, file: File, head: Vec<u8>) -> Result<Self, ReadError> {
        let sensor = String::from_utf8_lossy(&head).lines().find_map(|l| {
            let g = l.strip_prefix("%geometry:").or_else(|| l.strip_prefix("% geometry "))?;
            let mut it = g.split([',', 'x']);
            Some(SensorSize { width: it.next()?.trim().parse().ok()?, height: it.next()?.trim().parse().ok()? })
        });
        Ok(CsvReader {
            info: StreamInfo { path: path.to_path_buf(), format: crate::Format::Csv, sensor, header: Vec::new() },
            input: BufReader::with_capacity(1 << 20, std::io::Cursor::new(head).chain(file)),
            order: [0, 1, 2, 3],
            offset: 0,
            line_no: 0,
            line: String::new(),
            header_done: false,
        })
    }

    fn path(&self) -> PathBuf {
        self.info.path.clone()
    }

    fn bad_line(&self, msg: String) -> ReadError {
        ReadError::new(&self.info.path, self.offset, ReadErrorKind::Corrupt(format!("line {}: {msg}", self.line_no)))
    }
}

fn fields(line: &str) -> impl Iterator<Item = &str> {
    line.split([',', ';', '\t', ' ']).map(str::trim).filter(|f| !f.is_empty())
}

impl EventReader for CsvReader {
    fn info(&self) -> &StreamInfo {
        &self.info
    }

    fn read_into(&mut self, out: &mut EventPacket, max_events: usize) -> Result<usize, ReadError> {
        let start_len = out.len();
        let target = start_len + max_events.max(1);
        while out.len() < target {
            self.line.clear();
            let n = self.input.read_line(&mut self.line).map_err(|e| ReadError::new(&self.path(), self.offset, e.into()))?;
            if n == 0 {
                break;
            }
            self.line_no += 1;
            let line = self.line.trim();
            if line.is_empty() || line.starts_with('%') || line.starts_with('#') {
                self.offset += n as u64;
                continue;
            }
            if !self.header_done {
                self.header_done = true;
                if line.chars().any(|c| c.is_ascii_alphabetic()) {
                    let names: Vec<String> = fields(line).map(|f| f.to_ascii_lowercase()).collect();
                    let find = |alts: &[&str]| names.iter().position(|n| alts.contains(&n.as_str()));
                    let cols = [
                        find(&["t", "ts", "timestamp", "time", "t_us"]),
                        find(&["x"]),
                        find(&["y"]),
                        find(&["p", "pol", "polarity", "on"]),
                    ];
                    match cols {
                        [Some(t), Some(x), Some(y), Some(p)] => self.order = [t, x, y, p],
                        _ => return Err(self.bad_line(format!("header `{line}` must name columns t, x, y and p"))),
                    }
                    self.offset += n as u64;
                    continue;
                }
            }
            let mut vals = [""; 8];
            let mut count = 0;
            for f in fields(line) {
                if count < vals.len() {
                    vals[count] = f;
                }
                count += 1;
            }
            let need = self.order.iter().max().copied().unwrap_or(3) + 1;
            if count < need {
                return Err(self.bad_line(format!("expected {need} fields, found {count} in `{line}`")));
            }
            let [it, ix, iy, ip] = self.order;
            let t: i64 = vals[it].parse().map_err(|_| self.bad_line(format!("t `{}` is not an integer (microseconds)", vals[it])))?;
            let x: u16 = vals[ix].parse().map_err(|_| self.bad_line(format!("x `{}` is not a pixel column 0-65535", vals[ix])))?;
            let y: u16 = vals[iy].parse().map_err(|_| self.bad_line(format!("y `{}` is not a pixel row 0-65535", vals[iy])))?;
            let p = match vals[ip] {
                "1" | "true" | "True" | "+1" => 1,
                "0" | "-1" | "false" | "False" => 0,
                other => return Err(self.bad_line(format!("p `{other}` is not a polarity (1/0, 1/-1, true/false)"))),
            };
            out.push(t, x, y, p);
            self.offset += n as u64;
        }
        Ok(out.len() - start_len)
    }
}

/// Writes events as CSV: a header line `t,x,y,p`, then one event a line (p 1 for ON, 0 for OFF).
pub struct CsvWriter {
    out: BufWriter<File>,
    tmp: PathBuf,
    path: PathBuf,
}

impl CsvWriter {
    /// Writes to a temporary file beside `path`; [`CsvWriter::finish`] renames it into place.
    pub fn create(path: &Path) -> std::io::Result<Self> {
        let tmp = crate::evt3_writer::temp_path(path);
        let mut out = BufWriter::with_capacity(1 << 20, File::create(&tmp)?);
        out.write_all(b"t,x,y,p\n")?;
        Ok(CsvWriter { out, tmp, path: path.to_path_buf() })
    }

    pub fn write(&mut self, events: &EventPacket) -> std::io::Result<()> {
        for i in 0..events.len() {
            writeln!(self.out, "{},{},{},{}", events.t[i], events.x[i], events.y[i], events.p[i])?;
        }
        Ok(())
    }

    pub fn finish(mut self) -> std::io::Result<()> {
        self.out.flush()?;
        self.out.get_ref().sync_all()?;
        std::fs::rename(&self.tmp, &self.path)
    }
}
