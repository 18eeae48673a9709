//! Real logs from `../shared/data/flightlogs` (or `$EVENTPRO_DATA/flightlogs`); each test
//! prints SKIP and passes when they are absent.

use super::*;

fn log_bytes(name: &str) -> Option<Vec<u8>> {
    let dirs = [
        std::env::var("EVENTPRO_DATA").ok().map(std::path::PathBuf::from),
        Some(std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data")),
    ];
    let found = dirs.into_iter().flatten().map(|d| d.join("flightlogs").join(name)).find(|p| p.is_file());
    match found {
        Some(p) => std::fs::read(p).ok(),
        None => {
            println!("SKIP: flightlogs/{name} not found under ../shared/data or $EVENTPRO_DATA");
            None
        }
    }
}

const QUAD: &str = "px4_fmuv3_quad_escrpm_gps_mission.ulg";
const X500: &str = "px4_fmuv6xrt_x500_gps_motors.ulg";

#[test]
fn quad_log_reads_completely_with_esc_rpm() {
    let Some(bytes) = log_bytes(QUAD) else { return };
    let log = FlightLog::parse(&bytes).expect("readable");
    assert!(log.corruptions.is_empty(), "{:?}", log.corruptions);
    assert_eq!((log.esc.len(), log.gps.len(), log.local.len(), log.attitude.len()), (127, 179, 315, 1099));
    for s in &log.esc {
        assert_eq!(s.rpm.len(), 4);
        assert!(s.rpm.iter().all(|r| (1000.0..3500.0).contains(r)), "{:?}", s.rpm);
    }
    assert!(log.motors.is_empty());
    let g = &log.gps[0];
    assert!((g.lat_deg - 47.3565765).abs() < 1e-6 && (g.lon_deg - 8.5189121).abs() < 1e-6, "{g:?}");
    assert!(log.local.windows(2).all(|w| w[0].t_us < w[1].t_us));
}

#[test]
fn x500_log_reports_its_corrupt_records_and_keeps_the_rest() {
    let Some(bytes) = log_bytes(X500) else { return };
    let log = FlightLog::parse(&bytes).expect("readable");
    assert!(!log.corruptions.is_empty(), "the bad message id must be reported");
    assert!(log.corruptions.iter().any(|c| c.offset == 942_588), "{:?}", log.corruptions);
    let skipped: usize = log.corruptions.iter().map(|c| c.skipped_bytes).sum();
    assert!(skipped < 1000, "only the corrupt records are lost: {skipped} bytes");
    assert_eq!((log.motors.len(), log.local.len(), log.gps.len()), (953, 953, 59));
    let (t0, t1) = (log.local[0].t_us, log.local[log.local.len() - 1].t_us);
    assert!(t0 < 410_000_000 && t1 > 503_000_000, "{t0}..{t1}");
    assert!(log.motors.iter().all(|m| m.command.len() == 4), "X500: four motors");
}

#[test]
fn damaged_copies_are_recovered_or_reported() {
    let Some(bytes) = log_bytes(QUAD) else { return };
    let clean = FlightLog::parse(&bytes).expect("readable");
    // Bytes deleted in the middle of the data section: one corrupt stretch, the rest kept.
    let mut cut = bytes.clone();
    let at = bytes.len() / 2;
    cut.drain(at..at + 7);
    let damaged = FlightLog::parse(&cut).expect("readable");
    assert_eq!(damaged.corruptions.len(), 1, "{:?}", damaged.corruptions);
    let lost = clean.attitude.len() - damaged.attitude.len();
    assert!(lost <= 2, "lost {lost} attitude samples");
    // A truncated file ends with a reported truncation.
    let short = &bytes[..bytes.len() - 5];
    let truncated = FlightLog::parse(short).expect("readable");
    assert!(truncated.corruptions.last().is_some_and(|c| c.reason.contains("truncated")), "{:?}", truncated.corruptions);
    // Not a ULog at all.
    assert!(FlightLog::parse(b"not a ulog file, just text").is_err());
}
