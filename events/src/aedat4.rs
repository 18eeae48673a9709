//! iniVation AEDAT 4: `#!AER-DAT4.0\r\n`, an i32-length FlatBuffer `IOHeader` (compression,
//! data-table position, an XML description of the streams), then packets `i32 stream id,
//! i32 size, payload`. Payloads of the first `EVTS` stream are (optionally LZ4/zstd
//! compressed) FlatBuffer `EventPacket`s holding 16-byte `Event {i64 t, i16 x, i16 y, bool
//! on}` structs. Packets of other streams (frames, IMU, triggers) are skipped. The trailing
//! file data table, when present, is not read: packets are scanned in order.

use std::fs::File;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};

use crate::error::{ReadError, ReadErrorKind};
use crate::packet::{EventPacket, SensorSize};
use crate::reader::{EventReader, StreamInfo, read_full};

const MAGIC: &[u8] = b"#!AER-DAT4.0\r\n";

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Compression {
    None,
    Lz4,
    Zstd,
}

pub(crate) struct Aedat4Reader {
    info: StreamInfo,
    file: BufReader<std::io::Chain<std::io::Cursor<Vec<u8>>, File>>,
    offset: u64,
    end: Option<u64>,
    compression: Compression,
    event_stream: i32,
    pending: EventPacket,
    pending_pos: usize,
    done: bool,
}

fn err(path: &Path, offset: u64, kind: ReadErrorKind) -> ReadError {
    ReadError::new(path, offset, kind)
}

fn corrupt(path: &Path, offset: u64, msg: impl Into<String>) -> ReadError {
    err(path, offset, ReadErrorKind::Corrupt(msg.into()))
}

impl Aedat4Reader {
    pub fn new(path: &Path, file: File, head: Vec<u8>) -> Result<Self, ReadError> {
        let mut input = BufReader::with_capacity(1 << 20, std::io::Cursor::new(head).chain(file));
        let mut magic = [0u8; 14];
        read_exact_at(&mut input, &mut magic, path, 0, "AEDAT4 magic")?;
        if magic != MAGIC {
            return Err(corrupt(path, 0, "missing `#!AER-DAT4.0` magic"));
        }
        let mut len = [0u8; 4];
        read_exact_at(&mut input, &mut len, path, 14, "AEDAT4 header length")?;
        let header_len = i32::from_le_bytes(len);
        if !(8..=(64 << 20)).contains(&header_len) {
            return Err(corrupt(path, 14, format!("implausible IOHeader length {header_len}")));
        }
        let mut header = vec![0u8; header_len as usize];
        read_exact_at(&mut input, &mut header, path, 18, "AEDAT4 IOHeader")?;
        let fb = FlatBuffer { buf: &header, path, base: 18, compressed: false };
        let table = fb.root()?;
        let compression = match fb.scalar_i32(table, 0)?.unwrap_or(0) {
            0 => Compression::None,
            1 | 2 => Compression::Lz4,
            3 | 4 => Compression::Zstd,
            c => return Err(corrupt(path, 18, format!("unknown compression type {c}"))),
        };
        let data_table = fb.scalar_i64(table, 1)?.unwrap_or(-1);
        let xml = fb.string(table, 2)?.unwrap_or_default();
        let streams = parse_streams(&xml);
        let Some(events) = streams.iter().find(|s| s.type_id == "EVTS") else {
            return Err(err(
                path,
                18,
                ReadErrorKind::Unsupported(format!(
                    "no event (EVTS) stream; streams: {}",
                    streams.iter().map(|s| format!("{}={}", s.id, s.type_id)).collect::<Vec<_>>().join(", ")
                )),
            ));
        };
        let sensor = match (events.size_x, events.size_y) {
            (Some(width), Some(height)) => Some(SensorSize { width, height }),
            _ => None,
        };
        let mut header_lines = vec![("compression".to_string(), format!("{compression:?}"))];
        for s in &streams {
            header_lines.push((format!("stream {}", s.id), s.type_id.clone()));
        }
        Ok(Aedat4Reader {
            info: StreamInfo { path: path.to_path_buf(), format: crate::Format::Aedat4, sensor, header: header_lines },
            file: input,
            offset: 18 + header_len as u64,
            end: (data_table > 0).then_some(data_table as u64),
            compression,
            event_stream: events.id,
            pending: EventPacket::default(),
            pending_pos: 0,
            done: false,
        })
    }

