//! The `%`-prefixed text header shared by Prophesee RAW (EVT 2.0/3.0) and DAT files.

use crate::packet::SensorSize;

/// Parsed `%` header lines.
#[derive(Clone, Debug, Default)]
pub(crate) struct PercentHeader {
    /// Byte length of the header, i.e. where binary data starts.
    pub len: usize,
    /// `(key, value)` per line, `% key value` split at the first space or colon.
    pub lines: Vec<(String, String)>,
}

impl PercentHeader {
    /// Reads header lines while a line starts with `%`. A `% end` line ends the header too.
    pub fn parse(bytes: &[u8]) -> PercentHeader {
        let mut pos = 0;
        let mut lines = Vec::new();
        while pos < bytes.len() && bytes[pos] == b'%' {
            let Some(nl) = bytes[pos..].iter().position(|&b| b == b'\n') else { break };
            let line = String::from_utf8_lossy(&bytes[pos + 1..pos + nl]).trim().to_string();
            pos += nl + 1;
            if line == "end" {
                break;
            }
            let split = line.find([' ', ':']).unwrap_or(line.len());
            let (key, value) = line.split_at(split);
            let value = value.trim_start_matches([' ', ':']).trim();
            lines.push((key.to_ascii_lowercase(), value.to_string()));
        }
        PercentHeader { len: pos, lines }
    }

    pub fn get(&self, key: &str) -> Option<&str> {
        self.lines.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str())
    }

    /// Raw format from `% evt 2.0`, `% evt 3.0` or `% format EVT3;...`.
    pub fn evt_version(&self) -> Option<u8> {
        if let Some(v) = self.get("evt") {
            return match v.trim() {
                "2.0" | "2" => Some(2),
                "3.0" | "3" => Some(3),
                _ => None,
            };
        }
        let format = self.get("format")?.to_ascii_uppercase();
        if format.starts_with("EVT3") {
            Some(3)
        } else if format.starts_with("EVT2") {
            Some(2)
        } else {
            None
        }
    }

    /// Sensor size from `% geometry WxH`, `% format ...;width=W;height=H`, `% Width`/`% Height`
    /// lines, or else the sensor generation named by the plugin / integrator.
    pub fn sensor_size(&self) -> Option<SensorSize> {
        if let Some(g) = self.get("geometry") {
            let mut it = g.split(['x', ',', ' ']).filter(|s| !s.is_empty());
            if let (Some(w), Some(h)) = (it.next(), it.next())
                && let (Ok(width), Ok(height)) = (w.parse(), h.parse())
            {
                return Some(SensorSize { width, height });
            }
        }
        if let Some(f) = self.get("format") {
            let mut width = None;
            let mut height = None;
            for part in f.split(';') {
                if let Some(v) = part.strip_prefix("width=") {
                    width = v.parse().ok();
                } else if let Some(v) = part.strip_prefix("height=") {
                    height = v.parse().ok();
                }
            }
            if let (Some(width), Some(height)) = (width, height) {
                return Some(SensorSize { width, height });
            }
        }
        if let (Some(w), Some(h)) = (self.get("width"), self.get("height"))
            && let (Ok(width), Ok(height)) = (w.parse(), h.parse())
        {
            return Some(SensorSize { width, height });
        }
        let names = [self.get("plugin_name"), self.get("sensor_generation"), self.get("integrator_name")];
        names.into_iter().flatten().find_map(sensor_from_generation)
    }
}

/// Known Prophesee sensor generations, by the names their plugins carry.
fn sensor_from_generation(name: &str) -> Option<SensorSize> {
    let n = name.to_ascii_lowercase();
    let (width, height) = if n.contains("gen41") || n.contains("gen4") || n.contains("imx636") || n == "4.1" || n == "4.0" {
        (1280, 720)
    } else if n.contains("gen31") || n.contains("gen3") || n == "3.1" || n == "3.0" {
        (640, 480)
    } else if n.contains("genx320") || n.contains("imx8") {
        (320, 320)
    } else if n.contains("imx646") {
        (1280, 720)
    } else {
        return None;
    };
    Some(SensorSize { width, height })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_without_end_line_stops_at_binary_data() {
        let bytes = b"% evt 2.0\n% plugin_name hal_plugin_gen3_fx3\n\x70\x50\x00\x80";
        let h = PercentHeader::parse(bytes);
        assert_eq!(h.len, 44);
        assert_eq!(h.evt_version(), Some(2));
        assert_eq!(h.sensor_size(), Some(SensorSize { width: 640, height: 480 }));
    }

    #[test]
    fn geometry_and_format_lines_give_size() {
        let h = PercentHeader::parse(b"% geometry 1280x720\n% end\n");
        assert_eq!(h.sensor_size(), Some(SensorSize { width: 1280, height: 720 }));
        let h = PercentHeader::parse(b"% format EVT3;height=320;width=320\n% end\n");
        assert_eq!(h.evt_version(), Some(3));
        assert_eq!(h.sensor_size(), Some(SensorSize { width: 320, height: 320 }));
    }
}
