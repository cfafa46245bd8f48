//! Flight logs, read as the table of their magnetometer's messages.
//!
//! A log is binary and holds far more than the compass; each reader here picks the
//! magnetometer's messages out and writes them as a CSV table in memory,
//!
//! ```text
//! time_s,instance,device_id,mag_x_<unit>,mag_y_<unit>,mag_z_<unit>
//! ```
//!
//! one row per reading in time order, which the table reader ([`crate::input`]) then reads
//! like any file: the time column is found, the `instance` column tells the
//! magnetometers apart (`--instance N`), the unit is the columns' own, and `apply` and
//! `clean` write rows of this table. What a reader found (the topic, the magnetometers,
//! the time span, a cut-off end) comes back as notes for people.
//!
//! * PX4 ULog ([`ulog`]): `sensor_mag`, raw, in gauss, with each sensor's device id.
//! * ArduPilot DataFlash ([`dataflash`]): `MAG` (or `MAG2`, `MAG3`), in milligauss,
//!   rebuilt to the raw field from the corrections the vehicle applied.
//! * ROS 1 bags and ROS 2 bags in MCAP ([`ros`]): every topic of `sensor_msgs/MagneticField`
//!   (tesla) or `geometry_msgs/Vector3Stamped` (a unit of the driver's), one magnetometer
//!   per topic.

use crate::Error;
use std::fmt::Write as _;

/// The kinds of flight log magfit reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// PX4's ULog (`.ulg`).
    Ulog,
    /// ArduPilot's DataFlash log (`.bin`).
    DataFlash,
    /// A ROS 1 bag (`.bag`).
    RosBag,
    /// MCAP (`.mcap`), ROS 2's bag format.
    Mcap,
}

impl Kind {
    /// Its name for people.
    pub fn name(self) -> &'static str {
        match self {
            Kind::Ulog => "PX4 ULog",
            Kind::DataFlash => "ArduPilot DataFlash log",
            Kind::RosBag => "ROS 1 bag",
            Kind::Mcap => "MCAP file",
        }
    }

    /// Its name after "a" or "an".
    pub fn a(self) -> String {
        match self {
            Kind::Ulog | Kind::RosBag => format!("a {}", self.name()),
            Kind::DataFlash | Kind::Mcap => format!("an {}", self.name()),
        }
    }
}

/// How many leading bytes [`kind`] needs.
pub const MAGIC_BYTES: usize = 13;

/// The kind of log that begins with `head`, if it is one.
pub fn kind(head: &[u8]) -> Option<Kind> {
    if head.starts_with(b"ULog\x01\x12\x35") {
        Some(Kind::Ulog)
    } else if head.starts_with(&[dataflash::HEAD[0], dataflash::HEAD[1], dataflash::FMT]) {
        // Every DataFlash log opens with the format of its format messages.
        Some(Kind::DataFlash)
    } else if head.starts_with(ros::BAG) {
        Some(Kind::RosBag)
    } else if head.starts_with(ros::MCAP) {
        Some(Kind::Mcap)
    } else {
        None
    }
}

/// A log rewritten as a table.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    /// The CSV text: a header, then one row per reading.
    pub text: String,
    /// What reading the log found, for people.
    pub notes: Vec<String>,
}

/// One magnetometer reading of a log.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Reading {
    /// Seconds (the log's clock).
    time: f64,
    instance: u8,
    device: u32,
    /// As the log holds it (ULog's `float`s widened exactly).
    field: [f64; 3],
}

/// The table of the magnetometer readings of `bytes`, a log of the given kind; `source`
/// names it in errors.
pub fn table(bytes: &[u8], kind: Kind, source: &str) -> Result<Table, Error> {
    let (readings, unit, mut notes) = match kind {
        Kind::Ulog => ulog::readings(bytes, source)?,
        Kind::DataFlash => dataflash::readings(bytes, source)?,
        Kind::RosBag => ros::bag(bytes, source)?,
        Kind::Mcap => ros::mcap(bytes, source)?,
    };
    let mut readings = readings;
    let all = readings.len();
    readings.retain(|r| r.field.iter().all(|v| v.is_finite()));
    if readings.len() < all {
        notes.push(format!(
            "{} readings are not numbers (NaN or infinite: the sensor had none to give): left out",
            all - readings.len()
        ));
    }
    if readings.is_empty() {
        return Err(Error::input(source, None, format!("{} without magnetometer readings", kind.a())));
    }
    notes.insert(0, summary(kind, &readings));
    // A ULog's readings are `float`s: written as such, they read back to the same bits.
    Ok(Table { text: csv(&readings, unit, kind == Kind::Ulog), notes })
}

