//! Prophesee EVT 2.0: 32-bit words, little endian. `CD_OFF`/`CD_ON` words carry 6 low time
//! bits, 11-bit x and y; `EVT_TIME_HIGH` words carry the upper 28 bits of the timestamp.
//! Events before the first time-high word have no time base and are skipped, as Prophesee's
//! decoder does.

use std::fs::File;

use crate::error::ReadError;
use crate::packet::EventPacket;
use crate::reader::{EventReader, StreamInfo, WordFile, check_bounds};

const CD_OFF: u32 = 0x0;
const CD_ON: u32 = 0x1;
const TIME_HIGH: u32 = 0x8;

pub(crate) struct Evt2Reader {
    info: StreamInfo,
    io: WordFile,
    time_high: u64,
    wraps: u64,
    seen_time_high: bool,
}

impl Evt2Reader {
    pub fn new(info: StreamInfo, file: File, head: Vec<u8>, start: usize) -> Self {
        let io = WordFile::new(info.path.clone(), file, head, start, 4);
        Evt2Reader { info, io, time_high: 0, wraps: 0, seen_time_high: false }
    }

    /// The time of the stream's last time-high word, its 6 low bits clear, µs.
    fn time_base(&self) -> u64 {
        ((self.wraps << 28) + self.time_high) << 6
    }
}

/// The event of a CD word, `(t, x, y, polarity)` with `base` the time base
/// ([`Evt2Reader::time_base`]), or `None` for any other word.
#[inline(always)]
fn cd_event(w: u32, base: u64) -> Option<(i64, u16, u16, u8)> {
    let kind = w >> 28;
    let t = (base | ((w >> 22) & 0x3F) as u64) as i64;
    (kind <= CD_ON).then_some((t, ((w >> 11) & 0x7FF) as u16, (w & 0x7FF) as u16, kind as u8))
}

impl EventReader for Evt2Reader {
    fn info(&self) -> &StreamInfo {
        &self.info
    }

    fn read_into(&mut self, out: &mut EventPacket, max_events: usize) -> Result<usize, ReadError> {
        let start_len = out.len();
        let target = start_len + max_events.max(1);
        let (w_lim, h_lim) = self.info.sensor.map_or((u32::MAX, u32::MAX), |s| (s.width, s.height));
        loop {
            let bytes = self.io.available();
            let mut consumed = 0;
            let room = target.saturating_sub(out.len()).min(bytes.len() / 4);
            let mut columns = out.columns_with_room(room);
            while consumed + 4 <= bytes.len() && columns.len() < target {
                // A run of CD words (a time-high word comes every 64 us) in a loop of its own,
                // which stops at the first other word or one outside the sensor.
                if self.seen_time_high {
                    let base = self.time_base();
                    let n = columns.push_records(&bytes[consumed..], target - columns.len(), |w| {
                        let (t, x, y, p) = cd_event(w, base)?;
                        ((x as u32) < w_lim && (y as u32) < h_lim).then_some((t, x, y, p))
                    });
                    consumed += 4 * n;
                    if columns.len() >= target || consumed + 4 > bytes.len() {
                        break;
                    }
                }
                let w = u32::from_le_bytes([bytes[consumed], bytes[consumed + 1], bytes[consumed + 2], bytes[consumed + 3]]);
                match w >> 28 {
                    CD_OFF | CD_ON if self.seen_time_high => {
                        if let Some((t, x, y, p)) = cd_event(w, self.time_base()) {
                            if x as u32 >= w_lim || y as u32 >= h_lim {
                                let offset = self.io.offset() + consumed as u64;
                                check_bounds(self.info.sensor, x as u32, y as u32, &self.info.path, offset)?;
                            }
                            columns.push(t, x, y, p);
                        }
                    }
                    TIME_HIGH => {
                        let th = (w & 0x0FFF_FFFF) as u64;
                        if self.seen_time_high && th < self.time_high && self.time_high - th > (1 << 27) {
                            self.wraps += 1;
                        }
                        self.time_high = th;
                        self.seen_time_high = true;
                    }
                    _ => {}
                }
                consumed += 4;
            }
            drop(columns);
            self.io.pos += consumed;
            if out.len() >= target || !self.io.refill("EVT2 word")? {
                break;
            }
        }
        Ok(out.len() - start_len)
    }
}
