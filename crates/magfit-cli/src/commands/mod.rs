//! One module per subcommand: parse nothing, compute nothing; call the core and print.

pub mod apply;
pub mod attitude;
pub mod clean;
pub mod evaluate;
pub mod experiment;
pub mod fit;
pub mod heading;
pub mod judge;
pub mod live;
pub mod oriented;
pub mod quick;
pub mod reference;
pub mod report;
pub mod simulate;
pub mod stopping;
pub mod tune;
pub mod vehicle;

use crate::args::{FieldFlags, InputArgs, Units};
use crate::error::CliError;
use crate::input::{self, Column};
use magfit::nalgebra::Vector3;
use std::path::Path;

/// Read the input the flags name, saying on standard error what was skipped; of a file
/// with several magnetometers, the one `--instance` names (an error without it: `fit`
/// and `judge` take each, through [`read_magnetometers`]).
pub fn read_input(args: &InputArgs) -> Result<input::Samples, CliError> {
    let (samples, found) = read_magnetometers(args)?;
    match (found.len(), args.instance) {
        (n, None) if n >= 2 => Err(CliError::input(
            &samples.source,
            None,
            format!(
                "{n} magnetometers in this file ({}): --instance N picks one (magfit fit and magfit judge take each)",
                found.iter().map(|i| format!("{}: {}", i.number, i.label)).collect::<Vec<_>>().join("; ")
            ),
        )),
        _ => Ok(samples),
    }
}

/// The input, and the magnetometers it holds when there are several and `--instance`
/// did not pick one (then the samples are the first one's, as chosen by name).
pub fn read_magnetometers(args: &InputArgs) -> Result<(input::Samples, Vec<input::Instance>), CliError> {
    let samples = read_plain(args)?;
    if args.columns.is_some() || args.file == "-" {
        return match args.instance {
            Some(n) if n > 0 => {
                Err(CliError::input("--instance", None, format!("no magnetometer {n}: one is read")))
            }
            _ => Ok((samples, Vec::new())),
        };
    }
    let found = input::instances(&samples, &args.file);
    let Some(n) = args.instance else { return Ok((samples, found)) };
    if found.is_empty() {
        return match n {
            0 => Ok((samples, found)),
            _ => Err(CliError::input("--instance", None, format!("no magnetometer {n}: the file has one"))),
        };
    }
    let Some(one) = found.iter().find(|i| i.number == n) else {
        let have: Vec<String> = found.iter().map(|i| i.number.to_string()).collect();
        return Err(CliError::input(
            "--instance",
            None,
            format!("no magnetometer {n}: the file has {}", have.join(", ")),
        ));
    };
    let mut chosen = match (one.columns, one.only) {
        (Some(c), _) => {
            let spec = c.map(|i| (i + 1).to_string()).join(",");
            let mut picked = read_plain(&InputArgs { columns: Some(spec), ..args.clone() })?;
            picked.column_note = format!("magnetometer {n} of {}, chosen by their names", found.len());
            let header = picked.layout.header.clone().unwrap_or_default();
            picked.columns = c.map(|i| header.get(i).cloned().unwrap_or_else(|| format!("column {}", i + 1)));
            picked
        }
        (None, Some(only)) => {
            let picked = input::read_selected(&args.file, None, args.skip_bad_lines, only)?;
            for text in &picked.notes {
                note(&picked.source, text);
            }
            picked
        }
        (None, None) => samples,
    };
    chosen.instance = Some(n);
    Ok((chosen, Vec::new()))
}

/// Of a text with several magnetometers (read as `samples` from `path`), the one
/// `instance` names, read from the same text; an error without one. For the commands
/// that write rows back (`clean`, `apply`) and so read the text once.
pub fn one_of_several(
    text: &[u8],
    samples: input::Samples,
    path: &str,
    instance: Option<usize>,
    skip_bad_lines: bool,
) -> Result<input::Samples, CliError> {
    let found = if path == "-" { Vec::new() } else { input::instances(&samples, path) };
    if found.len() < 2 {
        return Ok(samples);
    }
    let source = samples.source.clone();
    let Some(n) = instance else {
        return Err(CliError::input(
            &source,
            None,
            format!("{} magnetometers in this file: --instance N picks one", found.len()),
        ));
    };
    let Some(one) = found.iter().find(|i| i.number == n) else {
        return Err(CliError::input("--instance", None, format!("no magnetometer {n} in {source}")));
    };
    let mut picked = match (one.columns, one.only) {
        (Some(c), _) => {
            let spec = c.map(|i| input::Column::Index(i + 1));
            input::parse_with(text, source, Some(&spec), skip_bad_lines)?
        }
        (None, only) => input::parse_selected(text, source, None, skip_bad_lines, only)?,
    };
    picked.instance = Some(n);
    Ok(picked)
}