/// The rows, time-sorted (stable, so each magnetometer keeps its own order).
fn csv(readings: &[Reading], unit: &str, single: bool) -> String {
    let mut sorted: Vec<&Reading> = readings.iter().collect();
    sorted.sort_by(|a, b| a.time.total_cmp(&b.time));
    let mut text = String::with_capacity(48 * (readings.len() + 1));
    let unit = if unit.is_empty() { String::new() } else { format!("_{unit}") };
    let _ = writeln!(text, "time_s,instance,device_id,mag_x{unit},mag_y{unit},mag_z{unit}");
    for r in sorted {
        let [x, y, z] = r.field;
        let _ = match single {
            true => writeln!(
                text,
                "{:.6},{},{},{},{},{}",
                r.time, r.instance, r.device, x as f32, y as f32, z as f32
            ),
            false => writeln!(text, "{:.6},{},{},{x},{y},{z}", r.time, r.instance, r.device),
        };
    }
    text
}

/// One line: the kind, each magnetometer's readings and device id, the time span.
fn summary(kind: Kind, readings: &[Reading]) -> String {
    let mut seen: Vec<(u8, u32, usize)> = Vec::new();
    for r in readings {
        match seen.iter_mut().find(|s| s.0 == r.instance) {
            Some(s) => s.2 += 1,
            None => seen.push((r.instance, r.device, 1)),
        }
    }
    seen.sort_unstable();
    let each: Vec<String> = seen
        .iter()
        .map(|(i, d, n)| match d {
            0 => format!("magnetometer {i}: {n} readings"),
            d => format!("magnetometer {i}: {n} readings, device id {d}"),
        })
        .collect();
    let (first, last) =
        readings.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), r| (a.min(r.time), b.max(r.time)));
    format!("read as {} ({}; {:.1} s)", kind.a(), each.join("; "), last - first)
}

