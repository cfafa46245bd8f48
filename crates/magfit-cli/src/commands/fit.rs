use crate::args::{FitArgs, FitFormat};
use crate::error::CliError;
use crate::output::FitReport;

/// `magfit fit FILE [MORE…]`: the output and the exit code (0, or 2 when a file of many
/// failed; one file's failure is the error).
pub fn run(args: &FitArgs) -> Result<(String, u8), CliError> {
    if args.more.is_empty() {
        return run_one(args, &args.input).map(|text| (text, crate::error::EXIT_OK));
    }
    let format = args.format.unwrap_or(FitFormat::Text);
    if !matches!(format, FitFormat::Text | FitFormat::Json | FitFormat::JsonLines) {
        return Err(CliError::input("--format", None, "with several files: text, json or json-lines".into()));
    }
    if args.output.is_some() || args.truth.is_some() {
        return Err(CliError::input("-o", None, "-o and --truth take one input file".into()));
    }
    Ok(super::many_files(&args.input, &args.more, format == FitFormat::JsonLines, |input| {
        run_one(args, input)
    }))
}

fn run_one(args: &FitArgs, input: &crate::args::InputArgs) -> Result<String, CliError> {
    if args.reference.orientation.is_some() {
        return super::oriented::run(args, input);
    }
    let accel = args.sensor == crate::args::Sensor::Accel;
    if args.vehicle && !accel {
        return vehicle(args, input, "--vehicle");
    }
    let (mut samples, found) = super::read_magnetometers(input)?;
    if found.len() >= 2 {
        return several(args, input, &found);
    }
    if args.attitude {
        return super::attitude::run(args, input, samples);
    }
    let mut known = args.known;
    if accel {
        let g = super::heading::as_accelerometer(&mut samples, &input.file, &args.accel, &args.gyro)?;
        known.field = known.field.or(g);
    }
    let options =
        magfit::Options { model: args.model, refine: !args.no_refine, ..args.judge.pipeline(known, None) };
    // Read before the readings are handed over (its check counts them).
    let device_id = (input.file != "-").then(|| magfit_io::input::device_id(&samples, &input.file)).flatten();
    // The readings are not needed after the fit: handed over, so that the judgement can
    // gather the inliers in place.
    let acc = match accel {
        false => super::heading::accelerometer(&samples, &input.file, &args.accel, Some(&args.gyro))?,
        true => None,
    };
    // A vehicle's level turns, chosen by themselves.
    if let Some(why) = super::vehicle::chosen(acc.as_ref(), &samples, accel, &input.file) {
        return vehicle(args, input, why);
    }
    super::vehicle::no_deviation_here(args.heading_column.as_deref())?;
    // The gyroscope calibrates a magnetometer, not an accelerometer.
    let gyro = if accel { super::heading::no_gyro() } else { args.gyro.clone() };
    let calibrated = super::calibrate_keeping(&mut samples, &input.file, &gyro, &options, acc.is_some())?;
    let fit = calibrated.fit().map_err(|e| super::fit_error(&samples, e.clone()))?;
    let mut report =
        FitReport::new(&samples.source, &samples.columns, &samples.column_note, fit, &calibrated.judgement);
    report.outliers = super::with_times(&samples, &input.file, report.outliers.take());
    report.instance = samples.instance;
    if accel {
        super::heading::judgement_for_accelerometer(&mut report.reasons, &mut report.missing_directions);
        report.sensor = Some("accel".into());
    }
    report.device_id = device_id;
    let format = args.format.unwrap_or_else(|| args.output.as_deref().map_or(FitFormat::Text, format_of));
    let units = super::units_of(args.field_flags.units, &samples).0;
    report.inclination = super::inclination(&args.field_flags)?;
    // The site's field, and the fitted one against it.
    let mut wmm = super::site(&args.field_flags.site)?;
    let mut site_text =
        wmm.as_mut().map(|w| super::site_lines(w, fit.calibration.field, units)).unwrap_or_default();
    // The site's F in the input's units is the field's strength, unless --field gives one
    // or the fitted field is too far from it to be the Earth's (then it stays the data's).
    if let (Some(w), Some(ratio), None, false) =
        (wmm.as_ref(), wmm.as_ref().and_then(|w| w.field_ratio), args.known.field, accel)
    {
        if (ratio - 1.0).abs() <= magfit::site::FIELD_TOLERANCE {
            let scale = 1.0 / ratio;
            report.matrix = report.matrix.map(|row| row.map(|m| m * scale));
            report.field *= scale;
            report.residual_rms_units *= scale;
            let unit = units.map_or("input units", |u| u.name());
            site_text += &format!(
                "          the calibration is scaled to it: |calibrated| = {} {unit} ({:.0} nT); --field F sets another\n",
                crate::output::sig(report.field),
                w.field.field_nt
            );
        }
    }
    report.heading = acc.map(|a| {
        super::heading::analyse(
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
        .map(|h| super::heading::lines(h, wmm.as_ref(), samples.points.len()))
        .unwrap_or_default();
    if let Some(why) = super::heading::over_limit(args.max_heading_error, report.heading.as_ref())? {
        report.verdict = magfit::judge::Verdict::Reject;
        report.reasons.insert(0, why);
    }
    report.wmm = wmm;
    let needs_units = matches!(format, FitFormat::Ardupilot | FitFormat::Px4 | FitFormat::Ros);
    let gauss = if needs_units { gauss_of(units)? } else { 1.0 };
    let render = |format: FitFormat| match format {
        FitFormat::Text => report.text(),
        FitFormat::Json => report.json(),
        FitFormat::JsonLines => serde_json::to_string(&report).expect("plain data serialises") + "\n",
        FitFormat::C => report.c_header(),
        FitFormat::Rust => report.rust_source(),
        FitFormat::Ardupilot => report.ardupilot_params(gauss),
        FitFormat::Px4 => report.px4_params(gauss),
        FitFormat::Ros => report.ros_params(gauss),
    };
    // Whether the field is the Earth's in the units given, or which units it looks like.
    let plausibility = Some(match accel {
        true => format!(
            "sensor    accelerometer: {}\n",
            match known.field {
                Some(g) => format!("scaled so that gravity reads {g} (its unit, as the readings' size says)"),
                None => "the readings' unit is neither m/s² nor g: say --field G in it".to_string(),
            }
        ),
        false => {
            super::field_line_of(fit.calibration.field, args.field_flags.units, &samples)
                + &site_text
                + &heading_text
                + &super::gyro_hint(&samples, &args.gyro)
        }
    });
    let against = match &args.truth {
        Some(path) => Some(truth_line(path, &fit.calibration)?),
        None => None,
    };
    let with_truth = |text: String| {
        let text = text + plausibility.as_deref().unwrap_or("");
        match &against {
            Some(line) => text + line,
            None => text,
        }
    };
    match &args.output {
        Some(path) => {
            super::write_file(path, &render(format))?;
            Ok(with_truth(report.text()))
        }
        None => match format {
            FitFormat::Text => Ok(with_truth(report.text())),
            other => Ok(render(other)),
        },
    }
}

/// Gauss per input unit, which ArduPilot's, PX4's and ROS's parameters need.
fn gauss_of(units: Option<crate::args::Units>) -> Result<f64, CliError> {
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

/// `magfit fit --vehicle` (or of planar data): the level-turn calibration, as text, or as
/// JSON (which `apply` reads).
fn vehicle(
    args: &FitArgs,
    input: &crate::args::InputArgs,
    chosen_by: &'static str,
) -> Result<String, CliError> {
    let (report, units) = super::vehicle::calibrate(&super::vehicle::VehicleArgs {
        input,
        known: args.known,
        field_flags: &args.field_flags,
        accel: &args.accel,
        gyro: &args.gyro,
        max_heading_error: args.max_heading_error,
        heading_column: args.heading_column.as_deref(),
        heading_true: args.heading_true,
        chosen_by,
    })?;
    let format = args.format.unwrap_or_else(|| args.output.as_deref().map_or(FitFormat::Text, format_of));
    let gauss = || gauss_of(units);
    let fit_report = report.as_fit_report();
    let render = |format: FitFormat| -> Result<String, CliError> {
        Ok(match format {
            FitFormat::Text => report.text(),
            FitFormat::Json => report.json(),
            FitFormat::JsonLines => serde_json::to_string(&report).expect("plain data serialises") + "\n",
            FitFormat::C => fit_report.c_header(),
            FitFormat::Rust => fit_report.rust_source(),
            FitFormat::Ardupilot => fit_report.ardupilot_params(gauss()?),
            FitFormat::Px4 => fit_report.px4_params(gauss()?),
            FitFormat::Ros => fit_report.ros_params(gauss()?),
        })
    };
    match &args.output {
        Some(path) => {
            super::write_file(path, &render(format)?)?;
            Ok(report.text())
        }
        None => render(format),
    }
}

/// `magfit fit` of a file with several magnetometers: each calibrated on its own, the
/// outputs one after another (text, JSON lines, and the parameter files, which name each
/// compass's parameters by its number).
fn several(
    args: &FitArgs,
    input: &crate::args::InputArgs,
    found: &[magfit_io::input::Instance],
) -> Result<String, CliError> {
    let format = args.format.unwrap_or_else(|| args.output.as_deref().map_or(FitFormat::Text, format_of));
    if !matches!(format, FitFormat::Text | FitFormat::JsonLines | FitFormat::Ardupilot | FitFormat::Px4) {
        return Err(CliError::input(
            &input.file,
            None,
            format!(
                "{} magnetometers in this file: --instance N picks one; --format text, json-lines, ardupilot or px4 \
                 takes them all",
                found.len()
            ),
        ));
    }
    let each = |format: FitFormat| -> Result<String, CliError> {
        let mut parts = Vec::new();
        for i in found {
            let one = crate::args::InputArgs { instance: Some(i.number), ..input.clone() };
            let one_args = FitArgs { format: Some(format), output: None, ..args.clone() };
            let text = run_one(&one_args, &one)?;
            parts.push(match format {
                FitFormat::Text => format!("magnetometer {} ({})\n{text}", i.number, i.label),
                _ => text,
            });
        }
        Ok(parts.join(if format == FitFormat::Text { "\n" } else { "" }))
    };
    match &args.output {
        Some(path) => {
            super::write_file(path, &each(format)?)?;
            each(FitFormat::Text)
        }
        None => each(format),
    }
}

/// The format a file's extension asks for; JSON (what `apply` reads) when it says none.
pub(crate) fn format_of(path: &std::path::Path) -> FitFormat {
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

/// `vs truth` for a simulated truth file: ε and the heading error it means.
fn truth_line(path: &std::path::Path, calibration: &magfit::Calibration) -> Result<String, CliError> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|e| CliError::input(&name, None, format!("cannot read: {e}")))?;
    let doc: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| CliError::input(&name, Some(e.line()), format!("not a truth file: {e}")))?;
    let truth: magfit::Distortion = serde_json::from_value(doc["distortion"].clone())
        .map_err(|e| CliError::input(&name, None, format!("not a truth file (its distortion): {e}")))?;
    let e = magfit::vector_error(calibration, &truth);
    // A vector error ε tilts the horizontal field by about ε / cos(inclination) radians.
    let inclination = doc["inclination_deg"].as_f64().unwrap_or(0.0);
    let heading = (e / inclination.to_radians().cos().abs().max(1e-3)).to_degrees();
    Ok(format!(
        "vs truth  ε {} against {name}: about {heading:.2}° of heading at its inclination of {inclination}°\n",
        crate::output::pct(e)
    ))
}