/// A note about an input, printed once however often the input is read (each
/// magnetometer of several reads it again).
fn note(source: &str, text: &str) {
    static SEEN: std::sync::Mutex<Vec<String>> = std::sync::Mutex::new(Vec::new());
    let line = format!("magfit: note: {source}: {text}");
    let mut seen = SEEN.lock().unwrap_or_else(|e| e.into_inner());
    if !seen.contains(&line) {
        eprintln!("{line}");
        seen.push(line);
    }
}

fn read_plain(args: &InputArgs) -> Result<input::Samples, CliError> {
    let samples =
        input::read_showing(&args.file, columns(args)?.as_ref(), args.skip_bad_lines, &|file, size| {
            Box::new(crate::terminal::byte_progress(size, "reading").wrap_read(file))
        })
        .map_err(|e| match e.line() {
            Some(_) if !args.skip_bad_lines => e.with_hint("--skip-bad-lines reads past such lines"),
            _ => e,
        })?;
    if let Some(note) = samples.skipped_note() {
        eprintln!("magfit: warning: {note}");
    }
    for text in &samples.notes {
        note(&samples.source, text);
    }
    Ok(samples)
}

/// What was left out, with its ranges in the file's time column as well, when it has one
/// (the file is read again for them: only the rows at the ends of the ranges are kept).
pub fn with_times(
    samples: &input::Samples,
    path: &str,
    outliers: Option<crate::output::OutliersJson>,
) -> Option<crate::output::OutliersJson> {
    let out = outliers?;
    let (Some(column), true) = (samples.layout.time, path != "-") else { return Some(out) };
    if out.kinds.iter().all(|k| k.ranges.is_empty()) {
        return Some(out);
    }
    let Ok((_, bytes)) = input::read_text(path) else { return Some(out) };
    let mut wanted: Vec<usize> =
        out.kinds.iter().flat_map(|k| k.ranges.iter().flat_map(|r| [r[0], r[1] - 1])).collect();
    wanted.sort_unstable();
    wanted.dedup();
    let mut value = std::collections::HashMap::new();
    let mut next = wanted.iter().peekable();
    for (k, row) in input::data_rows(&bytes, samples).enumerate() {
        let Some(&&w) = next.peek() else { break };
        if k == w {
            let field =
                samples.layout.split(&row).get(column).and_then(|f| f.trim_matches('"').parse::<f64>().ok());
            if let Some(t) = field {
                value.insert(k, t);
            }
            next.next();
        }
    }
    let times: Option<Vec<Vec<[f64; 2]>>> = out
        .kinds
        .iter()
        .map(|k| k.ranges.iter().map(|r| Some([*value.get(&r[0])?, *value.get(&(r[1] - 1))?])).collect())
        .collect();
    let name = samples
        .layout
        .header
        .as_ref()
        .and_then(|h| h.get(column).cloned())
        .unwrap_or_else(|| format!("column {}", column + 1));
    Some(match times {
        Some(t) => out.with_times(&name, t),
        None => out,
    })
}

/// The `--columns` flag, parsed.
pub fn columns(args: &InputArgs) -> Result<Option<[Column; 3]>, CliError> {
    args.columns
        .as_deref()
        .map(input::parse_columns)
        .transpose()
        .map_err(|m| CliError::input("--columns", None, m))
}

/// A fit that cannot be made, naming the columns it was made from (the commonest cause of
/// a plane or of no ellipsoid is a wrong column).
/// Columns of a file, one value per row (`None`: empty).
pub type Table = Vec<Vec<Option<f64>>>;

