//! `judge`: whether a recording is good enough to calibrate from, overall and in windows,
//! on the path `fit` would take.

use crate::options::{Format, Options, Sensor};
use crate::reading::Input;
use crate::Error as CliError;
use magfit::judge::Verdict;
use magfit_io::input::Instance;
use magfit_io::output::{AttitudeReport, JudgeReport, JudgementJson, PlanarReport};

/// What `judge` answers.
#[derive(Debug, Clone)]
pub enum Judged {
    /// The judgement of readings that turned over (and of their windows); `lines` are
    /// what its text adds, `columns` how the text names the columns.
    Sphere { report: Box<JudgeReport>, columns: String, lines: String },
    /// A vehicle's level turns.
    Vehicle(Box<PlanarReport>),
    /// A log's readings against its own attitude and the site's field.
    Attitude(Box<AttitudeReport>),
    /// Each magnetometer of a file that holds several.
    Several { source: String, each: Vec<(Instance, Result<Judged, CliError>)> },
}

impl Judged {
    /// Whether the overall verdict (of every magnetometer) is accept.
    pub fn accepted(&self) -> bool {
        match self {
            Judged::Sphere { report, .. } => report.overall.verdict == Verdict::Accept,
            Judged::Vehicle(report) => report.verdict == Verdict::Accept,
            Judged::Attitude(report) => report.verdict == Verdict::Accept,
            Judged::Several { each, .. } => each.iter().all(|(_, j)| j.as_ref().is_ok_and(Judged::accepted)),
        }
    }

    /// The judgement in `format`; several magnetometers take text or JSON lines.
    pub fn render(&self, format: Format) -> Result<String, CliError> {
        Ok(match self {
            Judged::Sphere { report, columns, lines } => match format {
                Format::Text => report.text(&report.source, columns) + lines,
                Format::Json => serde_json::to_string_pretty(report).expect("plain data serialises") + "\n",
                Format::JsonLines => crate::fit::json_line(report),
            },
            Judged::Vehicle(report) => match format {
                Format::Text => report.text(),
                Format::Json => report.json(),
                Format::JsonLines => crate::fit::json_line(report),
            },
            Judged::Attitude(report) => match format {
                Format::Text => report.text(),
                Format::Json => report.json(),
                Format::JsonLines => crate::fit::json_line(report.as_ref()),
            },
            Judged::Several { source, each } => {
                if format == Format::Json {
                    return Err(CliError::input(
                        source,
                        None,
                        format!(
                            "{} magnetometers in this file: --instance N picks one; --format text or json-lines \
                             judges them all",
                            each.len()
                        ),
                    ));
                }
                let mut out = String::new();
                for (i, judged) in each {
                    let text = judged.as_ref().map_err(Clone::clone)?.render(format)?;
                    match format {
                        Format::Text => {
                            if !out.is_empty() {
                                out.push('\n');
                            }
                            out.push_str(&format!("magnetometer {} ({})\n{text}", i.number, i.label));
                        }
                        _ => out.push_str(&text),
                    }
                }
                out
            }
        })
    }

    /// The text a person reads.
    pub fn text(&self) -> Result<String, CliError> {
        self.render(Format::Text)
    }

    /// The JSON document (JSON lines for several magnetometers).
    pub fn json(&self) -> Result<String, CliError> {
        match self {
            Judged::Several { .. } => self.render(Format::JsonLines),
            _ => self.render(Format::Json),
        }
    }
}

/// Judge `input` as `magfit judge FILE` does: each magnetometer of a file that holds
/// several, unless `instance` picks one.
pub fn judge(input: &Input, options: &Options) -> Result<Judged, CliError> {
    if input.flags.instance.is_none() {
        let (_, found) = crate::reading::read_magnetometers(input)?;
        if found.len() >= 2 {
            let mut each = Vec::new();
            for i in found {
                // An error is said when the judgement is shown, after what the format allows.
                let judged = judge_one(&input.with_instance(Some(i.number)), options);
                each.push((i, judged));
            }
            return Ok(Judged::Several { source: input.source.name(), each });
        }
    }
    judge_one(input, options)
}