    fn path(&self) -> PathBuf {
        self.info.path.clone()
    }

    /// Reads the next event packet into `pending`; returns false at end of file.
    fn next_packet(&mut self) -> Result<bool, ReadError> {
        loop {
            if self.end.is_some_and(|end| self.offset >= end) {
                return Ok(false);
            }
            let mut hdr = [0u8; 8];
            let n = read_full(&mut self.file, &mut hdr).map_err(|e| err(&self.path(), self.offset, e.into()))?;
            if n == 0 {
                if let Some(end) = self.end.filter(|&end| self.offset < end) {
                    return Err(err(
                        &self.path(),
                        self.offset,
                        ReadErrorKind::Truncated {
                            what: "AEDAT4 packet stream (the header's data table lies beyond the end)",
                            missing: end - self.offset,
                        },
                    ));
                }
                return Ok(false);
            }
            let packet_offset = self.offset;
            if n < 8 {
                return Err(err(
                    &self.path(),
                    packet_offset,
                    ReadErrorKind::Truncated { what: "AEDAT4 packet header", missing: (8 - n) as u64 },
                ));
            }
            let stream = i32::from_le_bytes([hdr[0], hdr[1], hdr[2], hdr[3]]);
            let size = i32::from_le_bytes([hdr[4], hdr[5], hdr[6], hdr[7]]);
            if size < 0 {
                return Err(corrupt(&self.path(), packet_offset + 4, format!("negative packet size {size}")));
            }
            let mut payload = vec![0u8; size as usize];
            let got = read_full(&mut self.file, &mut payload).map_err(|e| err(&self.path(), packet_offset + 8, e.into()))?;
            if got < payload.len() {
                return Err(err(
                    &self.path(),
                    packet_offset + 8 + got as u64,
                    ReadErrorKind::Truncated { what: "AEDAT4 packet", missing: (payload.len() - got) as u64 },
                ));
            }
            self.offset += 8 + size as u64;
            if stream != self.event_stream {
                continue;
            }
            let data = match self.compression {
                Compression::None => payload,
                Compression::Lz4 => {
                    let mut out = Vec::with_capacity(payload.len() * 4);
                    lz4_flex::frame::FrameDecoder::new(&payload[..])
                        .read_to_end(&mut out)
                        .map_err(|e| corrupt(&self.path(), packet_offset + 8, format!("LZ4 packet: {e}")))?;
                    out
                }
                Compression::Zstd => zstd::stream::decode_all(&payload[..])
                    .map_err(|e| corrupt(&self.path(), packet_offset + 8, format!("zstd packet: {e}")))?,
            };
            let path = self.path();
            self.pending.clear();
            self.pending_pos = 0;
            let compressed = self.compression != Compression::None;
            decode_event_packet(&data, &path, packet_offset + 8, compressed, &mut self.pending)?;
            if !self.pending.is_empty() {
                return Ok(true);
            }
        }
    }
}

impl EventReader for Aedat4Reader {
    fn info(&self) -> &StreamInfo {
        &self.info
    }

    fn read_into(&mut self, out: &mut EventPacket, max_events: usize) -> Result<usize, ReadError> {
        let start_len = out.len();
        let target = start_len + max_events.max(1);
        while out.len() < target && !self.done {
            if self.pending_pos == self.pending.len() && !self.next_packet()? {
                self.done = true;
                break;
            }
            let take = (target - out.len()).min(self.pending.len() - self.pending_pos);
            let r = self.pending_pos..self.pending_pos + take;
            out.t.extend_from_slice(&self.pending.t[r.clone()]);
            out.x.extend_from_slice(&self.pending.x[r.clone()]);
            out.y.extend_from_slice(&self.pending.y[r.clone()]);
            out.p.extend_from_slice(&self.pending.p[r]);
            self.pending_pos += take;
        }
        Ok(out.len() - start_len)
    }
}

