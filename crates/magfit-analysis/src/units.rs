//! What the fitted field says of the input's units (the Earth's 22–67 µT), and the
//! text lines that say it.

use crate::options::{GyroFlags, Units};
use magfit_io::input;

/// The Earth's field strength, µT, from the equator's weakest to the poles' strongest.
const EARTH_MICROTESLA: std::ops::RangeInclusive<f64> = 22.0..=67.0;

/// For people, what the fitted `field` is in the given units, or, without units, which
/// units it looks like (a field that is the Earth's in one of them): a label for the text
/// output's left column, and the message.
/// What the fitted field says of the units; `whole` when every reading is a whole number.
pub fn field_note(field: f64, units: Option<Units>, whole: bool) -> (&'static str, String) {
    let sig = magfit_io::output::sig;
    match units.map(|u| (u, u.gauss())) {
        None if whole && field >= 100.0 => (
            "units",
            format!(
                "a field of {} in whole numbers: probably raw counts{}; say --units counts (or the unit) to be sure",
                sig(field),
                if (220.0..=670.0).contains(&field) { " (the Earth's if they are mG)" } else { "" }
            ),
        ),
        Some((_, Some(gauss))) => {
            let microtesla = field * gauss * 100.0;
            if EARTH_MICROTESLA.contains(&microtesla) {
                ("field", format!("{} µT: within the Earth's 22–67 µT", sig(microtesla)))
            } else {
                (
                    "note",
                    format!(
                        "the field is {} µT in the units given, outside the Earth's 22–67 µT: check --units, \
                         or a magnet or steel near the sensor",
                        sig(microtesla)
                    ),
                )
            }
        }
        Some((_, None)) => ("field", format!("{} counts (raw sensor units)", sig(field))),
        None => {
            let candidates =
                [Units::Microtesla, Units::Gauss, Units::Milligauss, Units::Nanotesla, Units::Tesla];
            let earth =
                |u: &&Units| u.gauss().is_some_and(|g| EARTH_MICROTESLA.contains(&(field * g * 100.0)));
            match candidates.iter().find(earth) {
                Some(u) => (
                    "units",
                    format!(
                        "a field of {} is the Earth's if the input is in {}; say --units to be sure",
                        sig(field),
                        u.name()
                    ),
                ),
                None => (
                    "units",
                    format!(
                        "a field of {} is the Earth's in no common unit: raw counts? (--units counts)",
                        sig(field)
                    ),
                ),
            }
        }
    }
}

/// [`field_note`] as a line of the text output.
/// A note, when the file has a time column and three columns named like a gyroscope's
/// and `--gyro` was not given: how to calibrate with them.
pub fn gyro_hint(samples: &input::Samples, gyro: &GyroFlags) -> String {
    let (Some(header), Some(_), None) = (&samples.layout.header, samples.layout.time, &gyro.gyro) else {
        return String::new();
    };
    // "gyr_x", "GyroX", "gyro_y_deg_s", …: the axis letter after "gyr".
    let axis_of = |name: &str| -> Option<char> {
        let lower = name.to_ascii_lowercase();
        let rest = &lower[lower.find("gyr")? + 3..];
        let rest = rest.strip_prefix('o').unwrap_or(rest);
        rest.trim_start_matches(|c: char| !c.is_ascii_alphabetic()).chars().next()
    };
    let pick = |axis: char| header.iter().find(|n| axis_of(n) == Some(axis));
    let (Some(x), Some(y), Some(z)) = (pick('x'), pick('y'), pick('z')) else { return String::new() };
    let degrees = [x, y, z].iter().any(|n| n.to_ascii_lowercase().contains("deg") || n.contains('°'));
    format!(
        "gyroscope {x}, {y}, {z} look like a gyroscope's columns: `--gyro {x},{y},{z}{}` calibrates with it, \
         needing no sphere and not pulled by rests or a field that differs from place to place\n",
        if degrees { " --gyro-units deg/s" } else { "" }
    )
}

pub fn field_line(field: f64, units: Option<Units>, whole: bool) -> String {
    let (label, message) = field_note(field, units, whole);
    format!("{label:<10}{message}\n")
}

/// The input's units: `--units`, else as the file states them (a row of units, the
/// columns' names), and whether they are the file's.
pub fn units_of(flag: Option<Units>, samples: &input::Samples) -> (Option<Units>, bool) {
    match flag {
        Some(u) => (Some(u), false),
        None => {
            let stated = samples.units.as_deref().and_then(Units::from_name);
            (stated, stated.is_some())
        }
    }
}

/// [`field_line`] with the units [`units_of`] finds, saying when they are the file's.
pub fn field_line_of(field: f64, flag: Option<Units>, samples: &input::Samples) -> String {
    let (units, stated) = units_of(flag, samples);
    let line = field_line(field, units, samples.whole_numbers);
    match (stated, units) {
        (true, Some(u)) => format!("{} (in {}, as the file says)\n", line.trim_end(), u.name()),
        _ => line,
    }
}
