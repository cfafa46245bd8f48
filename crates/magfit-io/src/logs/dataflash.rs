//! ArduPilot's DataFlash log (<https://ardupilot.org/dev/docs/code-overview-adding-a-new-log-message.html>):
//! messages `A3 95 type payload`, their layouts given by `FMT` messages in the log itself;
//! or the same log as Mission Planner exports it as text (`.log`), one message per line,
//! its name then its fields, the layouts in `FMT` lines:
//!
//! ```text
//! FMT, 130, 45, MAG, QBhhhhhhhhhBI, TimeUS,I,MagX,MagY,MagZ,OfsX,OfsY,OfsZ,MOX,MOY,MOZ,Health,S
//! MAG, 2000000, 0, -120, 35, 410, -80, 35, 120, 6, -3, 10, 1, 0
//! ```
//!
//! The text holds each field in its unit (the centi-units of `c`, `C`, `e`, `E` divided,
//! `L` in degrees), as the binary reader decodes it; both are read by one decoder.
//!
//! The `MAG` message holds the field *after* the vehicle's corrections
//! (`AP_Compass_Backend::correct_field`, in the body frame, milligauss):
//!
//! ```text
//! MAG = M · (s · (raw + OFS)) + MO
//! ```
//!
//! with `OFS` and `MO` (the motor compensation added) logged in the same message, `M`
//! the symmetric matrix of `COMPASS_DIA*` and `COMPASS_ODI*` (the identity when the
//! diagonal is 0) and `s` = `COMPASS_SCALE` (1 outside 1/1.5…1.5, as the vehicle treats
//! it). The reader inverts it, `raw = M⁻¹ (MAG − MO) / s − OFS`, with the parameters in
//! force at each message (a `PARM` message changes them), as ArduPilot's own log-based
//! calibration (WebTools' MAGFit) does.
//!
//! Written here rather than with the `ardupilot-binlog` crate: that crate skips damaged
//! bytes and stops at a cut-off message without saying so, and a calibration must not
//! lose readings silently.

use super::{Reading, Track};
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
        b'h' | b'H' | b'c' | b'C' | b'g' => 2,
        b'i' | b'I' | b'f' | b'e' | b'E' | b'L' | b'n' => 4,
        b'd' | b'q' | b'Q' => 8,
        b'N' => 16,
        b'Z' | b'a' => 64,
        _ => return None,
    })
}

/// A numeric field's value in its unit (`None` for text and arrays): the centi-units of
/// `c`, `C`, `e`, `E` divided by 100, `L` (latitude, longitude) in degrees.
fn number(c: u8, b: &[u8]) -> Option<f64> {
    let a = |n: usize| -> Option<&[u8]> { b.get(..n) };
    Some(match c {
        b'b' => a(1)?[0] as i8 as f64,
        b'B' | b'M' => a(1)?[0] as f64,
        b'h' => i16::from_le_bytes(a(2)?.try_into().ok()?) as f64,
        b'H' => u16::from_le_bytes(a(2)?.try_into().ok()?) as f64,
        b'c' => i16::from_le_bytes(a(2)?.try_into().ok()?) as f64 / 100.0,
        b'C' => u16::from_le_bytes(a(2)?.try_into().ok()?) as f64 / 100.0,
        b'i' => i32::from_le_bytes(a(4)?.try_into().ok()?) as f64,
        b'L' => i32::from_le_bytes(a(4)?.try_into().ok()?) as f64 * 1e-7,
        b'I' => u32::from_le_bytes(a(4)?.try_into().ok()?) as f64,
        b'e' => i32::from_le_bytes(a(4)?.try_into().ok()?) as f64 / 100.0,
        b'E' => u32::from_le_bytes(a(4)?.try_into().ok()?) as f64 / 100.0,
        b'f' => f32::from_le_bytes(a(4)?.try_into().ok()?) as f64,
        b'g' => half(u16::from_le_bytes(a(2)?.try_into().ok()?)),
        b'd' => f64::from_le_bytes(a(8)?.try_into().ok()?),
        b'q' => i64::from_le_bytes(a(8)?.try_into().ok()?) as f64,
        b'Q' => u64::from_le_bytes(a(8)?.try_into().ok()?) as f64,
        _ => return None,
    })
}

