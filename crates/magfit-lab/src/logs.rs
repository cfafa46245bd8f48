//! Flight logs written as each vehicle writes them, from readings given in the
//! sensor's frame: PX4's ULog, ArduPilot's DataFlash (its `MAG` corrected as ArduPilot
//! corrects it), ROS 1 bags and MCAP (written by Foxglove's `mcap` crate). The readers'
//! tests and benches read them (feature `logs`).

use nalgebra::{Matrix3, Vector3};

/// A ULog as PX4 writes it: header, flag bits, the `sensor_mag` format, a parameter, a
/// subscription per magnetometer, then the readings in turn.
pub fn ulog(mags: &[(u32, Vec<Vector3<f64>>)]) -> Vec<u8> {
    fn record(out: &mut Vec<u8>, kind: u8, payload: &[u8]) {
        out.extend_from_slice(&(payload.len() as u16).to_le_bytes());
        out.push(kind);
        out.extend_from_slice(payload);
    }
    let mut out = b"ULog\x01\x12\x35\x01".to_vec();
    out.extend_from_slice(&0u64.to_le_bytes());
    record(&mut out, b'B', &[0; 40]);
    record(
        &mut out,
        b'F',
        b"sensor_mag:uint64_t timestamp;uint64_t timestamp_sample;uint32_t device_id;float x;float y;float z;\
          float temperature;uint32_t error_count;",
    );
    for (k, (id, _)) in mags.iter().enumerate() {
        let key = format!("int32_t CAL_MAG{k}_ID");
        let mut p = vec![key.len() as u8];
        p.extend_from_slice(key.as_bytes());
        p.extend_from_slice(&(*id as i32).to_le_bytes());
        record(&mut out, b'P', &p);
    }
    for k in 0..mags.len() {
        let mut a = vec![k as u8];
        a.extend_from_slice(&(k as u16).to_le_bytes());
        a.extend_from_slice(b"sensor_mag");
        record(&mut out, b'A', &a);
    }
    let n = mags[0].1.len();
    for i in 0..n {
        for (k, (id, readings)) in mags.iter().enumerate() {
            let t = 1_000_000 + i as u64 * 10_000 + k as u64 * 3;
            let mut d = (k as u16).to_le_bytes().to_vec();
            d.extend_from_slice(&t.to_le_bytes());
            d.extend_from_slice(&t.to_le_bytes());
            d.extend_from_slice(&id.to_le_bytes());
            for v in readings[i].iter() {
                d.extend_from_slice(&(*v as f32).to_le_bytes());
            }
            d.extend_from_slice(&25f32.to_le_bytes());
            d.extend_from_slice(&0u32.to_le_bytes());
            record(&mut out, b'D', &d);
        }
    }
    out
}

/// What the vehicle had when it logged: its calibration (milligauss, body frame) and the
/// motor compensation it added, which grows with the throttle.
pub struct Vehicle {
    /// COMPASS_OFS, milligauss.
    pub ofs: [f64; 3],
    /// COMPASS_DIA (all 0: no matrix).
    pub dia: [f64; 3],
    /// COMPASS_ODI.
    pub odi: [f64; 3],
    /// COMPASS_SCALE (outside 1/1.5…1.5: none).
    pub scale: f64,
    /// The motor compensation at full throttle, milligauss.
    pub motor: [f64; 3],
}

impl Vehicle {
    /// A vehicle with every correction in use: offsets, a matrix, a scale and motor
    /// compensation (what the benchmarks and tests write logs of).
    pub const EXAMPLE: Vehicle = Vehicle {
        ofs: [-80.0, 35.0, 120.0],
        dia: [1.02, 0.97, 1.01],
        odi: [0.01, -0.02, 0.015],
        scale: 1.03,
        motor: [12.0, -6.0, 20.0],
    };
}

/// ArduPilot's correction: `MAG = M · (s · (raw + OFS)) + MO`, no matrix when its
/// diagonal is 0 and no scale outside 1/1.5…1.5.
pub fn corrected(v: &Vehicle, raw: &Vector3<f64>, throttle: f64) -> ([i16; 3], [i16; 3]) {
    let m = match v.dia {
        [0.0, 0.0, 0.0] => Matrix3::identity(),
        d => Matrix3::new(d[0], v.odi[0], v.odi[1], v.odi[0], d[1], v.odi[2], v.odi[1], v.odi[2], d[2]),
    };
    let s = if (1.0 / 1.5..=1.5).contains(&v.scale) { v.scale } else { 1.0 };
    let mo = Vector3::from(v.motor) * throttle;
    let f = m * ((raw + Vector3::from(v.ofs)) * s) + mo;
    ([0, 1, 2].map(|k| f[k].round() as i16), [0, 1, 2].map(|k| mo[k].round() as i16))
}

