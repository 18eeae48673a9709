//! Decode throughput on one core: `cargo bench -p eventpro-events --bench decode`. Decodes a
//! synthetic EVT3 file (written by our writer: Y/X pairs), the same events as EVT 2.0 words, a
//! vectorised synthetic EVT3 file (as a Prophesee Gen4 sensor writes a busy scene), and the
//! vectorised real recording from ../shared/data when present, and prints a table of events/s.

use std::path::PathBuf;
use std::time::Instant;

use eventpro_events::{EventPacket, Evt3Writer, SensorSize, open};

fn decode_rate(path: &std::path::Path, repeats: usize) -> (usize, f64) {
    let mut best = f64::INFINITY;
    let mut n = 0;
    for _ in 0..repeats {
        let start = Instant::now();
        let mut reader = open(path).expect("open");
        let mut packet = EventPacket::with_capacity(1 << 16);
        n = 0;
        loop {
            packet.clear();
            let k = reader.read_into(&mut packet, 1 << 16).expect("decode");
            if k == 0 {
                break;
            }
            n += k;
        }
        best = best.min(start.elapsed().as_secs_f64());
    }
    (n, n as f64 / best)
}

/// The synthetic files' generator (a 64-bit LCG): its next state.
fn next(state: &mut u64) -> u64 {
    *state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    *state
}

/// Event `i` of the synthetic files: 20 a microsecond, anywhere on a 1280 x 720 sensor.
fn synthetic_event(i: i64, state: &mut u64) -> (i64, u32, u32, u32) {
    let s = next(state);
    (i / 20, ((s >> 33) % 1280) as u32, ((s >> 45) % 720) as u32, (s >> 63) as u32)
}

fn main() {
    let dir = std::env::temp_dir().join(format!("eventpro-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let synthetic = dir.join("synthetic.raw");
    let sensor = SensorSize { width: 1280, height: 720 };
    let mut w = Evt3Writer::create(&synthetic, sensor).expect("create");
    let mut p = EventPacket::default();
    let mut state = 12345u64;
    for i in 0..20_000_000i64 {
        let (t, x, y, pol) = synthetic_event(i, &mut state);
        p.push(t, x as u16, y as u16, pol as u8);
        if p.len() == 1 << 16 {
            w.write(&p).expect("write");
            p.clear();
        }
    }
    w.write(&p).expect("write");
    w.finish().expect("finish");

    // The same events as EVT 2.0 words: a time-high word every 64 us, then CD words.
    let synthetic_evt2 = dir.join("synthetic_evt2.raw");
    let mut words = Vec::with_capacity(4 * 20_000_000 + 4 * 20_000_000 / 1280 + 4);
    let mut state = 12345u64;
    let mut time_high = None;
    for i in 0..20_000_000i64 {
        let (t, x, y, p) = synthetic_event(i, &mut state);
        if time_high != Some(t >> 6) {
            time_high = Some(t >> 6);
            words.extend_from_slice(&(0x8000_0000u32 | (t >> 6) as u32).to_le_bytes());
        }
        words.extend_from_slice(&(p << 28 | ((t & 0x3F) as u32) << 22 | x << 11 | y).to_le_bytes());
    }
    let mut evt2 = b"% evt 2.0\n% format EVT2;height=720;width=1280\n% end\n".to_vec();
    evt2.extend_from_slice(&words);
    std::fs::write(&synthetic_evt2, evt2).expect("write EVT2");

    // Vectorised EVT3, as a Prophesee Gen4 sensor writes a busy scene: per microsecond a row,
    // a base x and two 12-pixel masks (about 15 events).
    let synthetic_vect = dir.join("synthetic_vect.raw");
    let mut words: Vec<u16> = Vec::with_capacity(8 * 1_400_000);
    let mut state = 12345u64;
    let mut time_high = None;
    let mut events = 0u64;
    for t in 0..1_400_000u32 {
        let state = next(&mut state);
        if time_high != Some(t >> 12) {
            time_high = Some(t >> 12);
            words.push(0x8000 | ((t >> 12) & 0xFFF) as u16);
        }
        let (y, x, p) = (((state >> 33) % 720) as u16, ((state >> 45) % 1200) as u16, (state >> 63) as u16);
        let (m1, m2) = (((state >> 8) & 0xFFF) as u16, ((state >> 20) & 0xFFF) as u16);
        events += u64::from(m1.count_ones() + m2.count_ones());
        words.extend_from_slice(&[0x6000 | (t & 0xFFF) as u16, y, 0x3000 | p << 11 | x, 0x4000 | m1, 0x4000 | m2]);
    }
    let mut vect = b"% evt 3.0\n% format EVT3;height=720;width=1280\n% end\n".to_vec();
    vect.extend(words.iter().flat_map(|w| w.to_le_bytes()));
    std::fs::write(&synthetic_vect, vect).expect("write vectorised EVT3");
    assert!(events > 0);

    println!("| file | events | M events/s (best of 5, one core) |");
    println!("|---|---:|---:|");
    let mut files = vec![synthetic.clone(), synthetic_evt2.clone(), synthetic_vect.clone()];
    let real =
        PathBuf::from(std::env::var("EVENTPRO_DATA").unwrap_or_else(|_| "../shared/data".into())).join("prophesee/street_gen41_evt3.raw");
    let real =
        if real.exists() { Some(real) } else { PathBuf::from("../../shared/data/prophesee/street_gen41_evt3.raw").canonicalize().ok() };
    files.extend(real);
    for f in &files {
        let (n, rate) = decode_rate(f, 5);
        println!("| {} | {} | {:.1} |", f.file_name().and_then(|s| s.to_str()).unwrap_or("?"), n, rate / 1e6);
    }
    let _ = std::fs::remove_dir_all(&dir);
}
