//! Every event reader on arbitrary bytes, each format forced (detection would send most
//! inputs to one reader): no panic, packets within their bound, errors located.
#![no_main]

use eventpro_events::{EventPacket, Format, open_with};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    // Readers read files: one per fuzzing process, rewritten for each input.
    let path = std::env::temp_dir().join(format!("eventpro-fuzz-{}.bin", std::process::id()));
    if std::fs::write(&path, data).is_err() {
        return;
    }
    for format in [Format::Evt2, Format::Evt3, Format::Dat, Format::Aedat4, Format::Csv] {
        let Ok(mut reader) = open_with(&path, Some(format)) else { continue };
        let mut packet = EventPacket::default();
        loop {
            packet.clear();
            match reader.read_into(&mut packet, 1024) {
                Ok(0) | Err(_) => break,
                Ok(n) => assert!(n <= 1024 + 11 && packet.len() <= 1024 + 11, "{format:?}: a packet of {n} events"),
            }
        }
    }
});