/// Judge one magnetometer: an error for a file with several unless `instance` picks one
/// (`magfit judge` of many files).
pub fn judge_one(input: &Input, options: &Options) -> Result<Judged, CliError> {
    crate::site::inclination(&options.field_flags)?;
    let accel = options.sensor == Sensor::Accel;
    let vehicle = |chosen_by: &'static str| -> Result<Judged, CliError> {
        let (report, _) =
            crate::vehicle::calibrate(&crate::vehicle::VehicleArgs::of(options, input, chosen_by))?;
        Ok(Judged::Vehicle(Box::new(report)))
    };
    if options.vehicle && !accel {
        return vehicle("--vehicle");
    }
    let mut samples = crate::reading::read_input(input)?;
    if let Some(chosen_by) = crate::attitude::chosen(options, input, &samples) {
        let (report, _) = crate::attitude::run(options, input, samples, chosen_by)?;
        return Ok(Judged::Attitude(Box::new(report)));
    }
    let mut known = options.known;
    if accel {
        let g = crate::accel::as_accelerometer(&mut samples, &input.source, &options.accel, &options.gyro)?;
        known.field = known.field.or(g);
    }
    let pipeline = magfit::Options {
        noise_correction: !options.no_noise_correction,
        ..options.judge.pipeline(known, options.window)
    };
    let acc = match accel {
        false => crate::accel::accelerometer(&samples, &input.source, &options.accel, Some(&options.gyro))?,
        true => None,
    };
    // A vehicle's level turns, chosen by themselves.
    if let Some(why) = crate::vehicle::chosen(acc.as_ref(), &samples, accel, &input.source) {
        return vehicle(why);
    }
    crate::vehicle::no_deviation_here(options.heading_column.as_deref())?;
    // The gyroscope calibrates a magnetometer, not an accelerometer.
    let gyro = if accel { crate::accel::no_gyro() } else { options.gyro.clone() };
    let calibrated =
        crate::reading::calibrate_keeping(&mut samples, &input.source, &gyro, &pipeline, acc.is_some())?;
    let (overall, windows) = (&calibrated.judgement, &calibrated.windows);
    let reference = calibrated.calibration().copied();
    let mut overall_json = JudgementJson::new(overall);
    overall_json.outliers = crate::reading::with_times(&samples, &input.source, overall_json.outliers.take());
    // The site's field, and the fitted one against it.
    let mut wmm = crate::site::site(&options.field_flags.site)?;
    let units = crate::units::units_of(options.field_flags.units, &samples).0;
    let site_text = match (wmm.as_mut(), reference) {
        (Some(w), Some(f)) => crate::site::site_lines(w, f.field, units),
        _ => String::new(),
    };
    let inclination = crate::site::inclination(&options.field_flags)?;
    let heading = match (acc, reference) {
        (Some(a), Some(c)) => {
            Some(crate::accel::analyse(&samples.points, &a, &c, inclination, overall_json.predicted_error))
        }
        _ => None,
    };
    let heading_text = heading
        .as_ref()
        .map(|h| crate::accel::lines(h, wmm.as_ref(), samples.points.len()))
        .unwrap_or_default();
    if let Some(why) = crate::accel::over_limit(options.max_heading_error, heading.as_ref())? {
        overall_json.verdict = Verdict::Reject;
        overall_json.reasons.insert(0, why);
    }
    let mut windows_json: Vec<JudgementJson> = windows.iter().map(JudgementJson::new).collect();
    if accel {
        for j in std::iter::once(&mut overall_json).chain(windows_json.iter_mut()) {
            crate::accel::judgement_for_accelerometer(&mut j.reasons, &mut j.missing_directions);
        }
    }
    let report = JudgeReport {
        source: samples.source.clone(),
        overall: overall_json,
        windows: windows_json,
        inclination,
        instance: samples.instance,
        wmm,
        heading,
    };
    let mut lines = String::new();
    if accel {
        lines += "sensor    accelerometer (--sensor accel)\n";
    } else {
        if let Some(f) = reference {
            lines += &crate::units::field_line_of(f.field, options.field_flags.units, &samples);
        }
        lines += &site_text;
        lines += &heading_text;
        lines += &crate::units::gyro_hint(&samples, &options.gyro);
    }
    let columns = format!("{} ({})", samples.columns.join(", "), samples.column_note);
    Ok(Judged::Sphere { report: Box::new(report), columns, lines })
}