/// An IEEE 754 half-precision float (`g`).
fn half(h: u16) -> f64 {
    let (sign, exponent, fraction) = (if h >> 15 == 1 { -1.0 } else { 1.0 }, (h >> 10) & 0x1f, h & 0x3ff);
    sign * match exponent {
        0 => fraction as f64 * 2f64.powi(-24),
        0x1f if fraction == 0 => f64::INFINITY,
        0x1f => f64::NAN,
        e => (1.0 + fraction as f64 / 1024.0) * 2f64.powi(e as i32 - 15),
    }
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

/// A text `FMT` line's cells (after `FMT`: type, length, name, types, labels…) as a
/// layout whose fields are the cells after the message's name; `None` when it is not one.
fn text_format(cells: &[&str]) -> Option<Format> {
    let (length, name, types) = (cells.get(1)?.parse().ok()?, cells.get(2)?, cells.get(3)?);
    // (Some exporters leave the `Columns` label out of `FMT`'s own line.)
    let labels = cells.get(4..)?;
    if name.is_empty() || types.len() != labels.len() || types.bytes().any(|c| width(c).is_none()) {
        return None;
    }
    let fields: Vec<_> =
        types.bytes().zip(labels).enumerate().map(|(k, (c, l))| (l.to_string(), c, k)).collect();
    let mag = MagLayout::of(name, &fields);
    Some(Format { name: name.to_string(), length, fields, mag })
}

/// A message's fields, wherever they are: [`Field`]'s offset is the byte in a binary
/// payload, or the cell in a text line.
trait Fields {
    fn number(&self, field: Field) -> Option<f64>;
    fn text(&self, field: Field) -> Option<String>;
}

/// A binary message's payload.
struct Payload<'a>(&'a [u8]);

impl Fields for Payload<'_> {
    fn number(&self, (c, o): Field) -> Option<f64> {
        number(c, self.0.get(o..)?)
    }
    fn text(&self, (c, o): Field) -> Option<String> {
        Some(text(self.0.get(o..o + width(c)?)?))
    }
}

