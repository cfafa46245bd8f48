use crate::args::{FitArgs, FitFormat};
use crate::error::CliError;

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
    let answer = magfit_analysis::fit(&super::input(input), &options(args)?)?;
    let (written, shown) = answer.outputs(args.format, args.output.as_deref())?;
    if let (Some(path), Some(text)) = (&args.output, written) {
        super::write_file(path, &text)?;
    }
    Ok(shown)
}

/// The analysis's options, from the flags (the truth file read).
pub fn options(args: &FitArgs) -> Result<magfit_analysis::Options, CliError> {
    let truth = match &args.truth {
        Some(path) => {
            let (name, text) = super::read_file(path, "")?;
            Some(magfit_analysis::truth::Truth::parse(&name, &text)?)
        }
        None => None,
    };
    Ok(magfit_analysis::Options {
        input: args.input.flags.clone(),
        model: args.model,
        no_refine: args.no_refine,
        no_noise_correction: args.no_noise_correction,
        known: args.known,
        field_flags: args.field_flags.clone(),
        judge: args.judge,
        reference: args.reference.clone(),
        gyro: args.gyro.clone(),
        accel: args.accel.clone(),
        max_heading_error: args.max_heading_error,
        vehicle: args.vehicle,
        heading_column: args.heading_column.clone(),
        heading_true: args.heading_true,
        mount: args.mount.clone(),
        attitude: args.attitude.attitude,
        no_attitude: args.attitude.no_attitude,
        attitude_model: args.attitude.attitude_model,
        sensor: args.sensor,
        window: None,
        truth,
    })
}