/// A field's value as ArduPilot stores it: an integer (centi-units and 1e-7 degrees as
/// the stored integer), a float or text.
#[derive(Debug, Clone, PartialEq)]
pub enum Cell {
    /// An integer field (`bBhHiIqQ`, and the scaled `cCeEL` as stored).
    I(i64),
    /// A float field (`f`, `d`).
    F(f64),
    /// A text field (`nNZ`).
    T(String),
}

/// A DataFlash log as its formats and messages, written either as the vehicle writes it
/// (`.bin`) or as Mission Planner exports it (text `.log`: `FMT, 65, 35, MAG, …` lines,
/// then `MAG, 2000000, 0, -120, …`, the scaled types written in their units).
#[derive(Debug, Clone)]
pub struct DataFlashLog {
    /// Type, name, field types, labels.
    formats: Vec<(u8, String, String, String)>,
    messages: Vec<(u8, Vec<Cell>)>,
}

/// The bytes a DataFlash field type takes.
fn width(c: char) -> usize {
    match c {
        'b' | 'B' | 'M' => 1,
        'h' | 'H' | 'c' | 'C' => 2,
        'i' | 'I' | 'f' | 'e' | 'E' | 'L' | 'n' => 4,
        'd' | 'q' | 'Q' => 8,
        'N' => 16,
        'Z' => 64,
        other => panic!("no DataFlash field type {other:?}"),
    }
}

/// `text`'s bytes, padded with NULs to `n` (DataFlash's fixed-width text).
fn fixed(text: &str, n: usize) -> Vec<u8> {
    let mut b = text.as_bytes().to_vec();
    b.resize(n, 0);
    b
}

impl Default for DataFlashLog {
    fn default() -> Self {
        let fmt = (0x80, "FMT".into(), "BBnNZ".into(), "Type,Length,Name,Format,Columns".into());
        DataFlashLog { formats: vec![fmt], messages: Vec::new() }
    }
}

impl DataFlashLog {
    /// Adds the layout of messages of type `kind`.
    pub fn format(&mut self, kind: u8, name: &str, types: &str, labels: &str) {
        self.formats.push((kind, name.into(), types.into(), labels.into()));
    }

    /// Adds a message of type `kind`, one cell per field.
    pub fn message(&mut self, kind: u8, cells: Vec<Cell>) {
        self.messages.push((kind, cells));
    }

    fn types(&self, kind: u8) -> &str {
        &self.formats.iter().find(|f| f.0 == kind).expect("a format for each message").2
    }

    /// As the vehicle writes it.
    pub fn binary(&self) -> Vec<u8> {
        let mut out = Vec::new();
        for (kind, name, types, labels) in &self.formats {
            let length = 3 + types.chars().map(width).sum::<usize>();
            out.extend([0xA3, 0x95, 0x80, *kind, length as u8]);
            out.extend(fixed(name, 4));
            out.extend(fixed(types, 16));
            out.extend(fixed(labels, 64));
        }
        for (kind, cells) in &self.messages {
            out.extend([0xA3, 0x95, *kind]);
            for (c, cell) in self.types(*kind).chars().zip(cells) {
                match (c, cell) {
                    ('b', Cell::I(v)) => out.push(*v as i8 as u8),
                    ('B' | 'M', Cell::I(v)) => out.push(*v as u8),
                    ('h' | 'c', Cell::I(v)) => out.extend((*v as i16).to_le_bytes()),
                    ('H' | 'C', Cell::I(v)) => out.extend((*v as u16).to_le_bytes()),
                    ('i' | 'e' | 'L', Cell::I(v)) => out.extend((*v as i32).to_le_bytes()),
                    ('I' | 'E', Cell::I(v)) => out.extend((*v as u32).to_le_bytes()),
                    ('q', Cell::I(v)) => out.extend(v.to_le_bytes()),
                    ('Q', Cell::I(v)) => out.extend((*v as u64).to_le_bytes()),
                    ('f', Cell::F(v)) => out.extend((*v as f32).to_le_bytes()),
                    ('d', Cell::F(v)) => out.extend(v.to_le_bytes()),
                    ('n' | 'N' | 'Z', Cell::T(t)) => out.extend(fixed(t, width(c))),
                    other => panic!("a cell that is not of its field's type: {other:?}"),
                }
            }
        }
        out
    }

