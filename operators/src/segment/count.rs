//! `propellers: auto | 1..16`: how many propellers the segmentation clusters, or `auto` to
//! infer it. One type for graph files, the JSON Schema and `eventpro estimate --propellers`.

use std::fmt;
use std::str::FromStr;

/// A propeller count, or `auto` (inferred by silhouette from the first events).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PropellerCount {
    Auto,
    Fixed(u32),
}

/// The largest count a graph may ask for.
pub const MAX_PROPELLERS: u32 = 16;

impl PropellerCount {
    /// K when fixed, `None` for `auto`.
    pub fn fixed(self) -> Option<u32> {
        match self {
            PropellerCount::Auto => None,
            PropellerCount::Fixed(k) => Some(k),
        }
    }

    fn from_count(k: u64) -> Result<Self, String> {
        match k {
            0 => Err("0: write `auto` to infer the count".into()),
            1..=16 => Ok(PropellerCount::Fixed(k as u32)),
            _ => Err(format!("{k}: expected 1 to {MAX_PROPELLERS} or `auto`")),
        }
    }
}

impl FromStr for PropellerCount {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s.trim() {
            "auto" => Ok(PropellerCount::Auto),
            t => t.parse::<u64>().map_err(|_| format!("`{s}`: expected 1 to {MAX_PROPELLERS} or `auto`")).and_then(Self::from_count),
        }
    }
}

impl fmt::Display for PropellerCount {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PropellerCount::Auto => f.write_str("auto"),
            PropellerCount::Fixed(k) => write!(f, "{k}"),
        }
    }
}

impl serde::Serialize for PropellerCount {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            PropellerCount::Auto => s.serialize_str("auto"),
            PropellerCount::Fixed(k) => s.serialize_u32(*k),
        }
    }
}

impl<'de> serde::Deserialize<'de> for PropellerCount {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Visitor;
        impl serde::de::Visitor<'_> for Visitor {
            type Value = PropellerCount;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                write!(f, "a propeller count from 1 to {MAX_PROPELLERS}, or `auto`")
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<PropellerCount, E> {
                PropellerCount::from_count(v).map_err(E::custom)
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<PropellerCount, E> {
                u64::try_from(v)
                    .map_err(|_| E::custom(format!("{v}: expected 1 to {MAX_PROPELLERS} or `auto`")))
                    .and_then(|v| self.visit_u64(v))
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<PropellerCount, E> {
                v.parse().map_err(E::custom)
            }
        }
        d.deserialize_any(Visitor)
    }
}

impl schemars::JsonSchema for PropellerCount {
    fn schema_name() -> std::borrow::Cow<'static, str> {
        "PropellerCount".into()
    }

    fn json_schema(_: &mut schemars::SchemaGenerator) -> schemars::Schema {
        schemars::json_schema!({
            "description": "A propeller count, or `auto` to infer it.",
            "oneOf": [
                { "type": "integer", "minimum": 1, "maximum": MAX_PROPELLERS },
                { "const": "auto" }
            ]
        })
    }
}
