//! What a recording holds, read once for a front end that shows it (Python's
//! `magfit.read`, the page): every magnetometer with its device id, and beside it the
//! accelerometer, the gyroscope, the reference orientation, the time, the position and
//! the current, each as the analysis would find it, and how the columns were chosen.

use crate::reading::{read_magnetometers, Input};
use crate::Error;
use magfit::nalgebra::Vector3;
use magfit_io::input::{self, Column, Samples};
use serde::Serialize;

/// One magnetometer of a recording.
#[derive(Debug, Clone, Serialize)]
pub struct Magnetometer {
    /// Its number (`instance`), 0 when the file holds one.
    pub instance: usize,
    /// For a person: its columns, or its rows.
    pub label: String,
    /// The columns its x, y, z were read from, and how they were chosen.
    pub columns: [String; 3],
    pub column_note: String,
    /// A flight log's device id, when it has one.
    pub device_id: Option<u64>,
    /// The readings, in the file's units.
    pub readings: Vec<[f64; 3]>,
}

/// Three columns of another sensor, one row per sample of the first magnetometer
/// (`NaN` where a row has none).
#[derive(Debug, Clone, Serialize)]
pub struct Triple {
    pub columns: [String; 3],
    pub values: Vec<[f64; 3]>,
}

/// What a recording holds.
#[derive(Debug, Clone, Serialize)]
pub struct Recording {
    /// The file's name.
    pub source: String,
    /// Every magnetometer, the first the one the analysis takes by default.
    pub magnetometers: Vec<Magnetometer>,
    /// The time column's name and its values in seconds, when it has one that increases.
    pub time: Option<(String, Vec<f64>)>,
    /// Columns named like an accelerometer's.
    pub accelerometer: Option<Triple>,
    /// Columns named like a gyroscope's, in the file's units.
    pub gyroscope: Option<Triple>,
    /// The vehicle's attitude (`q_w, q_x, q_y, q_z`, a flight log's), `NaN` where none.
    pub attitude: Option<Vec<[f64; 4]>>,
    /// Position (`lat_deg, lon_deg, alt_m`), where the log has one.
    pub position: Option<Vec<[f64; 3]>>,
    /// The current (`current_a`), amperes.
    pub current: Option<Vec<f64>>,
    /// The units the file states, if it does.
    pub units: Option<String>,
    /// Whatever reading noticed (a flight log's summary, the shape read).
    pub notes: Vec<String>,
    /// Every column the file's header names.
    pub header: Vec<String>,
}

/// Read everything [`Recording`] holds of `input`.
pub fn read(input: &Input) -> Result<Recording, Error> {
    let (first, found) = read_magnetometers(input)?;
    let mut magnetometers = Vec::new();
    if found.len() >= 2 {
        for i in &found {
            let samples = crate::reading::read_input(&input.with_instance(Some(i.number)))?;
            magnetometers.push(magnetometer(input, &samples, i.number, &i.label));
        }
    } else {
        let label = first.columns.join(", ");
        magnetometers.push(magnetometer(input, &first, first.instance.unwrap_or(0), &label));
    }
    // The other sensors are read beside the first magnetometer's rows, as `fit` reads them.
    let samples = match found.first() {
        Some(i) if found.len() >= 2 => crate::reading::read_input(&input.with_instance(Some(i.number)))?,
        _ => first,
    };
    let header = samples.layout.header.clone().unwrap_or_default();
    let name =
        |i: usize| header.get(i).map_or(format!("column {}", i + 1), |n| n.trim_matches('"').to_string());
    let time = samples.layout.time.and_then(|t| {
        let (times, _) = crate::reading::timed_columns(&samples, &input.source, "time", Vec::new()).ok()?;
        Some((name(t), times))
    });
    let triple = |stems: &[&str]| -> Result<Option<Triple>, Error> {
        let Some(axes) = crate::accel::named_axes(&header, stems) else { return Ok(None) };
        if input.is_stdin() {
            return Ok(None);
        }
        let wanted: Vec<Column> = axes.iter().map(|&i| Column::Index(i + 1)).collect();
        let table = input::read_columns(&samples, &input.source, &wanted)?;
        Ok(Some(Triple { columns: axes.map(name), values: rows(&table) }))
    };
    let accelerometer = triple(crate::accel::ACCEL)?;
    let gyroscope = triple(crate::accel::GYRO)?;
    let named = |names: &[&str]| -> Result<Option<Vec<Vec<f64>>>, Error> {
        let has = |n: &&str| header.iter().any(|h| h.trim_matches('"').eq_ignore_ascii_case(n));
        if input.is_stdin() || !names.iter().all(has) {
            return Ok(None);
        }
        let wanted: Vec<Column> = names.iter().map(|n| Column::Name(n.to_string())).collect();
        let table = input::read_columns(&samples, &input.source, &wanted)?;
        Ok(Some(
            (0..samples.points.len())
                .map(|k| table.iter().map(|c| c[k].unwrap_or(f64::NAN)).collect())
                .collect(),
        ))
    };
    let attitude = named(&crate::attitude::ATTITUDE_COLUMNS)?
        .map(|rows| rows.into_iter().map(|r| [r[0], r[1], r[2], r[3]]).collect());
    let position = named(&["lat_deg", "lon_deg", "alt_m"])?
        .map(|rows| rows.into_iter().map(|r| [r[0], r[1], r[2]]).collect());
    let current = named(&["current_a"])?.map(|rows| rows.into_iter().map(|r| r[0]).collect());
    Ok(Recording {
        source: samples.source.clone(),
        magnetometers,
        time,
        accelerometer,
        gyroscope,
        attitude,
        position,
        current,
        units: samples.units.clone(),
        notes: samples.notes.clone(),
        header,
    })
}

fn magnetometer(input: &Input, samples: &Samples, instance: usize, label: &str) -> Magnetometer {
    Magnetometer {
        instance,
        label: label.to_string(),
        columns: samples.columns.clone(),
        column_note: samples.column_note.clone(),
        device_id: (!input.is_stdin()).then(|| input::device_id(samples, &input.source)).flatten(),
        readings: samples.points.iter().map(|p: &Vector3<f64>| [p.x, p.y, p.z]).collect(),
    }
}

fn rows(table: &[Vec<Option<f64>>]) -> Vec<[f64; 3]> {
    (0..table[0].len()).map(|k| [0, 1, 2].map(|c| table[c][k].unwrap_or(f64::NAN))).collect()
}
