//! The graph loader on arbitrary text: YAML parsing, the spec, validation against every
//! registered operator. No panic; every problem located.
#![no_main]

use eventpro_graph::validate::validate;
use eventpro_graph::yaml::Yaml;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let Ok(doc) = Yaml::parse(text, "fuzz.yaml") else { return };
    let Ok(spec) = eventpro_graph::spec::parse(&doc, std::path::PathBuf::from("/nonexistent")) else { return };
    if let Err(problems) = validate(spec, eventpro_operators::registry()) {
        for d in &problems.0 {
            assert!(d.to_string().starts_with("error: "), "{d}");
        }
    }
});