fn read_exact_at(input: &mut impl Read, buf: &mut [u8], path: &Path, offset: u64, what: &'static str) -> Result<(), ReadError> {
    let n = read_full(input, buf).map_err(|e| err(path, offset, e.into()))?;
    if n < buf.len() {
        return Err(err(path, offset + n as u64, ReadErrorKind::Truncated { what, missing: (buf.len() - n) as u64 }));
    }
    Ok(())
}

/// Decodes a (possibly size-prefixed) FlatBuffer `EventPacket` into `out`.
/// `compressed`: `data` was decompressed from the payload at file offset `base`.
fn decode_event_packet(data: &[u8], path: &Path, base: u64, compressed: bool, out: &mut EventPacket) -> Result<(), ReadError> {
    let prefixed = data.len() >= 12 && u32::from_le_bytes([data[0], data[1], data[2], data[3]]) as usize == data.len() - 4;
    let buf = if prefixed { &data[4..] } else { data };
    let base = if compressed { base } else { base + if prefixed { 4 } else { 0 } };
    let fb = FlatBuffer { buf, path, base, compressed };
    let table = fb.root()?;
    let Some((start, count)) = fb.vector(table, 0)? else { return Ok(()) };
    let bytes = fb.slice(start, count.checked_mul(16).ok_or_else(|| fb.corrupt(start, "event vector too long"))?)?;
    out.t.reserve(count);
    out.x.reserve(count);
    out.y.reserve(count);
    out.p.reserve(count);
    for e in bytes.chunks_exact(16) {
        let t = i64::from_le_bytes([e[0], e[1], e[2], e[3], e[4], e[5], e[6], e[7]]);
        let x = i16::from_le_bytes([e[8], e[9]]);
        let y = i16::from_le_bytes([e[10], e[11]]);
        if x < 0 || y < 0 {
            return Err(fb.corrupt(start, format!("negative event coordinate x={x}, y={y}")));
        }
        out.push(t, x as u16, y as u16, (e[12] != 0) as u8);
    }
    Ok(())
}

/// Just enough FlatBuffers to read tables, scalars, strings and struct vectors, bounds-checked.
struct FlatBuffer<'a> {
    buf: &'a [u8],
    path: &'a Path,
    /// File offset of `buf[0]`, or of the compressed payload `buf` was decompressed from.
    base: u64,
    /// A position in a decompressed buffer is no file offset: errors then give the
    /// payload's offset, and the position within the decompressed packet in the message.
    compressed: bool,
}

