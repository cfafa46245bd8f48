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

pub mod dataflash;
pub mod ros;
pub mod ulog;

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