    /// As Mission Planner exports it: one line per message, the fields after its name.
    pub fn text(&self) -> String {
        let mut out = String::new();
        for (kind, name, types, labels) in &self.formats {
            let length = 3 + types.chars().map(width).sum::<usize>();
            out += &format!("FMT, {kind}, {length}, {name}, {types}, {labels}\n");
        }
        for (kind, cells) in &self.messages {
            out += &self.formats.iter().find(|f| f.0 == *kind).expect("a format").1;
            for (c, cell) in self.types(*kind).chars().zip(cells) {
                let text = match (c, cell) {
                    ('c' | 'C' | 'e' | 'E', Cell::I(v)) => format!("{:.2}", *v as f64 / 100.0),
                    ('L', Cell::I(v)) => format!("{:.7}", *v as f64 * 1e-7),
                    ('f', Cell::F(v)) => format!("{}", *v as f32),
                    (_, Cell::I(v)) => v.to_string(),
                    (_, Cell::F(v)) => v.to_string(),
                    (_, Cell::T(t)) => t.clone(),
                };
                out += ", ";
                out += &text;
            }
            out.push('\n');
        }
        out
    }
}

/// A DataFlash log as ArduPilot writes it: the formats, the compass parameters, then
/// `MAG` messages; `old` writes the older layout (`MAG`, `MAG2` without an instance field,
/// the motor offsets named `MOfsX…`).
pub fn dataflash(mags: &[(&Vehicle, Vec<Vector3<f64>>)], old: bool) -> DataFlashLog {
    let mut log = DataFlashLog::default();
    log.format(64, "PARM", "QNf", "TimeUS,Name,Value");
    if old {
        let labels = "TimeUS,MagX,MagY,MagZ,OfsX,OfsY,OfsZ,MOfsX,MOfsY,MOfsZ,Health,S";
        log.format(65, "MAG", "QhhhhhhhhhBI", labels);
        log.format(66, "MAG2", "QhhhhhhhhhBI", labels);
    } else {
        log.format(65, "MAG", "QBhhhhhhhhhBI", "TimeUS,I,MagX,MagY,MagZ,OfsX,OfsY,OfsZ,MOX,MOY,MOZ,Health,S");
    }
    for (k, (v, _)) in mags.iter().enumerate() {
        let n = if k == 0 { String::new() } else { (k + 1).to_string() };
        let mut params =
            vec![(format!("COMPASS_SCALE{n}"), v.scale), (format!("COMPASS_DEV_ID{n}"), 97539.0 + k as f64)];
        for (a, axis) in ["X", "Y", "Z"].iter().enumerate() {
            params.push((format!("COMPASS_OFS{n}_{axis}"), v.ofs[a]));
            params.push((format!("COMPASS_DIA{n}_{axis}"), v.dia[a]));
            params.push((format!("COMPASS_ODI{n}_{axis}"), v.odi[a]));
        }
        for (name, value) in params {
            log.message(64, vec![Cell::I(1000), Cell::T(name), Cell::F(value as f32 as f64)]);
        }
    }
    for i in 0..mags[0].1.len() {
        let throttle = 0.5 + 0.5 * (i as f64 * 0.05).sin();
        for (k, (v, readings)) in mags.iter().enumerate() {
            let (field, mo) = corrected(v, &readings[i], throttle);
            let mut cells = vec![Cell::I(2_000_000 + i as i64 * 10_000)];
            if !old {
                cells.push(Cell::I(k as i64));
            }
            let ofs = v.ofs.map(|o| o.round() as i16);
            cells.extend(field.iter().chain(ofs.iter()).chain(mo.iter()).map(|x| Cell::I(*x as i64)));
            cells.extend([Cell::I(1), Cell::I(0)]);
            log.message(if old { 65 + k as u8 } else { 65 }, cells);
        }
    }
    log
}

/// What a flight logged beside its compass, each at the compass's samples.
pub struct Flight<'a> {
    /// The attitude, body to north-east-down.
    pub attitude: &'a [nalgebra::UnitQuaternion<f64>],
    /// Latitude, longitude (degrees), height (metres).
    pub position: [f64; 3],
    /// The battery's current, amperes.
    pub current: &'a [f64],
    /// The GPS's UTC time at the first sample, seconds since 1970.
    pub utc_s: f64,
}