/// The time column (checked to increase) and the columns `wanted` of `samples`' rows, for
/// `flag` (`--gyro`, `--orientation`), which needs the time.
pub fn timed_columns(
    samples: &input::Samples,
    file: &str,
    flag: &str,
    wanted: Vec<Column>,
) -> Result<(Vec<f64>, Table), CliError> {
    let source = &samples.source;
    let time = samples.layout.time.ok_or_else(|| {
        CliError::input(
            source,
            None,
            format!("{flag} needs a time column (named t, time, …, or only increasing)"),
        )
    })?;
    let mut columns = vec![Column::Index(time + 1)];
    columns.extend(wanted);
    let mut table = input::read_columns(samples, file, &columns)?;
    let name = samples.layout.header.as_ref().and_then(|h| h.get(time)).map_or("", |n| n.as_str());
    let scale = seconds_per_unit(name);
    let times: Vec<f64> = table.remove(0).into_iter().map(|t| t.map_or(f64::NAN, |t| t * scale)).collect();
    // NaN (an empty time) counts as not increasing.
    if let Some(k) = times.windows(2).position(|w| w[1].partial_cmp(&w[0]).is_none_or(|o| o.is_lt())) {
        return Err(CliError::input(
            source,
            None,
            format!("the time column does not increase at sample {}", k + 1),
        ));
    }
    Ok((times, table))
}

/// Seconds per unit of a time column, from its name: `…ms`, `…(ms)`, `…_us`, `…µs`,
/// `…ns` (Android's and Sensor Logger's nanoseconds); otherwise seconds.
pub fn seconds_per_unit(name: &str) -> f64 {
    let lower = name.trim_matches('"').to_lowercase();
    let unit = lower.trim_end_matches([')', ']', ' ']);
    let ends = |u: &str| {
        unit.strip_suffix(u).is_some_and(|rest| {
            rest.is_empty() || rest.ends_with(|c: char| !c.is_ascii_alphabetic()) || rest.ends_with("time")
        })
    };
    if ends("ms") || ends("millis") || ends("msec") {
        1e-3
    } else if ends("us") || ends("µs") || ends("micros") || ends("usec") {
        1e-6
    } else if ends("ns") || ends("nanos") {
        1e-9
    } else {
        1.0
    }
}

/// The pipeline, with the gyroscope when `gyro` names its columns (then a time column
/// is needed). The readings are taken out of `samples`.
pub fn calibrate(
    samples: &mut input::Samples,
    file: &str,
    gyro: &crate::args::GyroFlags,
    options: &magfit::Options,
) -> Result<magfit::Calibrated, CliError> {
    calibrate_keeping(samples, file, gyro, options, false)
}

/// [`calibrate`], the readings left in `samples` when `keep` (the pipeline gets a copy).
pub fn calibrate_keeping(
    samples: &mut input::Samples,
    file: &str,
    gyro: &crate::args::GyroFlags,
    options: &magfit::Options,
    keep: bool,
) -> Result<magfit::Calibrated, CliError> {
    let points = |samples: &mut input::Samples| {
        if keep {
            samples.points.clone()
        } else {
            std::mem::take(&mut samples.points)
        }
    };
    let Some(spec) = &gyro.gyro else {
        // With a time column, the rests are found and thinned; a time that does not increase
        // is no time to find them by (the samples are calibrated as they are).
        if samples.layout.time.is_some() {
            if let Ok((times, _)) = timed_columns(samples, file, "rests", Vec::new()) {
                // Times in no unit known (a median step outside 0.1 ms – 1 s) find no rests.
                let mut steps: Vec<f64> = times.windows(2).map(|w| w[1] - w[0]).collect();
                let mid = steps.len() / 2;
                let median =
                    (!steps.is_empty()).then(|| *steps.select_nth_unstable_by(mid, f64::total_cmp).1);
                if median.is_some_and(|m| (1e-4..=1.0).contains(&m)) {
                    return Ok(magfit::pipeline::calibrate_timed(points(samples), &times, options));
                }
            }
        }
        return Ok(magfit::calibrate(points(samples), options));
    };
    let source = samples.source.clone();
    let gyro_columns = input::parse_column_list(spec, 3).map_err(|m| CliError::input("--gyro", None, m))?;
    let (times, table) = timed_columns(samples, file, "--gyro", gyro_columns)?;
    let scale = if gyro.gyro_units == "deg/s" { std::f64::consts::PI / 180.0 } else { 1.0 };
    let rates = (0..times.len())
        .map(|i| match (table[0][i], table[1][i], table[2][i]) {
            (Some(x), Some(y), Some(z)) => Ok(Vector3::new(x, y, z) * scale),
            _ => Err(CliError::input(
                &source,
                None,
                format!("sample {}: no angular rate in the --gyro columns {spec}", i + 1),
            )),
        })
        .collect::<Result<Vec<_>, _>>()?;
    let g = magfit::pipeline::Gyro { times: &times, rates: &rates, options: Default::default() };
    Ok(magfit::pipeline::calibrate_gyro(points(samples), &g, options))
}

