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

    /// Fields a line must have for the columns' order.
    fn fields_needed(&self) -> usize {
        self.order.iter().max().copied().unwrap_or(3) + 1
    }

    /// Takes the next line as an event when it is the plain form, complete in the buffer:
    /// fields of decimal digits (t may be negative, p is 0, 1 or -1) between single commas,
    /// ending in `\n` or `\r\n`. Anything else (comments, other separators or spaces, `true`, a value too long
    /// for its column, the file's last line without a newline) is left to the line-by-line
    /// path, which reads it as before: the same events, and the same errors at the same lines.
    /// Why: that path validated, trimmed and split every line as text, and parsed each field
    /// by the generic parser: about 10 M events a second, slower than a sensor writes them.
    fn fast_line(&mut self, out: &mut EventPacket) -> Result<bool, ReadError> {
        let buf = self.input.fill_buf().map_err(|e| ReadError::new(&self.info.path, self.offset, e.into()))?;
        // Per field: its value, a minus sign, and a single digit (a polarity's whole text).
        let (mut vals, mut negative, mut one_digit) = ([0u64; 8], [false; 8], [false; 8]);
        let (mut count, mut value, mut digits, mut minus) = (0, 0u64, 0, false);
        // One pass over the line's bytes, which ends it at `\n` (or `\r\n`).
        let mut n = 0;
        loop {
            let Some(&b) = buf.get(n) else { return Ok(false) };
            n += 1;
            match b {
                // At most 18 digits: an i64 holds them all.
                b'0'..=b'9' if digits < 18 => {
                    value = value * 10 + u64::from(b - b'0');
                    digits += 1;
                }
                b'-' if digits == 0 && !minus => minus = true,
                b',' | b'\n' | b'\r' if digits > 0 && count < vals.len() => {
                    (vals[count], negative[count], one_digit[count]) = (value, minus, digits == 1);
                    (count, value, digits, minus) = (count + 1, 0, 0, false);
                    match b {
                        b'\n' => break,
                        b'\r' if buf.get(n) == Some(&b'\n') => {
                            n += 1;
                            break;
                        }
                        b'\r' => return Ok(false),
                        _ => {}
                    }
                }
                _ => return Ok(false),
            }
        }
        let [it, ix, iy, ip] = self.order;
        if count < self.fields_needed() || negative[ix] || negative[iy] {
            return Ok(false);
        }
        let (Ok(x), Ok(y)) = (u16::try_from(vals[ix]), u16::try_from(vals[iy])) else { return Ok(false) };
        let p = match (one_digit[ip], negative[ip], vals[ip]) {
            (true, false, 1) => 1,
            (true, false, 0) | (true, true, 1) => 0,
            _ => return Ok(false),
        };
        let t = if negative[it] { -(vals[it] as i64) } else { vals[it] as i64 };
        out.push(t, x, y, p);
        self.input.consume(n);
        self.offset += n as u64;
        self.line_no += 1;
        Ok(true)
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
            if self.header_done && self.fast_line(out)? {
                continue;
            }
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
            let need = self.fields_needed();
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