/// A DataFlash log of a flight as ArduPilot writes it: `MAG` (raw readings in milligauss,
/// no correction in force), `ATT` (roll and pitch in centidegrees, yaw 0–360°), `GPS` (a
/// 3-D fix, its week and milliseconds) and `BAT`, at 10 ms steps.
pub fn dataflash_flight(readings: &[Vector3<f64>], flight: &Flight<'_>) -> DataFlashLog {
    let mut log = DataFlashLog::default();
    log.format(65, "MAG", "QBhhhhhhhhhBI", "TimeUS,I,MagX,MagY,MagZ,OfsX,OfsY,OfsZ,MOX,MOY,MOZ,Health,S");
    log.format(70, "ATT", "QccccCC", "TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw");
    log.format(71, "GPS", "QBBIHBcLLe", "TimeUS,I,Status,GMS,GWk,NSats,HDop,Lat,Lng,Alt");
    log.format(72, "BAT", "QBff", "TimeUS,Inst,Volt,Curr");
    // GPS time: weeks and milliseconds since 1980-01-06, 18 s ahead of UTC.
    let gps = flight.utc_s - 315_964_800.0 + 18.0;
    for (i, r) in readings.iter().enumerate() {
        let t = 2_000_000 + i as i64 * 10_000;
        let mut mag = vec![Cell::I(t), Cell::I(0)];
        mag.extend(r.iter().map(|v| v.round() as i64).chain([0; 6]).map(Cell::I));
        mag.extend([Cell::I(1), Cell::I(0)]);
        log.message(65, mag);
        let (roll, pitch, yaw) = flight.attitude[i].euler_angles();
        let centi = |a: f64| Cell::I((a.to_degrees() * 100.0).round() as i16 as i64);
        let yaw = Cell::I((yaw.to_degrees().rem_euclid(360.0) * 100.0).round() as u16 as i64);
        log.message(70, vec![Cell::I(t), Cell::I(0), centi(roll), Cell::I(0), centi(pitch), Cell::I(0), yaw]);
        if i % 20 == 0 {
            let now = gps + i as f64 * 0.01;
            let week = (now / 604_800.0).floor();
            let e7 = |d: f64| Cell::I((d * 1e7).round() as i32 as i64);
            log.message(
                71,
                vec![
                    Cell::I(t),
                    Cell::I(0),
                    Cell::I(3),
                    Cell::I(((now - week * 604_800.0) * 1000.0).round() as u32 as i64),
                    Cell::I(week as i64),
                    Cell::I(12),
                    Cell::I(90),
                    e7(flight.position[0]),
                    e7(flight.position[1]),
                    Cell::I((flight.position[2] * 100.0).round() as i64),
                ],
            );
            log.message(
                72,
                vec![Cell::I(t), Cell::I(0), Cell::F(16.0), Cell::F(flight.current[i] as f32 as f64)],
            );
        }
    }
    log
}

/// A MagneticField message in ROS 1's serialisation: header (seq, stamp, frame), the
/// field (tesla), its covariance.
fn ros1_magnetic_field(seq: u32, t: f64, v: &Vector3<f64>) -> Vec<u8> {
    let mut m = seq.to_le_bytes().to_vec();
    m.extend((t.floor() as u32).to_le_bytes());
    m.extend((((t - t.floor()) * 1e9) as u32).to_le_bytes());
    m.extend(3u32.to_le_bytes());
    m.extend(b"imu");
    for x in v.iter().chain([0.0; 9].iter()) {
        m.extend(x.to_le_bytes());
    }
    m
}

/// A ROS 1 bag record: its header fields, then its data.
fn bag_record(fields: &[(&str, &[u8])], data: &[u8]) -> Vec<u8> {
    let mut h = Vec::new();
    for (name, value) in fields {
        h.extend(((name.len() + 1 + value.len()) as u32).to_le_bytes());
        h.extend(name.as_bytes());
        h.push(b'=');
        h.extend(*value);
    }
    let mut r = (h.len() as u32).to_le_bytes().to_vec();
    r.extend(h);
    r.extend((data.len() as u32).to_le_bytes());
    r.extend(data);
    r
}

