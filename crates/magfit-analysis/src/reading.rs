//! Reading a recording for an analysis: the magnetometer the options name (one of
//! several), more of the file's columns, the time column, and what was skipped.

use crate::options::InputFlags;
use crate::Error as CliError;
use magfit::nalgebra::Vector3;
use magfit_io::input::{self, Column};
use magfit_io::Source;
use std::sync::Arc;

/// What reading says on the way: a note on the input (a flight log's summary, how its
/// shape was read) or a warning (lines skipped). A front end shows each once.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Notice {
    /// A note on the input named `source`.
    Note { source: String, text: String },
    /// Something a user should know: lines that were skipped.
    Warning(String),
}

/// Where notices go.
pub type Notify = Arc<dyn Fn(&Notice) + Send + Sync>;

/// A reader of a large file that may show its progress (a progress bar on a terminal).
pub type Progress = Arc<dyn Fn(std::fs::File, u64) -> Box<dyn std::io::Read> + Send + Sync>;

/// A recording to analyse: where its bytes are, how to read its magnetometer, and where
/// notices go.
#[derive(Clone)]
pub struct Input {
    pub source: Source,
    pub flags: InputFlags,
    pub notify: Notify,
    pub progress: Option<Progress>,
}

impl Input {
    /// An input whose notices are dropped.
    pub fn new(source: Source, flags: InputFlags) -> Self {
        Input { source, flags, notify: Arc::new(|_| {}), progress: None }
    }

    /// The same input, another magnetometer of it.
    pub fn with_instance(&self, instance: Option<usize>) -> Self {
        Input { flags: InputFlags { instance, ..self.flags.clone() }, ..self.clone() }
    }

    /// Standard input, which cannot be read a second time.
    pub fn is_stdin(&self) -> bool {
        self.source.is_stdin()
    }

    fn note(&self, source: &str, text: &str) {
        (self.notify)(&Notice::Note { source: source.to_string(), text: text.to_string() });
    }
}

/// Read the input the flags name, saying what was skipped; of a file with several
/// magnetometers, the one `instance` names (an error without it: `fit` and `judge` take
/// each, through [`read_magnetometers`]).
pub fn read_input(args: &Input) -> Result<input::Samples, CliError> {
    let (samples, found) = read_magnetometers(args)?;
    match (found.len(), args.flags.instance) {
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

/// The input, and the magnetometers it holds when there are several and `instance`
/// did not pick one (then the samples are the first one's, as chosen by name).
pub fn read_magnetometers(args: &Input) -> Result<(input::Samples, Vec<input::Instance>), CliError> {
    let samples = read_plain(args)?;
    if args.flags.columns.is_some() || args.is_stdin() {
        return match args.flags.instance {
            Some(n) if n > 0 => {
                Err(CliError::input("--instance", None, format!("no magnetometer {n}: one is read")))
            }
            _ => Ok((samples, Vec::new())),
        };
    }
    let found = input::instances(&samples, &args.source);
    let Some(n) = args.flags.instance else { return Ok((samples, found)) };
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
            let flags = InputFlags { columns: Some(spec), ..args.flags.clone() };
            let mut picked = read_plain(&Input { flags, ..args.clone() })?;
            picked.column_note = format!("magnetometer {n} of {}, chosen by their names", found.len());
            let header = picked.layout.header.clone().unwrap_or_default();
            picked.columns = c.map(|i| header.get(i).cloned().unwrap_or_else(|| format!("column {}", i + 1)));
            picked
        }
        (None, Some(only)) => {
            let picked = input::read_selected(&args.source, None, args.flags.skip_bad_lines, only)?;
            for text in &picked.notes {
                args.note(&picked.source, text);
            }
            picked
        }
        (None, None) => samples,
    };
    chosen.instance = Some(n);
    Ok((chosen, Vec::new()))
}

/// Of a text with several magnetometers (read as `samples` from `from`), the one
/// `instance` names, read from the same text; an error without one. For the commands
/// that write rows back (`clean`, `apply`) and so read the text once.
pub fn one_of_several(
    text: &[u8],
    samples: input::Samples,
    from: &Source,
    instance: Option<usize>,
    skip_bad_lines: bool,
) -> Result<input::Samples, CliError> {
    let found = if from.is_stdin() { Vec::new() } else { input::instances(&samples, from) };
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

fn read_plain(args: &Input) -> Result<input::Samples, CliError> {
    let plain = |file: std::fs::File, _| -> Box<dyn std::io::Read> { Box::new(file) };
    let progress: &dyn Fn(std::fs::File, u64) -> Box<dyn std::io::Read> = match &args.progress {
        Some(p) => p.as_ref(),
        None => &plain,
    };
    let samples = input::read_showing(
        &args.source,
        columns(&args.flags)?.as_ref(),
        args.flags.skip_bad_lines,
        progress,
    )
    .map_err(|e| match e.line() {
        Some(_) if !args.flags.skip_bad_lines => e.with_hint("--skip-bad-lines reads past such lines"),
        _ => e,
    })?;
    if let Some(note) = samples.skipped_note() {
        (args.notify)(&Notice::Warning(note));
    }
    for text in &samples.notes {
        args.note(&samples.source, text);
    }
    Ok(samples)
}

/// What was left out, with its ranges in the file's time column as well, when it has one
/// (the file is read again for them: only the rows at the ends of the ranges are kept).
pub fn with_times(
    samples: &input::Samples,
    from: &Source,
    outliers: Option<magfit_io::output::OutliersJson>,
) -> Option<magfit_io::output::OutliersJson> {
    let out = outliers?;
    let (Some(column), true) = (samples.layout.time, !from.is_stdin()) else { return Some(out) };
    if out.kinds.iter().all(|k| k.ranges.is_empty()) {
        return Some(out);
    }
    let Ok(bytes) = from.text() else { return Some(out) };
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
pub fn columns(args: &InputFlags) -> Result<Option<[Column; 3]>, CliError> {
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
    file: &Source,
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
    file: &Source,
    gyro: &crate::options::GyroFlags,
    options: &magfit::Options,
) -> Result<magfit::Calibrated, CliError> {
    calibrate_keeping(samples, file, gyro, options, false)
}

/// [`calibrate`], the readings left in `samples` when `keep` (the pipeline gets a copy).
pub fn calibrate_keeping(
    samples: &mut input::Samples,
    file: &Source,
    gyro: &crate::options::GyroFlags,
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
