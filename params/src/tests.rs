use serde::{Deserialize, Serialize};

use crate::{Ranged, params};

#[params]
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
struct Inner {
    /// Focal length, mm.
    #[param(default = 8.0, range = 0.5..=500.0)]
    focal_mm: f64,
}

#[params]
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
struct Outer {
    /// Window, µs.
    #[param(default = 5000, range = 10..=1_000_000)]
    window_us: i64,
    #[param(default = 1.0 / 3.0, range = 0.0..=1.0)]
    ratio: f64,
    #[param(default = [500.0, 12_000.0], range = 1.0..=100_000.0)]
    rpm_range: [f64; 2],
    #[param(range = 0.0..=5.0)]
    #[serde(default)]
    optional: Option<f64>,
    #[serde(default)]
    #[param(nested)]
    inner: Inner,
}

#[params]
#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
struct Required {
    path: String,
    #[param(default = 2)]
    blades: u32,
}

#[test]
fn defaults_come_from_the_declaration() {
    let o: Outer = serde_json::from_str("{}").expect("defaults");
    assert_eq!(o, Outer::default());
    assert_eq!(o.window_us, 5000);
    assert_eq!(o.ratio, 1.0 / 3.0);
    assert_eq!(o.rpm_range, [500.0, 12_000.0]);
    assert_eq!(o.optional, None);
    assert_eq!(o.inner.focal_mm, 8.0);
    assert!(o.out_of_range().is_empty());
    let r: Required = serde_json::from_str(r#"{"path": "x"}"#).expect("required given");
    assert_eq!(r.blades, 2);
    assert!(serde_json::from_str::<Required>("{}").is_err(), "a field without a default is required");
}

#[test]
fn every_value_out_of_range_is_reported() {
    let o: Outer = serde_json::from_str(
        r#"{"window_us": 5, "ratio": 2.0, "rpm_range": [0.5, 200000.0], "optional": 6.0, "inner": {"focal_mm": 0.1}}"#,
    )
    .expect("parse");
    let fields: Vec<String> = o.out_of_range().into_iter().map(|p| p.field).collect();
    assert_eq!(fields, ["window_us", "ratio", "rpm_range.0", "rpm_range.1", "optional", "inner.focal_mm"]);
    assert_eq!(o.out_of_range()[0].message, "5 is out of range: expected 10 to 1000000");
    let nan = Outer { ratio: f64::NAN, ..Outer::default() };
    assert_eq!(nan.out_of_range().len(), 1, "NaN fails every range");
}

#[test]
fn ranges_and_defaults_reach_the_schema() {
    let schema = serde_json::to_value(schemars::schema_for!(Outer)).expect("schema");
    let props = &schema["properties"];
    assert_eq!(props["window_us"]["minimum"], 10);
    assert_eq!(props["window_us"]["maximum"], 1_000_000);
    assert_eq!(props["window_us"]["default"], 5000);
    assert_eq!(props["window_us"]["description"], "Window, µs.");
    assert_eq!(props["ratio"]["maximum"], 1.0);
    assert_eq!(props["rpm_range"]["items"]["minimum"], 1.0);
    assert_eq!(props["rpm_range"]["items"]["maximum"], 100_000.0);
    assert_eq!(props["optional"]["maximum"], 5.0);
    let inner = serde_json::to_value(schemars::schema_for!(Inner)).expect("schema");
    assert_eq!(inner["properties"]["focal_mm"]["minimum"], 0.5);
}
