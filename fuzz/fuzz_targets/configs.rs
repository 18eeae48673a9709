//! The simulator's scene config and the flight simulator's config on arbitrary text, parsed
//! and checked as `eventpro sim` and `eventpro flight` do: no panic.
#![no_main]

use eventpro_graph::yaml::{Yaml, from_yaml};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let Ok(yaml) = Yaml::parse(text, "config.yaml") else { return };
    if let Ok(p) = from_yaml::<eventpro_sim::SimParams>(&yaml) {
        let _ = p.resolved(|p| p.to_path_buf());
    }
    if let Ok(p) = from_yaml::<eventpro_flight::FlightParams>(&yaml) {
        let _ = p.check();
    }
});
