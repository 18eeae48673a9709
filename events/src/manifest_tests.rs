//! Round trips through our own writer and reader (the manifest conformance suite over real
//! recordings lives in the workspace integration tests).

use crate::{EventPacket, Evt3Writer, SensorSize, open, read_all};

fn temp(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("eventpro-events-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn evt3_round_trip_across_wraps_and_gaps() {
    let path = temp("rt.raw");
    let sensor = SensorSize { width: 1280, height: 720 };
    let mut p = EventPacket::default();
    let times = [0i64, 1, 1, 4095, 4096, 70_000, (1 << 24) - 1, 1 << 24, (1 << 24) + 5, 3 << 24, 100_000_000];
    for (i, &t) in times.iter().enumerate() {
        p.push(t, (i * 97 % 1280) as u16, (i * 13 % 720) as u16, (i % 2) as u8);
    }
    let mut w = Evt3Writer::create(&path, sensor).unwrap();
    w.write(&p).unwrap();
    w.finish().unwrap();
    let mut r = open(&path).unwrap();
    assert_eq!(r.info().sensor, Some(sensor));
    assert_eq!(r.info().format, crate::Format::Evt3);
    let back = read_all(r.as_mut()).unwrap();
    assert_eq!(back, p);
}

#[test]
fn evt3_writer_rejects_time_going_back() {
    let path = temp("back.raw");
    let mut w = Evt3Writer::create(&path, SensorSize { width: 10, height: 10 }).unwrap();
    let mut p = EventPacket::default();
    p.push(10, 1, 1, 1);
    p.push(9, 1, 1, 1);
    assert!(w.write(&p).is_err());
}

/// A 64 x 64 EVT3 recording of `events` (t, x, y, p) by our writer: its path and bytes.
fn small_evt3(name: &str, events: &[(i64, u16, u16, u8)]) -> (std::path::PathBuf, Vec<u8>) {
    let path = temp(name);
    let mut w = Evt3Writer::create(&path, SensorSize { width: 64, height: 64 }).unwrap();
    let mut p = EventPacket::default();
    for &(t, x, y, pol) in events {
        p.push(t, x, y, pol);
    }
    w.write(&p).unwrap();
    w.finish().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    (path, bytes)
}

#[test]
fn truncated_evt3_names_offset() {
    let (path, mut bytes) = small_evt3("trunc.raw", &[(5, 1, 2, 1)]);
    bytes.push(0x20);
    std::fs::write(&path, &bytes).unwrap();
    let err = read_all(open(&path).unwrap().as_mut()).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains(&format!("byte {}", bytes.len() - 1)), "{msg}");
    assert!(msg.contains("truncated"), "{msg}");
}

#[test]
fn evt3_event_outside_the_sensor_names_its_word() {
    let (path, clean) = small_evt3("outside.raw", &[(5, 1, 2, 1), (6, 3, 5, 1)]);
    // The second event's words: ADDR_Y y=5, then ADDR_X x=3 with polarity 1.
    let at = clean.windows(4).rposition(|b| b == [0x05, 0x00, 0x03, 0x28]).expect("the Y/X pair");
    for (word, patch, what) in [(at + 2, [0x64, 0x28], "x=100, y=5"), (at, [0x64, 0x00], "x=3, y=100")] {
        let mut bytes = clean.clone();
        bytes[word..word + 2].copy_from_slice(&patch);
        std::fs::write(&path, &bytes).unwrap();
        let msg = read_all(open(&path).unwrap().as_mut()).unwrap_err().to_string();
        assert!(msg.contains(what) && msg.contains(&format!("byte {}", at + 2)), "{msg}");
    }
}

#[test]
fn evt3_event_outside_the_sensor_within_a_run_of_pairs_names_its_word() {
    // Two events of one time: the second pair is decoded in the same run as the first.
    let (path, clean) = small_evt3("outside_run.raw", &[(5, 1, 2, 1), (5, 4, 6, 1)]);
    let at = clean.windows(4).rposition(|b| b == [0x06, 0x00, 0x04, 0x28]).expect("the second Y/X pair");
    let mut bytes = clean.clone();
    bytes[at + 2..at + 4].copy_from_slice(&[0x64, 0x28]);
    std::fs::write(&path, &bytes).unwrap();
    let msg = read_all(open(&path).unwrap().as_mut()).unwrap_err().to_string();
    assert!(msg.contains("x=100, y=6") && msg.contains(&format!("byte {}", at + 2)), "{msg}");
    std::fs::write(&path, &clean).unwrap();
    let e = read_all(open(&path).unwrap().as_mut()).unwrap();
    assert_eq!((e.x, e.y), (vec![1, 4], vec![2, 6]));
}

