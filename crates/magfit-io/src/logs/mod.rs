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
//! * ArduPilot DataFlash ([`dataflash`]), binary or exported as text: `MAG` (or `MAG2`,
//!   `MAG3`), in milligauss, rebuilt to the raw field from the corrections the vehicle
//!   applied.
//! * ROS 1 bags and ROS 2 bags in MCAP ([`ros`]): every topic of `sensor_msgs/MagneticField`
//!   (tesla) or `geometry_msgs/Vector3Stamped` (a unit of the driver's), one magnetometer
//!   per topic.
//!
//! A PX4 or ArduPilot log that holds the vehicle's attitude adds it, and what goes with it,
//! as columns at each reading's time (the attitude-aided fit, `fit --attitude`, reads them):
//!
//! ```text
//! …,q_w,q_x,q_y,q_z[,lat_deg,lon_deg,alt_m][,current_a][,utc_s]
//! ```
//!
//! `q` the attitude, body (forward, right, down) to north-east-down, interpolated on the
//! sphere between the two around the reading (`vehicle_attitude`; `ATT`'s roll, pitch and
//! yaw); the position (`vehicle_global_position` or the GPS; `GPS` with a 3-D fix) and the
//! battery's current (`battery_status`; `BAT` or `CURR`), interpolated in time; `utc_s`
//! the GPS's UTC time, seconds since 1970. A cell is empty more than [`TRACK_GAP_S`] from
//! the nearest message, but the position's: the nearest fix, however far (the site's field
//! changes over kilometres).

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
    /// The same log exported as text by Mission Planner (`.log`).
    DataFlashText,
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
            Kind::DataFlashText => "ArduPilot DataFlash log as text",
            Kind::RosBag => "ROS 1 bag",
            Kind::Mcap => "MCAP file",
        }
    }

    /// Its name after "a" or "an".
    pub fn a(self) -> String {
        match self {
            Kind::Ulog | Kind::RosBag => format!("a {}", self.name()),
            Kind::DataFlash | Kind::DataFlashText | Kind::Mcap => format!("an {}", self.name()),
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
    } else if dataflash::is_text(head) {
        Some(Kind::DataFlashText)
    } else if head.starts_with(ros::BAG) {
        Some(Kind::RosBag)
    } else if head.starts_with(ros::MCAP) {
        Some(Kind::Mcap)
    } else {
        None
    }
}

/// What a log says of the vehicle beside its compass: each a time series on the log's
/// clock (seconds).
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct Track {
    /// The attitude, body to north-east-down, as `w, x, y, z`.
    pub attitude: Vec<(f64, [f64; 4])>,
    /// Latitude and longitude (degrees), height (metres).
    pub position: Vec<(f64, [f64; 3])>,
    /// The battery's current, amperes.
    pub current: Vec<(f64, f64)>,
    /// The GPS's UTC time, seconds since 1970.
    pub utc: Vec<(f64, f64)>,
}

/// A track's cell is left empty farther than this from the nearest message, seconds.
pub const TRACK_GAP_S: f64 = 1.0;

impl Track {
    fn sort(&mut self) {
        self.attitude.sort_by(|a, b| a.0.total_cmp(&b.0));
        self.position.sort_by(|a, b| a.0.total_cmp(&b.0));
        self.current.sort_by(|a, b| a.0.total_cmp(&b.0));
        self.utc.sort_by(|a, b| a.0.total_cmp(&b.0));
    }

    /// The header's added columns.
    fn header(&self) -> String {
        let mut h = String::new();
        if !self.attitude.is_empty() {
            h += ",q_w,q_x,q_y,q_z";
            if !self.position.is_empty() {
                h += ",lat_deg,lon_deg,alt_m";
            }
            if !self.current.is_empty() {
                h += ",current_a";
            }
            if !self.utc.is_empty() {
                h += ",utc_s";
            }
        }
        h
    }

    /// The added cells at time `t`.
    fn row(&self, t: f64, out: &mut String) {
        if self.attitude.is_empty() {
            return;
        }
        let cells = |out: &mut String, v: Option<&[f64]>, n: usize, digits: usize| match v {
            Some(v) => v.iter().for_each(|x| {
                let _ = write!(out, ",{x:.digits$}");
            }),
            None => (0..n).for_each(|_| out.push(',')),
        };
        let q = around(&self.attitude, t).map(|(a, b, f)| {
            use magfit::nalgebra::{Quaternion, UnitQuaternion};
            let unit =
                |q: &[f64; 4]| UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]));
            let (qa, qb) = (unit(&a), unit(&b));
            let q = qa.try_slerp(&qb, f, 1e-9).unwrap_or(if f < 0.5 { qa } else { qb });
            // One sign for one rotation: w ≥ 0.
            let q = if q.w < 0.0 { -q.into_inner() } else { q.into_inner() };
            [q.w, q.i, q.j, q.k]
        });
        cells(out, q.as_ref().map(|q| &q[..]), 4, 6);
        if !self.position.is_empty() {
            // The site's field changes over kilometres, not seconds: a reading far from every
            // fix (before the first, in a gap) takes the nearest.
            let p = around(&self.position, t)
                .map(|(a, b, f)| [0, 1, 2].map(|k| a[k] + f * (b[k] - a[k])))
                .or_else(|| nearest(&self.position, t));
            match p {
                Some(p) => {
                    let _ = write!(out, ",{:.7},{:.7},{:.2}", p[0], p[1], p[2]);
                }
                None => out.push_str(",,,"),
            }
        }
        if !self.current.is_empty() {
            let c = around(&self.current, t).map(|(a, b, f)| [a + f * (b - a)]);
            cells(out, c.as_ref().map(|c| &c[..]), 1, 3);
        }
        if !self.utc.is_empty() {
            // The offset of UTC from the log's clock, from the nearest fix.
            let k = self.utc.partition_point(|u| u.0 <= t).min(self.utc.len() - 1);
            let near = [k.saturating_sub(1), k]
                .into_iter()
                .min_by(|&a, &b| (self.utc[a].0 - t).abs().total_cmp(&(self.utc[b].0 - t).abs()))
                .unwrap_or(k);
            let (at, utc) = self.utc[near];
            let _ = write!(out, ",{:.3}", utc + (t - at));
        }
    }
}

