//! PX4 ULog flight logs into plain samples: rotor speeds (`esc_status`), normalised motor
//! commands (`actuator_motors`), GPS fixes (`vehicle_gps_position`), PX4's own position
//! estimate (`vehicle_local_position`) and attitude (`vehicle_attitude`).
//!
//! Parsing is `px4-ulog`'s; framing is ours ([`frame`]): `px4-ulog` stops at the first
//! corrupt record, so we feed it one record at a time, and where a record is corrupt we
//! report it ([`Corruption`]) and resynchronise on the next offset that starts a run of
//! plausible records. Nothing after a corrupt record is lost except what could not be framed.
//! Units are PX4's: NED metres, FRD body, quaternion `w, x, y, z` rotating FRD into NED,
//! timestamps in microseconds since boot.

mod frame;

use px4_ulog::stream_parser::model::DataMessage;
use px4_ulog::stream_parser::{LogParser, ParseableFieldType};

pub use frame::Corruption;

/// A log that cannot be read at all.
#[derive(Debug, thiserror::Error)]
pub enum UlogError {
    #[error("{path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("{path}: not a readable ULog file: {reason}")]
    Format { path: String, reason: String },
}

#[derive(Clone, Debug, PartialEq)]
pub struct EscSample {
    pub t_us: u64,
    /// Per ESC (`esc_count` of them), RPM.
    pub rpm: Vec<f64>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct MotorSample {
    pub t_us: u64,
    /// Per motor, normalised command 0-1 (unused slots, NaN in PX4, are dropped).
    pub command: Vec<f64>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct GpsSample {
    pub t_us: u64,
    pub lat_deg: f64,
    pub lon_deg: f64,
    /// Above mean sea level, m.
    pub alt_m: f64,
    pub eph_m: f64,
    pub epv_m: f64,
    pub fix_type: u8,
}

#[derive(Clone, Debug, PartialEq)]
pub struct LocalSample {
    pub t_us: u64,
    /// NED, m and m/s.
    pub ned: [f64; 3],
    pub ned_velocity: [f64; 3],
    pub ref_lat_deg: f64,
    pub ref_lon_deg: f64,
    pub ref_alt_m: f64,
    pub xy_valid: bool,
}

#[derive(Clone, Debug, PartialEq)]
pub struct AttitudeSample {
    pub t_us: u64,
    /// w, x, y, z: FRD body into NED.
    pub q: [f64; 4],
}

/// What a log holds of interest here (instance 0 of each topic).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FlightLog {
    pub esc: Vec<EscSample>,
    pub motors: Vec<MotorSample>,
    pub gps: Vec<GpsSample>,
    pub local: Vec<LocalSample>,
    pub attitude: Vec<AttitudeSample>,
    /// Corrupt stretches that were reported and skipped.
    pub corruptions: Vec<Corruption>,
}

fn get<T: ParseableFieldType>(m: &DataMessage, name: &str) -> Option<T> {
    m.flattened_format.get_field_parser::<T>(name).ok().map(|p| p.parse(m.data))
}

fn f32_field(m: &DataMessage, name: &str) -> Option<f64> {
    get::<f32>(m, name).map(f64::from)
}

impl FlightLog {
    /// Reads a `.ulg` file.
    pub fn read(path: &std::path::Path) -> Result<FlightLog, UlogError> {
        let bytes = std::fs::read(path).map_err(|source| UlogError::Io { path: path.display().to_string(), source })?;
        FlightLog::parse(&bytes).map_err(|reason| UlogError::Format { path: path.display().to_string(), reason })
    }

    /// Parses a whole log held in memory; `Err` only when the header or definitions are bad.
    pub fn parse(bytes: &[u8]) -> Result<FlightLog, String> {
        let mut log = FlightLog::default();
        let mut on_message = |m: &DataMessage| log.take(m);
        let mut parser = LogParser::default();
        parser.set_data_message_callback(&mut on_message);
        let corruptions = frame::feed(bytes, &mut parser)?;
        drop(parser);
        log.corruptions = corruptions;
        Ok(log)
    }

    fn take(&mut self, m: &DataMessage) {
        if m.multi_id.value() != 0 {
            return;
        }
        let Some(t_us) = m.flattened_format.timestamp_field.as_ref().map(|f| f.parse_timestamp(m.data)) else { return };
        match m.flattened_format.message_name() {
            "esc_status" => {
                let n = get::<u8>(m, "esc_count").unwrap_or(0);
                let rpm: Vec<f64> = (0..n).filter_map(|i| get::<i32>(m, &format!("esc[{i}].esc_rpm"))).map(f64::from).collect();
                if !rpm.is_empty() {
                    self.esc.push(EscSample { t_us, rpm });
                }
            }
            "actuator_motors" => {
                let command: Vec<f64> =
                    (0..12).map_while(|i| f32_field(m, &format!("control[{i}]"))).take_while(|c| c.is_finite()).collect();
                if !command.is_empty() {
                    self.motors.push(MotorSample { t_us, command });
                }
            }
            "vehicle_gps_position" => {
                // Newer PX4 logs degrees and metres as doubles; older ones scaled integers.
                let fix = match get::<f64>(m, "latitude_deg") {
                    Some(lat) => get::<f64>(m, "longitude_deg").zip(get::<f64>(m, "altitude_msl_m")).map(|(lon, alt)| (lat, lon, alt)),
                    None => get::<i32>(m, "lat")
                        .zip(get::<i32>(m, "lon"))
                        .zip(get::<i32>(m, "alt"))
                        .map(|((lat, lon), alt)| (f64::from(lat) * 1e-7, f64::from(lon) * 1e-7, f64::from(alt) * 1e-3)),
                };
                if let Some((lat_deg, lon_deg, alt_m)) = fix {
                    self.gps.push(GpsSample {
                        t_us,
                        lat_deg,
                        lon_deg,
                        alt_m,
                        eph_m: f32_field(m, "eph").unwrap_or(f64::NAN),
                        epv_m: f32_field(m, "epv").unwrap_or(f64::NAN),
                        fix_type: get::<u8>(m, "fix_type").unwrap_or(0),
                    });
                }
            }
            "vehicle_local_position" => {
                let f = |n: &str| f32_field(m, n).unwrap_or(f64::NAN);
                self.local.push(LocalSample {
                    t_us,
                    ned: [f("x"), f("y"), f("z")],
                    ned_velocity: [f("vx"), f("vy"), f("vz")],
                    ref_lat_deg: get::<f64>(m, "ref_lat").unwrap_or(f64::NAN),
                    ref_lon_deg: get::<f64>(m, "ref_lon").unwrap_or(f64::NAN),
                    ref_alt_m: f("ref_alt"),
                    xy_valid: get::<bool>(m, "xy_valid").unwrap_or(false),
                });
            }
            "vehicle_attitude" => {
                let q: Vec<f64> = (0..4).filter_map(|i| f32_field(m, &format!("q[{i}]"))).collect();
                if let [w, x, y, z] = q[..] {
                    self.attitude.push(AttitudeSample { t_us, q: [w, x, y, z] });
                }
            }
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests;