#[test]
fn evt3_long_runs_of_pairs_decode_eight_at_a_time_and_name_a_faulty_event_wherever_it_is() {
    // 45 events of one time then 3 of the next: every pair but the last few of each run goes
    // through the eight-at-a-time path (with AVX2), the rest through the record loop.
    let events: Vec<(i64, u16, u16, u8)> =
        (0..48u16).map(|i| (if i < 45 { 7 } else { 8 }, (i * 7) % 64, 63 - i % 64, (i % 3 == 0) as u8)).collect();
    let (path, clean) = small_evt3("long_run.raw", &events);
    let e = read_all(open(&path).unwrap().as_mut()).unwrap();
    let want: Vec<_> = e.t.iter().zip(&e.x).zip(&e.y).zip(&e.p).map(|(((&t, &x), &y), &p)| (t, x, y, p)).collect();
    assert_eq!(want, events);
    for faulty in [0usize, 5, 8, 23, 40, 44] {
        let (_, x, y, p) = events[faulty];
        let pair = [(y & 0xFF) as u8, (y >> 8) as u8, (x & 0xFF) as u8, 0x20 | (p << 3) | (x >> 8) as u8];
        let at = clean.windows(4).position(|b| b == pair).expect("the event's Y/X pair");
        let mut bytes = clean.clone();
        bytes[at + 2..at + 4].copy_from_slice(&[0x64, 0x20 | (p << 3)]);
        std::fs::write(&path, &bytes).unwrap();
        let msg = read_all(open(&path).unwrap().as_mut()).unwrap_err().to_string();
        assert!(msg.contains(&format!("x=100, y={y}")) && msg.contains(&format!("byte {}", at + 2)), "event {faulty}: {msg}");
    }
}

/// An EVT 2.0 file of `words` on a 64 x 64 sensor; returns its path and where the words start.
fn small_evt2(name: &str, words: &[u32]) -> (std::path::PathBuf, usize) {
    let path = temp(name);
    let mut bytes = b"% evt 2.0\n% format EVT2;height=64;width=64\n% end\n".to_vec();
    let start = bytes.len();
    for w in words {
        bytes.extend_from_slice(&w.to_le_bytes());
    }
    std::fs::write(&path, &bytes).unwrap();
    (path, start)
}

/// An EVT 2.0 CD word: polarity, the time's low 6 bits, x, y.
fn cd(p: u32, t_low: u32, x: u32, y: u32) -> u32 {
    p << 28 | t_low << 22 | x << 11 | y
}

#[test]
fn evt2_words_give_their_events_and_an_event_outside_the_sensor_names_its_word() {
    // A CD word before the first time-high word has no time base and is skipped; an
    // EXT_TRIGGER word (type 0xA) between CD words carries no event.
    let words = [cd(1, 1, 9, 9), 0x8000_0002, cd(1, 5, 3, 4), cd(0, 6, 10, 11), 0xA000_0000, cd(1, 7, 1, 2)];
    let (path, start) = small_evt2("words.raw", &words);
    let e = read_all(open(&path).unwrap().as_mut()).unwrap();
    assert_eq!(e.t, [133, 134, 135]);
    assert_eq!((e.x, e.y, e.p), (vec![3, 10, 1], vec![4, 11, 2], vec![1, 0, 1]));
    let mut bad = words;
    bad[3] = cd(0, 6, 100, 11);
    let (path, _) = small_evt2("words_outside.raw", &bad);
    let msg = read_all(open(&path).unwrap().as_mut()).unwrap_err().to_string();
    assert!(msg.contains("x=100, y=11") && msg.contains(&format!("byte {}", start + 12)), "{msg}");
}

#[test]
fn csv_plain_and_other_lines_read_alike_and_errors_keep_their_lines() {
    // Plain lines (the fast path) between lines only the line-by-line path reads: a space, a
    // comment, semicolons and `true`, CRLF endings, a negative time, the largest column.
    let good = "t,x,y,p\n5,1,2,1\n6,3,4,-1\n7 ,5,6,0\n# note\n8;7;8;true\r\n9,9,10,0\r\n-3,1,1,1\n11,65535,0,1\n";
    let path = temp("mixed.csv");
    std::fs::write(&path, good).unwrap();
    let e = read_all(open(&path).unwrap().as_mut()).unwrap();
    assert_eq!(e.t, [5, 6, 7, 8, 9, -3, 11]);
    assert_eq!(e.x, [1, 3, 5, 7, 9, 1, 65535]);
    assert_eq!(e.y, [2, 4, 6, 8, 10, 1, 0]);
    assert_eq!(e.p, [1, 0, 0, 1, 0, 1, 1]);
    for (bad, what) in [("12,65536,0,1\n", "x `65536`"), ("12,1,2,01\n", "p `01`"), ("12,1,2,-0\n", "p `-0`"), ("12,1,-2,1\n", "y `-2`")] {
        std::fs::write(&path, format!("{good}{bad}")).unwrap();
        let err = read_all(open(&path).unwrap().as_mut()).unwrap_err().to_string();
        assert!(err.contains("line 10") && err.contains(what) && err.contains(&format!("byte {}", good.len())), "{err}");
    }
}

#[test]
fn csv_with_header_in_any_order() {
    let path = temp("ev.csv");
    std::fs::write(&path, "%geometry:32,24\nx,y,p,t\n1,2,1,100\n3,4,0,200\n").unwrap();
    let mut r = open(&path).unwrap();
    assert_eq!(r.info().sensor, Some(SensorSize { width: 32, height: 24 }));
    let e = read_all(r.as_mut()).unwrap();
    assert_eq!(e.t, vec![100, 200]);
    assert_eq!(e.x, vec![1, 3]);
    assert_eq!(e.p, vec![1, 0]);
    std::fs::write(&path, "t,x,y,p\n1,2,3,1\n2,x,3,1\n").unwrap();
    let err = read_all(open(&path).unwrap().as_mut()).unwrap_err().to_string();
    assert!(err.contains("line 3") && err.contains("byte 16"), "{err}");
}
