//! Prophesee EVT 3.0: 16-bit words, little endian, type in the top 4 bits.
//!
//! The low-time field may step back by a few microseconds without the high field changing;
//! like Prophesee's reference decoder we use the value as given (treating it as a 4096 us wrap
//! drifts by tens of milliseconds). The 24-bit time high+low wraps every 2^24 us; a high field
//! that falls by more than half its range counts as a wrap.

use std::fs::File;

use crate::error::ReadError;
use crate::packet::EventPacket;
use crate::reader::{EventReader, MAX_READ_OVERSHOOT, StreamInfo, WordFile, check_bounds};

const ADDR_Y: u16 = 0x0;
const ADDR_X: u16 = 0x2;
const VECT_BASE_X: u16 = 0x3;
const VECT_12: u16 = 0x4;
const VECT_8: u16 = 0x5;
const TIME_LOW: u16 = 0x6;
const TIME_HIGH: u16 = 0x8;

/// Decoder state carried across words and chunks.
#[derive(Clone, Debug, Default)]
pub(crate) struct Evt3State {
    time_high: u64,
    time_low: u64,
    wraps: u64,
    seen_time_high: bool,
    y: u16,
    base_x: u16,
    pol: u8,
}

impl Evt3State {
    #[inline]
    fn t(&self) -> i64 {
        (((self.wraps << 12) + self.time_high) << 12 | self.time_low) as i64
    }
}

pub(crate) struct Evt3Reader {
    info: StreamInfo,
    io: WordFile,
    state: Evt3State,
}

impl Evt3Reader {
    pub fn new(info: StreamInfo, file: File, head: Vec<u8>, start: usize) -> Self {
        let io = WordFile::new(info.path.clone(), file, head, start, 2);
        Evt3Reader { info, io, state: Evt3State::default() }
    }
}

impl EventReader for Evt3Reader {
    fn info(&self) -> &StreamInfo {
        &self.info
    }

    fn read_into(&mut self, out: &mut EventPacket, max_events: usize) -> Result<usize, ReadError> {
        let start_len = out.len();
        let target = start_len + max_events.max(1);
        // The whole read's room at once (each call of `decode` reserves what it may add).
        out.t.reserve(max_events + MAX_READ_OVERSHOOT);
        out.x.reserve(max_events + MAX_READ_OVERSHOOT);
        out.y.reserve(max_events + MAX_READ_OVERSHOOT);
        out.p.reserve(max_events + MAX_READ_OVERSHOOT);
        loop {
            let words = self.io.available();
            let (consumed, bad) = decode(&mut self.state, words, out, target, self.info.sensor.map(|s| (s.width, s.height)));
            if let Some((word_index, x, y)) = bad {
                let offset = self.io.offset() + 2 * word_index as u64;
                check_bounds(self.info.sensor, x, y, &self.info.path, offset)?;
            }
            self.io.pos += consumed;
            if out.len() >= target || !self.io.refill("EVT3 word")? {
                break;
            }
        }
        Ok(out.len() - start_len)
    }
}

/// The event of two words taken as one little-endian 32-bit word, an ADDR_Y then an ADDR_X:
/// `(x, y, polarity)`, or `None` for any other pair of words.
#[inline(always)]
fn pair_event(pair: u32) -> Option<(u16, u16, u8)> {
    const PAIR: u32 = (ADDR_X as u32) << 28 | (ADDR_Y as u32) << 12;
    if pair & 0xF000_F000 != PAIR {
        return None;
    }
    let (y, x_word) = ((pair & 0x7FF) as u16, (pair >> 16) as u16);
    Some((x_word & 0x7FF, y, ((x_word >> 11) & 1) as u8))
}