/// A text message's cells after its name.
struct Cells<'a>(&'a [&'a str]);

impl Fields for Cells<'_> {
    fn number(&self, (c, k): Field) -> Option<f64> {
        let cell = self.0.get(k)?;
        // A `float` field read as one: its text, however short, is the same 32-bit value.
        let v: f64 = match c {
            b'f' => cell.parse::<f32>().ok()? as f64,
            _ => cell.parse().ok()?,
        };
        // Some exporters write `L` as the stored integer rather than in degrees.
        Some(if c == b'L' && !cell.contains('.') && v.abs() > 360.0 { v * 1e-7 } else { v })
    }
    fn text(&self, (_, k): Field) -> Option<String> {
        self.0.get(k).map(|s| s.to_string())
    }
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

/// What the messages of a log say, binary or text, as they are read in order.
#[derive(Default)]
struct Decoder {
    parameters: Parameters,
    /// Each compass's undoing, worked out again only when a parameter changes.
    inverses: Vec<(u8, Inverse)>,
    readings: Vec<Reading>,
    /// Which compasses had a correction in force.
    corrected: [bool; 3],
    /// `MAG` messages whose correction cannot be undone.
    singular: usize,
}

impl Decoder {
    fn message(&mut self, f: &Format, m: &impl Fields, track: &mut Track) {
        if f.name == "PARM" {
            let find = |label: &str| f.fields.iter().find(|(l, _, _)| l == label).map(|(_, c, o)| (*c, *o));
            let name = find("Name").filter(|(c, _)| *c == b'N').and_then(|n| m.text(n));
            if let (Some(name), Some(v)) = (name, find("Value").and_then(|v| m.number(v))) {
                if name.starts_with("COMPASS_") {
                    self.parameters.set(name, v);
                    self.inverses.clear();
                }
            }
        } else if let Some(mag) = &f.mag {
            let three = |f: [Field; 3]| Some([m.number(f[0])?, m.number(f[1])?, m.number(f[2])?]);
            let instance = match mag.instance {
                Which::Fixed(i) => i,
                Which::Field(f) => m.number(f).map_or(0, |i| i as u8),
            };
            let (Some(t), Some(field)) = (m.number(mag.time.0), three(mag.field)) else { return };
            let offsets = mag.offsets.and_then(three).unwrap_or([0.0; 3]);
            let motor = mag.motor.and_then(three).unwrap_or([0.0; 3]);
            let undo = match self.inverses.iter().find(|(i, _)| *i == instance) {
                Some((_, u)) => *u,
                None => {
                    let u = self.parameters.inverse(instance);
                    self.inverses.push((instance, u));
                    u
                }
            };
            if let Some(c) = self.corrected.get_mut(instance as usize) {
                *c |= undo.corrects || offsets != [0.0; 3] || motor != [0.0; 3];
            }
            let Some(inverse) = undo.inverse else {
                self.singular += 1;
                return;
            };
            let u = inverse * magfit::nalgebra::Vector3::from([0, 1, 2].map(|k| field[k] - motor[k]));
            let raw = [0, 1, 2].map(|k| u[k] / undo.scale - offsets[k]);
            self.readings.push(Reading { time: t * mag.time.1, instance, device: undo.device, field: raw });
        } else {
            vehicle(f, m, track);
        }
    }

    /// The readings, with the notes on what undoing the corrections did.
    fn finish(self, mut notes: Vec<String>) -> (Vec<Reading>, &'static str, Vec<String>) {
        if self.singular > 0 {
            notes.push(format!(
                "{} MAG messages left out: their COMPASS_DIA/ODI matrix has no inverse",
                self.singular
            ));
        }
        let which: Vec<String> =
            (0u8..3).filter(|&k| self.corrected[k as usize]).map(|k| k.to_string()).collect();
        if !which.is_empty() {
            notes.push(format!(
                "MAG holds the field the vehicle corrected: rebuilt to the raw field for magnetometer{} {} \
                 with each message's offsets (OfsX…) and motor compensation (MOX…) and the logged COMPASS_DIA*, \
                 COMPASS_ODI*, COMPASS_SCALE*: raw = M⁻¹ (MAG − MO) / SCALE − OFS",
                if which.len() == 1 { "" } else { "s" },
                which.join(", ")
            ));
        }
        (self.readings, "mG", notes)
    }
}

/// The raw magnetometer readings of a DataFlash log (in milligauss), and notes.
pub(super) fn readings(
    bytes: &[u8],
    source: &str,
    track: &mut Track,
) -> Result<(Vec<Reading>, &'static str, Vec<String>), Error> {
    let fail = |at: usize, what: String| Error::input(source, None, format!("byte {at}: {what}"));
    let mut formats: Vec<Option<Format>> = vec![None; 256];
    let mut decoder = Decoder::default();
    let mut notes = Vec::new();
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
        } else {
            decoder.message(layout.expect("a layout: length is not 0"), &Payload(payload), track);
        }
        at += length;
    }
    if let Some(start) = damaged {
        notes.push(format!("the log ends in {skipped} damaged bytes from byte {start}: not read"));
    } else if at < bytes.len() {
        notes.push(format!("the log ends inside a message at byte {at} (cut off): read up to it"));
    }
    Ok(decoder.finish(notes))
}

/// Whether `head` opens a DataFlash log as text: its first line a `FMT` line.
pub fn is_text(head: &[u8]) -> bool {
    let head = head.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(head);
    let start = head.iter().position(|c| !c.is_ascii_whitespace()).unwrap_or(head.len());
    head[start..].starts_with(b"FMT,")
}

