//! `fit`: which calibration a recording gets, and its answer.
//!
//! The path is chosen in this order, each saying why: a reference orientation
//! (`orientation`), a vehicle's level turns (`vehicle`, or readings that lie on a plane,
//! or a level accelerometer beside them), each of several magnetometers in turn, the
//! vehicle's own attitude (`attitude`, or a log that holds it and the site), else the sphere (the paper's ellipsoid fit,
//! judged), with the accelerometer as the sensor when `sensor` says so.

use crate::options::{FitFormat, Options, Sensor, Units};
use crate::reading::Input;
use crate::Error as CliError;
use magfit_io::input::Instance;
use magfit_io::output::{AttitudeReport, FitReport, OrientedReport, PlanarReport};

/// The sphere path's answer: the report, and the lines its text adds (the field against
/// the units and the site, the heading, a gyroscope's hint, the truth).
#[derive(Debug, Clone)]
pub struct SphereAnswer {
    pub report: FitReport,
    pub lines: String,
    pub units: Option<Units>,
}

/// What `fit` answers: the calibration(s) of the path taken, each with its report.
#[derive(Debug, Clone)]
pub enum Answer {
    /// The ellipsoid fit of readings that turned over, judged.
    Sphere(Box<SphereAnswer>),
    /// A vehicle's level turns.
    Vehicle { report: Box<PlanarReport>, units: Option<Units> },
    /// Against the vehicle's own attitude and the site's field; `gauss` per input unit.
    Attitude { report: Box<AttitudeReport>, gauss: f64 },
    /// Against a reference orientation.
    Oriented(Box<OrientedReport>),
    /// Each magnetometer of a file that holds several, or why it has no answer.
    Several { source: String, each: Vec<(Instance, Result<Answer, CliError>)> },
}

impl Answer {
    /// The path taken: `sphere`, `vehicle`, `attitude`, `oriented` or `several`.
    pub fn path(&self) -> &'static str {
        match self {
            Answer::Sphere(_) => "sphere",
            Answer::Vehicle { .. } => "vehicle",
            Answer::Attitude { .. } => "attitude",
            Answer::Oriented(_) => "oriented",
            Answer::Several { .. } => "several",
        }
    }

    /// The text a person reads (an error only for a magnetometer of several that has
    /// no answer).
    pub fn text(&self) -> Result<String, CliError> {
        self.render(FitFormat::Text)
    }

    /// The JSON document (`magfit fit --format json`; JSON lines for several
    /// magnetometers).
    pub fn json(&self) -> Result<String, CliError> {
        match self {
            Answer::Several { .. } => self.render(FitFormat::JsonLines),
            _ => self.render(FitFormat::Json),
        }
    }

    /// The answer in `format`; an error when the path has no such output (or it needs
    /// units the input does not state).
    pub fn render(&self, format: FitFormat) -> Result<String, CliError> {
        Ok(match self {
            Answer::Sphere(a) => {
                let report = &a.report;
                match format {
                    FitFormat::Text => report.text() + &a.lines,
                    FitFormat::Json => report.json(),
                    FitFormat::JsonLines => json_line(report),
                    FitFormat::C => report.c_header(),
                    FitFormat::Rust => report.rust_source(),
                    FitFormat::Ardupilot => report.ardupilot_params(gauss_of(a.units)?),
                    FitFormat::Px4 => report.px4_params(gauss_of(a.units)?),
                    FitFormat::Ros => report.ros_params(gauss_of(a.units)?),
                }
            }
            Answer::Vehicle { report, units } => {
                let fit_report = || report.as_fit_report();
                match format {
                    FitFormat::Text => report.text(),
                    FitFormat::Json => report.json(),
                    FitFormat::JsonLines => json_line(report.as_ref()),
                    FitFormat::C => fit_report().c_header(),
                    FitFormat::Rust => fit_report().rust_source(),
                    FitFormat::Ardupilot => fit_report().ardupilot_params(gauss_of(*units)?),
                    FitFormat::Px4 => fit_report().px4_params(gauss_of(*units)?),
                    FitFormat::Ros => fit_report().ros_params(gauss_of(*units)?),
                }
            }
            Answer::Attitude { report, gauss } => match format {
                FitFormat::Text => report.text(),
                FitFormat::Json => report.json(),
                FitFormat::JsonLines => json_line(report.as_ref()),
                FitFormat::C => report.c_header(),
                FitFormat::Rust => report.rust_source(),
                FitFormat::Ardupilot => report.ardupilot_params(*gauss),
                FitFormat::Px4 => report.px4_params(*gauss),
                FitFormat::Ros => report.ros_params(*gauss),
            },
            Answer::Oriented(report) => match format {
                FitFormat::Json => report.json(),
                FitFormat::Text => report.text(),
                _ => {
                    return Err(CliError::input("--format", None, "with --orientation: text or json".into()))
                }
            },
            Answer::Several { source, each } => {
                if !matches!(
                    format,
                    FitFormat::Text | FitFormat::JsonLines | FitFormat::Ardupilot | FitFormat::Px4
                ) {
                    return Err(CliError::input(
                        source,
                        None,
                        format!(
                            "{} magnetometers in this file: --instance N picks one; --format text, json-lines, \
                             ardupilot or px4 takes them all",
                            each.len()
                        ),
                    ));
                }
                let mut parts = Vec::new();
                for (i, answer) in each {
                    let text = answer.as_ref().map_err(Clone::clone)?.render(format)?;
                    parts.push(match format {
                        FitFormat::Text => format!("magnetometer {} ({})\n{text}", i.number, i.label),
                        _ => text,
                    });
                }
                parts.join(if format == FitFormat::Text { "\n" } else { "" })
            }
        })
    }

    /// What `fit` writes for `-o FILE` (`None` without one) and what it shows: the
    /// format asked, else the one the file's extension says; with a file, the text is
    /// shown beside it.
    pub fn outputs(
        &self,
        format: Option<FitFormat>,
        file: Option<&std::path::Path>,
    ) -> Result<(Option<String>, String), CliError> {
        if let Answer::Oriented(report) = self {
            // The orientation's document is JSON whatever the file is called.
            let written = file.map(|_| report.json());
            return Ok((written, self.render(format.unwrap_or(FitFormat::Text))?));
        }
        let format = format.unwrap_or_else(|| file.map_or(FitFormat::Text, format_of));
        match file {
            Some(_) => Ok((Some(self.render(format)?), self.text()?)),
            None => Ok((None, self.render(format)?)),
        }
    }
}

