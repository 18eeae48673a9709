//! Prophesee DAT: a `%` text header, one byte event type, one byte event size, then 8-byte
//! records `u32 t_us, u32 address` with x in bits 0-13, y in bits 14-27, polarity in bit 28
//! (the Event2D layout of DAT version 2 files). A u32 timestamp that falls by more than half
//! its range counts as a wrap.

use std::fs::File;

use crate::error::{ReadError, ReadErrorKind};
use crate::packet::EventPacket;
use crate::reader::{EventReader, StreamInfo, WordFile, check_bounds};

pub(crate) struct DatReader {
    info: StreamInfo,
    io: WordFile,
    last_t: u32,
    wraps: u64,
}

impl DatReader {
    pub fn new(info: StreamInfo, file: File, head: Vec<u8>, start: usize) -> Result<Self, ReadError> {
        let type_and_size = head.get(start..start + 2).ok_or_else(|| {
            ReadError::new(
                &info.path,
                start as u64,
                ReadErrorKind::Truncated { what: "DAT event type/size bytes", missing: (start + 2 - head.len()) as u64 },
            )
        })?;
        let (event_type, event_size) = (type_and_size[0], type_and_size[1]);
        if event_size != 8 {
            return Err(ReadError::new(
                &info.path,
                start as u64 + 1,
                ReadErrorKind::Unsupported(format!(
                    "DAT event type {event_type} with {event_size}-byte records; only 8-byte Event2D records are supported"
                )),
            ));
        }
        let io = WordFile::new(info.path.clone(), file, head, start + 2, 8);
        Ok(DatReader { info, io, last_t: 0, wraps: 0 })
    }
}

impl EventReader for DatReader {
    fn info(&self) -> &StreamInfo {
        &self.info
    }

    fn read_into(&mut self, out: &mut EventPacket, max_events: usize) -> Result<usize, ReadError> {
        let start_len = out.len();
        let target = start_len + max_events.max(1);
        loop {
            let bytes = self.io.available();
            let mut consumed = 0;
            for rec in bytes.chunks_exact(8) {
                if out.len() >= target {
                    break;
                }
                let t = u32::from_le_bytes([rec[0], rec[1], rec[2], rec[3]]);
                let addr = u32::from_le_bytes([rec[4], rec[5], rec[6], rec[7]]);
                let x = addr & 0x3FFF;
                let y = (addr >> 14) & 0x3FFF;
                check_bounds(self.info.sensor, x, y, &self.info.path, self.io.offset() + consumed as u64)?;
                if t < self.last_t && self.last_t - t > (1 << 31) {
                    self.wraps += 1;
                }
                self.last_t = t;
                out.push(((self.wraps << 32) + t as u64) as i64, x as u16, y as u16, ((addr >> 28) & 1) as u8);
                consumed += 8;
            }
            self.io.pos += consumed;
            if out.len() >= target || !self.io.refill("DAT record")? {
                break;
            }
        }
        Ok(out.len() - start_len)
    }
}
