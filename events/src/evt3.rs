//! Prophesee EVT 3.0: 16-bit words, little endian, type in the top 4 bits.
//!
//! The low-time field may step back by a few microseconds without the high field changing;
//! like Prophesee's reference decoder we use the value as given (treating it as a 4096 us wrap
//! drifts by tens of milliseconds). The 24-bit time high+low wraps every 2^24 us; a high field
//! that falls by more than half its range counts as a wrap.

use std::fs::File;

use crate::error::ReadError;
use crate::packet::{Columns, EventPacket};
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

/// The leading ADDR_Y/ADDR_X pairs of `records` on the sensor (`limits`: width, height),
/// eight at a time with AVX2, appended at time `t`: how many (a multiple of eight; none
/// without AVX2). The record loop takes the rest. A dense stream's runs of pairs sharing a
/// time are hundreds long (the 0.2 m close-up: 280 events a microsecond), and one at a time
/// the decoder spent about 4.5 cycles an event there.
#[inline(always)]
fn push_pairs_by_eight(out: &mut Columns, records: &[u8], most: usize, t: i64, limits: (u32, u32)) -> usize {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, just checked.
        return unsafe { pairs_avx2::push(out, records, most, t, limits) };
    }
    let _ = (out, records, most, t, limits);
    0
}

#[cfg(target_arch = "x86_64")]
mod pairs_avx2 {
    use std::arch::x86_64::*;

    use super::{ADDR_X, ADDR_Y};
    use crate::packet::Columns;

    /// [`super::push_pairs_by_eight`] for a CPU with AVX2: eight pairs are eight 32-bit lanes.
    #[target_feature(enable = "avx2")]
    pub(super) fn push(out: &mut Columns, records: &[u8], most: usize, t: i64, (width, height): (u32, u32)) -> usize {
        const PAIR: i32 = ((ADDR_X as u32) << 28 | (ADDR_Y as u32) << 12) as i32;
        let (chunks, _) = records.as_chunks::<32>();
        let types = _mm256_set1_epi32(0xF000_F000u32 as i32);
        let pairs = _mm256_set1_epi32(PAIR);
        let field = _mm256_set1_epi32(0x7FF);
        let one = _mm256_set1_epi32(1);
        // Coordinates are 11 bits: a signed compare with a limit capped to i32::MAX is exact.
        let limit = |l: u32| _mm256_set1_epi32(l.min(i32::MAX as u32) as i32);
        let (width, height) = (limit(width), limit(height));
        out.push_eights(t, chunks, most, |chunk| {
            // SAFETY: `chunk` is 32 bytes; the load is unaligned.
            let v = unsafe { _mm256_loadu_si256(chunk.as_ptr().cast()) };
            let y = _mm256_and_si256(v, field);
            let x = _mm256_and_si256(_mm256_srli_epi32::<16>(v), field);
            let is_pair = _mm256_cmpeq_epi32(_mm256_and_si256(v, types), pairs);
            let on_sensor = _mm256_and_si256(_mm256_cmpgt_epi32(width, x), _mm256_cmpgt_epi32(height, y));
            if _mm256_movemask_epi8(_mm256_and_si256(is_pair, on_sensor)) != -1 {
                return None;
            }
            // Packing works within each 128-bit half: [x0-3 y0-3 | x4-7 y4-7], then the
            // quarters reordered to [x0-7 | y0-7].
            let xy = _mm256_permute4x64_epi64::<0b11_01_10_00>(_mm256_packus_epi32(x, y));
            let p = _mm256_and_si256(_mm256_srli_epi32::<27>(v), one);
            let p8 = _mm256_packus_epi16(_mm256_packus_epi32(p, p), _mm256_setzero_si256());
            let (mut xs, mut ys) = ([0u16; 8], [0u16; 8]);
            // SAFETY: each store writes 16 bytes into a 16-byte array.
            unsafe {
                _mm_storeu_si128(xs.as_mut_ptr().cast(), _mm256_castsi256_si128(xy));
                _mm_storeu_si128(ys.as_mut_ptr().cast(), _mm256_extracti128_si256::<1>(xy));
            }
            let (low, high) = (_mm256_cvtsi256_si32(p8) as u32, _mm256_extract_epi32::<4>(p8) as u32);
            let ps = (u64::from(low) | u64::from(high) << 32).to_le_bytes();
            Some((xs, ys, ps))
        })
    }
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
            let by_eight = push_pairs_by_eight(&mut out, &bytes[2 * i..], most, t, (w_lim, h_lim));
            let n = by_eight
                + out.push_records(&bytes[2 * i + 4 * by_eight..], most - by_eight, |pair| {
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
