//! ROS bags: ROS 1's own format (<http://wiki.ros.org/Bags/Format/2.0>) and MCAP
//! (<https://mcap.dev/spec>), ROS 2's default since Iron. Each topic of
//! `sensor_msgs/MagneticField` (tesla) or `geometry_msgs/Vector3Stamped` (the unit is the
//! driver's: older IMU drivers published their magnetometer so) is one magnetometer,
//! numbered in the order the topics first appear; the time is the message header's stamp
//! (the recording time when the stamp is 0).
//!
//! ROS 1 bags are walked here, record by record, rather than read with the `rosbag`
//! crate: that crate needs the index at the end of the bag, which a recording stopped by
//! a crash or a pulled cable does not have, and panics on it. MCAP is walked here too:
//! the `mcap` crate allocates the length a damaged record states before it checks it
//! (gigabytes for a few bytes of a cut-off file), and can panic inside a damaged chunk.
//! Chunks are decompressed with `ruzstd` (zstd) and `lz4_flex` (LZ4 frames), pure Rust.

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

impl<'a> Bytes<'a> {
    /// Little-endian (or CDR big-endian) bytes packed: ROS 1 messages, MCAP records.
    fn packed(data: &'a [u8]) -> Self {
        Bytes { data, at: 0, origin: 0, aligned: false, big: false }
    }
    fn take<const N: usize>(&mut self) -> Option<[u8; N]> {
        if self.aligned {
            let rel = self.at - self.origin;
            self.at += (N - rel % N) % N;
        }
        let b: [u8; N] = self.slice(N)?.try_into().ok()?;
        Some(if self.big {
            let mut r = b;
            r.reverse();
            r
        } else {
            b
        })
    }
    fn slice(&mut self, n: usize) -> Option<&'a [u8]> {
        let b = self.data.get(self.at..self.at.checked_add(n)?)?;
        self.at += n;
        Some(b)
    }
    fn u16(&mut self) -> Option<u16> {
        self.take::<2>().map(u16::from_le_bytes)
    }
    fn u32(&mut self) -> Option<u32> {
        self.take::<4>().map(u32::from_le_bytes)
    }
    fn u64(&mut self) -> Option<u64> {
        self.take::<8>().map(u64::from_le_bytes)
    }
    fn f64(&mut self) -> Option<f64> {
        self.take::<8>().map(f64::from_le_bytes)
    }
    /// A string after its 4-byte length (CDR's counts its closing NUL).
    fn string(&mut self) -> Option<&'a str> {
        let n = self.u32()? as usize;
        std::str::from_utf8(self.slice(n)?).ok()
    }
}

/// The stamp (seconds) and the vector of a message: the header (ROS 1: seq, stamp,
/// frame; ROS 2: stamp, frame), then three doubles.
fn decode(b: &mut Bytes) -> Option<(f64, [f64; 3])> {
    if !b.aligned {
        b.u32()?; // seq
    }
    let (sec, nsec) = (b.u32()?, b.u32()?);
    let frame = b.u32()? as usize;
    b.slice(frame)?;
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
pub(super) fn bag(bytes: &[u8], source: &str) -> Result<(Vec<Reading>, &'static str, Vec<String>), Error> {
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
                    Some(other) => {
                        Err(format!("compression {:?} is not one ROS writes", String::from_utf8_lossy(other)))
                    }
                };
                match inner {
                    Ok(inner) => chunks.push((at, inner)),
                    Err(why) => notes.push(format!("a chunk at byte {at} cannot be read ({why}): left out")),
                }
            }
            Some(0x07) => {
                // A connection's data is the header of the topic it carries.
                let kind = record_fields(body)
                    .iter()
                    .find(|(n, _)| *n == "type")
                    .and_then(|(_, v)| Type::of(&String::from_utf8_lossy(v)));
                let topic = field("topic").map(String::from_utf8_lossy);
                if let (Some(conn), Some(kind), Some(topic)) = (field("conn").and_then(u32_of), kind, topic) {
                    if !bag.connections.iter().any(|(c, _)| *c == conn) {
                        let n = bag.found.topics.number(&topic, kind);
                        bag.connections.push((conn, n));
                    }
                }
            }
            Some(0x02) => {
                let conn = field("conn").and_then(u32_of);
                if let Some(&(_, instance)) = conn.and_then(|c| bag.connections.iter().find(|(k, _)| *k == c))
                {
                    let recorded = field("time").filter(|t| t.len() == 8).map_or(0.0, |t| {
                        u32_of(t).unwrap_or(0) as f64 + u32_of(&t[4..]).unwrap_or(0) as f64 * 1e-9
                    });
                    let mut b = Bytes::packed(body);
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
    let len =
        |k: usize| data.get(k..k + 4).map(|b| u32::from_le_bytes(b.try_into().expect("4 bytes")) as usize);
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
pub(super) fn mcap(bytes: &[u8], source: &str) -> Result<(Vec<Reading>, &'static str, Vec<String>), Error> {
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
        let mut c = Bytes::packed(content);
        match opcode {
            0x03 => {
                if let (Some(id), Some(name)) = (c.u16(), c.string()) {
                    file.schemas.push((id, Type::of(name)));
                }
            }
            0x04 => {
                let (id, schema, topic, encoding) = (c.u16(), c.u16(), c.string(), c.string());
                if let (Some(id), Some(schema), Some(topic), Some("cdr")) = (id, schema, topic, encoding) {
                    let kind = file.schemas.iter().rev().find(|(s, _)| *s == schema).and_then(|(_, k)| *k);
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
                    _ => notes.push(format!("a chunk at byte {at} cannot be read (its header): left out")),
                }
            }
            _ => {}
        }
        at = end;
    }
}
