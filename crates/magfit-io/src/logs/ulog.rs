//! PX4's ULog (<https://docs.px4.io/main/en/dev_log/ulog_file_format.html>), parsed by
//! PX4's own `px4-ulog` crate, one record at a time so that a broken record is named by
//! its byte offset.

use super::{Reading, Track};
use crate::Error;
use px4_ulog::stream_parser::{DataMessage, LogParser, ParameterMessage};

/// The file header: magic, version, start time.
const HEADER: usize = 16;

/// Topics that carry the magnetometer, the raw one first. The others are calibrated
/// by the vehicle already (`CAL_MAG*`), so a fit of them finds what that left.
const TOPICS: [(&str, [&str; 3]); 3] = [
    ("sensor_mag", ["x", "y", "z"]),
    ("vehicle_magnetometer", ["magnetometer_ga[0]", "magnetometer_ga[1]", "magnetometer_ga[2]"]),
    ("sensor_combined", ["magnetometer_ga[0]", "magnetometer_ga[1]", "magnetometer_ga[2]"]),
];

/// The magnetometer readings of a ULog (in gauss), and notes.
pub(super) fn readings(
    bytes: &[u8],
    source: &str,
    track: &mut Track,
) -> Result<(Vec<Reading>, &'static str, Vec<String>), Error> {
    let mut found: [Vec<Reading>; 3] = Default::default();
    let mut ids: Vec<(String, i32)> = Vec::new();
    let mut notes = Vec::new();
    // Positions from the estimator, else from the GPS.
    let mut gps: Vec<(f64, [f64; 3])> = Vec::new();
    {
        let mut on_data = |m: &DataMessage| {
            let name = m.flattened_format.message_name();
            if let Some(k) = TOPICS.iter().position(|(t, _)| *t == name) {
                if let Some(r) = reading(m, TOPICS[k].1) {
                    found[k].push(r);
                }
            } else if m.multi_id.value() == 0 {
                vehicle(m, name, track, &mut gps);
            }
        };
        let mut on_parameter = |p: &ParameterMessage| {
            if let ParameterMessage::Int32(name, value, _) = p {
                if name.starts_with("CAL_MAG") && name.ends_with("_ID") {
                    ids.push((name.to_string(), *value));
                }
            }
        };
        let mut parser = LogParser::default();
        parser.set_data_message_callback(&mut on_data);
        parser.set_parameter_message_callback(&mut on_parameter);
        if bytes.len() < HEADER {
            return Err(Error::input(source, None, "a PX4 ULog cut off inside its header".into()));
        }
        let fail = |at: usize, what: String| Error::input(source, None, format!("byte {at}: {what}"));
        parser.consume_bytes(&bytes[..HEADER]).map_err(|e| fail(0, e.description))?;
        let mut at = HEADER;
        while at < bytes.len() {
            if at + 3 > bytes.len() {
                notes.push(format!("the log ends inside a record at byte {at} (cut off): read up to it"));
                break;
            }
            let size = u16::from_le_bytes([bytes[at], bytes[at + 1]]) as usize;
            let end = at + 3 + size;
            // Data appended after a crash starts at an offset the header gives; what lies
            // between is not a record.
            if let Some(&o) = parser.appended_offsets().iter().find(|&&o| o as usize > at) {
                if end > o as usize && o as usize <= bytes.len() {
                    parser.clear_leftover();
                    at = o as usize;
                    continue;
                }
            }
            if end > bytes.len() {
                notes.push(format!("the log ends inside a record at byte {at} (cut off): read up to it"));
                break;
            }
            let parsed = match sound(bytes[at + 2], &bytes[at + 3..end]) {
                true => parser.consume_bytes(&bytes[at..end]).map_err(|e| short(&e.description)),
                false => Err("shorter than its kind needs".to_string()),
            };
            if let Err(why) = parsed {
                if !parser.in_data() {
                    return Err(fail(at, format!("not a readable PX4 ULog: {why}")));
                }
                notes.push(format!("a broken record at byte {at} ({why}): the log is read up to it"));
                break;
            }
            at = end;
        }
    }
    if track.position.is_empty() {
        track.position = gps;
    }
    let Some(k) = found.iter().position(|f| !f.is_empty()) else {
        return Ok((Vec::new(), "gauss", notes));
    };
    if k > 0 {
        notes.push(format!(
            "no sensor_mag in this log: {} read instead, which the vehicle has already calibrated with its \
             CAL_MAG* parameters (a fit of it shows what that calibration left)",
            TOPICS[k].0
        ));
    }
    let mut readings = std::mem::take(&mut found[k]);
    if k > 0 {
        // These topics repeat the last reading of a slower magnetometer.
        let mut last: Vec<(u8, [f64; 3])> = Vec::new();
        readings.retain(|r| match last.iter_mut().find(|l| l.0 == r.instance) {
            Some(l) if l.1 == r.field => false,
            Some(l) => {
                l.1 = r.field;
                true
            }
            None => {
                last.push((r.instance, r.field));
                true
            }
        });
    }
    let mut devices: Vec<(u8, u32)> = readings.iter().map(|r| (r.instance, r.device)).collect();
    devices.sort_unstable();
    devices.dedup();
    for (instance, device) in devices {
        let slots: Vec<&str> =
            ids.iter().filter(|(_, id)| *id != 0 && *id as u32 == device).map(|(n, _)| n.as_str()).collect();
        if !slots.is_empty() {
            notes.push(format!(
                "magnetometer {instance} (device id {device}) is the log's {}",
                slots.join(" and ")
            ));
        }
    }
    Ok((readings, "gauss", notes))
}

