//! ArduPilot's DataFlash log (<https://ardupilot.org/dev/docs/code-overview-adding-a-new-log-message.html>):
//! messages `A3 95 type payload`, their layouts given by `FMT` messages in the log itself.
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
    track: &mut Track,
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
                f.fields.iter().find(|(l, _, _)| l == label).and_then(|(_, c, o)| number(*c, &payload[*o..]))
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
        } else {
            vehicle(f, payload, track);
        }
        at += length;
    }
    if let Some(start) = damaged {
        notes.push(format!("the log ends in {skipped} damaged bytes from byte {start}: not read"));
    } else if at < bytes.len() {
        notes.push(format!("the log ends inside a message at byte {at} (cut off): read up to it"));
    }
    if singular > 0 {
        notes.push(format!("{singular} MAG messages left out: their COMPASS_DIA/ODI matrix has no inverse"));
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

/// Seconds from the Unix epoch to the GPS epoch (1980-01-06), and the leap seconds GPS
/// time runs ahead of UTC by (since 2017).
const GPS_EPOCH_UNIX: f64 = 315_964_800.0;
const GPS_LEAP_S: f64 = 18.0;

/// The vehicle's attitude (`ATT`), position and UTC time (`GPS`, first receiver, 3-D fix)
/// and current (`BAT`, first battery; `CURR` in older logs).
fn vehicle(f: &Format, payload: &[u8], track: &mut Track) {
    if !matches!(f.name.as_str(), "ATT" | "GPS" | "BAT" | "CURR") {
        return;
    }
    let value = |label: &str| {
        f.fields
            .iter()
            .find(|(l, _, _)| l == label)
            .and_then(|(_, c, o)| Some((*c, number(*c, payload.get(*o..)?)?)))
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
                track.position.push((t, [lat * 1e-7, lng * 1e-7, v("Alt").unwrap_or(0.0)]));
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
