//! Conformance of every reader against `../shared/data/manifest.json`: exact counts, ON/OFF
//! split, first/last timestamps, coordinate ranges, first five and last events, and the sum
//! of all timestamps. Skips, saying why, when the data folder is absent
//! (set `EVENTPRO_DATA` to point elsewhere).

use std::path::PathBuf;

use eventpro_events::{EventPacket, Format, open};
use serde_json::Value;

fn data_dir() -> Option<PathBuf> {
    let candidates =
        [std::env::var("EVENTPRO_DATA").ok().map(PathBuf::from), Some(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data"))];
    candidates.into_iter().flatten().find(|d| d.join("manifest.json").exists())
}

/// The data folder and its manifest, or `None` (after printing why `what` is skipped).
fn manifest(what: &str) -> Option<(PathBuf, Value)> {
    let Some(dir) = data_dir() else {
        println!("SKIP: no ../shared/data/manifest.json (set EVENTPRO_DATA); {what} not checked");
        return None;
    };
    let manifest = serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).unwrap()).unwrap();
    Some((dir, manifest))
}

#[test]
fn every_manifest_file_decodes_exactly() {
    let Some((dir, manifest)) = manifest("real-recording conformance") else { return };
    let mut failures = Vec::new();
    for entry in manifest.as_array().unwrap() {
        let file = entry["file"].as_str().unwrap();
        let path = dir.join(file);
        let expected_format: Format = entry["format"].as_str().unwrap().parse().unwrap();
        let mut reader = open(&path).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(reader.info().format, expected_format, "{file}: format");
        if let Some(wh) = entry["sensor_width_height"].as_array() {
            let s = reader.info().sensor.unwrap_or_else(|| panic!("{file}: no sensor size"));
            assert_eq!([s.width as u64, s.height as u64], [wh[0].as_u64().unwrap(), wh[1].as_u64().unwrap()], "{file}: sensor");
        }
        // Small packets exercise the packet boundaries.
        let mut all = EventPacket::default();
        let mut packet = EventPacket::default();
        loop {
            packet.clear();
            let n = reader.read_into(&mut packet, 1000).unwrap_or_else(|e| panic!("{e}"));
            if n == 0 {
                break;
            }
            assert!(n <= 1011, "{file}: packet of {n} events exceeds the bound");
            all.extend_from(&packet);
        }
        let n = all.len() as u64;
        let on = all.on_count() as u64;
        let tsum = all.t.iter().fold(0u64, |a, &t| a.wrapping_add(t as u64));
        let got = serde_json::json!({
            "events": n, "on_events": on, "off_events": n - on,
            "t_first_us": all.t.first(), "t_last_us": all.t.last(),
            "x_min": all.x.iter().min(), "x_max": all.x.iter().max(),
            "y_min": all.y.iter().min(), "y_max": all.y.iter().max(),
            "first_events_t_x_y_p": (0..5.min(all.len())).map(|i| serde_json::json!([all.t[i], all.x[i], all.y[i], all.p[i]])).collect::<Vec<_>>(),
            "last_event_t_x_y_p": all.len().checked_sub(1).map(|i| serde_json::json!([all.t[i], all.x[i], all.y[i], all.p[i]])),
            "t_sum_mod_2_64": tsum,
        });
        for (key, value) in got.as_object().unwrap() {
            if &entry[key] != value {
                failures.push(format!("{file}: {key}: expected {}, got {value}", entry[key]));
            }
        }
        println!("ok {file}: {n} events");
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn evt3_matches_prophesee_reference_csv() {
    let Some(dir) = data_dir() else {
        println!("SKIP: no ../shared/data; reference-decoder comparison not checked");
        return;
    };
    let gz = dir.join("prophesee/street_gen41_evt3.reference.csv.gz");
    let out = std::process::Command::new("gzip").arg("-dc").arg(&gz).output();
    let Ok(out) = out else {
        println!("SKIP: gzip not available");
        return;
    };
    let text = String::from_utf8(out.stdout).unwrap();
    let ours = eventpro_events::read_all(open(&dir.join("prophesee/street_gen41_evt3.raw")).unwrap().as_mut()).unwrap();
    let mut i = 0;
    for line in text.lines().filter(|l| !l.starts_with('%')) {
        let v: Vec<i64> = line.split(',').map(|f| f.parse().unwrap()).collect();
        assert!(i < ours.len(), "reference has more events than ours");
        assert_eq!([ours.x[i] as i64, ours.y[i] as i64, ours.p[i] as i64, ours.t[i]], [v[0], v[1], v[2], v[3]], "event {i}");
        i += 1;
    }
    assert_eq!(i, ours.len(), "event count");
}

/// Every format, cut short or damaged, fails with the file and a byte offset — never a panic.
#[test]
fn truncated_and_corrupt_real_files_are_located_errors() {
    let Some(dir) = data_dir() else {
        println!("SKIP: no ../shared/data; truncation of real files not checked");
        return;
    };
    let tmp = std::env::temp_dir().join(format!("eventpro-trunc-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    let cases = [
        // (file, bytes to keep (negative: from the end), what the error says)
        ("prophesee/spinner_gen3_evt2.raw", -3, "truncated EVT2 word"),
        ("prophesee/street_gen41_evt3.raw", -1, "truncated EVT3 word"),
        ("prophesee/ncars_sample.dat", -5, "truncated DAT record"),
        ("aedat4/dvxplorer_person.aedat4", 500_000, "truncated AEDAT4 packet"),
        ("aedat4/dvxplorer_person.aedat4", 40, "truncated AEDAT4 IOHeader"),
    ];
    for (file, keep, what) in cases {
        let bytes = std::fs::read(dir.join(file)).unwrap();
        let n = if keep < 0 { (bytes.len() as i64 + keep) as usize } else { keep as usize };
        let path = tmp.join(file.replace('/', "_"));
        std::fs::write(&path, &bytes[..n]).unwrap();
        let result = open(&path).and_then(|mut r| eventpro_events::read_all(r.as_mut()).map(|e| e.len()));
        let err = match result {
            Err(e) => e,
            Ok(events) => panic!("{file} cut to {n} bytes decoded {events} events without an error"),
        };
        let msg = err.to_string();
        assert!(msg.contains(path.file_name().unwrap().to_str().unwrap()) && msg.contains("byte "), "{msg}");
        assert!(msg.contains(what), "{file}: `{msg}` lacks `{what}`");
    }
    // A corrupt AEDAT4 payload: flip bytes inside the first packet.
    let mut bytes = std::fs::read(dir.join("aedat4/dvxplorer_person.aedat4")).unwrap();
    let start = 14 + 4 + i32::from_le_bytes(bytes[14..18].try_into().unwrap()) as usize + 8;
    for b in &mut bytes[start..start + 64] {
        *b ^= 0x5A;
    }
    let path = tmp.join("corrupt.aedat4");
    std::fs::write(&path, &bytes).unwrap();
    let err = match eventpro_events::read_all(open(&path).unwrap().as_mut()) {
        Err(e) => e,
        Ok(events) => panic!("a corrupt payload decoded {} events without an error", events.len()),
    };
    assert!(err.to_string().contains("corrupt data") && err.to_string().contains(&format!("byte {start}")), "{err}");
}

/// Every manifest file damaged as a flaky disk or a bad download would: cut at 24 offsets,
/// 24 single bytes flipped, 8 runs of 16 random bytes written over it, and its first 64 bytes
/// (the header, which claims sizes and counts) scrambled. Property: the reader never panics,
/// each damaged file is read to its end or to an error naming the file, and packets stay
/// within their bound (a header cannot make a reader hold what it claims). Seeded; skips when
/// the data folder is absent.
#[test]
fn damaged_files_never_panic_and_errors_name_the_file() {
    let Some((dir, manifest)) = manifest("damaged-file cases") else { return };
    let out = std::env::temp_dir().join(format!("eventpro-hostile-{}", std::process::id()));
    std::fs::create_dir_all(&out).unwrap();
    let (mut cases, mut errors) = (0usize, 0usize);
    for entry in manifest.as_array().unwrap() {
        let file = entry["file"].as_str().unwrap();
        let original = std::fs::read(dir.join(file)).unwrap();
        let name = std::path::Path::new(file).file_name().unwrap().to_string_lossy().to_string();
        let damaged = eventpro_events::hostile::damaged_copies(&original, 0x2545_f491_4f6c_dd1d ^ cases as u64);
        for eventpro_events::hostile::Damaged { what, bytes } in damaged {
            let path = out.join(&name);
            std::fs::write(&path, &bytes).unwrap();
            cases += 1;
            let result = std::panic::catch_unwind(|| -> Result<(), String> {
                let mut reader = open(&path).map_err(|e| e.to_string())?;
                let mut packet = EventPacket::default();
                loop {
                    packet.clear();
                    let got = reader.read_into(&mut packet, 4096).map_err(|e| e.to_string())?;
                    assert!(got <= 4096 + 11 && packet.len() <= 4096 + 11, "packet of {got} events");
                    if got == 0 {
                        return Ok(());
                    }
                }
            });
            match result {
                Err(_) => panic!("{file}, {what}: the reader panicked"),
                Ok(Err(message)) => {
                    errors += 1;
                    assert!(message.contains(&name), "{file}, {what}: the error does not name the file: {message}");
                    let offset = message.split(": byte ").nth(1).and_then(|r| r.split(':').next()?.parse::<u64>().ok());
                    assert!(
                        offset.is_some_and(|o| o <= bytes.len() as u64),
                        "{file}, {what}: the error gives no byte offset within the file: {message}"
                    );
                }
                Ok(Ok(())) => {}
            }
        }
    }
    let _ = std::fs::remove_dir_all(&out);
    println!("{cases} damaged files read, {errors} ended in an error naming the file, none panicked");
}
