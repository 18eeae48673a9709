//! ULog record framing with recovery from corrupt records.
//!
//! A ULog file is a 16-byte header then records `[u16 size][u8 type][size bytes]`. A record
//! is *plausible* when its type is known, it fits in the file and, for data records (`D`),
//! its message id is subscribed with exactly that size. We hand `px4-ulog` one plausible
//! record at a time. When a record is implausible or `px4-ulog` rejects it, the stretch up to
//! the next offset that starts [`RESYNC_RUN`] plausible records in a row (or ends the file) is
//! reported and skipped; a rejected record whose successors frame cleanly costs only itself.

use std::collections::HashMap;

use px4_ulog::stream_parser::LogParser;

/// Plausible records in a row that count as back in sync.
const RESYNC_RUN: usize = 8;

/// Record types of the definitions and data sections; `B` (flag bits) only right after the
/// file header.
const KNOWN_TYPES: &[u8] = b"FIMPQARSOLCD";
const HEADER_LEN: usize = 16;

/// A corrupt stretch of a log that was skipped.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Corruption {
    /// Byte offset in the file.
    pub offset: usize,
    pub skipped_bytes: usize,
    pub reason: String,
}

impl std::fmt::Display for Corruption {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "byte {}: {} ({} bytes skipped)", self.offset, self.reason, self.skipped_bytes)
    }
}

/// Subscribed message ids and, once a data record of the id was accepted, its record size.
#[derive(Default)]
struct Subscriptions(HashMap<u16, Option<usize>>);

fn u16_at(b: &[u8], p: usize) -> Option<u16> {
    Some(u16::from_le_bytes([*b.get(p)?, *b.get(p + 1)?]))
}

impl Subscriptions {
    /// Length of a plausible record at `p`.
    fn plausible(&self, b: &[u8], p: usize) -> Option<usize> {
        let size = u16_at(b, p)? as usize;
        let kind = *b.get(p + 2)?;
        if p + 3 + size > b.len() || !(KNOWN_TYPES.contains(&kind) || (kind == b'B' && p == HEADER_LEN)) {
            return None;
        }
        if kind == b'D' {
            match self.0.get(&u16_at(b, p + 3)?) {
                None => return None,
                Some(Some(known)) if *known != size => return None,
                _ => {}
            }
        }
        Some(3 + size)
    }

    fn starts_run(&self, b: &[u8], mut p: usize) -> bool {
        for _ in 0..RESYNC_RUN {
            if p == b.len() {
                return true;
            }
            match self.plausible(b, p) {
                Some(n) => p += n,
                None => return false,
            }
        }
        true
    }

    fn accepted(&mut self, record: &[u8]) {
        match record[2] {
            b'A' => {
                if let Some(id) = u16_at(record, 4) {
                    self.0.insert(id, None);
                }
            }
            b'D' => {
                if let Some(id) = u16_at(record, 3) {
                    self.0.insert(id, Some(record.len() - 3));
                }
            }
            b'R' => {
                if let Some(id) = u16_at(record, 3) {
                    self.0.remove(&id);
                }
            }
            _ => {}
        }
    }
}

/// Feeds a whole log to `parser`; returns the corrupt stretches skipped. `Err` when the file
/// header or the definitions are unreadable.
pub fn feed(b: &[u8], parser: &mut LogParser) -> Result<Vec<Corruption>, String> {
    let header = b.get(..HEADER_LEN).ok_or_else(|| format!("{} bytes: shorter than the 16-byte ULog header", b.len()))?;
    parser.consume_bytes(header).map_err(|e| e.description)?;
    let mut subs = Subscriptions::default();
    let mut corrupt = Vec::new();
    let mut off = HEADER_LEN;
    while off < b.len() {
        let reason = match subs.plausible(b, off) {
            Some(n) => match parser.consume_bytes(&b[off..off + n]) {
                Ok(()) => {
                    subs.accepted(&b[off..off + n]);
                    off += n;
                    continue;
                }
                Err(e) if !parser.in_data() => return Err(format!("byte {off}: {}", e.description)),
                Err(e) if subs.starts_run(b, off + n) => {
                    corrupt.push(Corruption { offset: off, skipped_bytes: n, reason: e.description });
                    off += n;
                    continue;
                }
                Err(e) => e.description,
            },
            None => {
                let size = u16_at(b, off).map_or(0, usize::from);
                if off + 3 + size > b.len() && !(off + 1..b.len()).any(|p| subs.starts_run(b, p)) {
                    corrupt.push(Corruption { offset: off, skipped_bytes: b.len() - off, reason: "truncated last record".into() });
                    break;
                }
                match (b.get(off + 2), u16_at(b, off + 3)) {
                    (Some(b'D'), Some(id)) => format!("data record of size {size} for message id {id}: not subscribed with that size"),
                    _ => format!("implausible record header {:02x?}", &b[off..(off + 3).min(b.len())]),
                }
            }
        };
        let next = (off + 1..b.len()).find(|&p| subs.starts_run(b, p)).unwrap_or(b.len());
        corrupt.push(Corruption { offset: off, skipped_bytes: next - off, reason });
        off = next;
    }
    Ok(corrupt)
}