pub fn fit_error(samples: &input::Samples, e: magfit::Error) -> CliError {
    // Data on one plane from standard input (which the level-turn path cannot read again).
    let vehicle = match e {
        magfit::Error::Planar { .. } => "; a vehicle's level turns: --vehicle",
        _ => "",
    };
    CliError::input(
        &samples.source,
        None,
        format!("{e} (columns {}: {}){vehicle}", samples.columns.join(", "), samples.column_note),
    )
}

/// Stream lines to `path`, or to standard output when there is none, through a buffer:
/// large outputs are never held whole in memory. A closed pipe (`| head`) ends quietly.
pub fn stream(
    path: Option<&Path>,
    write: impl FnOnce(&mut dyn std::io::Write) -> std::io::Result<()>,
) -> Result<(), CliError> {
    use std::io::Write;
    let name = path.map_or("<stdout>".to_string(), |p| p.display().to_string());
    let fail = |e: std::io::Error| CliError::input(&name, None, format!("cannot write: {e}"));
    let result = match path {
        Some(p) => {
            let file = std::fs::File::create(p).map_err(fail)?;
            let mut out = std::io::BufWriter::with_capacity(1 << 16, file);
            write(&mut out).and_then(|_| out.flush())
        }
        None => {
            let mut out = std::io::BufWriter::with_capacity(1 << 16, std::io::stdout().lock());
            write(&mut out).and_then(|_| out.flush())
        }
    };
    match result {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe && path.is_none() => Ok(()),
        other => other.map_err(fail),
    }
}

/// Write `text` to `path`, naming the file in the error.
pub fn write_file(path: &Path, text: &str) -> Result<(), CliError> {
    std::fs::write(path, text)
        .map_err(|e| CliError::input(&path.display().to_string(), None, format!("cannot write: {e}")))
}

/// The Earth's field strength, µT, from the equator's weakest to the poles' strongest.
const EARTH_MICROTESLA: std::ops::RangeInclusive<f64> = 22.0..=67.0;