/// Whether a record of kind `kind` is long enough for the parser, which indexes the
/// payloads of subscriptions (`A`) and parameters (`P`) without looking.
fn sound(kind: u8, payload: &[u8]) -> bool {
    match kind {
        b'A' => payload.len() >= 3,
        b'P' => payload.first().is_some_and(|&k| (k as usize) < payload.len()),
        _ => true,
    }
}

/// The parser's reason, without the message layout it may print whole.
fn short(why: &str) -> String {
    match why.find(", format:") {
        Some(k) => why[..k].to_string(),
        None => why.chars().take(120).collect(),
    }
}

/// One reading of a magnetometer topic, when its fields are there.
fn reading(m: &DataMessage, axes: [&str; 3]) -> Option<Reading> {
    let f = m.flattened_format;
    let float = |name: &str| f.get_field_parser::<f32>(name).ok().map(|p| p.parse(m.data));
    let time = f
        .get_field_parser::<u64>("timestamp_sample")
        .or_else(|_| f.get_field_parser::<u64>("timestamp"))
        .ok()?
        .parse(m.data);
    let device = f.get_field_parser::<u32>("device_id").map_or(0, |p| p.parse(m.data));
    Some(Reading {
        time: time as f64 * 1e-6,
        instance: m.multi_id.value(),
        device,
        field: [float(axes[0])? as f64, float(axes[1])? as f64, float(axes[2])? as f64],
    })
}

/// Any numeric field, widened to `f64`.
fn number(m: &DataMessage, name: &str) -> Option<f64> {
    let f = m.flattened_format;
    macro_rules! try_as {
        ($($t:ty),*) => {
            $(if let Ok(p) = f.get_field_parser::<$t>(name) {
                return Some(p.parse(m.data) as f64);
            })*
        };
    }
    try_as!(f32, f64, i32, u32, u64, i64, i16, u16, u8, i8);
    None
}

/// The vehicle's attitude, position, current and UTC time, from the topics that hold them.
fn vehicle(m: &DataMessage, name: &str, track: &mut Track, gps: &mut Vec<(f64, [f64; 3])>) {
    let Some(time) = number(m, "timestamp_sample").or_else(|| number(m, "timestamp")) else { return };
    let t = time * 1e-6;
    match name {
        "vehicle_attitude" => {
            let q = [number(m, "q[0]"), number(m, "q[1]"), number(m, "q[2]"), number(m, "q[3]")];
            if let [Some(w), Some(x), Some(y), Some(z)] = q {
                if (w * w + x * x + y * y + z * z - 1.0).abs() < 0.01 {
                    track.attitude.push((t, [w, x, y, z]));
                }
            }
        }
        "vehicle_global_position" => {
            if let (Some(lat), Some(lon), Some(alt)) = (number(m, "lat"), number(m, "lon"), number(m, "alt"))
            {
                if lat.is_finite() && lon.is_finite() && (lat, lon) != (0.0, 0.0) {
                    track.position.push((t, [lat, lon, alt]));
                }
            }
        }
        "sensor_gps" | "vehicle_gps_position" if number(m, "fix_type").is_some_and(|f| f >= 3.0) => {
            {
                // Degrees as doubles in newer logs, 1e-7 degrees and millimetres in older ones.
                let p = match (number(m, "latitude_deg"), number(m, "longitude_deg")) {
                    (Some(lat), Some(lon)) => Some([lat, lon, number(m, "altitude_msl_m").unwrap_or(0.0)]),
                    _ => match (number(m, "lat"), number(m, "lon")) {
                        (Some(lat), Some(lon)) => {
                            Some([lat * 1e-7, lon * 1e-7, number(m, "alt").unwrap_or(0.0) * 1e-3])
                        }
                        _ => None,
                    },
                };
                if let Some(p) = p {
                    gps.push((t, p));
                }
                if let Some(utc) = number(m, "time_utc_usec").filter(|&u| u > 1e15) {
                    track.utc.push((t, utc * 1e-6));
                }
            }
        }
        "battery_status" => {
            if let Some(c) = number(m, "current_a").filter(|c| c.is_finite() && *c >= 0.0) {
                track.current.push((t, c));
            }
        }
        _ => {}
    }
}