/// One JSON line of a report (`--format json-lines`).
pub fn json_line<T: serde::Serialize>(report: &T) -> String {
    serde_json::to_string(report).expect("plain data serialises") + "\n"
}

/// Calibrate `input` as `magfit fit` does: the path the options and the data call for.
pub fn fit(input: &Input, options: &Options) -> Result<Answer, CliError> {
    if options.reference.orientation.is_some() {
        return crate::oriented::run(options, input).map(|r| Answer::Oriented(Box::new(r)));
    }
    let accel = options.sensor == Sensor::Accel;
    if options.vehicle && !accel {
        return vehicle(options, input, "--vehicle");
    }
    let (mut samples, found) = crate::reading::read_magnetometers(input)?;
    if found.len() >= 2 {
        let mut each = Vec::new();
        for i in found {
            // An error is said when the answer is shown, after what the format allows.
            let answer = fit(&input.with_instance(Some(i.number)), options);
            each.push((i, answer));
        }
        return Ok(Answer::Several { source: input.source.name(), each });
    }
    if let Some(chosen_by) = crate::attitude::chosen(options, input, &samples) {
        let (report, gauss) = crate::attitude::run(options, input, samples, chosen_by)?;
        return Ok(Answer::Attitude { report: Box::new(report), gauss });
    }
    let mut known = options.known;
    if accel {
        let g = crate::accel::as_accelerometer(&mut samples, &input.source, &options.accel, &options.gyro)?;
        known.field = known.field.or(g);
    }
    let pipeline = magfit::Options {
        model: options.model,
        refine: !options.no_refine,
        noise_correction: !options.no_noise_correction,
        ..options.judge.pipeline(known, None)
    };
    // Read before the readings are handed over (its check counts them).
    let device_id =
        (!input.is_stdin()).then(|| magfit_io::input::device_id(&samples, &input.source)).flatten();
    let acc = match accel {
        false => crate::accel::accelerometer(&samples, &input.source, &options.accel, Some(&options.gyro))?,
        true => None,
    };
    // A vehicle's level turns, chosen by themselves.
    if let Some(why) = crate::vehicle::chosen(acc.as_ref(), &samples, accel, &input.source) {
        return vehicle(options, input, why);
    }
    crate::vehicle::no_deviation_here(options.heading_column.as_deref())?;
    // The gyroscope calibrates a magnetometer, not an accelerometer.
    let gyro = if accel { crate::accel::no_gyro() } else { options.gyro.clone() };
    let calibrated =
        crate::reading::calibrate_keeping(&mut samples, &input.source, &gyro, &pipeline, acc.is_some())?;
    let fit = calibrated.fit().map_err(|e| crate::reading::fit_error(&samples, e.clone()))?;
    let mut report =
        FitReport::new(&samples.source, &samples.columns, &samples.column_note, fit, &calibrated.judgement);
    report.outliers = crate::reading::with_times(&samples, &input.source, report.outliers.take());
    report.instance = samples.instance;
    if accel {
        crate::accel::judgement_for_accelerometer(&mut report.reasons, &mut report.missing_directions);
        report.sensor = Some("accel".into());
    }
    report.device_id = device_id;
    let units = crate::units::units_of(options.field_flags.units, &samples).0;
    report.inclination = crate::site::inclination(&options.field_flags)?;
    // The site's field, and the fitted one against it.
    let mut wmm = crate::site::site(&options.field_flags.site)?;
    let mut site_text =
        wmm.as_mut().map(|w| crate::site::site_lines(w, fit.calibration.field, units)).unwrap_or_default();
    // The site's F in the input's units is the field's strength, unless a field is given
    // or the fitted field is too far from it to be the Earth's (then it stays the data's).
    if let (Some(w), Some(ratio), None, false) =
        (wmm.as_ref(), wmm.as_ref().and_then(|w| w.field_ratio), options.known.field, accel)
    {
        if (ratio - 1.0).abs() <= magfit::site::FIELD_TOLERANCE {
            let scale = 1.0 / ratio;
            report.matrix = report.matrix.map(|row| row.map(|m| m * scale));
            report.field *= scale;
            report.residual_rms_units *= scale;
            let unit = units.map_or("input units", |u| u.name());
            site_text += &format!(
                "          the calibration is scaled to it: |calibrated| = {} {unit} ({:.0} nT); --field F sets another\n",
                magfit_io::output::sig(report.field),
                w.field.field_nt
            );
        }
    }
    report.heading = acc.map(|a| {
        crate::accel::analyse(
            &samples.points,
            &a,
            &fit.calibration,
            report.inclination,
            report.predicted_error,
        )
    });
    let heading_text = report
        .heading
        .as_ref()
        .map(|h| crate::accel::lines(h, wmm.as_ref(), samples.points.len()))
        .unwrap_or_default();
    if let Some(why) = crate::accel::over_limit(options.max_heading_error, report.heading.as_ref())? {
        report.verdict = magfit::judge::Verdict::Reject;
        report.reasons.insert(0, why);
    }
    report.wmm = wmm;
    // Whether the field is the Earth's in the units given, or which units it looks like.
    let mut lines = match accel {
        true => format!(
            "sensor    accelerometer: {}\n",
            match known.field {
                Some(g) => format!("scaled so that gravity reads {g} (its unit, as the readings' size says)"),
                None => "the readings' unit is neither m/s² nor g: say --field G in it".to_string(),
            }
        ),
        false => {
            crate::units::field_line_of(fit.calibration.field, options.field_flags.units, &samples)
                + &site_text
                + &heading_text
                + &crate::units::gyro_hint(&samples, &options.gyro)
        }
    };
    if let Some(truth) = &options.truth {
        lines += &truth.line(&fit.calibration);
    }
    Ok(Answer::Sphere(Box::new(SphereAnswer { report, lines, units })))
}