/// For people, what the fitted `field` is in the given units, or, without units, which
/// units it looks like (a field that is the Earth's in one of them): a label for the text
/// output's left column, and the message.
/// What the fitted field says of the units; `whole` when every reading is a whole number.
pub fn field_note(field: f64, units: Option<Units>, whole: bool) -> (&'static str, String) {
    let sig = crate::output::sig;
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
pub fn gyro_hint(samples: &input::Samples, gyro: &crate::args::GyroFlags) -> String {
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
    use clap::ValueEnum;
    match flag {
        Some(u) => (Some(u), false),
        None => {
            let stated = samples.units.as_deref().and_then(|u| Units::from_str(u, false).ok());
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

/// `--inclination`, checked; else the site's (`--lat`, `--lon`).
pub fn inclination(flags: &FieldFlags) -> Result<Option<f64>, CliError> {
    match flags.inclination {
        Some(i) if !(i.is_finite() && (-90.0..=90.0).contains(&i)) => Err(CliError::input(
            "--inclination",
            None,
            format!("must be between -90 and 90 degrees, got {i}"),
        )),
        Some(i) => Ok(Some(i)),
        None => Ok(site(&flags.site)?.map(|s| s.field.inclination_deg)),
    }
}

/// The site `--lat`, `--lon`, `--alt`, `--date` name and the World Magnetic Model's field
/// there (`None` without them); an error naming the flag that is outside the model.
pub fn site(flags: &crate::args::SiteFlags) -> Result<Option<crate::output::WmmJson>, CliError> {
    let (Some(lat), Some(lon)) = (flags.lat, flags.lon) else { return Ok(None) };
    let (year, month, day) = match &flags.date {
        Some(d) => parse_date(d).ok_or_else(|| {
            CliError::input("--date", None, format!("{d:?} is not a date written YYYY-MM-DD"))
        })?,
        None => today(),
    };
    let altitude_m = flags.alt.unwrap_or(0.0);
    let site = magfit::site::Site {
        latitude_deg: lat,
        longitude_deg: lon,
        altitude_m,
        year,
        day: ordinal(year, month, day),
    };
    let field = site.field().map_err(|e| {
        let why = e.to_string();
        let flag = ["latitude", "longitude", "height", "date"]
            .iter()
            .zip(["--lat", "--lon", "--alt", "--date"])
            .find(|(w, _)| why.contains(*w))
            .map_or("--lat", |(_, f)| f);
        CliError::input(flag, None, why)
    })?;
    Ok(Some(crate::output::WmmJson {
        latitude_deg: lat,
        longitude_deg: lon,
        altitude_m,
        date: format!("{year:04}-{month:02}-{day:02}"),
        field,
        field_ratio: None,
    }))
}

/// `YYYY-MM-DD` as year, month, day, when it is a date.
fn parse_date(text: &str) -> Option<(i32, u8, u8)> {
    let mut parts = text.trim().splitn(3, '-');
    let year: i32 = parts.next()?.parse().ok()?;
    let month: u8 = parts.next()?.parse().ok()?;
    let day: u8 = parts.next()?.parse().ok()?;
    ((1..=12).contains(&month) && day >= 1 && day <= days_in(year, month)).then_some((year, month, day))
}

fn leap(year: i32) -> bool {
    (year % 4 == 0 && year % 100 != 0) || year % 400 == 0
}

fn days_in(year: i32, month: u8) -> u8 {
    match month {
        2 if leap(year) => 29,
        2 => 28,
        4 | 6 | 9 | 11 => 30,
        _ => 31,
    }
}

/// The day of the year, 1–366.
fn ordinal(year: i32, month: u8, day: u8) -> u16 {
    (1..month).map(|m| days_in(year, m) as u16).sum::<u16>() + day as u16
}

/// Today's date (UTC), from the system clock.
fn today() -> (i32, u8, u8) {
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
    date_of_unix(secs)
}

/// The UTC date `secs` seconds after 1970-01-01, as `YYYY-MM-DD`.
pub fn date_text(secs: u64) -> String {
    let (y, m, d) = date_of_unix(secs);
    format!("{y:04}-{m:02}-{d:02}")
}

fn date_of_unix(secs: u64) -> (i32, u8, u8) {
    let mut days = (secs / 86_400) as i64;
    let mut year = 1970;
    loop {
        let n = if leap(year) { 366 } else { 365 };
        if days < n {
            break;
        }
        days -= n;
        year += 1;
    }
    let mut month = 1;
    while days >= days_in(year, month) as i64 {
        days -= days_in(year, month) as i64;
        month += 1;
    }
    (year, month, days as u8 + 1)
}

/// The site's lines: the model's field there, and the fitted `field` against it in the
/// input's `units` (or which unit would make it the site's). Sets `wmm.field_ratio`.
pub fn site_lines(wmm: &mut crate::output::WmmJson, field: f64, units: Option<Units>) -> String {
    let f = &wmm.field;
    let ns = if wmm.latitude_deg >= 0.0 { "N" } else { "S" };
    let ew = if wmm.longitude_deg >= 0.0 { "E" } else { "W" };
    let mut text = format!(
        "site      WMM at {:.4}° {ns} {:.4}° {ew}, {} m, {}: F {:.0} ± {:.0} nT, inclination {:.2} ± {:.2}°, \
         declination {:.2} ± {:.2}°\n",
        wmm.latitude_deg.abs(),
        wmm.longitude_deg.abs(),
        wmm.altitude_m,
        wmm.date,
        f.field_nt,
        f.field_uncertainty_nt,
        f.inclination_deg,
        f.inclination_uncertainty_deg,
        f.declination_deg,
        f.declination_uncertainty_deg
    );
    let nt_per_unit = |u: Units| u.gauss().map(|g| g * 1e5);
    match units.and_then(nt_per_unit) {
        Some(nt) => {
            let ratio = field * nt / f.field_nt;
            wmm.field_ratio = Some(ratio);
            let off = (ratio - 1.0) * 100.0;
            let word = if off < 0.0 { "below" } else { "above" };
            let line =
                format!("the fitted field, {:.0} nT, is {:.1} % {word} the site's", field * nt, off.abs());
            if (ratio - 1.0).abs() > magfit::site::FIELD_TOLERANCE {
                text += &format!(
                    "          {line}: not the Earth's field here (ArduPilot refuses a calibration 30 % off); check \
                     --units, or steel, a magnet or electronics near the sensor\n"
                );
            } else {
                text += &format!("          {line}\n");
            }
        }
        None => {
            use clap::ValueEnum;
            let fits = Units::value_variants().iter().copied().find(|&u| {
                nt_per_unit(u)
                    .is_some_and(|nt| (field * nt / f.field_nt - 1.0).abs() <= magfit::site::FIELD_TOLERANCE)
            });
            text += &match fits {
                Some(u) => format!(
                    "          the field is the site's if the input is in {} (--units {})\n",
                    u.name(),
                    u.name()
                ),
                None => "          the field is the site's in no unit: raw counts, or a disturbed site\n"
                    .to_string(),
            };
        }
    }
    text
}

/// Run `one` on `first` and each of `more`, on all cores, and join the outputs in the
/// order given; a file that fails is one line (JSON `{"source", "error"}` in JSON lines,
/// else a `magfit: error:` line on standard error) and the others go on. The exit code is
/// 2 when any failed.
pub fn many_files(
    first: &InputArgs,
    more: &[String],
    json_lines: bool,
    one: impl Fn(&InputArgs) -> Result<String, CliError> + Sync,
) -> (String, u8) {
    use rayon::prelude::*;
    let files: Vec<&str> =
        std::iter::once(first.file.as_str()).chain(more.iter().map(String::as_str)).collect();
    let results: Vec<(String, Result<String, CliError>)> = files
        .par_iter()
        .map(|f| {
            let input = InputArgs { file: f.to_string(), ..first.clone() };
            let source = if *f == "-" { "<stdin>".to_string() } else { f.to_string() };
            (source, one(&input))
        })
        .collect();
    let mut out = String::new();
    let mut code = crate::error::EXIT_OK;
    for (k, (source, r)) in results.into_iter().enumerate() {
        match r {
            Ok(text) => {
                if k > 0 && !json_lines {
                    out.push('\n');
                }
                out.push_str(&text);
            }
            Err(e) => {
                code = crate::error::EXIT_ERROR;
                let label = crate::terminal::stderr_paint("magfit: error:", crate::terminal::Colour::Red);
                eprintln!("{label} {e}");
                if json_lines {
                    #[derive(serde::Serialize)]
                    struct Failed<'a> {
                        source: &'a str,
                        error: String,
                    }
                    let line = Failed { source: &source, error: e.to_string() };
                    out.push_str(&(serde_json::to_string(&line).expect("plain data serialises") + "\n"));
                }
            }
        }
    }
    (out, code)
}

/// A reference orientation from a row's W, X, Y, Z: `None` where a cell is empty or the four
/// are no rotation (a reference that was lost, or not a quaternion at all).
pub fn rotation(
    w: Option<f64>,
    x: Option<f64>,
    y: Option<f64>,
    z: Option<f64>,
) -> Option<magfit::nalgebra::UnitQuaternion<f64>> {
    let q = magfit::nalgebra::Quaternion::new(w?, x?, y?, z?);
    (q.norm() > 0.5 && q.norm() < 2.0).then(|| magfit::nalgebra::UnitQuaternion::from_quaternion(q))
}