/// Decodes words until `packet` holds `target` events. Returns the bytes consumed and, when an
/// event fell outside `sensor`, the index of its word and its coordinates (then the count
/// consumed is only a place to stop: the caller reports the error).
#[inline(never)]
pub(crate) fn decode(
    s: &mut Evt3State,
    bytes: &[u8],
    packet: &mut EventPacket,
    target: usize,
    sensor: Option<(u32, u32)>,
) -> (usize, Option<(usize, u32, u32)>) {
    let (w_lim, h_lim) = sensor.unwrap_or((u32::MAX, u32::MAX));
    let n_words = bytes.len() / 2;
    // Room for the most a call can add: a vector word past `target` adds at most
    // `MAX_READ_OVERSHOOT` events.
    let room = target.saturating_sub(packet.len()) + MAX_READ_OVERSHOOT;
    let mut out = packet.columns_with_room(room);
    let mut i = 0;
    let mut bad = None;
    while i < n_words {
        if out.len() >= target {
            break;
        }
        // An ADDR_Y word then an ADDR_X word is one event: a sparse sensor's commonest pair,
        // and our writer's for every event that changes row. Taken as one 32-bit word, it
        // skips the dispatch on each word's type (an indirect jump: perf put over a quarter
        // of the decode's time there).
        // A run of such pairs shares one time: decoded in a loop of its own, which stops at
        // the first word that is not such a pair or lies outside the sensor (told apart after).
        // Tried only at an ADDR_Y word: a vectorised stream's other words went through it.
        if s.seen_time_high && u16::from(bytes[2 * i + 1] >> 4) == ADDR_Y {
            let most = target - out.len();
            let t = s.t();
            let on_sensor = |x: u16, y: u16| (x as u32) < w_lim && (y as u32) < h_lim;
            let n = out.push_records(&bytes[2 * i..], most, |pair| {
                let (x, y, p) = pair_event(pair)?;
                on_sensor(x, y).then_some((t, x, y, p))
            });
            i += 2 * n;
            if n > 0 {
                s.y = u16::from_le_bytes([bytes[2 * i - 4], bytes[2 * i - 3]]) & 0x7FF;
            }
            if let Some(&pair) = bytes.get(2 * i..).and_then(<[u8]>::first_chunk::<4>)
                && out.len() < target
                && let Some((x, y, _)) = pair_event(u32::from_le_bytes(pair))
                && !on_sensor(x, y)
            {
                s.y = y;
                bad = Some((i + 1, x as u32, y as u32));
                break;
            }
            if n > 0 {
                continue;
            }
        }
        let w = u16::from_le_bytes([bytes[2 * i], bytes[2 * i + 1]]);
        match w >> 12 {
            ADDR_Y => s.y = w & 0x7FF,
            ADDR_X => {
                let x = w & 0x7FF;
                if s.seen_time_high {
                    if x as u32 >= w_lim || s.y as u32 >= h_lim {
                        bad = Some((i, x as u32, s.y as u32));
                        break;
                    }
                    out.push(s.t(), x, s.y, ((w >> 11) & 1) as u8);
                }
            }
            VECT_BASE_X => {
                s.base_x = w & 0x7FF;
                s.pol = ((w >> 11) & 1) as u8;
            }
            VECT_12 | VECT_8 => {
                let (mask, width) = if w >> 12 == VECT_12 { (w & 0xFFF, 12) } else { (w & 0xFF, 8) };
                if s.seen_time_high && mask != 0 {
                    let (y, pol, base_x) = (s.y, s.pol, s.base_x);
                    let mut m = mask;
                    out.push_run(s.t(), usize::MAX, || {
                        if m == 0 {
                            return None;
                        }
                        let x = base_x + m.trailing_zeros() as u16;
                        if x as u32 >= w_lim || y as u32 >= h_lim {
                            bad = Some((i, x as u32, y as u32));
                            return None;
                        }
                        m &= m - 1;
                        Some((x, y, pol))
                    });
                    if bad.is_some() {
                        break;
                    }
                    // The room holds a whole vector word past `target` (MAX_READ_OVERSHOOT).
                    assert!(m == 0, "EVT3 decode: a vector word's events past the room reserved");
                }
                s.base_x += width;
            }
            TIME_LOW => s.time_low = (w & 0xFFF) as u64,
            TIME_HIGH => {
                let th = (w & 0xFFF) as u64;
                if s.seen_time_high && th < s.time_high && s.time_high - th > 0x800 {
                    s.wraps += 1;
                }
                s.time_high = th;
                s.seen_time_high = true;
            }
            // EXT_TRIGGER, OTHERS, CONTINUED_4/12 and reserved types carry no CD events.
            _ => {}
        }
        i += 1;
    }
    (2 * i, bad)
}