/// Gauss per input unit, which ArduPilot's, PX4's and ROS's parameters need.
pub fn gauss_of(units: Option<Units>) -> Result<f64, CliError> {
    match units.map(|u| u.gauss()) {
        Some(Some(gauss)) => Ok(gauss),
        None => Err(CliError::input(
            "--units",
            None,
            "ArduPilot's, PX4's and ROS's parameters have units of their own (milligauss, gauss): say the \
                 input's, e.g. --units uT"
                .into(),
        )),
        Some(None) => Err(CliError::input(
            "--units",
            None,
            "counts have no fixed size in gauss: ArduPilot's, PX4's and ROS's parameters need the input in \
                 uT, nT, T, gauss or mG"
                .into(),
        )),
    }
}

/// The level-turn calibration, as `fit` answers it.
fn vehicle(options: &Options, input: &Input, chosen_by: &'static str) -> Result<Answer, CliError> {
    let (report, units) =
        crate::vehicle::calibrate(&crate::vehicle::VehicleArgs::of(options, input, chosen_by))?;
    Ok(Answer::Vehicle { report: Box::new(report), units })
}

/// The format a file's extension asks for; JSON (what `apply` reads) when it says none.
pub fn format_of(path: &std::path::Path) -> FitFormat {
    match path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
        Some("h" | "c" | "hpp") => FitFormat::C,
        Some("rs") => FitFormat::Rust,
        Some("txt") => FitFormat::Text,
        Some("param" | "parm") => FitFormat::Ardupilot,
        Some("params") => FitFormat::Px4,
        Some("yaml" | "yml") => FitFormat::Ros,
        _ => FitFormat::Json,
    }
}
