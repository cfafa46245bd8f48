use crate::args::{Format, JudgeArgs};
use crate::error::CliError;
use crate::output::{JudgeReport, JudgementJson};
use magfit::judge::Verdict;

/// `magfit judge FILE [MORE…]`: the output and the exit code — 0 when every verdict is
/// accept, 1 when one is reject, 2 when a file of many could not be judged.
pub fn run(args: &JudgeArgs) -> Result<(String, u8), CliError> {
    use crate::error::{EXIT_OK, EXIT_REJECT};
    let code = |accept: bool| if accept { EXIT_OK } else { EXIT_REJECT };
    if args.more.is_empty() && args.input.instance.is_none() {
        let (_, found) = super::read_magnetometers(&args.input)?;
        if found.len() >= 2 {
            return several(args, &found).map(|(text, accept)| (text, code(accept)));
        }
    }
    if args.more.is_empty() {
        return run_one(args, &args.input).map(|(text, accept)| (text, code(accept)));
    }
    let rejected = std::sync::atomic::AtomicBool::new(false);
    let (text, status) =
        super::many_files(&args.input, &args.more, args.format == Format::JsonLines, |input| {
            run_one(args, input).map(|(text, accept)| {
                if !accept {
                    rejected.store(true, std::sync::atomic::Ordering::Relaxed);
                }
                text
            })
        });
    let status = if status == EXIT_OK && rejected.into_inner() { EXIT_REJECT } else { status };
    Ok((text, status))
}

/// A file with several magnetometers: each judged on its own, one after another (text,
/// or a JSON line each); accept when every one is.
fn several(args: &JudgeArgs, found: &[magfit_io::input::Instance]) -> Result<(String, bool), CliError> {
    if args.format == Format::Json {
        return Err(CliError::input(
            &args.input.file,
            None,
            format!(
                "{} magnetometers in this file: --instance N picks one; --format text or json-lines judges them all",
                found.len()
            ),
        ));
    }
    let mut out = String::new();
    let mut all = true;
    for i in found {
        let one = crate::args::InputArgs { instance: Some(i.number), ..args.input.clone() };
        let (text, accept) = run_one(args, &one)?;
        all &= accept;
        match args.format {
            Format::Text => {
                if !out.is_empty() {
                    out.push('\n');
                }
                out.push_str(&format!("magnetometer {} ({})\n{text}", i.number, i.label));
            }
            _ => out.push_str(&text),
        }
    }
    Ok((out, all))
}

/// One file: the output and whether the overall verdict is accept.
fn run_one(args: &JudgeArgs, input: &crate::args::InputArgs) -> Result<(String, bool), CliError> {
    super::inclination(&args.field_flags)?;
    let accel = args.sensor == crate::args::Sensor::Accel;
    let vehicle = |chosen_by: &'static str| -> Result<(String, bool), CliError> {
        let (report, _) = super::vehicle::calibrate(&super::vehicle::VehicleArgs {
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
        let accepted = report.verdict == Verdict::Accept;
        Ok((
            match args.format {
                Format::Text => report.text(),
                Format::Json => report.json(),
                Format::JsonLines => serde_json::to_string(&report).expect("plain data serialises") + "\n",
            },
            accepted,
        ))
    };
    if args.vehicle && !accel {
        return vehicle("--vehicle");
    }
    let mut samples = super::read_input(input)?;
    let mut known = args.known;
    if accel {
        let g = super::heading::as_accelerometer(&mut samples, &input.file, &args.accel, &args.gyro)?;
        known.field = known.field.or(g);
    }
    let options = args.judge.pipeline(known, args.window.window);
    let acc = match accel {
        false => super::heading::accelerometer(&samples, &input.file, &args.accel, Some(&args.gyro))?,
        true => None,
    };
    // A vehicle's level turns, chosen by themselves.
    if let Some(why) = super::vehicle::chosen(acc.as_ref(), &samples, accel, &input.file) {
        return vehicle(why);
    }
    super::vehicle::no_deviation_here(args.heading_column.as_deref())?;
    // The gyroscope calibrates a magnetometer, not an accelerometer.
    let gyro = if accel { super::heading::no_gyro() } else { args.gyro.clone() };
    let calibrated = super::calibrate_keeping(&mut samples, &input.file, &gyro, &options, acc.is_some())?;
    let (overall, windows) = (&calibrated.judgement, &calibrated.windows);
    let reference = calibrated.calibration().copied();
    let mut overall_json = JudgementJson::new(overall);
    overall_json.outliers = super::with_times(&samples, &input.file, overall_json.outliers.take());
    // The site's field, and the fitted one against it.
    let mut wmm = super::site(&args.field_flags.site)?;
    let units = super::units_of(args.field_flags.units, &samples).0;
    let site_text = match (wmm.as_mut(), reference) {
        (Some(w), Some(f)) => super::site_lines(w, f.field, units),
        _ => String::new(),
    };
    let inclination = super::inclination(&args.field_flags)?;
    let heading = match (acc, reference) {
        (Some(a), Some(c)) => {
            Some(super::heading::analyse(&samples.points, &a, &c, inclination, overall_json.predicted_error))
        }
        _ => None,
    };
    let heading_text = heading
        .as_ref()
        .map(|h| super::heading::lines(h, wmm.as_ref(), samples.points.len()))
        .unwrap_or_default();
    if let Some(why) = super::heading::over_limit(args.max_heading_error, heading.as_ref())? {
        overall_json.verdict = Verdict::Reject;
        overall_json.reasons.insert(0, why);
    }
    let mut windows_json: Vec<JudgementJson> = windows.iter().map(JudgementJson::new).collect();
    if accel {
        for j in std::iter::once(&mut overall_json).chain(windows_json.iter_mut()) {
            super::heading::judgement_for_accelerometer(&mut j.reasons, &mut j.missing_directions);
        }
    }
    let accepted = overall_json.verdict == Verdict::Accept;
    let report = JudgeReport {
        source: samples.source.clone(),
        overall: overall_json,
        windows: windows_json,
        inclination,
        instance: samples.instance,
        wmm,
        heading,
    };
    let text = match args.format {
        Format::Text => {
            let mut text = report
                .text(&samples.source, &format!("{} ({})", samples.columns.join(", "), samples.column_note));
            if accel {
                text += "sensor    accelerometer (--sensor accel)\n";
            } else {
                if let Some(f) = reference {
                    text += &super::field_line_of(f.field, args.field_flags.units, &samples);
                }
                text += &site_text;
                text += &heading_text;
                text += &super::gyro_hint(&samples, &args.gyro);
            }
            text
        }
        Format::Json => serde_json::to_string_pretty(&report).expect("plain data serialises") + "\n",
        Format::JsonLines => serde_json::to_string(&report).expect("plain data serialises") + "\n",
    };
    Ok((text, accepted))
}