/// The raw magnetometer readings of a DataFlash log exported as text (milligauss), and
/// notes: lines that are not messages of the log's formats are skipped and counted.
pub(super) fn text_readings(
    bytes: &[u8],
    source: &str,
    track: &mut Track,
) -> Result<(Vec<Reading>, &'static str, Vec<String>), Error> {
    let bytes = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
    // By name: a text log names every message, and holds millions of lines.
    let mut formats: std::collections::HashMap<String, Format> = std::collections::HashMap::new();
    let mut decoder = Decoder::default();
    // Lines that are not messages: how many, the first, and the first of an unknown name.
    let (mut bad, mut first_bad, mut unknown) = (0usize, 0usize, None::<(usize, String)>);
    let mut cells: Vec<&str> = Vec::new();
    for (k, line) in bytes.split(|&b| b == b'\n').enumerate() {
        let number = k + 1;
        let Ok(line) = std::str::from_utf8(line) else {
            bad += 1;
            first_bad = if first_bad == 0 { number } else { first_bad };
            continue;
        };
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        cells.clear();
        cells.extend(line.split(',').map(str::trim));
        let name = cells[0];
        if name == "FMT" && cells.get(3) != Some(&"FMT") {
            let f = text_format(&cells[1..]).ok_or_else(|| {
                Error::input(source, None, format!("line {number}: a format line (FMT) that cannot be read"))
            })?;
            formats.insert(f.name.clone(), f);
            continue;
        }
        if name == "FMT" {
            continue;
        }
        match formats.get(name) {
            Some(f) if cells.len() > f.fields.len() => decoder.message(f, &Cells(&cells[1..]), track),
            Some(_) => {
                bad += 1;
                first_bad = if first_bad == 0 { number } else { first_bad };
            }
            None => {
                if unknown.is_none() {
                    unknown = Some((number, name.chars().take(16).collect()));
                }
                bad += 1;
                first_bad = if first_bad == 0 { number } else { first_bad };
            }
        }
    }
    let mut notes = Vec::new();
    if bad > 0 {
        let unknown =
            unknown.map_or(String::new(), |(n, name)| format!("; line {n}'s {name:?} has no FMT line"));
        notes.push(format!(
            "{bad} line{} that {} not messages of the log's formats (the first at line {first_bad}{unknown}): skipped",
            if bad == 1 { "" } else { "s" },
            if bad == 1 { "is" } else { "are" },
        ));
    }
    Ok(decoder.finish(notes))
}

/// Seconds from the Unix epoch to the GPS epoch (1980-01-06), and the leap seconds GPS
/// time runs ahead of UTC by (since 2017).
const GPS_EPOCH_UNIX: f64 = 315_964_800.0;
const GPS_LEAP_S: f64 = 18.0;

/// The vehicle's attitude (`ATT`), position and UTC time (`GPS`, first receiver, 3-D fix)
/// and current (`BAT`, first battery; `CURR` in older logs).
fn vehicle(f: &Format, m: &impl Fields, track: &mut Track) {
    if !matches!(f.name.as_str(), "ATT" | "GPS" | "BAT" | "CURR") {
        return;
    }
    let value = |label: &str| {
        f.fields.iter().find(|(l, _, _)| l == label).and_then(|(_, c, o)| Some((*c, m.number((*c, *o))?)))
    };
    let v = |label: &str| value(label).map(|(_, x)| x);
    let Some(t) = v("TimeUS").map(|t| t * 1e-6).or_else(|| v("TimeMS").map(|t| t * 1e-3)) else { return };
    match f.name.as_str() {
        "ATT" => {
            if let (Some(r), Some(p), Some(y)) = (v("Roll"), v("Pitch"), v("Yaw")) {
                // ZYX Euler angles, body to north-east-down.
                let q = magfit::nalgebra::UnitQuaternion::from_euler_angles(
                    r.to_radians(),
                    p.to_radians(),
                    y.to_radians(),
                );
                track.attitude.push((t, [q.w, q.i, q.j, q.k]));
            }
        }
        "GPS" => {
            if v("I").is_some_and(|i| i != 0.0) || v("Status").is_none_or(|s| s < 3.0) {
                return;
            }
            if let (Some(lat), Some(lng)) = (v("Lat"), v("Lng")) {
                track.position.push((t, [lat, lng, v("Alt").unwrap_or(0.0)]));
            }
            if let (Some(week), Some(ms)) = (v("GWk"), v("GMS")) {
                if week > 0.0 {
                    track.utc.push((t, GPS_EPOCH_UNIX + week * 604_800.0 + ms * 1e-3 - GPS_LEAP_S));
                }
            }
        }
        _ => {
            if v("Instance").or_else(|| v("Inst")).is_some_and(|i| i != 0.0) {
                return;
            }
            // Amperes: `CURR` of older logs kept centiamperes in an integer.
            let current = match value("Curr") {
                Some((b'h' | b'H' | b'i', c)) => Some(c / 100.0),
                other => other.map(|(_, c)| c),
            };
            if let Some(c) = current.filter(|c| c.is_finite()) {
                track.current.push((t, c));
            }
        }
    }
}