impl FlatBuffer<'_> {
    fn corrupt(&self, at: usize, msg: impl Into<String>) -> ReadError {
        let (offset, within) = if self.compressed { (self.base, " (in the decompressed packet)") } else { (self.base + at as u64, "") };
        corrupt(self.path, offset, format!("FlatBuffer{within}: {}", msg.into()))
    }

    fn slice(&self, at: usize, len: usize) -> Result<&[u8], ReadError> {
        at.checked_add(len)
            .and_then(|end| self.buf.get(at..end))
            .ok_or_else(|| self.corrupt(at, format!("{len} bytes at {at} exceed the {}-byte buffer", self.buf.len())))
    }

    fn u32(&self, at: usize) -> Result<u32, ReadError> {
        let b = self.slice(at, 4)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    fn u16(&self, at: usize) -> Result<u16, ReadError> {
        let b = self.slice(at, 2)?;
        Ok(u16::from_le_bytes([b[0], b[1]]))
    }

    fn root(&self) -> Result<usize, ReadError> {
        Ok(self.u32(0)? as usize)
    }

    /// Absolute position of field `id` of the table at `table`, if present.
    fn field(&self, table: usize, id: usize) -> Result<Option<usize>, ReadError> {
        let soffset = self.u32(table)? as i32 as i64;
        let vtable = table as i64 - soffset;
        if vtable < 0 {
            return Err(self.corrupt(table, "vtable before buffer start"));
        }
        let vtable = vtable as usize;
        let vt_len = self.u16(vtable)? as usize;
        let slot = 4 + 2 * id;
        if slot + 2 > vt_len {
            return Ok(None);
        }
        let off = self.u16(vtable + slot)? as usize;
        Ok((off != 0).then_some(table + off))
    }

    fn scalar_i32(&self, table: usize, id: usize) -> Result<Option<i32>, ReadError> {
        self.field(table, id)?.map(|at| self.u32(at).map(|v| v as i32)).transpose()
    }

    fn scalar_i64(&self, table: usize, id: usize) -> Result<Option<i64>, ReadError> {
        self.field(table, id)?
            .map(|at| self.slice(at, 8).map(|b| i64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]])))
            .transpose()
    }

    /// `(start of elements, element count)` of a vector field.
    fn vector(&self, table: usize, id: usize) -> Result<Option<(usize, usize)>, ReadError> {
        let Some(at) = self.field(table, id)? else { return Ok(None) };
        let vec = at + self.u32(at)? as usize;
        let len = self.u32(vec)? as usize;
        Ok(Some((vec + 4, len)))
    }

    fn string(&self, table: usize, id: usize) -> Result<Option<String>, ReadError> {
        let Some((start, len)) = self.vector(table, id)? else { return Ok(None) };
        Ok(Some(String::from_utf8_lossy(self.slice(start, len)?).into_owned()))
    }
}

#[derive(Debug)]
struct StreamDesc {
    id: i32,
    type_id: String,
    size_x: Option<u32>,
    size_y: Option<u32>,
}

/// Pulls stream ids, type identifiers and sizes out of the header's XML description.
fn parse_streams(xml: &str) -> Vec<StreamDesc> {
    let mut streams: Vec<StreamDesc> = Vec::new();
    for segment in xml.split("<node name=\"").skip(1) {
        let name = segment.split('"').next().unwrap_or("");
        if let Ok(id) = name.parse::<i32>() {
            streams.push(StreamDesc { id, type_id: String::new(), size_x: None, size_y: None });
        }
        let Some(current) = streams.last_mut() else { continue };
        if let Some(v) = attr(segment, "typeIdentifier") {
            current.type_id = v.to_string();
        }
        if let Some(v) = attr(segment, "sizeX").and_then(|v| v.parse().ok()) {
            current.size_x = Some(v);
        }
        if let Some(v) = attr(segment, "sizeY").and_then(|v| v.parse().ok()) {
            current.size_y = Some(v);
        }
    }
    streams
}

fn attr<'a>(segment: &'a str, key: &str) -> Option<&'a str> {
    let at = segment.find(&format!("key=\"{key}\""))?;
    let rest = &segment[at..];
    let open = rest.find('>')? + 1;
    let close = rest[open..].find('<')?;
    Some(rest[open..open + close].trim())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stream_description_names_event_stream_and_size() {
        let xml = r#"<dv version="2.0"><node name="outInfo" path="/"><node name="0" path="/0/">
            <attr key="typeIdentifier" type="string">FRME</attr></node>
            <node name="1" path="/1/"><attr key="typeIdentifier" type="string">EVTS</attr>
            <node name="info" path="/1/info/"><attr key="sizeX" type="int">346</attr>
            <attr key="sizeY" type="int">260</attr></node></node></node></dv>"#;
        let s = parse_streams(xml);
        assert_eq!(s.len(), 2);
        assert_eq!(s[1].id, 1);
        assert_eq!(s[1].type_id, "EVTS");
        assert_eq!((s[1].size_x, s[1].size_y), (Some(346), Some(260)));
        assert_eq!(s[0].size_x, None);
    }
}