/// The value of the message nearest `t`, however far.
fn nearest<T: Copy>(series: &[(f64, T)], t: f64) -> Option<T> {
    let k = series.partition_point(|s| s.0 <= t);
    [k.checked_sub(1), (k < series.len()).then_some(k)]
        .into_iter()
        .flatten()
        .min_by(|&a, &b| (series[a].0 - t).abs().total_cmp(&(series[b].0 - t).abs()))
        .map(|i| series[i].1)
}

/// The two messages around `t` (or the one within [`TRACK_GAP_S`] at an end) and the
/// fraction of the way from the first to the second.
fn around<T: Copy>(series: &[(f64, T)], t: f64) -> Option<(T, T, f64)> {
    let k = series.partition_point(|s| s.0 <= t);
    match (k.checked_sub(1).map(|i| series[i]), series.get(k).copied()) {
        (Some(a), Some(b)) if b.0 - a.0 <= 2.0 * TRACK_GAP_S && b.0 > a.0 => {
            Some((a.1, b.1, (t - a.0) / (b.0 - a.0)))
        }
        (Some(a), Some(b)) => {
            let near = if t - a.0 <= b.0 - t { a } else { b };
            ((near.0 - t).abs() <= TRACK_GAP_S).then_some((near.1, near.1, 0.0))
        }
        (Some(a), None) | (None, Some(a)) => ((a.0 - t).abs() <= TRACK_GAP_S).then_some((a.1, a.1, 0.0)),
        (None, None) => None,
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
    let mut track = Track::default();
    let (readings, unit, mut notes) = match kind {
        Kind::Ulog => ulog::readings(bytes, source, &mut track)?,
        Kind::DataFlash => dataflash::readings(bytes, source, &mut track)?,
        Kind::DataFlashText => dataflash::text_readings(bytes, source, &mut track)?,
        Kind::RosBag => ros::bag(bytes, source)?,
        Kind::Mcap => ros::mcap(bytes, source)?,
    };
    track.sort();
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
    if !track.attitude.is_empty() {
        notes.push(format!(
            "the vehicle's attitude ({} messages){}{}{} added as columns (the attitude-aided fit reads them)",
            track.attitude.len(),
            if track.position.is_empty() { "" } else { ", its position" },
            if track.current.is_empty() { "" } else { ", the battery's current" },
            if track.utc.is_empty() { "" } else { ", the GPS's UTC time" },
        ));
    }
    // A ULog's readings are `float`s: written as such, they read back to the same bits.
    Ok(Table { text: csv(&readings, unit, kind == Kind::Ulog, &track), notes })
}

/// The rows, time-sorted (stable, so each magnetometer keeps its own order).
fn csv(readings: &[Reading], unit: &str, single: bool, track: &Track) -> String {
    let mut sorted: Vec<&Reading> = readings.iter().collect();
    sorted.sort_by(|a, b| a.time.total_cmp(&b.time));
    let mut text = String::with_capacity(48 * (readings.len() + 1));
    let unit = if unit.is_empty() { String::new() } else { format!("_{unit}") };
    let _ = writeln!(text, "time_s,instance,device_id,mag_x{unit},mag_y{unit},mag_z{unit}{}", track.header());
    for r in sorted {
        let [x, y, z] = r.field;
        let _ = match single {
            true => write!(
                text,
                "{:.6},{},{},{},{},{}",
                r.time, r.instance, r.device, x as f32, y as f32, z as f32
            ),
            false => write!(text, "{:.6},{},{},{x},{y},{z}", r.time, r.instance, r.device),
        };
        track.row(r.time, &mut text);
        text.push('\n');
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A reading far from every fix still has the site: the nearest fix's position.
    #[test]
    fn the_position_is_the_nearest_fix_however_far() {
        let track = Track {
            attitude: vec![(0.0, [1.0, 0.0, 0.0, 0.0]), (100.0, [1.0, 0.0, 0.0, 0.0])],
            position: vec![(50.0, [47.0, 8.0, 400.0]), (51.0, [47.5, 8.5, 410.0])],
            ..Track::default()
        };
        let row = |t: f64| {
            let mut out = String::new();
            track.row(t, &mut out);
            out
        };
        assert_eq!(row(0.0), ",1.000000,0.000000,0.000000,0.000000,47.0000000,8.0000000,400.00");
        assert_eq!(row(50.5), ",,,,,47.2500000,8.2500000,405.00");
        assert_eq!(row(100.0), ",1.000000,0.000000,0.000000,0.000000,47.5000000,8.5000000,410.00");
    }
}