/// PX4's ULog (<https://docs.px4.io/main/en/dev_log/ulog_file_format.html>), parsed by
/// PX4's own `px4-ulog` crate, one record at a time so that a broken record is named by
/// its byte offset.
pub mod ulog {
    use super::Reading;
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
    ) -> Result<(Vec<Reading>, &'static str, Vec<String>), Error> {
        let mut found: [Vec<Reading>; 3] = Default::default();
        let mut ids: Vec<(String, i32)> = Vec::new();
        let mut notes = Vec::new();
        {
            let mut on_data = |m: &DataMessage| {
                if let Some(k) = TOPICS.iter().position(|(t, _)| *t == m.flattened_format.message_name()) {
                    if let Some(r) = reading(m, TOPICS[k].1) {
                        found[k].push(r);
                    }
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
            let slots: Vec<&str> = ids
                .iter()
                .filter(|(_, id)| *id != 0 && *id as u32 == device)
                .map(|(n, _)| n.as_str())
                .collect();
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
}

/// ArduPilot's DataFlash log (<https://ardupilot.org/dev/docs/code-overview-adding-a-new-log-message.html>):
/// messages `A3 95 type payload`, their layouts given by `FMT` messages in the log itself.
///
/// The `MAG` message holds the field *after* the vehicle's corrections
/// (`AP_Compass_Backend::correct_field`, in the body frame, milligauss):
///
/// ```text
/// MAG = M · (s · (raw + OFS)) + MO
/// ```
///
/// with `OFS` and `MO` (the motor compensation added) logged in the same message, `M`
/// the symmetric matrix of `COMPASS_DIA*` and `COMPASS_ODI*` (the identity when the
/// diagonal is 0) and `s` = `COMPASS_SCALE` (1 outside 1/1.5…1.5, as the vehicle treats
/// it). The reader inverts it, `raw = M⁻¹ (MAG − MO) / s − OFS`, with the parameters in
/// force at each message (a `PARM` message changes them), as ArduPilot's own log-based
/// calibration (WebTools' MAGFit) does.
///
/// Written here rather than with the `ardupilot-binlog` crate: that crate skips damaged
/// bytes and stops at a cut-off message without saying so, and a calibration must not
/// lose readings silently.
pub mod dataflash {
    use super::Reading;
    use crate::Error;

    /// The two bytes that open every message.
    pub const HEAD: [u8; 2] = [0xA3, 0x95];
    /// The type of the `FMT` message.
    pub const FMT: u8 = 0x80;
    /// `FMT`'s payload: type, length, name (4), format (16), labels (64).
    const FMT_PAYLOAD: usize = 86;

    /// One message layout.
    #[derive(Debug, Clone)]
    struct Format {
        name: String,
        /// Whole message length, with the three head bytes.
        length: usize,
        /// Each field's label, type character and offset in the payload.
        fields: Vec<(String, u8, usize)>,
        /// Where a magnetometer message keeps what the reader needs, found once.
        mag: Option<MagLayout>,
    }

    /// A field's type character and offset.
    type Field = (u8, usize);

    /// The fields of a `MAG` message the reader needs.
    #[derive(Debug, Clone)]
    struct MagLayout {
        /// The compass (`MAG2`, `MAG3`: fixed; `MAG`: its `I` field, else 0).
        instance: Which,
        /// The time and its seconds per unit.
        time: (Field, f64),
        field: [Field; 3],
        offsets: Option<[Field; 3]>,
        motor: Option<[Field; 3]>,
    }

    /// Which compass a message is of.
    #[derive(Debug, Clone, Copy)]
    enum Which {
        Fixed(u8),
        Field(Field),
    }

    impl MagLayout {
        fn of(name: &str, fields: &[(String, u8, usize)]) -> Option<MagLayout> {
            let find = |label: &str| fields.iter().find(|(l, _, _)| l == label).map(|(_, c, o)| (*c, *o));
            let three = |names: [&str; 3]| Some([find(names[0])?, find(names[1])?, find(names[2])?]);
            let instance = match name {
                "MAG" => find("I").map_or(Which::Fixed(0), Which::Field),
                "MAG2" => Which::Fixed(1),
                "MAG3" => Which::Fixed(2),
                _ => return None,
            };
            let time = find("TimeUS").map(|f| (f, 1e-6)).or_else(|| find("TimeMS").map(|f| (f, 1e-3)))?;
            Some(MagLayout {
                instance,
                time,
                field: three(["MagX", "MagY", "MagZ"])?,
                offsets: three(["OfsX", "OfsY", "OfsZ"]),
                motor: three(["MOX", "MOY", "MOZ"]).or_else(|| three(["MOfsX", "MOfsY", "MOfsZ"])),
            })
        }
    }

    /// The bytes a field of type `c` takes.
    fn width(c: u8) -> Option<usize> {
        Some(match c {
            b'b' | b'B' | b'M' => 1,
            b'h' | b'H' | b'c' | b'C' => 2,
            b'i' | b'I' | b'f' | b'e' | b'E' | b'L' | b'n' => 4,
            b'd' | b'q' | b'Q' => 8,
            b'N' => 16,
            b'Z' | b'a' => 64,
            _ => return None,
        })
    }

    /// A numeric field's value (`None` for text and arrays).
    fn number(c: u8, b: &[u8]) -> Option<f64> {
        let a = |n: usize| -> Option<&[u8]> { b.get(..n) };
        Some(match c {
            b'b' => a(1)?[0] as i8 as f64,
            b'B' | b'M' => a(1)?[0] as f64,
            b'h' => i16::from_le_bytes(a(2)?.try_into().ok()?) as f64,
            b'H' => u16::from_le_bytes(a(2)?.try_into().ok()?) as f64,
            b'c' => i16::from_le_bytes(a(2)?.try_into().ok()?) as f64 / 100.0,
            b'C' => u16::from_le_bytes(a(2)?.try_into().ok()?) as f64 / 100.0,
            b'i' | b'L' => i32::from_le_bytes(a(4)?.try_into().ok()?) as f64,
            b'I' => u32::from_le_bytes(a(4)?.try_into().ok()?) as f64,
            b'e' => i32::from_le_bytes(a(4)?.try_into().ok()?) as f64 / 100.0,
            b'E' => u32::from_le_bytes(a(4)?.try_into().ok()?) as f64 / 100.0,
            b'f' => f32::from_le_bytes(a(4)?.try_into().ok()?) as f64,
            b'd' => f64::from_le_bytes(a(8)?.try_into().ok()?),
            b'q' => i64::from_le_bytes(a(8)?.try_into().ok()?) as f64,
            b'Q' => u64::from_le_bytes(a(8)?.try_into().ok()?) as f64,
            _ => return None,
        })
    }

    /// Text up to its first NUL.
    fn text(b: &[u8]) -> String {
        let end = b.iter().position(|&c| c == 0).unwrap_or(b.len());
        String::from_utf8_lossy(&b[..end]).trim().to_string()
    }

    /// A `FMT` payload as a layout; `None` when it is not one.
    fn format(p: &[u8]) -> Option<(u8, Format)> {
        let (kind, length) = (p[0], p[1] as usize);
        let name = text(&p[2..6]);
        let types = text(&p[6..22]);
        let labels = text(&p[22..86]);
        let mut fields = Vec::new();
        let mut at = 0;
        for (c, label) in types.bytes().zip(labels.split(',')) {
            fields.push((label.to_string(), c, at));
            at += width(c)?;
        }
        let mag = MagLayout::of(&name, &fields);
        (length >= 3 && at + 3 <= length && !name.is_empty())
            .then_some((kind, Format { name, length, fields, mag }))
    }

    /// The compass parameters in force, by name.
    #[derive(Debug, Default)]
    struct Parameters(Vec<(String, f64)>);

    impl Parameters {
        fn set(&mut self, name: String, value: f64) {
            match self.0.iter_mut().find(|(n, _)| *n == name) {
                Some(p) => p.1 = value,
                None => self.0.push((name, value)),
            }
        }
        fn get(&self, name: &str) -> Option<f64> {
            self.0.iter().find(|(n, _)| n == name).map(|(_, v)| *v)
        }
        /// What undoes compass `instance`'s correction: `M⁻¹` (`None`: singular), `s`,
        /// whether there is one, and the compass's device id.
        fn inverse(&self, instance: u8) -> Inverse {
            let (m, s) = self.correction(instance);
            let identity = m == [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
            let n = if instance == 0 { String::new() } else { (instance as u16 + 1).to_string() };
            let device = self.get(&format!("COMPASS_DEV_ID{n}")).map_or(0, |d| d as u32);
            let inverse = magfit::nalgebra::Matrix3::from_fn(|i, j| m[i][j]).try_inverse();
            Inverse { inverse, scale: s, corrects: !identity || s != 1.0, device }
        }
        /// `M` and `s` of compass `instance` (0-based).
        fn correction(&self, instance: u8) -> ([[f64; 3]; 3], f64) {
            let n = match instance {
                0 => String::new(),
                k => (k as u16 + 1).to_string(),
            };
            let p = |name: &str| self.get(&format!("COMPASS_{name}")).unwrap_or(0.0);
            let d = [p(&format!("DIA{n}_X")), p(&format!("DIA{n}_Y")), p(&format!("DIA{n}_Z"))];
            let o = [p(&format!("ODI{n}_X")), p(&format!("ODI{n}_Y")), p(&format!("ODI{n}_Z"))];
            let m = if d == [0.0; 3] {
                [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
            } else {
                [[d[0], o[0], o[1]], [o[0], d[1], o[2]], [o[1], o[2], d[2]]]
            };
            let s = p(&format!("SCALE{n}"));
            (m, if (1.0 / 1.5..=1.5).contains(&s) { s } else { 1.0 })
        }
    }

    /// A compass's correction, undone (see [`Parameters::inverse`]).
    #[derive(Debug, Clone, Copy)]
    struct Inverse {
        inverse: Option<magfit::nalgebra::Matrix3<f64>>,
        scale: f64,
        corrects: bool,
        device: u32,
    }

    /// The raw magnetometer readings of a DataFlash log (in milligauss), and notes.
    pub(super) fn readings(
        bytes: &[u8],
        source: &str,
    ) -> Result<(Vec<Reading>, &'static str, Vec<String>), Error> {
        let fail = |at: usize, what: String| Error::input(source, None, format!("byte {at}: {what}"));
        let mut formats: Vec<Option<Format>> = vec![None; 256];
        let mut parameters = Parameters::default();
        let mut inverses: Vec<(u8, Inverse)> = Vec::new();
        let mut readings = Vec::new();
        let mut notes = Vec::new();
        let mut corrected = [false; 3];
        let mut singular = 0usize;
        let mut at = 0;
        let mut damaged: Option<usize> = None;
        let mut skipped = 0usize;
        while at + 3 <= bytes.len() {
            let layout = formats[bytes[at + 2] as usize].as_ref();
            let length = if bytes[at + 2] == FMT { FMT_PAYLOAD + 3 } else { layout.map_or(0, |f| f.length) };
            if bytes[at..at + 2] != HEAD || length == 0 {
                // Damaged bytes: read on from the next message that can be read.
                if at == 0 {
                    return Err(fail(0, "not a readable ArduPilot DataFlash log".into()));
                }
                damaged.get_or_insert(at);
                skipped += 1;
                at += 1;
                continue;
            }
            if at + length > bytes.len() {
                notes.push(format!("the log ends inside a message at byte {at} (cut off): read up to it"));
                at = bytes.len();
                break;
            }
            if let Some(start) = damaged.take() {
                notes.push(format!(
                    "{skipped} damaged byte{} at byte {start} are not a message: skipped, read on from byte {at}",
                    if skipped == 1 { "" } else { "s" }
                ));
                skipped = 0;
            }
            let payload = &bytes[at + 3..at + length];
            if bytes[at + 2] == FMT {
                let (kind, f) = format(payload)
                    .ok_or_else(|| fail(at, "a format message (FMT) that cannot be read".into()))?;
                formats[kind as usize] = Some(f);
                at += length;
                continue;
            }
            let f = layout.expect("a layout: length is not 0");
            if f.name == "PARM" {
                let value = |label: &str| {
                    f.fields
                        .iter()
                        .find(|(l, _, _)| l == label)
                        .and_then(|(_, c, o)| number(*c, &payload[*o..]))
                };
                let name = f
                    .fields
                    .iter()
                    .find(|(l, c, _)| l == "Name" && *c == b'N')
                    .map(|(_, _, o)| text(&payload[*o..*o + 16]));
                if let (Some(name), Some(v)) = (name, value("Value")) {
                    if name.starts_with("COMPASS_") {
                        parameters.set(name, v);
                        inverses.clear();
                    }
                }
            } else if let Some(mag) = &f.mag {
                let get = |(c, o): Field| number(c, &payload[o..]);
                let three = |f: [Field; 3]| Some([get(f[0])?, get(f[1])?, get(f[2])?]);
                let instance = match mag.instance {
                    Which::Fixed(i) => i,
                    Which::Field(f) => get(f).map_or(0, |i| i as u8),
                };
                let (Some(t), Some(field)) = (get(mag.time.0), three(mag.field)) else {
                    at += length;
                    continue;
                };
                let offsets = mag.offsets.and_then(three).unwrap_or([0.0; 3]);
                let motor = mag.motor.and_then(three).unwrap_or([0.0; 3]);
                // Worked out again only when a parameter changes.
                let undo = match inverses.iter().find(|(i, _)| *i == instance) {
                    Some((_, u)) => *u,
                    None => {
                        let u = parameters.inverse(instance);
                        inverses.push((instance, u));
                        u
                    }
                };
                if let Some(c) = corrected.get_mut(instance as usize) {
                    *c |= undo.corrects || offsets != [0.0; 3] || motor != [0.0; 3];
                }
                let Some(inverse) = undo.inverse else {
                    singular += 1;
                    at += length;
                    continue;
                };
                let u = inverse * magfit::nalgebra::Vector3::from([0, 1, 2].map(|k| field[k] - motor[k]));
                let raw = [0, 1, 2].map(|k| u[k] / undo.scale - offsets[k]);
                readings.push(Reading { time: t * mag.time.1, instance, device: undo.device, field: raw });
            }
            at += length;
        }
        if let Some(start) = damaged {
            notes.push(format!("the log ends in {skipped} damaged bytes from byte {start}: not read"));
        } else if at < bytes.len() {
            notes.push(format!("the log ends inside a message at byte {at} (cut off): read up to it"));
        }
        if singular > 0 {
            notes.push(format!(
                "{singular} MAG messages left out: their COMPASS_DIA/ODI matrix has no inverse"
            ));
        }
        let which: Vec<String> = (0u8..3).filter(|&k| corrected[k as usize]).map(|k| k.to_string()).collect();
        if !which.is_empty() {
            notes.push(format!(
                "MAG holds the field the vehicle corrected: rebuilt to the raw field for magnetometer{} {} \
                 with each message's offsets (OfsX…) and motor compensation (MOX…) and the logged COMPASS_DIA*, \
                 COMPASS_ODI*, COMPASS_SCALE*: raw = M⁻¹ (MAG − MO) / SCALE − OFS",
                if which.len() == 1 { "" } else { "s" },
                which.join(", ")
            ));
        }
        Ok((readings, "mG", notes))
    }
}

/// ROS bags: ROS 1's own format (<http://wiki.ros.org/Bags/Format/2.0>) and MCAP
/// (<https://mcap.dev/spec>), ROS 2's default since Iron. Each topic of
/// `sensor_msgs/MagneticField` (tesla) or `geometry_msgs/Vector3Stamped` (the unit is the
/// driver's: older IMU drivers published their magnetometer so) is one magnetometer,
/// numbered in the order the topics first appear; the time is the message header's stamp
/// (the recording time when the stamp is 0).
///
/// ROS 1 bags are walked here, record by record, rather than read with the `rosbag`
/// crate: that crate needs the index at the end of the bag, which a recording stopped by
/// a crash or a pulled cable does not have, and panics on it. MCAP is walked here too:
/// the `mcap` crate allocates the length a damaged record states before it checks it
/// (gigabytes for a few bytes of a cut-off file), and can panic inside a damaged chunk.
/// Chunks are decompressed with `ruzstd` (zstd) and `lz4_flex` (LZ4 frames), pure Rust.
pub mod ros {
    use super::Reading;
    use crate::Error;

    /// The first bytes of a ROS 1 bag.
    pub const BAG: &[u8] = b"#ROSBAG V2.0\n";
    /// The first bytes of an MCAP file.
    pub const MCAP: &[u8] = b"\x89MCAP0\r\n";

    /// What a topic's messages hold.
    #[derive(Debug, Clone, Copy, PartialEq)]
    enum Type {
        MagneticField,
        Vector3Stamped,
    }

    impl Type {
        fn of(name: &str) -> Option<Type> {
            match name.replace("/msg/", "/").as_str() {
                "sensor_msgs/MagneticField" => Some(Type::MagneticField),
                "geometry_msgs/Vector3Stamped" => Some(Type::Vector3Stamped),
                _ => None,
            }
        }
    }

    /// The topics found, in order, with their type: a topic's number is its instance.
    #[derive(Debug, Default)]
    struct Topics(Vec<(String, Type)>);

    impl Topics {
        fn number(&mut self, topic: &str, kind: Type) -> u8 {
            match self.0.iter().position(|(t, _)| t == topic) {
                Some(k) => k as u8,
                None => {
                    self.0.push((topic.to_string(), kind));
                    (self.0.len() - 1) as u8
                }
            }
        }

        /// The unit of the columns, and a note naming each magnetometer's topic.
        fn finish(&self, notes: &mut Vec<String>) -> &'static str {
            let each: Vec<String> = self
                .0
                .iter()
                .enumerate()
                .map(|(k, (t, kind))| format!("magnetometer {k}: {t} ({kind:?})"))
                .collect();
            if !each.is_empty() {
                notes.push(format!("topics read: {}", each.join("; ")));
            }
            if self.0.iter().all(|(_, k)| *k == Type::MagneticField) {
                "T"
            } else {
                if self.0.iter().any(|(_, k)| *k == Type::Vector3Stamped) {
                    notes.push("geometry_msgs/Vector3Stamped states no unit: say it with --units".into());
                }
                ""
            }
        }
    }

    /// A little-endian reader of a message's bytes.
    struct Bytes<'a> {
        data: &'a [u8],
        at: usize,
        /// Where alignment counts from (CDR: after the encapsulation header).
        origin: usize,
        /// CDR aligns each value to its size; ROS 1 packs them.
        aligned: bool,
        big: bool,
    }

    impl Bytes<'_> {
        fn take<const N: usize>(&mut self) -> Option<[u8; N]> {
            if self.aligned {
                let rel = self.at - self.origin;
                self.at += (N - rel % N) % N;
            }
            let b: [u8; N] = self.data.get(self.at..self.at + N)?.try_into().ok()?;
            self.at += N;
            Some(if self.big {
                let mut r = b;
                r.reverse();
                r
            } else {
                b
            })
        }
        fn u32(&mut self) -> Option<u32> {
            self.take::<4>().map(u32::from_le_bytes)
        }
        fn f64(&mut self) -> Option<f64> {
            self.take::<8>().map(f64::from_le_bytes)
        }
        fn string(&mut self) -> Option<()> {
            let n = self.u32()? as usize;
            self.at = self.at.checked_add(n).filter(|&e| e <= self.data.len())?;
            Some(())
        }
    }

    /// The stamp (seconds) and the vector of a message: the header (ROS 1: seq, stamp,
    /// frame; ROS 2: stamp, frame), then three doubles.
    fn decode(b: &mut Bytes) -> Option<(f64, [f64; 3])> {
        if !b.aligned {
            b.u32()?; // seq
        }
        let (sec, nsec) = (b.u32()?, b.u32()?);
        b.string()?;
        let v = [b.f64()?, b.f64()?, b.f64()?];
        Some((sec as f64 + nsec as f64 * 1e-9, v))
    }

    fn reading(time: f64, recorded: f64, instance: u8, v: [f64; 3]) -> Reading {
        let time = if time > 0.0 { time } else { recorded };
        Reading { time, instance, device: 0, field: v }
    }

    /// What a bag's messages have given so far: the magnetometers' topics and readings.
    #[derive(Default)]
    struct Found {
        topics: Topics,
        readings: Vec<Reading>,
        /// Messages too short for their type.
        undecoded: usize,
    }

    impl Found {
        /// A message of magnetometer `instance` (`b` at its start), recorded at `recorded`
        /// seconds.
        fn take(&mut self, b: &mut Bytes, instance: u8, recorded: f64) {
            match decode(b) {
                Some((t, v)) => self.readings.push(reading(t, recorded, instance, v)),
                None => self.undecoded += 1,
            }
        }

        fn finish(self, mut notes: Vec<String>) -> (Vec<Reading>, &'static str, Vec<String>) {
            if self.undecoded > 0 {
                notes.push(format!("{} messages shorter than their type: left out", self.undecoded));
            }
            let unit = self.topics.finish(&mut notes);
            (self.readings, unit, notes)
        }
    }

    /// The readings of a ROS 1 bag.
    pub(super) fn bag(
        bytes: &[u8],
        source: &str,
    ) -> Result<(Vec<Reading>, &'static str, Vec<String>), Error> {
        if !bytes.starts_with(BAG) {
            return Err(Error::input(source, None, "byte 0: not a ROS 1 bag (version 2.0)".into()));
        }
        let mut bag = Bag::default();
        let mut notes = Vec::new();
        let mut chunks = Vec::new();
        walk_bag(bytes, BAG.len(), 0, &mut bag, &mut chunks, &mut notes);
        for (at, inner) in chunks {
            walk_bag(&inner, 0, at, &mut bag, &mut Vec::new(), &mut notes);
        }
        Ok(bag.found.finish(notes))
    }

    /// What a ROS 1 bag's records have told so far.
    #[derive(Default)]
    struct Bag {
        /// Connection id → the magnetometer's number, when the connection is one.
        connections: Vec<(u32, u8)>,
        found: Found,
    }

    /// The records of `data` from `at` (header length, `name=value` fields, data length,
    /// data): connections and messages taken in, chunks handed back decompressed. `base`
    /// places a chunk's records in the file for the notes (0: the file itself).
    fn walk_bag(
        data: &[u8],
        mut at: usize,
        base: usize,
        bag: &mut Bag,
        chunks: &mut Vec<(usize, Vec<u8>)>,
        notes: &mut Vec<String>,
    ) {
        let u32_of = |v: &[u8]| v.get(..4).map(|b| u32::from_le_bytes(b.try_into().expect("4 bytes")));
        while at < data.len() {
            let Some((fields, body, end)) = record(data, at) else {
                notes.push(match base {
                    0 => format!("the bag ends inside a record at byte {at} (cut off): read up to it"),
                    _ => format!("the chunk at byte {base} ends inside a record: read up to it"),
                });
                return;
            };
            let field = |name: &str| fields.iter().find(|(n, _)| *n == name).map(|(_, v)| *v);
            match field("op").and_then(|o| o.first().copied()) {
                Some(0x05) if base == 0 => {
                    let size = field("size").and_then(u32_of).unwrap_or(0) as usize;
                    let inner = match field("compression") {
                        Some(b"none") | None => Ok(body.to_vec()),
                        Some(b"bz2") => inflate(bzip2::read::BzDecoder::new(body), size),
                        Some(b"lz4") => inflate(lz4_flex::frame::FrameDecoder::new(body), size),
                        Some(other) => Err(format!(
                            "compression {:?} is not one ROS writes",
                            String::from_utf8_lossy(other)
                        )),
                    };
                    match inner {
                        Ok(inner) => chunks.push((at, inner)),
                        Err(why) => {
                            notes.push(format!("a chunk at byte {at} cannot be read ({why}): left out"))
                        }
                    }
                }
                Some(0x07) => {
                    // A connection's data is the header of the topic it carries.
                    let kind = record_fields(body)
                        .iter()
                        .find(|(n, _)| *n == "type")
                        .and_then(|(_, v)| Type::of(&String::from_utf8_lossy(v)));
                    let topic = field("topic").map(String::from_utf8_lossy);
                    if let (Some(conn), Some(kind), Some(topic)) =
                        (field("conn").and_then(u32_of), kind, topic)
                    {
                        if !bag.connections.iter().any(|(c, _)| *c == conn) {
                            let n = bag.found.topics.number(&topic, kind);
                            bag.connections.push((conn, n));
                        }
                    }
                }
                Some(0x02) => {
                    let conn = field("conn").and_then(u32_of);
                    if let Some(&(_, instance)) =
                        conn.and_then(|c| bag.connections.iter().find(|(k, _)| *k == c))
                    {
                        let recorded = field("time").filter(|t| t.len() == 8).map_or(0.0, |t| {
                            u32_of(t).unwrap_or(0) as f64 + u32_of(&t[4..]).unwrap_or(0) as f64 * 1e-9
                        });
                        let mut b = Bytes { data: body, at: 0, origin: 0, aligned: false, big: false };
                        bag.found.take(&mut b, instance, recorded);
                    }
                }
                _ => {}
            }
            at = end;
        }
    }

    /// A chunk's records, decompressed: no more than the `size` its header gives (a
    /// damaged header cannot make the reader take all memory).
    fn inflate(decoder: impl std::io::Read, size: usize) -> Result<Vec<u8>, String> {
        let mut out = Vec::new();
        std::io::Read::read_to_end(&mut std::io::Read::take(decoder, size as u64), &mut out)
            .map(|_| out)
            .map_err(|e| e.to_string())
    }

    /// The record at `at`: its header fields, its data and where it ends.
    #[allow(clippy::type_complexity)]
    fn record(data: &[u8], at: usize) -> Option<(Vec<(&str, &[u8])>, &[u8], usize)> {
        let len = |k: usize| {
            data.get(k..k + 4).map(|b| u32::from_le_bytes(b.try_into().expect("4 bytes")) as usize)
        };
        let h = len(at)?;
        let header = data.get(at + 4..(at + 4).checked_add(h)?)?;
        let d = len(at + 4 + h)?;
        let start = at + 8 + h;
        let body = data.get(start..start.checked_add(d)?)?;
        Some((record_fields(header), body, start + d))
    }

    /// `name=value` fields, each after its length.
    fn record_fields(header: &[u8]) -> Vec<(&str, &[u8])> {
        let mut out = Vec::new();
        let mut at = 0;
        while let Some(n) =
            header.get(at..at + 4).map(|b| u32::from_le_bytes(b.try_into().expect("4 bytes")) as usize)
        {
            let Some(f) = header.get(at + 4..(at + 4).saturating_add(n)) else { break };
            if let Some(eq) = f.iter().position(|&c| c == b'=') {
                if let Ok(name) = std::str::from_utf8(&f[..eq]) {
                    out.push((name, &f[eq + 1..]));
                }
            }
            at += 4 + n;
        }
        out
    }

    /// The readings of an MCAP file (ROS 2: CDR messages).
    pub(super) fn mcap(
        bytes: &[u8],
        source: &str,
    ) -> Result<(Vec<Reading>, &'static str, Vec<String>), Error> {
        if !bytes.starts_with(MCAP) {
            return Err(Error::input(source, None, "byte 0: not an MCAP file".into()));
        }
        let mut file = Mcap::default();
        let mut notes = Vec::new();
        let mut chunks = Vec::new();
        walk_mcap(bytes, MCAP.len(), 0, &mut file, &mut chunks, &mut notes);
        for (at, compression, size, records) in chunks {
            let inner = match compression.as_str() {
                "" => Ok(records.to_vec()),
                "zstd" => ruzstd::decoding::StreamingDecoder::new(records)
                    .map_err(|e| e.to_string())
                    .and_then(|d| inflate(d, size)),
                "lz4" => inflate(lz4_flex::frame::FrameDecoder::new(records), size),
                other => Err(format!("compression {other:?} is not one MCAP defines")),
            };
            match inner {
                Ok(inner) => walk_mcap(&inner, 0, at, &mut file, &mut Vec::new(), &mut notes),
                Err(why) => notes.push(format!("a chunk at byte {at} cannot be read ({why}): left out")),
            }
        }
        Ok(file.found.finish(notes))
    }

    /// What an MCAP file's records have told so far.
    #[derive(Default)]
    struct Mcap {
        /// Schema id → message type.
        schemas: Vec<(u16, Option<Type>)>,
        /// Channel id → the magnetometer's number, when the channel is one.
        channels: Vec<(u16, u8)>,
        found: Found,
    }

    /// A chunk found: its byte, compression, uncompressed size and compressed records.
    type Chunk<'a> = (usize, String, usize, &'a [u8]);

    /// The records of `data` from `at` (opcode, 8-byte length, content; <https://mcap.dev/spec>):
    /// schemas, channels and messages taken in, chunks handed back. `base` places a
    /// chunk's records in the file for the notes.
    fn walk_mcap<'a>(
        data: &'a [u8],
        mut at: usize,
        base: usize,
        file: &mut Mcap,
        chunks: &mut Vec<Chunk<'a>>,
        notes: &mut Vec<String>,
    ) {
        while at < data.len() {
            // The end magic closes a whole file.
            if base == 0 && data.get(at..) == Some(MCAP) {
                return;
            }
            let whole = data.get(at + 1..at + 9).and_then(|l| {
                let len = u64::from_le_bytes(l.try_into().expect("8 bytes"));
                let end = (at as u64 + 9).checked_add(len).filter(|&e| e <= data.len() as u64)?;
                Some((data[at], &data[at + 9..end as usize], end as usize))
            });
            let Some((opcode, content, end)) = whole else {
                notes.push(match base {
                    0 => format!("the file ends inside a record at byte {at} (cut off): read up to it"),
                    _ => format!("the chunk at byte {base} ends inside a record: read up to it"),
                });
                return;
            };
            let mut c = Fields { data: content, at: 0 };
            match opcode {
                0x03 => {
                    if let (Some(id), Some(name)) = (c.u16(), c.string()) {
                        file.schemas.push((id, Type::of(name)));
                    }
                }
                0x04 => {
                    let (id, schema, topic, encoding) = (c.u16(), c.u16(), c.string(), c.string());
                    if let (Some(id), Some(schema), Some(topic), Some("cdr")) = (id, schema, topic, encoding)
                    {
                        let kind =
                            file.schemas.iter().rev().find(|(s, _)| *s == schema).and_then(|(_, k)| *k);
                        if let (Some(kind), false) = (kind, file.channels.iter().any(|(c, _)| *c == id)) {
                            let n = file.found.topics.number(topic, kind);
                            file.channels.push((id, n));
                        }
                    }
                }
                0x05 => {
                    let (channel, _, log_time) = (c.u16(), c.u32(), c.u64());
                    let instance =
                        channel.and_then(|ch| file.channels.iter().find(|(k, _)| *k == ch)).map(|(_, n)| *n);
                    if let (Some(instance), Some(log_time), Some(_)) = (instance, log_time, c.u64()) {
                        let data = &content[c.at..];
                        let big = data.get(1).is_some_and(|&k| k & 1 == 0);
                        let mut b = Bytes { data, at: 4, origin: 4, aligned: true, big };
                        file.found.take(&mut b, instance, log_time as f64 * 1e-9);
                    }
                }
                0x06 if base == 0 => {
                    let (_, _, size, _) = (c.u64(), c.u64(), c.u64(), c.u32());
                    let compression = c.string().map(str::to_string);
                    let records = c.u64().and_then(|n| content.get(c.at..c.at.checked_add(n as usize)?));
                    match (size, compression, records) {
                        (Some(size), Some(compression), Some(records)) => {
                            chunks.push((at, compression, size as usize, records))
                        }
                        _ => {
                            notes.push(format!("a chunk at byte {at} cannot be read (its header): left out"))
                        }
                    }
                }
                _ => {}
            }
            at = end;
        }
    }

    /// An MCAP record's fields, little-endian and packed.
    struct Fields<'a> {
        data: &'a [u8],
        at: usize,
    }

    impl<'a> Fields<'a> {
        fn take(&mut self, n: usize) -> Option<&'a [u8]> {
            let b = self.data.get(self.at..self.at.checked_add(n)?)?;
            self.at += n;
            Some(b)
        }
        fn u16(&mut self) -> Option<u16> {
            self.take(2).map(|b| u16::from_le_bytes(b.try_into().expect("2 bytes")))
        }
        fn u32(&mut self) -> Option<u32> {
            self.take(4).map(|b| u32::from_le_bytes(b.try_into().expect("4 bytes")))
        }
        fn u64(&mut self) -> Option<u64> {
            self.take(8).map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes")))
        }
        fn string(&mut self) -> Option<&'a str> {
            let n = self.u32()? as usize;
            std::str::from_utf8(self.take(n)?).ok()
        }
    }
}