/// A ROS 1 bag as `rosbag record` writes it, one chunk of the given compression holding a
/// connection per topic and the messages; `index` false leaves the index out (a recording
/// that was not closed).
pub fn ros1_bag(topics: &[(&str, Vec<Vector3<f64>>)], compression: &str, index: bool) -> Vec<u8> {
    let mut chunk = Vec::new();
    for (k, (topic, _)) in topics.iter().enumerate() {
        let conn = (k as u32).to_le_bytes();
        let inner = bag_record(
            &[
                ("topic", topic.as_bytes()),
                ("type", b"sensor_msgs/MagneticField"),
                ("md5sum", b"2f3b0b43eed0c9501de0fa3ff89a45aa"),
            ],
            &[],
        );
        // A connection record's data is its own header fields.
        let data = inner[4..inner.len() - 4].to_vec();
        chunk.extend(bag_record(&[("op", &[0x07]), ("conn", &conn), ("topic", topic.as_bytes())], &data));
    }
    for i in 0..topics[0].1.len() {
        for (k, (_, readings)) in topics.iter().enumerate() {
            let t = 1_700_000_000.0 + i as f64 * 0.01;
            let mut time = (t as u32).to_le_bytes().to_vec();
            time.extend((((t - t.floor()) * 1e9) as u32).to_le_bytes());
            let msg = ros1_magnetic_field(i as u32, t, &readings[i]);
            chunk.extend(bag_record(
                &[("op", &[0x02]), ("conn", &(k as u32).to_le_bytes()), ("time", &time)],
                &msg,
            ));
        }
    }
    let size = (chunk.len() as u32).to_le_bytes();
    let body = match compression {
        "none" => chunk,
        "bz2" => {
            let mut e = bzip2::write::BzEncoder::new(Vec::new(), bzip2::Compression::default());
            std::io::Write::write_all(&mut e, &chunk).unwrap();
            e.finish().unwrap()
        }
        _ => {
            let mut e = lz4_flex::frame::FrameEncoder::new(Vec::new());
            std::io::Write::write_all(&mut e, &chunk).unwrap();
            e.finish().unwrap()
        }
    };
    let mut bag = b"#ROSBAG V2.0\n".to_vec();
    let chunk =
        bag_record(&[("op", &[0x05]), ("compression", compression.as_bytes()), ("size", &size)], &body);
    let index_pos = if index { (bag.len() + 4096 + 8 + chunk.len()) as u64 } else { 0 };
    let header = bag_record(
        &[
            ("op", &[0x03]),
            ("index_pos", &index_pos.to_le_bytes()),
            ("conn_count", &(topics.len() as u32).to_le_bytes()),
            ("chunk_count", &1u32.to_le_bytes()),
        ],
        &[],
    );
    // The bag header is padded to 4096 bytes.
    let pad = 4096 - header.len();
    let mut header = header[..header.len() - 4].to_vec();
    header.extend((pad as u32).to_le_bytes());
    header.extend(vec![b' '; pad]);
    bag.extend(header);
    bag.extend(chunk);
    if index {
        for k in 0..topics.len() {
            bag.extend(bag_record(
                &[
                    ("op", &[0x04]),
                    ("ver", &1u32.to_le_bytes()),
                    ("conn", &(k as u32).to_le_bytes()),
                    ("count", &0u32.to_le_bytes()),
                ],
                &[],
            ));
        }
    }
    bag
}

/// An MCAP file as ROS 2 writes it: a schema and a channel per topic, CDR messages
/// (little-endian), chunked with the given compression.
pub fn mcap_bag(topics: &[(&str, Vec<Vector3<f64>>)], compression: Option<mcap::Compression>) -> Vec<u8> {
    let mut out = std::io::Cursor::new(Vec::new());
    {
        let mut w =
            mcap::WriteOptions::new().compression(compression).profile("ros2").create(&mut out).unwrap();
        let schema = w.add_schema("sensor_msgs/msg/MagneticField", "ros2msg", b"std_msgs/Header header\ngeometry_msgs/Vector3 magnetic_field\nfloat64[9] magnetic_field_covariance").unwrap();
        let channels: Vec<u16> = topics
            .iter()
            .map(|(t, _)| w.add_channel(schema, t, "cdr", &Default::default()).unwrap())
            .collect();
        for i in 0..topics[0].1.len() {
            for (k, (_, readings)) in topics.iter().enumerate() {
                let ns = 1_700_000_000_000_000_000u64 + i as u64 * 10_000_000;
                let mut m = vec![0, 1, 0, 0];
                m.extend(((ns / 1_000_000_000) as i32).to_le_bytes());
                m.extend(((ns % 1_000_000_000) as u32).to_le_bytes());
                m.extend(4u32.to_le_bytes());
                m.extend(b"imu\0");
                for x in readings[i].iter().chain([0.0; 9].iter()) {
                    m.extend(x.to_le_bytes());
                }
                let header = mcap::records::MessageHeader {
                    channel_id: channels[k],
                    sequence: i as u32,
                    log_time: ns,
                    publish_time: ns,
                };
                w.write_to_known_channel(&header, &m).unwrap();
            }
        }
        w.finish().unwrap();
    }
    out.into_inner()
}
